//! `POST /v1/torque` to the numeric core's torque analysis, and its
//! answer back to the wire, in API Spec 11E's conventions.

use bpu_ssp_core::identify::InputError;
use bpu_ssp_core::model::{CrankAngleReference, LeverClass, Rotation, UnitType};
use bpu_ssp_core::torque::card::MAX_LOAD_N;
use bpu_ssp_core::torque::units::{inch_pounds, newtons, pounds, METRES_PER_INCH};
use bpu_ssp_core::torque::{
    analyse, Card, Counterbalance, CounterbalanceSource, Designation, Extreme, MotorPower, TorqueAnalysis,
    TorqueInput, TorqueSample, TorqueUnit,
};

use super::tools::unit_of;
use crate::http::error::ApiError;
use crate::http::wire::torque::{
    CounterbalanceSourceName, CounterbalanceUsed, EnvelopeReport, EnvelopeRow, GearboxReport,
    IdealCounterbalanceReport, TorqueExtreme, TorqueReport, TorqueRequest, TorqueRow, TorqueTableRow,
    WorkReport,
};
use crate::http::wire::CrankAngleReferenceName;

/// The efficiency of motor and drive taken when motor power comes without
/// one: a standard-efficiency motor at part load behind V-belts. It is
/// said in the warnings, as the estimated counterbalance scales with it.
pub const DEFAULT_MOTOR_EFFICIENCY: f64 = 0.85;

/// A validated `POST /v1/torque`: the analysis to run.
#[derive(Debug, Clone)]
pub struct TorqueJob {
    input: TorqueInput,
    warnings: Vec<String>,
}

impl TryFrom<TorqueRequest> for TorqueJob {
    type Error = ApiError;

