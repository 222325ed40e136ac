//! The paper's procedure (section 2.3, Fig 2), exactly: detect or take the
//! strokes, minimise eq 11 over `[R, L, P, H, L_B]` within the bounds of
//! eq 13 with CEPSO (or the PSO baseline), restarting from a fresh Latin
//! hypercube until `f <= Delta` or the restart budget is spent, scale the
//! best vector by `k = R_m / R_if` (eq 15) and estimate the front arm by
//! eq 14 with Chauvenet's criterion. The crank angle is taken as measured
//! from BDC counterclockwise, as the paper assumes, unless the caller
//! declares the sensor's frame; nothing is estimated.
//!
//! The result is then assessed as the field preset's is (noise, outliers,
//! covariance at the result, verdict), so that its answer says how sure it
//! is too.

use crate::model::{CrankFrame, LeverClass, Rotation, Stroke};
use crate::optimize::{Bounds, Observer, Progress, RunReport, Termination};

use super::beam_fit::{self, BeamData};
use super::field::{estimate_front_arm, paper_angles};
use super::front_arm::FrontArmEstimate;
use super::lever::{self, LeverFinding};
use super::objective::{CrankAngleObjective, PaperCost};
use super::quality::{self, Evidence, Quality};
use super::stroke::{self, HarmonicFit};
use super::uncertainty::{theta_bottom_variance, uncertainty, Uncertainty};
use super::{Identification, IdentifyConfig, IdentifyError, IdentifyProgress, Measurements};
use crate::model::Linkage;

/// The distance of `linkage` from `best` in standard errors of `best`,
/// over L, P, H and L_B.
fn mahalanobis(linkage: &Linkage, best: &beam_fit::BeamFit) -> f64 {
    let a = linkage.to_vector();
    let b = best.linkage.to_vector();
    let d = nalgebra::DVector::from_fn(4, |i, _| a[i + 1] - b[i + 1]);
    let c = nalgebra::DMatrix::from_fn(4, 4, |i, j| best.covariance[i][j]);
    match c.try_inverse() {
        Some(inv) => (d.transpose() * inv * &d)[(0, 0)].max(0.0).sqrt(),
        None => f64::INFINITY,
    }
}

/// The paper's procedure, stage by stage: the record read the paper's
/// way, the global stage, the scaling of eq 15, then the assessment.
pub(super) fn run(
    data: &Measurements,
    config: &IdentifyConfig,
    observer: &mut dyn Observer<IdentifyProgress>,
) -> Result<Identification, IdentifyError> {
    let paper = Paper::new(data, config)?;
    let global = paper.global(observer)?;
    let scaled = Scaled::of(&global.report, data.crank_radius_m())?;
    let assessment = paper.assess(&global.report, &scaled);
    Ok(paper.assemble(global, scaled, assessment))
}

/// The record read the paper's way, for the procedure's stages: the
/// reading chosen, the class and the strokes of eq 11.
struct Paper<'a> {
    data: &'a Measurements,
    config: &'a IdentifyConfig,
    finding: LeverFinding,
    class: LeverClass,
    frame: CrankFrame,
    /// The tilt taken with the chosen reading's sign: the paper's theta (deg).
    beam: Vec<f64>,
    /// The paper's phi of each sample (rad).
    phi: Vec<f64>,
    strokes_detected: bool,
    objective: CrankAngleObjective,
}

/// What the global stage leaves: its best run and its tallies.
struct Global {
    report: RunReport,
    runs: usize,
    iterations: usize,
    evaluations: usize,
    termination: Termination,
}

/// The best vector before and after the scaling of eq 15.
struct Scaled {
    /// xi_if of eq 15.
    raw: Linkage,
    /// k = R_m / R_if.
    scale: f64,
    linkage: Linkage,
}

impl Scaled {
    /// Eq 15: the best vector scaled so that R is R_m.
    fn of(report: &RunReport, crank_radius_m: f64) -> Result<Self, IdentifyError> {
        let x = &report.best_position;
        let raw = Linkage::from_vector([x[0], x[1], x[2], x[3], x[4]]);
        if raw.crank_radius.is_nan() || raw.crank_radius <= 1e-9 {
            return Err(IdentifyError::DegenerateScale(raw.crank_radius));
        }
        let scale = crank_radius_m / raw.crank_radius;
        Ok(Scaled {
            raw,
            scale,
            linkage: raw.scaled(scale),
        })
    }
}

