//! The record of a job's torque analysis, inside its result record
//! ([`super::record::ResultRecord`]): every figure of the analysis but the
//! per-sample rows, which a job shown whole computes again from its input
//! record (see [`JobTorque`]). Named fields, so that a field added later
//! reads back with its default from the records before it.

use bpu_ssp_core::torque::analysis::RotaryReport;
use bpu_ssp_core::torque::counterbalance::{EfficiencyFit, RotaryFit};
use bpu_ssp_core::torque::peak::{Bump, Corner, ErrorParts, ExtremeKind};
use bpu_ssp_core::torque::{
    Counterbalance, CounterbalanceFit, CounterbalanceReport, Extreme, GearboxLoading, IdealCounterbalance,
    IdealReport, ImpliedCounterbalance, LoadLimits, PermissibleLoad, TorqueAnalysis, TorqueSample, Work,
};
use serde::{Deserialize, Serialize};

use crate::jobs::model::JobTorque;
use crate::jobs::store::{RecordError, StoreError};

/// A job's torque: analysed, or why not.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TorqueRecord {
    /// The analysis.
    Analysed(Box<AnalysisRecord>),
    /// Why there is none.
    Unavailable(String),
}

/// The torque every 15 deg.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RowRecord {
    crank_angle_deg: f64,
    polished_rod_load_n: f64,
    torque_factor_m: f64,
    rod_torque_n_m: f64,
    counterbalance_torque_n_m: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    articulating_inertia_torque_n_m: Option<f64>,
    /// Absent in records of builds without the rotary inertia's term.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    rotary_inertia_torque_n_m: Option<f64>,
    net_torque_n_m: f64,
}

/// The peak or the minimum.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExtremeRecord {
    net_torque_n_m: f64,
    crank_angle_deg: f64,
    std_error_n_m: f64,
    interval_95_n_m: (f64, f64),
    /// Geometry, load noise, counterbalance (N m).
    parts_n_m: (f64, f64, f64),
    sample_index: usize,
    sample_net_torque_n_m: f64,
    samples_fitted: usize,
    /// Angle, torque, standard error of each.
    competitors: Vec<(f64, f64, f64)>,
    /// The quadratic's misfit beyond the noise (N m); absent where it fit,
    /// and in records of builds that did not test it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    misfit_n_m: Option<f64>,
    /// Where a corner's fit measured the extreme: the quadratic's estimate,
    /// standard error and misfit (N m). Absent otherwise, and in records of
    /// builds that measured every extreme by the quadratic.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    corner: Option<(f64, f64, f64)>,
}

/// The counterbalance fitted from motor power.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitRecord {
    max_moment_n_m: f64,
    offset_deg: f64,
    std_error_moment_n_m: f64,
    std_error_offset_deg: f64,
    interval_moment_n_m: (f64, f64),
    interval_offset_deg: (f64, f64),
    structural_unbalance_n: f64,
    std_error_unbalance_n: Option<f64>,
    covariance: [[f64; 3]; 3],
    residual_std_n_m: f64,
    samples_used: usize,
    /// The efficiency used, and its standard error and the record's own
    /// when fitted; absent in records of builds before it, which did not
    /// keep the efficiency.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    efficiency: Option<(f64, Option<f64>, Option<f64>)>,
    /// J (kg m^2), its standard error when fitted, its covariance with the
    /// counterbalance's components; absent without the rotary term.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    rotary: Option<(f64, Option<f64>, [f64; 3])>,
}

/// The permitted loads at one angle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LimitsRecord {
    crank_angle_deg: f64,
    torque_factor_m: f64,
    max_load_n: Option<f64>,
    min_load_n: Option<f64>,
    feasible: bool,
}

