//! `POST /v1/torque` to the numeric core's torque analysis, and its
//! answer back to the wire, in API Spec 11E's conventions.

use bpu_ssp_core::model::CrankAngleReference;
use bpu_ssp_core::torque::units::{inch_pounds, pounds, METRES_PER_INCH};
use bpu_ssp_core::torque::{
    power_mismatch, Card, CounterbalanceFallback, Designation, Extreme, ImpliedDrive, RecordAnalysis,
    RecordTorque, TorqueAnalysis, TorqueSample, TorqueUnit,
};

use super::record_torque::{record_torque, unit_data};
use crate::channels;
use crate::http::error::ApiError;
use crate::http::wire::torque::{
    CounterbalanceSourceName, CounterbalanceUsed, EnvelopeReport, EnvelopeRow, GearboxReport,
    IdealCounterbalanceReport, RotaryInertiaReport, TorqueExtreme, TorqueReport, TorqueRequest, TorqueRow,
    TorqueTableRow, WorkReport, TORQUE_GEOMETRY,
};

/// A validated `POST /v1/torque`: the analysis to run.
#[derive(Debug, Clone)]
pub struct TorqueJob {
    record: RecordTorque,
    unit: TorqueUnit,
    crank_api_deg: Vec<f64>,
    designation: Option<Designation>,
}

impl TryFrom<TorqueRequest> for TorqueJob {
    type Error = ApiError;

