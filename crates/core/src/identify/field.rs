//! The field preset: what the service does by default.
//!
//! 1. A Fourier fit of the beam angle against the crank-angle reading puts
//!    BDC at the reading where the beam angle is highest: the start of the
//!    crank-zero offset, whatever the sensor's zero (unless declared).
//! 2. For each rotation (both unless declared), the global stage: CEPSO (or
//!    PSO) over `[L, P, H, L_B]` in multiples of R_m and a shift of the zero
//!    of up to [`field_defaults::SHIFT_LIMIT_DEG`], with R fixed at R_m (so
//!    no rescaling by eq 15 is needed), on eq 11 over a subsample spread
//!    evenly in crank angle, stopping when the swarm stagnates; restarted
//!    while f > Delta.
//! 3. The robust weighted beam-angle fit of [`beam_fit`] from there, the
//!    offset free; the rotation whose fit has the higher likelihood wins.
//! 4. L_A by the least-squares slope of eq 14 over the inliers, the
//!    uncertainty and the verdict.

use crate::model::kinematics::theta_at_q;
use crate::model::lever::bottom_crank_angle;
use crate::model::{CrankFrame, Kinematics, LeverClass, Linkage, Rotation, Stroke, TiltConvention};
use std::ops::ControlFlow;

use crate::optimize::{Bounds, Progress, RunReport, Termination};

use super::beam_fit::{self, BeamData, BeamFit, FitStart};
use super::config::field_defaults;
use super::config::GlobalObjective;
use super::front_arm::{self, FrontArmEstimate, FrontArmMethod};
use super::lever;
use super::objective::{BeamAngleObjective, CrankAngleObjective, FieldBox, FieldCost, ShiftedObjective};
use super::quality::{self, Evidence};
use super::stroke::{self, HarmonicFit};
use super::uncertainty::{theta_bottom_variance, uncertainty, Uncertainty};
use super::{
    spread_in_phase, warnings, Identification, IdentifyConfig, IdentifyError, IdentifyProgress, Measurements,
};
use crate::optimize::Observer;

/// Fraction of a range within which a length counts as at the box's edge.
const EDGE_MARGIN: f64 = 0.005;

#[derive(Clone)]
struct Candidate {
    global: RunReport,
    linkage: Linkage,
    frame: CrankFrame,
    /// The fit on the subsample.
    pre: Option<BeamFit>,
    /// The fit on every sample.
    fit: Option<BeamFit>,
    search: FieldBox,
}

/// The runner-up rotation is fitted on every sample too unless the
/// subsample puts it behind by this many times the ambiguity margin.
const FULL_FIT_MARGIN: f64 = 3.0;
/// A fit's residual spread may exceed the smooth curve's by this factor...
const FIT_FACTOR: f64 = 1.5;
/// ...plus this much (deg), for records so clean that both are rounding.
const FIT_FLOOR_DEG: f64 = 0.005;

fn nll(f: &Option<BeamFit>) -> f64 {
    f.as_ref().map_or(f64::INFINITY, |f| f.neg_log_likelihood)
}

/// Paper-frame crank angles (rad) of the readings.
pub(super) fn paper_angles(reading_deg: &[f64], frame: &CrankFrame) -> Vec<f64> {
    reading_deg.iter().map(|r| frame.to_paper(*r)).collect()
}

/// The stroke of each sample: by the model where the linkage works, else
/// by the Fourier fit.
pub(super) fn strokes_at(
    linkage: &Linkage,
    phi: &[f64],
    fallback: impl FnOnce() -> Vec<Stroke>,
) -> Vec<Stroke> {
    match Kinematics::new(*linkage) {
        Ok(k) => phi.iter().map(|p| k.stroke_at(*p)).collect(),
        Err(_) => fallback(),
    }
}

/// One reading of the record: the tilt taken with a sign, and what the
/// fit needs of it.
struct Reading {
    beam_sign: f64,
    rotation: Rotation,
    bdc0: f64,
    /// Index of this sign's [`Signed`] among those fitted.
    signed: usize,
}

