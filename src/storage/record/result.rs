//! A job's result: the identification, field by field.

use bpu_ssp_core::identify::beam_fit::NoiseEstimate;
use bpu_ssp_core::identify::{
    FrontArmEstimate, FrontArmMethod, Identification, LeverFinding, Preset, Quality, Source, Uncertainty,
    Verdict,
};
use bpu_ssp_core::model::{CrankFrame, LeverClass, Linkage, Rotation, TiltConvention};
use bpu_ssp_core::optimize::Termination;
use serde::{Deserialize, Serialize};

use crate::jobs::model::{best_objective, JobResult};
use crate::jobs::store::StoreError;

use super::{parse, ChangeRecord};
use crate::storage::torque_record::TorqueRecord;
use crate::storage::unit_match_record::UnitMatchRecord;
use bpu_ssp_core::crank_reading::{
    information_set, DriveRatio, Found, LoadReading, Method, RatioOrigin, SwitchMismatch,
};
use bpu_ssp_core::sensorless::load::{DriveCoefficients, Estimate};

/// A result: the identification, field by field.
///
/// Version 2 wrote several groups of fields as positional tuples (the front
/// arm, the frame, the uncertainty, the counts...). Version 3 gives every
/// value a name; each group is a struct whose fields are in the order of
/// the tuple it replaces, and serde reads a struct from a sequence of its
/// fields in order, so a version 2 record reads into these types unchanged
/// (the tests below hold a version 2 record written by the earlier code).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResultRecord {
    /// Wall time (ms).
    pub elapsed_ms: u64,
    /// The preset.
    pub preset: String,
    /// The lengths (m).
    pub linkage: LinkageRecord,
    /// The front arm L_A and how it was found.
    pub front_arm: Option<FrontArmRecord>,
    /// The crank-angle reading at BDC and the rotation.
    pub frame: FrameRecord,
    /// Whether the offset and the rotation were estimated.
    pub estimated: EstimatedRecord,
    /// Standard errors.
    pub uncertainty: Option<UncertaintyRecord>,
    /// Standard error of I = sqrt(P^2 - H^2) (m); absent from the results
    /// kept before it was computed, which read back without it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub horizontal_offset_std_m: Option<f64>,
    /// The covariance of [L, P, H, L_B] (m^2); absent from the results kept
    /// before it was, which read back without it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub length_covariance_m2: Option<[[f64; 4]; 4]>,
    /// The noise found in the record.
    pub noise: Option<NoiseRecord>,
    /// The verdict and its reasons.
    pub quality: QualityRecord,
    /// The warnings.
    pub warnings: Vec<String>,
    /// Eq 11 at the result (deg).
    pub objective_deg: f64,
    /// RMS beam residual (deg).
    pub beam_rms_deg: Option<f64>,
    /// Outlier samples.
    pub outliers: Vec<usize>,
    /// xi_if (m).
    pub raw: LinkageRecord,
    /// k of eq 15.
    pub scale: f64,
    /// f <= Delta.
    pub tolerance_met: bool,
    /// Restarts, iterations, evaluations.
    pub counts: CountsRecord,
    /// The convergence curve; none where no linkage tried had assembled
    /// (an infinite best objective).
    pub convergence: Vec<Option<f64>>,
    /// Refined.
    pub refined: bool,
    /// How the last run ended.
    pub termination: String,
    /// Strokes detected.
    pub strokes_detected: bool,
    /// Turns.
    pub turns: f64,
    /// The lever class and the tilt's sign; absent from the results of
    /// builds that served Class I units only, which read back as Class I
    /// with the tilt as sent, both declared.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lever: Option<LeverRecord>,
    /// The torque analysis of a record with a load channel; absent from
    /// the others and from the results of builds before it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub torque: Option<TorqueRecord>,
    /// How the crank angle of a record without one was found; absent for a
    /// measured crank angle and from the results of builds before it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crank_angle: Option<CrankAngleRecord>,
    /// The units of the library nearest the identified one; absent from
    /// the results of builds before the unit library, which read back
    /// without a match.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unit_match: Option<UnitMatchRecord>,
    /// What changed on the well since its last comparable job, empty when
    /// nothing did; absent when there was none to compare with and from
    /// the results of builds before the comparison, which read back
    /// without it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub changes: Option<Vec<ChangeRecord>>,
}