    /// The unit (its dimensions, class and rotation), the card with its
    /// crank angles turned into API 11E's, and the record's channels and
    /// unit data by the rules a job's are checked by; the analysis's own
    /// rules are checked when it runs.
    fn try_from(r: TorqueRequest) -> Result<Self, ApiError> {
        let data = &r.unit;
        let mut designation = None;
        let g = r.geometry.resolve(TORQUE_GEOMETRY, || {
            designation = unit_data(data)?.designation;
            Ok(designation.map(|d| d.class()))
        })?;
        let unit = TorqueUnit::new(g.unit, g.class, g.rotation, 0.0)?;
        let cycle = r.cycle;
        let n = cycle.crank_angle_deg.len();
        let given = cycle.channels.resolve(n)?;
        if let Some(e) = channels::crank_angle_sources(&given) {
            return Err(e.into());
        }
        let missing = || {
            ApiError::invalid(
                "cycle.polished_rod_load_n",
                "is required: the load cell's reading per sample (or polished_rod_load_lbf)",
            )
        };
        let card = channels::load_channels(&given).ok_or_else(missing)?;
        // Both references count in the direction of rotation, so a reading
        // from the bottom is the API angle less a constant.
        let crank_api_deg = match g.reference {
            CrankAngleReference::TwelveOClock => cycle.crank_angle_deg,
            CrankAngleReference::BottomDeadCentre => {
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
        // The card's own rules (the sample count, the crank's path) first,
        // as they name the crank angles the caller sent.
        Card::new(card.polished_rod_load_n, crank_api_deg.clone(), card.time_s)?;
        let record = record_torque(n, &given, data, CounterbalanceFallback::Refused)?.ok_or_else(missing)?;
        Ok(TorqueJob {
            record,
            unit,
            crank_api_deg,
            designation,
        })
    }
}

impl TorqueJob {
    /// Runs the analysis (CPU work: call it on the runner's pool).
    pub fn analyse(&self) -> Result<RecordAnalysis, ApiError> {
        Ok(self.record.analyse(
            self.unit,
            self.crank_api_deg.clone(),
            None,
            None,
            ImpliedDrive::default(),
        )?)
    }

    /// The analysis as `POST /v1/torque` answers it.
    pub fn report(&self) -> Result<TorqueReport, ApiError> {
        let r = self.analyse()?;
        let mut report = torque_report(&r.unit, &r.analysis);
        report.warnings.extend(power_mismatch(&r));
        Ok(report)
    }

    /// The torque plot.
    pub fn plot(&self) -> Result<String, ApiError> {
        let r = self.analyse()?;
        let caption = match &self.designation {
            Some(d) => format!("Torque analysis of a {d}"),
            None => "Torque analysis".to_string(),
        };
        crate::report::torque_plot_svg(&caption, &r.unit, &r.card, &r.analysis)
            .map_err(|e| ApiError::Internal(e.to_string()))
    }
}

/// One per-sample row on the wire.
pub fn torque_row(s: &TorqueSample) -> TorqueRow {
    TorqueRow {
        crank_angle_deg: s.crank_angle_deg,
        polished_rod_load_n: s.polished_rod_load_n,
        torque_factor_m: s.torque_factor_m,
        rod_torque_n_m: s.rod_torque_n_m,
        counterbalance_torque_n_m: s.counterbalance_torque_n_m,
        articulating_inertia_torque_n_m: s.articulating_inertia_torque_n_m,
        rotary_inertia_torque_n_m: s.rotary_inertia_torque_n_m,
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
        quadratic_n_m: e.corner.map(|c| c.quadratic_n_m),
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
        samples: Some(a.samples.iter().map(torque_row).collect()),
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
                rotary_inertia_torque_n_m: s.rotary_inertia_torque_n_m,
                net_torque_n_m: s.net_torque_n_m,
                polished_rod_load_lb: pounds(s.polished_rod_load_n),
                torque_factor_in: s.torque_factor_m / METRES_PER_INCH,
                net_torque_in_lb: inch_pounds(s.net_torque_n_m),
            })
            .collect(),
        peak: extreme(&a.peak),
        minimum: extreme(&a.minimum),
        gearbox: a.loading.map(|l| GearboxReport {
            rating_n_m: l.rating_n_m,
            rating_in_lb: inch_pounds(l.rating_n_m),
            loading_percent: l.loading_percent,
            probability_peak_exceeds: l.probability_peak_exceeds,
            probability_minimum_exceeds: l.probability_minimum_exceeds,
            probability_exceeds: l.probability_exceeds,
        }),
        structure_rating_n: a.structure_rating_n,
        structure_loading_percent: a.structure_loading_percent,
        counterbalance: CounterbalanceUsed {
            max_moment_n_m: cb.used.max_moment_n_m(),
            max_moment_in_lb: inch_pounds(cb.used.max_moment_n_m()),
            offset_deg: cb.used.offset_deg(),
            source: match (fit, &cb.implied) {
                (Some(_), _) => CounterbalanceSourceName::Estimated,
                (None, Some(_)) => CounterbalanceSourceName::Implied,
                (None, None) => CounterbalanceSourceName::Declared,
            },
            max_moment_std_error_n_m: fit
                .map(|f| f.std_error_moment_n_m)
                .or(cb.implied.map(|i| i.std_error_moment_n_m)),
            offset_std_error_deg: fit
                .map(|f| f.std_error_offset_deg)
                .or(cb.implied.and_then(|i| i.std_error_offset_deg)),
            max_moment_interval_95_n_m: fit
                .map(|f| f.interval_moment_n_m)
                .or(cb.implied.map(|i| i.interval_moment_n_m()))
                .map(|(lo, hi)| [lo, hi]),
            structural_unbalance_n: cb.structural_unbalance_n,
            effect_n: cb.effect_n,
            effect_lb: cb.effect_n.map(pounds),
            effect_std_error_n: cb.effect_std_error_n,
            motor_efficiency: fit.map(|f| f.efficiency.efficiency).filter(|e| e.is_finite()),
            motor_efficiency_std_error: fit.and_then(|f| f.efficiency.std_error),
        },
        ideal_counterbalance: IdealCounterbalanceReport {
            max_moment_n_m: ideal.max_moment_n_m,
            max_moment_in_lb: inch_pounds(ideal.max_moment_n_m),
            change_n_m: ideal.change_n_m,
            peak_net_torque_n_m: ideal.peak_net_torque_n_m,
            present_peak_net_torque_n_m: ideal.present_peak_net_torque_n_m,
            effect_n: a.ideal.effect_n,
            counterweight_shift_m: a.ideal.counterweight_shift_m,
            counterweight_shift_in: a.ideal.counterweight_shift_m.map(|m| m / METRES_PER_INCH),
        },
        envelope: a.envelope.as_ref().map(|e| EnvelopeReport {
            table: e
                .table
                .iter()
                .map(|l| EnvelopeRow {
                    crank_angle_deg: l.crank_angle_deg,
                    max_load_n: l.max_load_n,
                    min_load_n: l.min_load_n,
                })
                .collect(),
            samples_above: e.above.clone(),
            samples_below: e.below.clone(),
        }),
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
        rotary_inertia: a.rotary.map(|r| RotaryInertiaReport {
            inertia_kg_m2: r.inertia_kg_m2,
            source: match (r.implied, r.std_error_kg_m2) {
                (true, _) => CounterbalanceSourceName::Implied,
                (false, Some(_)) => CounterbalanceSourceName::Estimated,
                (false, None) => CounterbalanceSourceName::Declared,
            },
            std_error_kg_m2: r.std_error_kg_m2,
            largest_torque_n_m: r.largest_torque_n_m,
            share_percent: r.share_percent,
            speed_variation: r.speed_variation,
        }),
        warnings: a.warnings.clone(),
    }
}