/// Everything about one sign of the tilt that the readings of that sign
/// share.
struct Signed {
    beam: Vec<f64>,
    harmonic: HarmonicFit,
    beam_sub: Vec<f64>,
    beam_data: BeamData,
    beam_sub_data: BeamData,
}

impl Signed {
    fn new(sign: f64, tilt: &[f64], reading: &[f64], sub: &[usize]) -> Option<Self> {
        let beam: Vec<f64> = tilt.iter().map(|t| sign * t).collect();
        let harmonic = HarmonicFit::new(&beam, reading)?;
        let beam_data = BeamData::new(&beam, reading);
        Some(Signed {
            beam_sub: sub.iter().map(|&i| beam[i]).collect(),
            beam_sub_data: beam_data.subset(sub),
            beam_data,
            harmonic,
            beam,
        })
    }
}

/// A run of the global stage on one sign of the tilt is given up from
/// this iteration on...
const GIVE_UP_AFTER: usize = 8;
/// ...once its best objective is this many times the final one of a
/// reading of the other sign that fits...
const GIVE_UP_FACTOR: f64 = 4.0;
/// ...and this many times that reading's at the same iteration: the tilt
/// read with the wrong sign fits no working unit, and its runs stay far
/// behind, while two readings that both fit keep pace and are both run
/// to the end, so that the fit, not the order, decides between them.
const BEHIND_FACTOR: f64 = 1.5;

/// Circular distance between two readings (deg).
fn reading_distance(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(360.0);
    d.min(360.0 - d)
}

/// A declared reading at the horsehead's bottom tells the class when it
/// lies this much closer (deg) to one extreme of theta than to the other.
const BDC_CLASS_MARGIN_DEG: f64 = 30.0;

/// The (class, convention) pairs the record's declarations and
/// displacement allow.
fn hypotheses_of(data: &Measurements) -> Vec<(LeverClass, TiltConvention)> {
    let correlation = data
        .displacement_m()
        .and_then(|s| lever::correlation(s, data.beam_angle_deg()));
    lever::hypotheses(&data.lever(), correlation)
}

/// The readings (tilt sign, paper rotation) the field preset fits.
pub(super) fn readings(data: &Measurements) -> Vec<(f64, Rotation)> {
    lever::readings(&hypotheses_of(data), data.frame().rotation)
}