/// The analysis, but its per-sample rows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AnalysisRecord {
    table: Vec<RowRecord>,
    peak: ExtremeRecord,
    minimum: ExtremeRecord,
    /// Rating (N m), loading (%), probabilities that the peak, the minimum,
    /// either exceeds it; null without a gearbox rating (every record of
    /// the builds that required one has it).
    loading: Option<(f64, f64, f64, f64, f64)>,
    structure_rating_n: Option<f64>,
    structure_loading_percent: Option<f64>,
    /// M (N m) and tau (deg) used.
    counterbalance: (f64, f64),
    fit: Option<FitRecord>,
    /// The implied counterbalance's M (N m), tau (deg), M's standard error
    /// (N m) and tau's when estimated (deg); absent when it was not the one
    /// used, and in records of builds before it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    implied: Option<(f64, f64, f64, Option<f64>)>,
    structural_unbalance_n: f64,
    effect_n: Option<f64>,
    effect_std_error_n: Option<f64>,
    layout_moment_n_m: Option<f64>,
    /// M (N m), its peak, the present peak, the change (N m).
    ideal: (f64, f64, f64, f64),
    ideal_effect_n: Option<f64>,
    counterweight_shift_m: Option<f64>,
    /// Null without a gearbox rating, and then the envelope's table and
    /// samples are empty.
    envelope_rating_n_m: Option<f64>,
    envelope_table: Vec<LimitsRecord>,
    samples_above: Vec<usize>,
    samples_below: Vec<usize>,
    turns: usize,
    polished_rod_work_per_stroke_j: f64,
    net_torque_work_per_stroke_j: f64,
    mean_net_torque_n_m: f64,
    strokes_per_minute: Option<f64>,
    polished_rod_power_w: Option<f64>,
    load_noise_n: f64,
    load_noise_estimated: bool,
    inertia_included: bool,
    /// J (kg m^2), its standard error, the largest |J epsilon| (N m), its
    /// share (%), the crank's speed variation; absent without the rotary
    /// term and in records of builds before it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    rotary: Option<(f64, Option<f64>, f64, f64, f64)>,
    /// Whether J is the one the `load` method's fit implies; absent when
    /// not, and in records of builds before it.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    rotary_implied: bool,
    warnings: Vec<String>,
}