/// How the crank angle of a record without one was found
/// (`bpu_ssp_core::crank_reading::Found`), enough to build it again.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CrankAngleRecord {
    /// The method (`motor_speed`, `motor_power`, `time`).
    pub method: String,
    /// The drive ratio, its standard error and its origin (`given`,
    /// `beam_angle`, `switch`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub drive_ratio: Option<(f64, Option<f64>, String)>,
    /// The crank's period (s) of the time method over the record.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub period_s: Option<f64>,
    /// The reading at the first sample (deg).
    pub first_reading_deg: f64,
    /// The speed's variation within the turn (fraction).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_variation: Option<f64>,
    /// The speed model's residual (rpm).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_residual_rpm: Option<f64>,
    /// Whether a switch firing set the zero.
    pub zero_at_switch: bool,
    /// The `load` method's joint fit; absent for the other methods and
    /// from the results of builds before it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub load: Option<LoadReadingRecord>,
    /// Why the `load` method's fit failed on a record with a load.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub load_failure: Option<String>,
    /// The 95 % half-width of `[L, P, H, L_B]` relative to each.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub length_half_width: Option<[f64; 4]>,
    /// The switch's firings left out: the later firing's index, the
    /// interval (s) and the beam angle's period (s); absent when the
    /// switch was used, had fewer than two firings, or the result is from
    /// a build before the check.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub switch_ignored: Option<(usize, f64, f64)>,
    /// The record's own drive ratio, its standard error and its origin,
    /// where the declared one contradicts it; absent otherwise and from
    /// the results of builds before the check.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ratio_contradicted: Option<(f64, Option<f64>, String)>,
}

/// `bpu_ssp_core::crank_reading::LoadReading`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LoadReadingRecord {
    /// The crank reading per sample (deg).
    pub reading_deg: Vec<f64>,
    /// `[L, P, H, L_B]` of the joint fit (m).
    pub lengths_m: [f64; 4],
    /// Their covariance (m^2).
    pub length_covariance: [[f64; 4]; 4],
    /// RMS of the beam-angle residuals (deg).
    pub beam_rms_deg: f64,
    /// w0 (rad/s) and its standard error.
    pub zero_torque_speed_rad_s: (f64, f64),
    /// c1 and its standard error.
    pub load_coefficient: (f64, f64),
    /// c2 and its standard error.
    pub counterbalance_sin: (f64, f64),
    /// c3 and its standard error, with the offset free.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub counterbalance_cos: Option<(f64, f64)>,
    /// tau (s) and its standard error, when estimated.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_constant_s: Option<(f64, f64)>,
    /// W_ref (N).
    pub reference_load_n: f64,
    /// M (N m) the fit implies, and its standard error; absent in records
    /// from before it was reported.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub counterbalance_moment_n_m: Option<(f64, f64)>,
    /// tau (deg) the fit implies, and its standard error, when estimated.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub counterbalance_offset_deg: Option<(f64, f64)>,
    /// J (kg m^2) the fit implies, and its standard error; absent in
    /// records from before it was reported.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotary_inertia_kg_m2: Option<(f64, f64)>,
    /// The Cramer-Rao bound per information set (its name): the 95 %
    /// half-width of `[L, P, H, L_B]` relative to each.
    pub bounds: Vec<(String, [f64; 4])>,
}

fn pair(e: &Estimate) -> (f64, f64) {
    (e.value, e.std_error)
}

fn estimate((value, std_error): (f64, f64)) -> Estimate {
    Estimate { value, std_error }
}

impl From<&LoadReading> for LoadReadingRecord {
    fn from(l: &LoadReading) -> Self {
        let d = &l.drive;
        LoadReadingRecord {
            reading_deg: l.reading_deg.clone(),
            lengths_m: l.lengths_m,
            length_covariance: l.length_covariance,
            beam_rms_deg: l.beam_rms_deg,
            zero_torque_speed_rad_s: pair(&d.zero_torque_speed_rad_s),
            load_coefficient: pair(&d.load_coefficient),
            counterbalance_sin: pair(&d.counterbalance_sin),
            counterbalance_cos: d.counterbalance_cos.as_ref().map(pair),
            time_constant_s: d.time_constant_s.as_ref().map(pair),
            reference_load_n: d.reference_load_n,
            counterbalance_moment_n_m: d.counterbalance_moment_n_m.as_ref().map(pair),
            counterbalance_offset_deg: d.counterbalance_offset_deg.as_ref().map(pair),
            rotary_inertia_kg_m2: d.rotary_inertia_kg_m2.as_ref().map(pair),
            bounds: l
                .bounds
                .iter()
                .map(|(s, h)| (s.as_str().to_string(), *h))
                .collect(),
        }
    }
}