    /// The unit (its dimensions, class and rotation), the designation, the
    /// card with its crank angles turned into API 11E's, and where the
    /// counterbalance comes from; the analysis's own rules (ratings, noise,
    /// inertia, speed) are checked when it runs.
    fn try_from(r: TorqueRequest) -> Result<Self, ApiError> {
        let pumping_unit = unit_of(r.ssp.as_ref(), r.api_11e_in.as_ref())?;
        let designation = r
            .api_designation
            .as_deref()
            .map(Designation::parse)
            .transpose()
            .map_err(InputError::from)?;
        let class = match (r.unit_class, designation) {
            (Some(u), _) => UnitType::from(u).class(),
            (None, Some(d)) => d.class(),
            (None, None) => LeverClass::I,
        };
        let rotation = r.rotation.map_or(Rotation::Clockwise, Into::into);
        let unit = TorqueUnit::new(
            pumping_unit,
            class,
            rotation,
            r.structural_unbalance_n.unwrap_or(0.0),
        )?;
        let cycle = r.cycle;
        let load = match (cycle.polished_rod_load_n, cycle.polished_rod_load_lbf) {
            (Some(n), None) => n,
            (None, Some(lbf)) => {
                // Checked in the caller's unit, so that an error names the
                // field and the value sent.
                let n = cycle.crank_angle_deg.len();
                if lbf.len() != n {
                    return Err(ApiError::invalid(
                        "cycle.polished_rod_load_lbf",
                        format!("must have as many samples as cycle.crank_angle_deg ({n}), got {}", lbf.len()),
                    ));
                }
                let max = pounds(MAX_LOAD_N);
                if let Some((i, v)) = lbf.iter().enumerate().find(|(_, v)| !(v.is_finite() && v.abs() <= max)) {
                    return Err(ApiError::invalid(
                        format!("cycle.polished_rod_load_lbf[{i}]"),
                        format!("must be a finite number between -{max:.0} and {max:.0} lbf, got {v}"),
                    ));
                }
                lbf.into_iter().map(newtons).collect()
            }
            (Some(_), Some(_)) => {
                return Err(ApiError::invalid(
                    "cycle.polished_rod_load_lbf",
                    "give the load in newtons (polished_rod_load_n) or in pounds (polished_rod_load_lbf), not both",
                ))
            }
            (None, None) => {
                return Err(ApiError::invalid(
                    "cycle.polished_rod_load_n",
                    "is required: the load cell's reading per sample (or polished_rod_load_lbf)",
                ))
            }
        };
        // Both references count in the direction of rotation, so a reading
        // from the bottom is the API angle less a constant.
        let crank = match r.crank_angle_reference.unwrap_or(CrankAngleReferenceName::Api) {
            CrankAngleReferenceName::Api => cycle.crank_angle_deg,
            CrankAngleReferenceName::Bdc => {
                let motion = unit.motion();
                let phi = motion
                    .crank_frame(CrankAngleReference::BottomDeadCentre)
                    .to_paper(0.0);
                let bdc_api = motion
                    .crank_frame(CrankAngleReference::TwelveOClock)
                    .to_reading(phi);
                cycle.crank_angle_deg.into_iter().map(|a| a + bdc_api).collect()
            }
        };
        let n = crank.len();
        let card = Card::new(load, crank, cycle.time_s)?;
        let mut warnings = Vec::new();
        // Checked whether or not they are used (a declared counterbalance
        // leaves the power unused), so that no value beyond a rule passes.
        if let Some(e) = r.motor_efficiency {
            if !(e > 0.0 && e <= 1.0) {
                return Err(ApiError::invalid(
                    "motor_efficiency",
                    format!("must be above 0 and at most 1, got {e}"),
                ));
            }
        }
        if let Some(power) = &cycle.motor_power_w {
            if power.len() != n {
                return Err(ApiError::invalid(
                    "cycle.motor_power_w",
                    format!(
                        "must have one power per sample: {} given for {n} crank angles",
                        power.len()
                    ),
                ));
            }
            MotorPower::new(
                power.clone(),
                r.motor_efficiency.unwrap_or(DEFAULT_MOTOR_EFFICIENCY),
            )?;
        }
        let counterbalance = match (r.counterbalance, cycle.motor_power_w) {
            (Some(c), _) => CounterbalanceSource::Declared(Counterbalance::new(c.max_moment_n_m, c.offset_deg)?),
            (None, Some(power)) => {
                if card.time_s().is_none() {
                    return Err(ApiError::invalid(
                        "cycle.time_s",
                        "is needed with cycle.motor_power_w: the crank's speed turns power into torque",
                    ));
                }
                let efficiency = match r.motor_efficiency {
                    Some(e) => e,
                    None => {
                        warnings.push(format!(
                            "No motor_efficiency was given: {DEFAULT_MOTOR_EFFICIENCY} is taken. The estimated \
                             counterbalance moment scales with it; give the motor and drive's efficiency."
                        ));
                        DEFAULT_MOTOR_EFFICIENCY
                    }
                };
                CounterbalanceSource::MotorPower {
                    power: MotorPower::new(power, efficiency)?,
                    fit_unbalance: false,
                }
            }
            (None, None) => {
                return Err(ApiError::invalid(
                    "counterbalance",
                    "is required without cycle.motor_power_w: give the cranks' max_moment_n_m and offset_deg, or \
                     the motor's power with cycle.time_s to estimate them",
                ))
            }
        };
        Ok(TorqueJob {
            input: TorqueInput {
                unit,
                designation,
                gearbox_rating_n_m: r.gearbox_rating_n_m,
                structure_rating_n: r.structure_rating_n,
                card,
                counterbalance,
                geometry_covariance: None,
                load_noise_n: r.load_noise_n,
                articulating_inertia_kg_m2: r.articulating_inertia_kg_m2,
                strokes_per_minute: r.strokes_per_minute,
                counterweights: None,
            },
            warnings,
        })
    }
}

impl TorqueJob {
    /// Runs the analysis (CPU work: call it on the runner's pool).
    pub fn analyse(&self) -> Result<TorqueAnalysis, ApiError> {
        let mut a = analyse(&self.input)?;
        a.warnings.splice(0..0, self.warnings.iter().cloned());
        Ok(a)
    }

    /// The analysis as `POST /v1/torque` answers it.
    pub fn report(&self) -> Result<TorqueReport, ApiError> {
        Ok(torque_report(&self.input.unit, &self.analyse()?))
    }

    /// The torque plot.
    pub fn plot(&self) -> Result<String, ApiError> {
        let a = self.analyse()?;
        let caption = match &self.input.designation {
            Some(d) => format!("Torque analysis of a {d}"),
            None => "Torque analysis".to_string(),
        };
        crate::report::torque_plot_svg(&caption, &self.input.unit, &self.input.card, &a)
            .map_err(|e| ApiError::Internal(e.to_string()))
    }
}

fn row(s: &TorqueSample) -> TorqueRow {
    TorqueRow {
        crank_angle_deg: s.crank_angle_deg,
        polished_rod_load_n: s.polished_rod_load_n,
        torque_factor_m: s.torque_factor_m,
        rod_torque_n_m: s.rod_torque_n_m,
        counterbalance_torque_n_m: s.counterbalance_torque_n_m,
        articulating_inertia_torque_n_m: s.articulating_inertia_torque_n_m,
        net_torque_n_m: s.net_torque_n_m,
    }
}