/// The result assessed as the field preset's is.
struct Assessment {
    fit: Option<beam_fit::BeamFit>,
    front_arm: Option<FrontArmEstimate>,
    uncertainty: Option<Uncertainty>,
    quality: Quality,
    warnings: Vec<String>,
    tolerance_met: bool,
}

impl<'a> Paper<'a> {
    /// The reading, the class and the strokes (detected unless given).
    fn new(data: &'a Measurements, config: &'a IdentifyConfig) -> Result<Self, IdentifyError> {
        config.check_work(data.len(), 1)?;
        let spec = data.frame();
        // The paper's record is theta as measured, turning its way; only what
        // the caller declares (a sign, a class, a rotation) changes that.
        let lever_spec = data.lever();
        let correlation = data
            .displacement_m()
            .and_then(|s| lever::correlation(s, data.beam_angle_deg()));
        let hypotheses = lever::hypotheses(&lever_spec, correlation);
        let possible = lever::readings(&hypotheses, spec.rotation);
        let paper_reading = (1.0, spec.rotation.unwrap_or(Rotation::Counterclockwise));
        let chosen = possible
            .iter()
            .copied()
            .find(|r| spec.rotation.is_some() || *r == paper_reading)
            .or(possible.first().copied())
            .unwrap_or(paper_reading);
        let classes = lever::classes_with(&hypotheses, spec.rotation, chosen);
        let finding = lever::resolve(&lever_spec, &classes, chosen.0, None);
        let class = finding.class_or_default();
        let frame = CrankFrame::new(spec.bdc_reading_deg.unwrap_or(0.0), chosen.1);
        let beam: Vec<f64> = data.beam_angle_deg().iter().map(|t| chosen.0 * t).collect();
        let phi = paper_angles(data.crank_angle_deg(), &frame);
        let phi_deg: Vec<f64> = phi.iter().map(|p| p.to_degrees()).collect();
        let harmonic = HarmonicFit::new(&beam, &phi_deg);
        let detected = harmonic.as_ref().map(|h| {
            let at_max = CrankFrame::new(h.bdc_reading_deg(), Rotation::Counterclockwise);
            h.strokes(&phi_deg, &at_max)
        });
        let (strokes, strokes_detected): (Vec<Stroke>, bool) = match data.stroke() {
            Some(s) => (
                stroke::paper_branches(s, data.stroke_meaning(), &classes, chosen.1, detected.as_deref()),
                false,
            ),
            None => (detected.ok_or(IdentifyError::StrokeDetection)?, true),
        };
        let objective = CrankAngleObjective::new(&beam, &phi, &strokes);
        Ok(Paper {
            data,
            config,
            finding,
            class,
            frame,
            beam,
            phi,
            strokes_detected,
            objective,
        })
    }

    /// The global stage: CEPSO (eqs 16-23) on eq 11 within the bounds of
    /// eq 13, from a fresh Latin hypercube per run, until `f <= Delta` or
    /// the restart budget is spent.
    fn global(&self, observer: &mut dyn Observer<IdentifyProgress>) -> Result<Global, IdentifyError> {
        let config = self.config;
        let (lo, hi) = config.bounds();
        let bounds = Bounds::uniform(5, lo, hi)?;
        let solver = config.algorithm().solver();
        let mut best: Option<(usize, RunReport)> = None;
        let (mut iterations, mut evaluations, mut made) = (0, 0, 0);
        let mut termination = Termination::MaxIterations;
        for run in 0..config.max_runs() {
            made = run + 1;
            let mut per_run = |p: &Progress| {
                observer.observe(&IdentifyProgress {
                    restart: run,
                    iteration: p.iteration,
                    best_objective_deg: p.best_cost,
                })
            };
            let report = solver.minimize(
                &PaperCost(&self.objective),
                &bounds,
                config.seed(),
                run as u64,
                &mut per_run,
            );
            iterations += report.iterations;
            evaluations += report.evaluations;
            termination = report.termination;
            if termination == Termination::Cancelled {
                return Err(IdentifyError::Cancelled);
            }
            if best.as_ref().is_none_or(|(_, b)| report.best_cost < b.best_cost) {
                best = Some((run, report));
            }
            let met = config
                .tolerance_deg()
                .is_some_and(|d| best.as_ref().is_some_and(|(_, b)| b.best_cost <= d));
            if met {
                break;
            }
        }
        let Some((_, report)) = best else {
            return Err(IdentifyError::Internal("no run of the global stage was made"));
        };
        Ok(Global {
            report,
            runs: made,
            iterations,
            evaluations,
            termination,
        })
    }