impl LoadReadingRecord {
    fn to_reading(&self) -> Result<LoadReading, StoreError> {
        Ok(LoadReading {
            reading_deg: self.reading_deg.clone(),
            lengths_m: self.lengths_m,
            length_covariance: self.length_covariance,
            beam_rms_deg: self.beam_rms_deg,
            drive: DriveCoefficients {
                zero_torque_speed_rad_s: estimate(self.zero_torque_speed_rad_s),
                load_coefficient: estimate(self.load_coefficient),
                counterbalance_sin: estimate(self.counterbalance_sin),
                counterbalance_cos: self.counterbalance_cos.map(estimate),
                time_constant_s: self.time_constant_s.map(estimate),
                reference_load_n: self.reference_load_n,
                counterbalance_moment_n_m: self.counterbalance_moment_n_m.map(estimate),
                counterbalance_offset_deg: self.counterbalance_offset_deg.map(estimate),
                rotary_inertia_kg_m2: self.rotary_inertia_kg_m2.map(estimate),
            },
            bounds: self
                .bounds
                .iter()
                .map(|(s, h)| Ok((parse("information set", s, information_set)?, *h)))
                .collect::<Result<_, StoreError>>()?,
        })
    }
}

impl From<&Found> for CrankAngleRecord {
    fn from(f: &Found) -> Self {
        CrankAngleRecord {
            method: f.method.as_str().into(),
            drive_ratio: f.drive_ratio.as_ref().map(ratio_record),
            period_s: f.period_s,
            first_reading_deg: f.first_reading_deg,
            speed_variation: f.speed_variation,
            speed_residual_rpm: f.speed_residual_rpm,
            zero_at_switch: f.zero_at_switch,
            load: f.load.as_ref().map(LoadReadingRecord::from),
            load_failure: f.load_failure.clone(),
            length_half_width: f.length_half_width,
            switch_ignored: f.switch_ignored.map(|m| (m.index, m.interval_s, m.period_s)),
            ratio_contradicted: f.ratio_contradicted.as_ref().map(ratio_record),
        }
    }
}

impl CrankAngleRecord {
    fn to_found(&self) -> Result<Found, StoreError> {
        Ok(Found {
            method: parse("crank-angle method", &self.method, Method::parse)?,
            drive_ratio: self.drive_ratio.as_ref().map(ratio_of).transpose()?,
            period_s: self.period_s,
            first_reading_deg: self.first_reading_deg,
            speed_variation: self.speed_variation,
            speed_residual_rpm: self.speed_residual_rpm,
            zero_at_switch: self.zero_at_switch,
            load: self
                .load
                .as_ref()
                .map(LoadReadingRecord::to_reading)
                .transpose()?,
            load_failure: self.load_failure.clone(),
            length_half_width: self.length_half_width,
            switch_ignored: self
                .switch_ignored
                .map(|(index, interval_s, period_s)| SwitchMismatch {
                    index,
                    interval_s,
                    period_s,
                }),
            ratio_contradicted: self.ratio_contradicted.as_ref().map(ratio_of).transpose()?,
        })
    }
}

fn ratio_record(d: &DriveRatio) -> (f64, Option<f64>, String) {
    (d.ratio, d.std_error, d.origin.as_str().into())
}

fn ratio_of((ratio, std_error, origin): &(f64, Option<f64>, String)) -> Result<DriveRatio, StoreError> {
    Ok(DriveRatio {
        ratio: *ratio,
        std_error: *std_error,
        origin: parse("drive ratio origin", origin, RatioOrigin::parse)?,
    })
}

/// The five lengths of a linkage (m), in the order of version 2's array
/// `[R, L, P, H, L_B]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LinkageRecord {
    /// R.
    pub crank_radius_m: f64,
    /// L.
    pub link_length_m: f64,
    /// P.
    pub base_length_m: f64,
    /// H.
    pub height_m: f64,
    /// L_B.
    pub rear_arm_m: f64,
}

impl LinkageRecord {
    fn from_vector([crank_radius_m, link_length_m, base_length_m, height_m, rear_arm_m]: [f64; 5]) -> Self {
        LinkageRecord {
            crank_radius_m,
            link_length_m,
            base_length_m,
            height_m,
            rear_arm_m,
        }
    }

    fn to_vector(self) -> [f64; 5] {
        [
            self.crank_radius_m,
            self.link_length_m,
            self.base_length_m,
            self.height_m,
            self.rear_arm_m,
        ]
    }
}