pub(super) fn run(
    data: &Measurements,
    config: &IdentifyConfig,
    observer: &mut dyn Observer<IdentifyProgress>,
) -> Result<Identification, IdentifyError> {
    let n = data.len();
    let reading = data.crank_angle_deg();
    let tilt = data.beam_angle_deg();
    let spec = data.frame();
    let lever_spec = data.lever();
    let hypotheses = hypotheses_of(data);
    let candidates_of_reading = readings(data);
    config.check_work(n, candidates_of_reading.len())?;
    let r_m = data.crank_radius_m();
    // A declared reading at the horsehead's bottom is the paper's phi = 0
    // when every possible class is I; otherwise the bottom is theta's
    // smallest for Class III, which moves with the lengths, so the offset
    // is found as if undeclared and held to the declaration at the end.
    let all_class_i = hypotheses.iter().all(|(c, _)| *c == LeverClass::I);
    let fixed_bdc = spec.bdc_reading_deg.filter(|_| all_class_i);
    let shift_limit = fixed_bdc
        .is_none()
        .then(|| field_defaults::SHIFT_LIMIT_DEG.to_radians());
    let sub = spread_in_phase(reading, config.subsample());
    // Each reading points at its sign's shared fit by index, so that a
    // record whose declarations leave one sign only (a Class I unit
    // declared with the horsehead's side known from displacement, say)
    // never asks for the other.
    let mut signed: Vec<(f64, Signed)> = Vec::new();
    let mut readings: Vec<Reading> = Vec::with_capacity(candidates_of_reading.len());
    for (sign, rotation) in &candidates_of_reading {
        let index = match signed.iter().position(|(s, _)| s == sign) {
            Some(i) => i,
            None => {
                let one = Signed::new(*sign, tilt, reading, &sub).ok_or(IdentifyError::StrokeDetection)?;
                signed.push((*sign, one));
                signed.len() - 1
            }
        };
        readings.push(Reading {
            beam_sign: *sign,
            rotation: *rotation,
            bdc0: fixed_bdc.unwrap_or(signed[index].1.harmonic.bdc_reading_deg()),
            signed: index,
        });
    }
    let signed: Vec<Signed> = signed.into_iter().map(|(_, one)| one).collect();
    let of = |r: &Reading| -> &Signed { &signed[r.signed] };
    let solver = config.algorithm().solver();

    // A linkage that fits must follow the data as closely as a smooth curve
    // does; a run of the global stage that ends in another basin does not,
    // and is run again from a fresh stream.
    let fits = |c: &Candidate, r: &Reading| {
        let reference = of(r).harmonic.residual_scale_deg();
        c.pre
            .as_ref()
            .is_some_and(|f| f.residual_scale_deg() <= FIT_FACTOR * reference + FIT_FLOOR_DEG)
    };
    let mut run_index = 0;
    let (mut iterations, mut evaluations) = (0, 0);
    let mut termination = Termination::MaxIterations;
    let mut candidates: Vec<Option<Candidate>> = vec![None; readings.len()];
    // The likelier sign first: the extended dead centre (theta largest) is
    // the sharper extreme on most units, so the tilt read with the sign
    // that puts its sharper extreme on top is fitted first, and a reading
    // of the other sign can be given up early once one of this sign fits.
    // The order only saves time: each reading keeps its own stream.
    let likelier = match readings.iter().find(|r| r.beam_sign > 0.0) {
        Some(r) => {
            let (top, bottom) = of(r).harmonic.extreme_curvatures();
            if top >= bottom {
                1.0
            } else {
                -1.0
            }
        }
        None => -1.0,
    };
    let mut order: Vec<usize> = (0..readings.len()).collect();
    order.sort_by_key(|&k| readings[k].beam_sign != likelier);
    for attempt in 0..config.max_runs() {
        for &k in &order {
            let r = &readings[k];
            if candidates[k].as_ref().is_some_and(|c| fits(c, r)) {
                continue;
            }
            // A reading of another sign that fits: its convergence is what
            // this run must keep up with.
            let pace: Option<Vec<f64>> = candidates
                .iter()
                .zip(&readings)
                .filter(|(c, other)| {
                    other.beam_sign != r.beam_sign && c.as_ref().is_some_and(|c| fits(c, other))
                })
                .filter_map(|(c, _)| c.as_ref().map(|c| c.global.history.clone()))
                .next();
            let sd = of(r);
            let frame0 = CrankFrame::new(r.bdc0, r.rotation);
            let phi_sub: Vec<f64> = sub.iter().map(|&i| frame0.to_paper(reading[i])).collect();
            let objective: Box<dyn ShiftedObjective> = match config.global_objective() {
                GlobalObjective::BeamAngle => Box::new(BeamAngleObjective::new(&sd.beam_sub, &phi_sub)),
                GlobalObjective::CrankAngle => {
                    let detected = sd.harmonic.strokes(reading, &frame0);
                    let all = match data.stroke() {
                        Some(s) => {
                            let classes =
                                lever::classes_with(&hypotheses, spec.rotation, (r.beam_sign, r.rotation));
                            stroke::paper_branches(
                                s,
                                data.stroke_meaning(),
                                &classes,
                                r.rotation,
                                Some(&detected),
                            )
                        }
                        None => detected,
                    };
                    let strokes: Vec<Stroke> = sub.iter().map(|&i| all[i]).collect();
                    Box::new(CrankAngleObjective::new(&sd.beam_sub, &phi_sub, &strokes))
                }
            };
            let cost = FieldCost {
                objective: objective.as_ref(),
                crank_radius: r_m,
                search: FieldBox::new(r_m, config.bounds(), shift_limit),
            };
            let bounds = Bounds::uniform(cost.search.dim(), 0.0, 1.0)?;
            let this_run = run_index;
            run_index += 1;
            let mut given_up = false;
            let global = {
                let mut per_run = |p: &Progress| {
                    if let Some(pace) = &pace {
                        let last = pace.last().copied().unwrap_or(f64::INFINITY);
                        let then = pace.get(p.iteration - 1).copied().unwrap_or(last);
                        let behind =
                            p.best_cost > GIVE_UP_FACTOR * last && p.best_cost > BEHIND_FACTOR * then;
                        if p.iteration >= GIVE_UP_AFTER && behind {
                            given_up = true;
                            return ControlFlow::Break(());
                        }
                    }
                    observer.observe(&IdentifyProgress {
                        restart: this_run,
                        iteration: p.iteration,
                        best_objective_deg: p.best_cost,
                    })
                };
                let stream = ((k as u64) << 32) | attempt as u64;
                solver.minimize(&cost, &bounds, config.seed(), stream, &mut per_run)
            };
            iterations += global.iterations;
            evaluations += global.evaluations;
            termination = global.termination;
            if termination == Termination::Cancelled && !given_up {
                return Err(IdentifyError::Cancelled);
            }
            let (linkage, shift) = cost.decode(&global.best_position);
            let frame = CrankFrame::new(r.bdc0 + r.rotation.sign() * shift.to_degrees(), r.rotation);
            // A first fit on the subsample: cheap to move far on, and enough
            // to rank the readings and to tell a good basin.
            let pre = if given_up {
                beam_fit::assess(&sd.beam_sub_data, &linkage, &frame)
            } else if config.refine() {
                beam_fit::fit(
                    &sd.beam_sub_data,
                    &FitStart {
                        linkage,
                        frame,
                        offset_free: shift_limit.is_some(),
                    },
                )
            } else {
                beam_fit::assess(&sd.beam_sub_data, &linkage, &frame)
            };
            let candidate = Candidate {
                global,
                linkage,
                frame,
                pre,
                fit: None,
                search: cost.search.clone(),
            };
            let better = candidates[k]
                .as_ref()
                .is_none_or(|old| nll(&candidate.pre) < nll(&old.pre));
            if better {
                candidates[k] = Some(candidate);
            }
        }
        if candidates
            .iter()
            .zip(&readings)
            .any(|(c, r)| c.as_ref().is_some_and(|c| fits(c, r)))
        {
            break;
        }
    }
    let mut ranked: Vec<(Reading, Candidate)> = readings
        .into_iter()
        .zip(candidates)
        .filter_map(|(r, c)| c.map(|c| (r, c)))
        .collect();
    let finish = |r: &Reading, c: &Candidate| -> Option<BeamFit> {
        let beam_data = &of(r).beam_data;
        match (&c.pre, config.refine()) {
            (Some(pre), true) => beam_fit::fit(beam_data, &pre.as_start()),
            (_, true) => beam_fit::fit(
                beam_data,
                &FitStart {
                    linkage: c.linkage,
                    frame: c.frame,
                    offset_free: shift_limit.is_some(),
                },
            ),
            (_, false) => beam_fit::assess(beam_data, &c.linkage, &c.frame),
        }
    };
    // Rank by the subsample fits; fit the leader on every sample, and each
    // other reading too unless the subsample already puts it far behind.
    ranked.sort_by(|a, b| nll(&a.1.pre).total_cmp(&nll(&b.1.pre)));
    if ranked.is_empty() {
        return Err(IdentifyError::Internal(
            "no reading of the record was fitted by the global stage",
        ));
    }
    let scale_up = n as f64 / sub.len() as f64;
    let lead_pre = nll(&ranked[0].1.pre);
    ranked[0].1.fit = finish(&ranked[0].0, &ranked[0].1);
    let lead_failed = ranked[0].1.fit.is_none();
    for (reading, candidate) in ranked.iter_mut().skip(1) {
        let pre_margin = (nll(&candidate.pre) - lead_pre) * scale_up;
        if pre_margin < FULL_FIT_MARGIN * quality::ROTATION_MARGIN || lead_failed {
            candidate.fit = finish(reading, candidate);
        }
    }
    // Where both were fitted on every sample, those fits decide; a reading
    // fitted on the subsample only stays behind, by its subsample margin.
    ranked.sort_by(|a, b| match (&a.1.fit, &b.1.fit) {
        (Some(x), Some(y)) => x.neg_log_likelihood.total_cmp(&y.neg_log_likelihood),
        (Some(_), None) => std::cmp::Ordering::Less,
        (None, Some(_)) => std::cmp::Ordering::Greater,
        (None, None) => nll(&a.1.pre).total_cmp(&nll(&b.1.pre)),
    });
    let margin_over = |keep: &dyn Fn(&Reading) -> bool| -> Option<f64> {
        let lead = &ranked[0].1;
        let lead_fit = lead.fit.as_ref()?;
        ranked[1..]
            .iter()
            .filter(|(r, _)| keep(r))
            .map(|(_, c)| match &c.fit {
                Some(f) => f.neg_log_likelihood - lead_fit.neg_log_likelihood,
                None => (nll(&c.pre) - nll(&lead.pre)) * scale_up,
            })
            .min_by(f64::total_cmp)
    };
    let (lead_sign, lead_rotation) = (ranked[0].0.beam_sign, ranked[0].0.rotation);
    let rotation_margin = margin_over(&|r| r.beam_sign == lead_sign && r.rotation != lead_rotation);
    let sign_margin = margin_over(&|r| r.beam_sign != lead_sign);
    let (chosen_reading, mut chosen) = ranked.swap_remove(0);
    let sd = of(&chosen_reading);
    let beam = &sd.beam;
    let (mut linkage, mut frame) = match &chosen.fit {
        Some(f) => (f.linkage, f.frame),
        None => (chosen.linkage, chosen.frame),
    };

    // The class: by the declarations, the sign and the displacement, or by
    // which extreme of theta a declared reading at the bottom names.
    let classes = lever::classes_with(
        &hypotheses,
        spec.rotation,
        (chosen_reading.beam_sign, chosen_reading.rotation),
    );
    let kinematics = Kinematics::new(linkage).ok();
    let extreme_readings = kinematics.map(|k| {
        (
            frame.to_reading(bottom_crank_angle(&k, LeverClass::I)),
            frame.to_reading(bottom_crank_angle(&k, LeverClass::III)),
        )
    });
    let by_bdc_reading = spec
        .bdc_reading_deg
        .zip(extreme_readings)
        .and_then(|(d, (i, iii))| {
            let (di, diii) = (reading_distance(d, i), reading_distance(d, iii));
            if di + BDC_CLASS_MARGIN_DEG < diii {
                Some(LeverClass::I)
            } else if diii + BDC_CLASS_MARGIN_DEG < di {
                Some(LeverClass::III)
            } else {
                None
            }
        });
    let finding = lever::resolve(&lever_spec, &classes, chosen_reading.beam_sign, by_bdc_reading);
    let class = finding.class_or_default();
    let mut other_warnings = Vec::new();
    if finding.class.is_none() {
        if let Some((i, iii)) = extreme_readings {
            other_warnings.push(lever::undetermined_warning(i, iii));
        }
    }

    // A declared reading at the bottom not yet used as the offset is held
    // to now (see `hold_bottom`).
    if let (Some(declared), None) = (spec.bdc_reading_deg, fixed_bdc) {
        if let Some(held) = hold_bottom(&sd.beam_data, config.refine(), declared, class, (linkage, frame)) {
            linkage = held.linkage;
            frame = held.frame;
            chosen.fit = Some(held);
        }
    }

    let phi = paper_angles(reading, &frame);
    let strokes = strokes_at(&linkage, &phi, || sd.harmonic.strokes(reading, &frame));
    let objective_deg = CrankAngleObjective::new(beam, &phi, &strokes).evaluate(&linkage);

    let keep = chosen
        .fit
        .as_ref()
        .map_or_else(|| vec![true; n], |f| f.inlier.clone());
    let var = chosen
        .fit
        .as_ref()
        .map_or(0.0, |f| theta_bottom_variance(f, class));
    let mut contradictions = Vec::new();
    let front_arm = data.displacement_m().and_then(|s| {
        estimate_front_arm(
            config.front_arm_method(),
            &linkage,
            class,
            (beam, s, &keep),
            var,
            (&mut other_warnings, &mut contradictions),
        )
    });
    let uncertainty = chosen.fit.as_ref().map(|f| {
        uncertainty(
            f,
            data.crank_radius_std_m(),
            front_arm.as_ref().map(|e| e.std_error),
            class,
        )
    });
    let x = linkage.to_vector();
    let at_edge = chosen.search.at_edge(&[x[1], x[2], x[3], x[4], 0.0], EDGE_MARGIN);
    let tolerance_met = config
        .tolerance_deg()
        .is_none_or(|d| chosen.global.best_cost <= d);
    let quality = quality::assess(&Evidence {
        linkage: &linkage,
        front_arm: front_arm.as_ref().map(|e| e.front_arm),
        fit: chosen.fit.as_ref(),
        uncertainty: uncertainty.as_ref(),
        beam_angle_deg: beam,
        crank_angle: &phi,
        at_edge,
        rotation_margin,
        sign_margin,
        contradictions,
        unmet: (!tolerance_met).then_some(
            "No run of the global stage found a linkage that follows the data as closely as a smooth curve \
             does (within 1.5 times its residual spread): the answer may be a local optimum; raise \
             options.max_restarts or options.population.",
        ),
        distance_from_best_fit: None,
    });
    let warnings = warnings(&quality, data, other_warnings);
    Ok(Identification {
        preset: config.preset(),
        linkage,
        front_arm,
        frame,
        lever: finding,
        offset_estimated: spec.bdc_reading_deg.is_none(),
        rotation_estimated: spec.rotation.is_none(),
        noise: chosen.fit.as_ref().map(|f| f.noise),
        beam_rms_deg: chosen.fit.as_ref().map(|f| f.rms_deg()),
        outliers: chosen
            .fit
            .as_ref()
            .map(|f| (0..n).filter(|i| !f.inlier[*i]).collect())
            .unwrap_or_default(),
        // Reported only when every standard error is a number (the verdict
        // says why otherwise).
        uncertainty: uncertainty.filter(Uncertainty::is_finite),
        quality,
        warnings,
        objective_deg,
        raw: linkage,
        scale: 1.0,
        tolerance_met,
        restarts: run_index - 1,
        iterations,
        evaluations,
        convergence: chosen.global.history,
        refined: config.refine() && chosen.fit.is_some(),
        termination,
        strokes_detected: data.stroke().is_none(),
        turns: data.turns(),
    })
}