    /// The lengths of the raw vector within 0.5 % of the range of eq 13's
    /// bounds (H may be 0).
    fn at_edge(&self, raw: &Linkage) -> Vec<&'static str> {
        let (lo, hi) = self.config.bounds();
        ["crank_radius", "link_length", "base_length", "height", "rear_arm"]
            .iter()
            .zip(raw.to_vector())
            .filter(|(name, v)| {
                let margin = 0.005 * (hi - lo);
                (**name != "height" && v - lo < margin) || hi - v < margin
            })
            .map(|(name, _)| *name)
            .collect()
    }

    /// The assessment: L_A by eq 14, the standard errors, the distance from
    /// the best fit, the verdict and the warnings.
    fn assess(&self, report: &RunReport, scaled: &Scaled) -> Assessment {
        let (data, config, class) = (self.data, self.config, self.class);
        let (linkage, frame, beam) = (scaled.linkage, self.frame, self.beam.as_slice());
        let beam_data = BeamData::new(beam, data.crank_angle_deg());
        let fit = beam_fit::assess(&beam_data, &linkage, &frame);
        let mut warnings = Vec::new();
        // theta_m (eq 14) from the identified model: the model is fitted to the
        // whole cycle, so its BDC angle is less noisy than any sample.
        let keep = vec![true; beam.len()];
        let var = fit.as_ref().map_or(0.0, |f| theta_bottom_variance(f, class));
        let mut contradictions = Vec::new();
        let front_arm = data.displacement_m().and_then(|s| {
            estimate_front_arm(
                config.front_arm_method(),
                &linkage,
                class,
                (beam, s, &keep),
                var,
                (&mut warnings, &mut contradictions),
            )
        });
        let uncertainty = fit.as_ref().map(|f| {
            uncertainty(
                f,
                data.crank_radius_std_m(),
                front_arm.as_ref().map(|e| e.std_error),
                class,
            )
        });
        let tolerance_met = config.tolerance_deg().is_none_or(|d| report.best_cost <= d);
        let edge = self.at_edge(&scaled.raw);
        // The best fit of the same data from the paper's result, for the
        // verdict only: how far the paper's method stopped from it.
        let distance_from_best_fit = fit.as_ref().and_then(|_| {
            let best = beam_fit::fit(
                &beam_data,
                &beam_fit::FitStart {
                    linkage,
                    frame,
                    offset_free: false,
                },
            )?;
            Some(mahalanobis(&linkage, &best))
        });
        let quality = quality::assess(&Evidence {
            linkage: &linkage,
            front_arm: front_arm.as_ref().map(|e| e.front_arm),
            fit: fit.as_ref(),
            uncertainty: uncertainty.as_ref(),
            beam_angle_deg: beam,
            crank_angle: &self.phi,
            at_edge: edge,
            rotation_margin: None,
            sign_margin: None,
            contradictions,
            unmet: (!tolerance_met).then_some(
                "The objective f of eq 11 did not reach Delta (options.tolerance_deg) in any run.",
            ),
            distance_from_best_fit,
        });
        let warnings = super::warnings(&quality, data, warnings);
        Assessment {
            fit,
            front_arm,
            uncertainty,
            quality,
            warnings,
            tolerance_met,
        }
    }

    /// The result's assembly.
    fn assemble(self, global: Global, scaled: Scaled, a: Assessment) -> Identification {
        let (data, fit) = (self.data, a.fit.as_ref());
        Identification {
            preset: self.config.preset(),
            linkage: scaled.linkage,
            front_arm: a.front_arm,
            frame: self.frame,
            lever: self.finding,
            offset_estimated: false,
            rotation_estimated: false,
            noise: fit.map(|f| f.noise),
            beam_rms_deg: fit.map(|f| f.rms_deg()),
            outliers: fit
                .map(|f| (0..data.len()).filter(|i| !f.inlier[*i]).collect())
                .unwrap_or_default(),
            // Reported only when every standard error is a number (the verdict
            // says why otherwise).
            uncertainty: a.uncertainty.filter(Uncertainty::is_finite),
            quality: a.quality,
            warnings: a.warnings,
            objective_deg: global.report.best_cost,
            raw: scaled.raw,
            scale: scaled.scale,
            tolerance_met: a.tolerance_met,
            restarts: global.runs - 1,
            iterations: global.iterations,
            evaluations: global.evaluations,
            convergence: global.report.history,
            refined: false,
            termination: global.termination,
            strokes_detected: self.strokes_detected,
            turns: data.turns(),
        }
    }
}