/// L_A and how it was found (see [`FrontArmEstimate`]), in the order of
/// version 2's tuple.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrontArmRecord {
    /// L_A (m).
    pub front_arm_m: f64,
    /// Its standard error (m).
    pub std_error_m: f64,
    /// `least_squares` or `chauvenet`.
    pub method: String,
    /// Samples left out near BDC.
    pub bdc_excluded: usize,
    /// Samples rejected as outliers.
    pub rejected: usize,
    /// Samples used.
    pub used: usize,
    /// Standard deviation of the residuals (m).
    pub residual_std_m: f64,
}

/// The crank frame of a result, in the order of version 2's tuple.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameRecord {
    /// The crank-angle reading at BDC (deg).
    pub bdc_reading_deg: f64,
    /// The rotation, by name.
    pub rotation: String,
}

/// What was estimated rather than declared, in the order of version 2's
/// tuple.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EstimatedRecord {
    /// The reading at BDC.
    pub offset: bool,
    /// The rotation.
    pub rotation: bool,
}

/// Standard errors of a result, in the order of version 2's tuple.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct UncertaintyRecord {
    /// Of the lengths (m).
    pub lengths: LinkageRecord,
    /// Of L_A (m).
    pub front_arm_m: Option<f64>,
    /// Of the reading at BDC (deg).
    pub bdc_reading_deg: f64,
}

/// The noise found in a record (deg), in the order of version 2's tuple.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NoiseRecord {
    /// Beam angle.
    pub beam_angle_deg: f64,
    /// Crank angle.
    pub crank_angle_deg: f64,
}

/// The verdict and its reasons, in the order of version 2's tuple.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QualityRecord {
    /// `good`, `questionable` or `poor`.
    pub verdict: String,
    /// Why.
    pub reasons: Vec<String>,
}

/// The work of a run, in the order of version 2's tuple.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CountsRecord {
    /// Restarts.
    pub restarts: usize,
    /// Iterations.
    pub iterations: usize,
    /// Objective evaluations.
    pub evaluations: usize,
}

/// The lever class and the tilt's sign of a result, by name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LeverRecord {
    /// `I`, `III`, or none when undetermined.
    pub class: Option<String>,
    /// Where the class comes from.
    pub class_source: String,
    /// `theta = beam_sign * tilt`.
    pub beam_sign: f64,
    /// The tilt convention, by name.
    pub tilt: String,
    /// Where it comes from.
    pub tilt_source: String,
}

impl From<&LeverFinding> for LeverRecord {
    fn from(f: &LeverFinding) -> Self {
        LeverRecord {
            class: f.class.map(|c| c.as_str().to_string()),
            class_source: f.class_source.as_str().into(),
            beam_sign: f.beam_sign,
            tilt: f.tilt.as_str().into(),
            tilt_source: f.tilt_source.as_str().into(),
        }
    }
}

impl LeverRecord {
    fn to_finding(&self) -> Result<LeverFinding, StoreError> {
        Ok(LeverFinding {
            class: match &self.class {
                Some(c) => Some(parse("lever class", c, LeverClass::parse)?),
                None => None,
            },
            class_source: parse("lever class source", &self.class_source, Source::parse)?,
            beam_sign: self.beam_sign,
            tilt: parse("tilt convention", &self.tilt, TiltConvention::parse)?,
            tilt_source: parse("tilt source", &self.tilt_source, Source::parse)?,
        })
    }
}