fn extreme(e: &Extreme) -> TorqueExtreme {
    TorqueExtreme {
        net_torque_n_m: e.net_torque_n_m,
        net_torque_in_lb: inch_pounds(e.net_torque_n_m),
        crank_angle_deg: e.crank_angle_deg,
        std_error_n_m: e.std_error_n_m,
        interval_95_n_m: [e.interval_95_n_m.0, e.interval_95_n_m.1],
        sample_net_torque_n_m: e.sample_net_torque_n_m,
        sample_index: e.sample_index,
    }
}

/// A torque analysis on the wire: the one conversion, for `POST
/// /v1/torque` and a job's result alike.
pub fn torque_report(unit: &TorqueUnit, a: &TorqueAnalysis) -> TorqueReport {
    let cb = &a.counterbalance;
    let fit = cb.fit.as_ref();
    let ideal = &a.ideal.ideal;
    TorqueReport {
        lever_class: unit.class().into(),
        rotation: unit.rotation().into(),
        samples: a.samples.iter().map(row).collect(),
        table: a
            .table
            .iter()
            .map(|s| TorqueTableRow {
                crank_angle_deg: s.crank_angle_deg,
                polished_rod_load_n: s.polished_rod_load_n,
                torque_factor_m: s.torque_factor_m,
                rod_torque_n_m: s.rod_torque_n_m,
                counterbalance_torque_n_m: s.counterbalance_torque_n_m,
                articulating_inertia_torque_n_m: s.articulating_inertia_torque_n_m,
                net_torque_n_m: s.net_torque_n_m,
                polished_rod_load_lb: pounds(s.polished_rod_load_n),
                torque_factor_in: s.torque_factor_m / METRES_PER_INCH,
                net_torque_in_lb: inch_pounds(s.net_torque_n_m),
            })
            .collect(),
        peak: extreme(&a.peak),
        minimum: extreme(&a.minimum),
        gearbox: GearboxReport {
            rating_n_m: a.loading.rating_n_m,
            rating_in_lb: inch_pounds(a.loading.rating_n_m),
            loading_percent: a.loading.loading_percent,
            probability_peak_exceeds: a.loading.probability_peak_exceeds,
            probability_minimum_exceeds: a.loading.probability_minimum_exceeds,
            probability_exceeds: a.loading.probability_exceeds,
        },
        structure_rating_n: a.structure_rating_n,
        structure_loading_percent: a.structure_loading_percent,
        counterbalance: CounterbalanceUsed {
            max_moment_n_m: cb.used.max_moment_n_m(),
            max_moment_in_lb: inch_pounds(cb.used.max_moment_n_m()),
            offset_deg: cb.used.offset_deg(),
            source: if fit.is_some() {
                CounterbalanceSourceName::Estimated
            } else {
                CounterbalanceSourceName::Declared
            },
            max_moment_std_error_n_m: fit.map(|f| f.std_error_moment_n_m),
            offset_std_error_deg: fit.map(|f| f.std_error_offset_deg),
            max_moment_interval_95_n_m: fit.map(|f| [f.interval_moment_n_m.0, f.interval_moment_n_m.1]),
            structural_unbalance_n: cb.structural_unbalance_n,
            effect_n: cb.effect_n,
            effect_lb: cb.effect_n.map(pounds),
        },
        ideal_counterbalance: IdealCounterbalanceReport {
            max_moment_n_m: ideal.max_moment_n_m,
            max_moment_in_lb: inch_pounds(ideal.max_moment_n_m),
            change_n_m: ideal.change_n_m,
            peak_net_torque_n_m: ideal.peak_net_torque_n_m,
            present_peak_net_torque_n_m: ideal.present_peak_net_torque_n_m,
            effect_n: a.ideal.effect_n,
        },
        envelope: EnvelopeReport {
            table: a
                .envelope
                .table
                .iter()
                .map(|l| EnvelopeRow {
                    crank_angle_deg: l.crank_angle_deg,
                    max_load_n: l.max_load_n,
                    min_load_n: l.min_load_n,
                })
                .collect(),
            samples_above: a.envelope.above.clone(),
            samples_below: a.envelope.below.clone(),
        },
        work: WorkReport {
            turns: a.work.turns,
            polished_rod_work_per_stroke_j: a.work.polished_rod_work_per_stroke_j,
            net_torque_work_per_stroke_j: a.work.net_torque_work_per_stroke_j,
            mean_net_torque_n_m: a.work.mean_net_torque_n_m,
            strokes_per_minute: a.work.strokes_per_minute,
            polished_rod_power_w: a.work.polished_rod_power_w,
        },
        load_noise_n: a.load_noise_n,
        load_noise_estimated: a.load_noise_estimated,
        inertia_included: a.inertia_included,
        warnings: a.warnings.clone(),
    }
}