/// Most refits made to hold a declared bottom reading.
const HOLD_STEPS: usize = 12;

/// The signed difference `a - b` of two readings (deg), in [-180, 180).
fn reading_difference(a: f64, b: f64) -> f64 {
    (a - b + 180.0).rem_euclid(360.0) - 180.0
}

/// The fit whose offset puts the horsehead's bottom at the `declared`
/// reading, the lengths refitted at that offset (`refine`, else only
/// assessed), from the free fit `(linkage, frame)`: a root of
/// `g(o) = declared - s bottom(L(o)) - o`, L(o) the lengths fitted at the
/// offset o, by the secant method. The bottom is the four-bar's phi = 0
/// on a Class I unit, so one step lands on it; on a Class III unit it is
/// the four-bar's top dead centre, which moves with the lengths faster
/// than a refit moves them back, so that the plain iteration
/// `o <- declared - s bottom(L(o))` runs away from the root. `None` when
/// no refit assembles.
fn hold_bottom(
    data: &BeamData,
    refine: bool,
    declared: f64,
    class: LeverClass,
    (linkage, frame): (Linkage, CrankFrame),
) -> Option<BeamFit> {
    let rotation = frame.rotation;
    let gap = |l: &Linkage, offset: f64| {
        let bottom = Kinematics::new(*l).map_or(0.0, |k| bottom_crank_angle(&k, class));
        reading_difference(declared - rotation.sign() * bottom.to_degrees(), offset)
    };
    let mut before = (frame.bdc_reading_deg, gap(&linkage, frame.bdc_reading_deg));
    let mut at = before;
    let mut current = linkage;
    let mut best: Option<(f64, BeamFit)> = None;
    for step in 0..HOLD_STEPS {
        let slope = (at.1 - before.1) / reading_difference(at.0, before.0);
        let offset = if step > 0 && slope.is_finite() && slope.abs() > 1e-12 && at.1 != 0.0 {
            // The secant's root of g.
            at.0 - at.1 / slope
        } else {
            at.0 + at.1
        }
        .rem_euclid(360.0);
        let start = CrankFrame::new(offset, rotation);
        let refit = if refine {
            beam_fit::fit(
                data,
                &FitStart {
                    linkage: current,
                    frame: start,
                    offset_free: false,
                },
            )
        } else {
            beam_fit::assess(data, &current, &start)
        };
        let Some(refit) = refit else { break };
        let moved = reading_distance(offset, at.0);
        let g = gap(&refit.linkage, offset);
        current = refit.linkage;
        before = at;
        at = (offset, g);
        if best.as_ref().is_none_or(|(b, _)| g.abs() <= *b) {
            best = Some((g.abs(), refit));
        }
        if moved < 1e-9 {
            break;
        }
    }
    best.map(|(_, fit)| fit)
}