impl From<&JobResult> for ResultRecord {
    fn from(r: &JobResult) -> Self {
        let i = &r.identification;
        ResultRecord {
            elapsed_ms: r.elapsed_ms,
            preset: i.preset.as_str().into(),
            linkage: LinkageRecord::from_vector(i.linkage.to_vector()),
            front_arm: i.front_arm.as_ref().map(|f| FrontArmRecord {
                front_arm_m: f.front_arm,
                std_error_m: f.std_error,
                method: f.method.as_str().into(),
                bdc_excluded: f.bdc_excluded,
                rejected: f.rejected,
                used: f.used,
                residual_std_m: f.residual_std_m,
            }),
            frame: FrameRecord {
                bdc_reading_deg: i.frame.bdc_reading_deg,
                rotation: i.frame.rotation.as_str().into(),
            },
            estimated: EstimatedRecord {
                offset: i.offset_estimated,
                rotation: i.rotation_estimated,
            },
            uncertainty: i.uncertainty.map(|u| UncertaintyRecord {
                lengths: LinkageRecord::from_vector(u.lengths),
                front_arm_m: u.front_arm,
                bdc_reading_deg: u.bdc_reading_deg,
            }),
            horizontal_offset_std_m: i.uncertainty.and_then(|u| u.horizontal_offset),
            length_covariance_m2: i.uncertainty.and_then(|u| u.length_covariance),
            noise: i.noise.map(|n| NoiseRecord {
                beam_angle_deg: n.beam_angle_deg,
                crank_angle_deg: n.crank_angle_deg,
            }),
            quality: QualityRecord {
                verdict: i.quality.verdict.as_str().into(),
                reasons: i.quality.reasons.clone(),
            },
            warnings: i.warnings.clone(),
            objective_deg: i.objective_deg,
            beam_rms_deg: i.beam_rms_deg,
            outliers: i.outliers.clone(),
            raw: LinkageRecord::from_vector(i.raw.to_vector()),
            scale: i.scale,
            tolerance_met: i.tolerance_met,
            counts: CountsRecord {
                restarts: i.restarts,
                iterations: i.iterations,
                evaluations: i.evaluations,
            },
            convergence: i.convergence.iter().map(|c| best_objective(*c)).collect(),
            refined: i.refined,
            termination: i.termination.as_str().into(),
            strokes_detected: i.strokes_detected,
            turns: i.turns,
            lever: Some(LeverRecord::from(&i.lever)),
            torque: r.torque.as_ref().map(TorqueRecord::from),
            crank_angle: r.crank_angle.as_ref().map(CrankAngleRecord::from),
            unit_match: r.unit_match.as_ref().map(UnitMatchRecord::from),
            changes: r
                .changes
                .as_ref()
                .map(|c| c.iter().map(ChangeRecord::from).collect()),
        }
    }
}

impl ResultRecord {
    pub(super) fn to_result(&self) -> Result<JobResult, StoreError> {
        let front_arm = match &self.front_arm {
            Some(f) => Some(FrontArmEstimate {
                front_arm: f.front_arm_m,
                std_error: f.std_error_m,
                method: parse("front arm method", &f.method, FrontArmMethod::parse)?,
                bdc_excluded: f.bdc_excluded,
                rejected: f.rejected,
                used: f.used,
                residual_std_m: f.residual_std_m,
            }),
            None => None,
        };
        Ok(JobResult {
            elapsed_ms: self.elapsed_ms,
            torque: self.torque.as_ref().map(TorqueRecord::to_torque).transpose()?,
            crank_angle: self
                .crank_angle
                .as_ref()
                .map(CrankAngleRecord::to_found)
                .transpose()?,
            unit_match: self
                .unit_match
                .as_ref()
                .map(UnitMatchRecord::to_match)
                .transpose()?,
            changes: self
                .changes
                .as_ref()
                .map(|c| c.iter().map(ChangeRecord::to_change).collect())
                .transpose()?,
            identification: Identification {
                preset: parse("preset", &self.preset, Preset::parse)?,
                linkage: Linkage::from_vector(self.linkage.to_vector()),
                front_arm,
                frame: CrankFrame::new(
                    self.frame.bdc_reading_deg,
                    parse("rotation", &self.frame.rotation, Rotation::parse)?,
                ),
                lever: match &self.lever {
                    Some(l) => l.to_finding()?,
                    None => LeverFinding::CLASS_I,
                },
                offset_estimated: self.estimated.offset,
                rotation_estimated: self.estimated.rotation,
                uncertainty: self.uncertainty.map(|u| Uncertainty {
                    lengths: u.lengths.to_vector(),
                    horizontal_offset: self.horizontal_offset_std_m,
                    front_arm: u.front_arm_m,
                    bdc_reading_deg: u.bdc_reading_deg,
                    length_covariance: self.length_covariance_m2,
                }),
                noise: self.noise.map(|n| NoiseEstimate {
                    beam_angle_deg: n.beam_angle_deg,
                    crank_angle_deg: n.crank_angle_deg,
                }),
                quality: Quality {
                    verdict: parse("verdict", &self.quality.verdict, Verdict::parse)?,
                    reasons: self.quality.reasons.clone(),
                },
                warnings: self.warnings.clone(),
                objective_deg: self.objective_deg,
                beam_rms_deg: self.beam_rms_deg,
                outliers: self.outliers.clone(),
                raw: Linkage::from_vector(self.raw.to_vector()),
                scale: self.scale,
                tolerance_met: self.tolerance_met,
                restarts: self.counts.restarts,
                iterations: self.counts.iterations,
                evaluations: self.counts.evaluations,
                convergence: self
                    .convergence
                    .iter()
                    .map(|c| c.unwrap_or(f64::INFINITY))
                    .collect(),
                refined: self.refined,
                termination: parse("termination", &self.termination, Termination::parse)?,
                strokes_detected: self.strokes_detected,
                turns: self.turns,
            },
        })
    }
}