fn row(s: &TorqueSample) -> RowRecord {
    RowRecord {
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

fn sample(r: &RowRecord) -> TorqueSample {
    TorqueSample {
        crank_angle_deg: r.crank_angle_deg,
        polished_rod_load_n: r.polished_rod_load_n,
        torque_factor_m: r.torque_factor_m,
        rod_torque_n_m: r.rod_torque_n_m,
        counterbalance_torque_n_m: r.counterbalance_torque_n_m,
        articulating_inertia_torque_n_m: r.articulating_inertia_torque_n_m,
        rotary_inertia_torque_n_m: r.rotary_inertia_torque_n_m,
        net_torque_n_m: r.net_torque_n_m,
    }
}

fn extreme_record(e: &Extreme) -> ExtremeRecord {
    ExtremeRecord {
        net_torque_n_m: e.net_torque_n_m,
        crank_angle_deg: e.crank_angle_deg,
        std_error_n_m: e.std_error_n_m,
        interval_95_n_m: e.interval_95_n_m,
        parts_n_m: (
            e.parts.geometry_n_m,
            e.parts.load_noise_n_m,
            e.parts.counterbalance_n_m,
        ),
        sample_index: e.sample_index,
        sample_net_torque_n_m: e.sample_net_torque_n_m,
        samples_fitted: e.samples_fitted,
        competitors: e
            .competitors
            .iter()
            .map(|b| (b.crank_angle_deg, b.net_torque_n_m, b.std_error_n_m))
            .collect(),
        misfit_n_m: e.misfit_n_m,
        corner: e
            .corner
            .map(|c| (c.quadratic_n_m, c.quadratic_std_error_n_m, c.quadratic_misfit_n_m)),
    }
}

fn extreme(kind: ExtremeKind, r: &ExtremeRecord) -> Extreme {
    Extreme {
        kind,
        net_torque_n_m: r.net_torque_n_m,
        crank_angle_deg: r.crank_angle_deg,
        std_error_n_m: r.std_error_n_m,
        interval_95_n_m: r.interval_95_n_m,
        parts: ErrorParts {
            geometry_n_m: r.parts_n_m.0,
            load_noise_n_m: r.parts_n_m.1,
            counterbalance_n_m: r.parts_n_m.2,
        },
        sample_index: r.sample_index,
        sample_net_torque_n_m: r.sample_net_torque_n_m,
        samples_fitted: r.samples_fitted,
        competitors: r
            .competitors
            .iter()
            .map(|&(crank_angle_deg, net_torque_n_m, std_error_n_m)| Bump {
                crank_angle_deg,
                net_torque_n_m,
                std_error_n_m,
            })
            .collect(),
        misfit_n_m: r.misfit_n_m,
        corner: r.corner.map(
            |(quadratic_n_m, quadratic_std_error_n_m, quadratic_misfit_n_m)| Corner {
                quadratic_n_m,
                quadratic_std_error_n_m,
                quadratic_misfit_n_m,
            },
        ),
    }
}

fn counterbalance(what: &str, (m, tau): (f64, f64)) -> Result<Counterbalance, StoreError> {
    Counterbalance::new(m, tau).map_err(|e| StoreError::Corrupt(RecordError::malformed(what, e.rule)))
}

impl From<&JobTorque> for TorqueRecord {
    fn from(t: &JobTorque) -> Self {
        let a = match t {
            JobTorque::Unavailable(why) => return TorqueRecord::Unavailable(why.clone()),
            JobTorque::Analysed(a) => a,
        };
        let cb = &a.counterbalance;
        let ideal = &a.ideal.ideal;
        TorqueRecord::Analysed(Box::new(AnalysisRecord {
            table: a.table.iter().map(row).collect(),
            peak: extreme_record(&a.peak),
            minimum: extreme_record(&a.minimum),
            loading: a.loading.map(|l| {
                (
                    l.rating_n_m,
                    l.loading_percent,
                    l.probability_peak_exceeds,
                    l.probability_minimum_exceeds,
                    l.probability_exceeds,
                )
            }),
            structure_rating_n: a.structure_rating_n,
            structure_loading_percent: a.structure_loading_percent,
            counterbalance: (cb.used.max_moment_n_m(), cb.used.offset_deg()),
            implied: cb.implied.map(|i| {
                (
                    i.counterbalance.max_moment_n_m(),
                    i.counterbalance.offset_deg(),
                    i.std_error_moment_n_m,
                    i.std_error_offset_deg,
                )
            }),
            fit: cb.fit.as_ref().map(|f| FitRecord {
                max_moment_n_m: f.counterbalance.max_moment_n_m(),
                offset_deg: f.counterbalance.offset_deg(),
                std_error_moment_n_m: f.std_error_moment_n_m,
                std_error_offset_deg: f.std_error_offset_deg,
                interval_moment_n_m: f.interval_moment_n_m,
                interval_offset_deg: f.interval_offset_deg,
                structural_unbalance_n: f.structural_unbalance_n,
                std_error_unbalance_n: f.std_error_unbalance_n,
                covariance: f.covariance,
                residual_std_n_m: f.residual_std_n_m,
                samples_used: f.samples_used,
                efficiency: Some((
                    f.efficiency.efficiency,
                    f.efficiency.std_error,
                    f.efficiency.data_std_error,
                )),
                rotary: f.rotary.map(|r| {
                    (
                        r.inertia_kg_m2,
                        r.std_error_kg_m2,
                        r.covariance_with_counterbalance,
                    )
                }),
            }),
            structural_unbalance_n: cb.structural_unbalance_n,
            effect_n: cb.effect_n,
            effect_std_error_n: cb.effect_std_error_n,
            layout_moment_n_m: cb.layout_moment_n_m,
            ideal: (
                ideal.max_moment_n_m,
                ideal.peak_net_torque_n_m,
                ideal.present_peak_net_torque_n_m,
                ideal.change_n_m,
            ),
            ideal_effect_n: a.ideal.effect_n,
            counterweight_shift_m: a.ideal.counterweight_shift_m,
            envelope_rating_n_m: a.envelope.as_ref().map(|e| e.rating_n_m),
            envelope_table: a
                .envelope
                .iter()
                .flat_map(|e| &e.table)
                .map(|l| LimitsRecord {
                    crank_angle_deg: l.crank_angle_deg,
                    torque_factor_m: l.torque_factor_m,
                    max_load_n: l.max_load_n,
                    min_load_n: l.min_load_n,
                    feasible: l.feasible,
                })
                .collect(),
            samples_above: a.envelope.iter().flat_map(|e| e.above.iter().copied()).collect(),
            samples_below: a.envelope.iter().flat_map(|e| e.below.iter().copied()).collect(),
            turns: a.work.turns,
            polished_rod_work_per_stroke_j: a.work.polished_rod_work_per_stroke_j,
            net_torque_work_per_stroke_j: a.work.net_torque_work_per_stroke_j,
            mean_net_torque_n_m: a.work.mean_net_torque_n_m,
            strokes_per_minute: a.work.strokes_per_minute,
            polished_rod_power_w: a.work.polished_rod_power_w,
            load_noise_n: a.load_noise_n,
            load_noise_estimated: a.load_noise_estimated,
            inertia_included: a.inertia_included,
            rotary: a.rotary.map(|r| {
                (
                    r.inertia_kg_m2,
                    r.std_error_kg_m2,
                    r.largest_torque_n_m,
                    r.share_percent,
                    r.speed_variation,
                )
            }),
            rotary_implied: a.rotary.is_some_and(|r| r.implied),
            warnings: a.warnings.clone(),
        }))
    }
}

impl TorqueRecord {
    /// The job's torque; a counterbalance beyond the rules is corrupt.
    pub fn to_torque(&self) -> Result<JobTorque, StoreError> {
        let r = match self {
            TorqueRecord::Unavailable(why) => return Ok(JobTorque::Unavailable(why.clone())),
            TorqueRecord::Analysed(r) => r,
        };
        let fit = match &r.fit {
            Some(f) => Some(CounterbalanceFit {
                counterbalance: counterbalance("fitted counterbalance", (f.max_moment_n_m, f.offset_deg))?,
                std_error_moment_n_m: f.std_error_moment_n_m,
                std_error_offset_deg: f.std_error_offset_deg,
                interval_moment_n_m: f.interval_moment_n_m,
                interval_offset_deg: f.interval_offset_deg,
                structural_unbalance_n: f.structural_unbalance_n,
                std_error_unbalance_n: f.std_error_unbalance_n,
                covariance: f.covariance,
                residual_std_n_m: f.residual_std_n_m,
                samples_used: f.samples_used,
                efficiency: match f.efficiency {
                    Some((efficiency, std_error, data_std_error)) => EfficiencyFit {
                        efficiency,
                        std_error,
                        data_std_error,
                    },
                    // Not kept by the builds before it.
                    None => EfficiencyFit {
                        efficiency: f64::NAN,
                        std_error: None,
                        data_std_error: None,
                    },
                },
                rotary: f.rotary.map(|(j, se, c)| RotaryFit {
                    inertia_kg_m2: j,
                    std_error_kg_m2: se,
                    covariance_with_counterbalance: c,
                }),
            }),
            None => None,
        };
        Ok(JobTorque::Analysed(Box::new(TorqueAnalysis {
            samples: Vec::new(),
            table: r.table.iter().map(sample).collect(),
            peak: extreme(ExtremeKind::Peak, &r.peak),
            minimum: extreme(ExtremeKind::Minimum, &r.minimum),
            loading: r
                .loading
                .map(
                    |(rating_n_m, loading_percent, peak_p, minimum_p, either_p)| GearboxLoading {
                        rating_n_m,
                        loading_percent,
                        probability_peak_exceeds: peak_p,
                        probability_minimum_exceeds: minimum_p,
                        probability_exceeds: either_p,
                    },
                ),
            structure_rating_n: r.structure_rating_n,
            structure_loading_percent: r.structure_loading_percent,
            counterbalance: CounterbalanceReport {
                used: counterbalance("counterbalance", r.counterbalance)?,
                fit,
                implied: match r.implied {
                    Some((m, tau, se_m, se_tau)) => Some(ImpliedCounterbalance {
                        counterbalance: counterbalance("implied counterbalance", (m, tau))?,
                        std_error_moment_n_m: se_m,
                        std_error_offset_deg: se_tau,
                    }),
                    None => None,
                },
                structural_unbalance_n: r.structural_unbalance_n,
                effect_n: r.effect_n,
                effect_std_error_n: r.effect_std_error_n,
                layout_moment_n_m: r.layout_moment_n_m,
            },
            ideal: IdealReport {
                ideal: IdealCounterbalance {
                    max_moment_n_m: r.ideal.0,
                    peak_net_torque_n_m: r.ideal.1,
                    present_peak_net_torque_n_m: r.ideal.2,
                    change_n_m: r.ideal.3,
                },
                effect_n: r.ideal_effect_n,
                counterweight_shift_m: r.counterweight_shift_m,
            },
            envelope: r.envelope_rating_n_m.map(|rating_n_m| PermissibleLoad {
                rating_n_m,
                samples: Vec::new(),
                table: r
                    .envelope_table
                    .iter()
                    .map(|l| LoadLimits {
                        crank_angle_deg: l.crank_angle_deg,
                        torque_factor_m: l.torque_factor_m,
                        max_load_n: l.max_load_n,
                        min_load_n: l.min_load_n,
                        feasible: l.feasible,
                    })
                    .collect(),
                above: r.samples_above.clone(),
                below: r.samples_below.clone(),
            }),
            work: Work {
                turns: r.turns,
                polished_rod_work_per_stroke_j: r.polished_rod_work_per_stroke_j,
                net_torque_work_per_stroke_j: r.net_torque_work_per_stroke_j,
                mean_net_torque_n_m: r.mean_net_torque_n_m,
                strokes_per_minute: r.strokes_per_minute,
                polished_rod_power_w: r.polished_rod_power_w,
            },
            load_noise_n: r.load_noise_n,
            load_noise_estimated: r.load_noise_estimated,
            inertia_included: r.inertia_included,
            rotary: r.rotary.map(
                |(inertia_kg_m2, std_error_kg_m2, largest_torque_n_m, share_percent, speed_variation)| {
                    RotaryReport {
                        inertia_kg_m2,
                        std_error_kg_m2,
                        largest_torque_n_m,
                        share_percent,
                        speed_variation,
                        implied: r.rotary_implied,
                    }
                },
            ),
            warnings: r.warnings.clone(),
        })))
    }
}