/// L_A from displacement by `method` (eq 14 read forwards): S against the
/// beam angle's travel from the horsehead's bottom, `theta_max - theta`
/// for Class I and `theta - theta_min` for Class III, over the samples
/// `(beam_deg, s, keep)`; `theta_bottom_var` is the variance of that
/// bottom's beam angle (rad^2). A front arm of 0 or less is no dimension:
/// `None`, with the contradiction said (it makes the verdict poor);
/// too few samples, `None` with a warning.
pub(super) fn estimate_front_arm(
    method: FrontArmMethod,
    linkage: &Linkage,
    class: LeverClass,
    (beam_deg, s, keep): (&[f64], &[f64], &[bool]),
    theta_bottom_var: f64,
    (warnings, contradictions): (&mut Vec<String>, &mut Vec<String>),
) -> Option<FrontArmEstimate> {
    // Measured from the bottom in the direction the horsehead rises, the
    // travel is `theta_b - theta` of Class I in both classes.
    let flip = -class.horsehead_sign();
    let theta: Vec<f64> = beam_deg.iter().map(|t| flip * t.to_radians()).collect();
    let l = linkage;
    let q_bottom = l.link_length - class.horsehead_sign() * l.crank_radius;
    let q_top = l.link_length + class.horsehead_sign() * l.crank_radius;
    let theta_bottom = flip * theta_at_q(l, q_bottom);
    let theta_top = flip * theta_at_q(l, q_top);
    let estimate = match method {
        FrontArmMethod::LeastSquares => {
            front_arm::least_squares_estimate(&theta, s, keep, theta_bottom, theta_bottom_var)
        }
        FrontArmMethod::Chauvenet => front_arm::chauvenet_estimate(&theta, s, theta_bottom, theta_top),
    };
    match estimate {
        None => {
            warnings.push("Too few samples away from BDC to estimate the front arm.".to_string());
            None
        }
        Some(e) if e.front_arm <= 0.0 => {
            contradictions.push(front_arm_contradiction(e.front_arm, class));
            None
        }
        Some(e) => Some(e),
    }
}

/// Why a front arm of `value` (m, not positive) is no dimension.
fn front_arm_contradiction(value: f64, class: LeverClass) -> String {
    format!(
        "The displacement falls as the horsehead rises for a Class {} unit (front arm {value:.3} m from \
         cycle.displacement_m): the displacement, unit_class or cycle.beam_angle_positive is wrong, so no \
         front arm is reported.",
        class.as_str()
    )
}
