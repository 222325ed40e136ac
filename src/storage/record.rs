//! The records the durable stores keep, version 2: serde types of their
//! own, converted from and to the job model here, once, so that renaming a
//! field of the API never touches a database and a stored record is read
//! the same way by every store.
//!
//! A job's record ([`JobRecord`]) is small and read often; its input
//! ([`InputRecord`], the arrays of samples) is read once, by the worker that
//! claims the job.

use bpu_ssp_core::identify::beam_fit::NoiseEstimate;
use bpu_ssp_core::identify::{
    AlgorithmKind, CepsoSettings, FrameSpec, FrontArmEstimate, FrontArmMethod, GlobalObjective,
    Identification, IdentifyConfig, LeverFinding, LeverSpec, Measurements, Preset, PsoSettings, Quality,
    Settings, Source, Uncertainty, Verdict,
};
use bpu_ssp_core::model::{CrankFrame, LeverClass, Linkage, Rotation, Stroke, TiltConvention, UnitType};
use bpu_ssp_core::optimize::{Range, Stagnation, Termination};
use chrono::{DateTime, Utc};
use serde::{Deserialize, Serialize};
use uuid::Uuid;

use crate::jobs::callback::{Callback, DeliveryLease, DeliveryState};
use crate::jobs::model::{
    best_objective, Fingerprint, Job, JobErrorCode, JobFailure, JobId, JobInput, JobResult, JobStatus,
    Progress,
};
use crate::jobs::store::StoreError;

/// The version of the records below.
pub const RECORD_VERSION: u32 = 2;

fn corrupt(what: &str, detail: impl std::fmt::Display) -> StoreError {
    StoreError::Corrupt(format!("{what}: {detail}"))
}

fn parse<T>(what: &str, s: &str, f: impl Fn(&str) -> Option<T>) -> Result<T, StoreError> {
    f(s).ok_or_else(|| corrupt(what, format!("unknown value {s:?}")))
}

/// A job, without its input.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JobRecord {
    /// [`RECORD_VERSION`].
    pub version: u32,
    /// The id.
    pub id: Uuid,
    /// The well.
    pub well_id: Option<String>,
    /// The status, by name.
    pub status: String,
    /// When accepted.
    pub created_at: DateTime<Utc>,
    /// When started.
    pub started_at: Option<DateTime<Utc>>,
    /// When finished.
    pub finished_at: Option<DateTime<Utc>>,
    /// The effective settings.
    pub settings: SettingsRecord,
    /// The latest progress.
    pub progress: Option<ProgressRecord>,
    /// The result.
    pub result: Option<ResultRecord>,
    /// The error.
    pub error: Option<ErrorRecord>,
    /// The request's fingerprint, hex.
    pub fingerprint: String,
    /// The callback and its delivery; absent from jobs without one and from
    /// the records of builds before callbacks, which read back without.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub callback: Option<CallbackRecord>,
}

/// A job's callback and its delivery (see [`Callback`]).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct CallbackRecord {
    /// Where the job's view is POSTed.
    pub url: String,
    /// `pending`, `delivered` or `failed`.
    pub state: String,
    /// Attempts made, one in flight included.
    pub attempts: u32,
    /// When the job ended (the start of the 24 h of attempts).
    #[serde(default)]
    pub due_since: Option<DateTime<Utc>>,
    /// When the next attempt is due.
    #[serde(default)]
    pub next_attempt_at: Option<DateTime<Utc>>,
    /// Why the latest attempt failed.
    #[serde(default)]
    pub last_error: Option<String>,
    /// The attempt in flight: its instance and the end of its lease.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lease: Option<(String, DateTime<Utc>)>,
}

impl From<&Callback> for CallbackRecord {
    fn from(c: &Callback) -> Self {
        CallbackRecord {
            url: c.url.clone(),
            state: c.state.as_str().into(),
            attempts: c.attempts,
            due_since: c.due_since,
            next_attempt_at: c.next_attempt_at,
            last_error: c.last_error.clone(),
            lease: c.lease.as_ref().map(|l| (l.owner.clone(), l.until)),
        }
    }
}

impl CallbackRecord {
    fn to_callback(&self) -> Result<Callback, StoreError> {
        Ok(Callback {
            url: self.url.clone(),
            state: parse("callback state", &self.state, DeliveryState::parse)?,
            attempts: self.attempts,
            due_since: self.due_since,
            next_attempt_at: self.next_attempt_at,
            last_error: self.last_error.clone(),
            lease: self.lease.as_ref().map(|(owner, until)| DeliveryLease {
                owner: owner.clone(),
                until: *until,
            }),
        })
    }
}

/// Every setting (see [`Settings`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SettingsRecord {
    /// `field` or `paper`.
    pub preset: String,
    /// `cepso` or `pso`.
    pub algorithm: String,
    /// m.
    pub population: usize,
    /// t_max.
    pub max_iterations: usize,
    /// v_max.
    pub velocity_limit: f64,
    /// (window, tolerance).
    pub stagnation: Option<(usize, f64)>,
    /// CEPSO's settings.
    pub cepso: Option<CepsoRecord>,
    /// PSO: (w, c1, c2).
    pub pso: Option<(f64, f64, f64)>,
    /// The search box.
    pub bounds: (f64, f64),
    /// Delta (deg).
    pub tolerance_deg: Option<f64>,
    /// Restarts.
    pub max_restarts: usize,
    /// Refinement.
    pub refine: bool,
    /// Subsample of the field preset.
    pub subsample: Option<usize>,
    /// `least_squares` or `chauvenet`.
    pub front_arm_method: String,
    /// `beam_angle` or `crank_angle`.
    pub global_objective: String,
    /// The seed.
    pub seed: u64,
}

/// CEPSO's settings: the (min, max) of w, c1 and c2, opposition, rebound.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CepsoRecord {
    /// w_min, w_max.
    pub inertia: (f64, f64),
    /// c1_min, c1_max.
    pub cognitive: (f64, f64),
    /// c2_min, c2_max.
    pub social: (f64, f64),
    /// Opposition-based learning.
    pub opposition: bool,
    /// Boundary rebound.
    pub boundary_rebound: bool,
}

/// Progress.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ProgressRecord {
    /// Run.
    pub run: u32,
    /// Iteration.
    pub iteration: u32,
    /// Best objective (deg); none while no linkage tried assembled.
    pub best_objective_deg: Option<f64>,
}

/// A job's error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ErrorRecord {
    /// The code, by name.
    pub code: String,
    /// The message.
    pub message: String,
}

/// A result: the identification, field by field.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResultRecord {
    /// Wall time (ms).
    pub elapsed_ms: u64,
    /// The preset.
    pub preset: String,
    /// [R, L, P, H, L_B] (m).
    pub linkage: [f64; 5],
    /// L_A: (value, std error, method, bdc excluded, rejected, used, residual std).
    pub front_arm: Option<(f64, f64, String, usize, usize, usize, f64)>,
    /// The reading at BDC (deg) and the rotation.
    pub frame: (f64, String),
    /// Whether the offset and the rotation were estimated.
    pub estimated: (bool, bool),
    /// Standard errors: lengths [R, L, P, H, L_B], L_A, reading at BDC.
    pub uncertainty: Option<([f64; 5], Option<f64>, f64)>,
    /// Standard error of I = sqrt(P^2 - H^2) (m); absent from the results
    /// kept before it was computed, which read back without it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub horizontal_offset_std_m: Option<f64>,
    /// The covariance of [L, P, H, L_B] (m^2); absent from the results kept
    /// before it was, which read back without it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub length_covariance_m2: Option<[[f64; 4]; 4]>,
    /// Noise: beam angle, crank angle (deg).
    pub noise: Option<(f64, f64)>,
    /// The verdict and its reasons.
    pub quality: (String, Vec<String>),
    /// The warnings.
    pub warnings: Vec<String>,
    /// Eq 11 at the result (deg).
    pub objective_deg: f64,
    /// RMS beam residual (deg).
    pub beam_rms_deg: Option<f64>,
    /// Outlier samples.
    pub outliers: Vec<usize>,
    /// xi_if (m).
    pub raw: [f64; 5],
    /// k of eq 15.
    pub scale: f64,
    /// f <= Delta.
    pub tolerance_met: bool,
    /// Restarts, iterations, evaluations.
    pub counts: (usize, usize, usize),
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

/// A job's input.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InputRecord {
    /// [`RECORD_VERSION`].
    pub version: u32,
    /// Beam angle (deg).
    pub beam_angle_deg: Vec<f64>,
    /// Crank-angle readings (deg).
    pub crank_angle_deg: Vec<f64>,
    /// Displacement (m).
    pub displacement_m: Option<Vec<f64>>,
    /// Strokes, true for up.
    pub up_stroke: Option<Vec<bool>>,
    /// R_m (m).
    pub crank_radius_m: f64,
    /// Uncertainty of R_m (m).
    pub crank_radius_std_m: f64,
    /// Declared reading at BDC (deg).
    pub bdc_reading_deg: Option<f64>,
    /// Declared rotation.
    pub rotation: Option<String>,
    /// Declared unit type; absent from records of builds before it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unit_class: Option<String>,
    /// Declared tilt convention; absent from records of builds before it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub beam_angle_positive: Option<String>,
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn unhex(s: &str) -> Option<[u8; 32]> {
    if s.len() != 64 {
        return None;
    }
    let mut out = [0u8; 32];
    for (i, b) in out.iter_mut().enumerate() {
        *b = u8::from_str_radix(s.get(2 * i..2 * i + 2)?, 16).ok()?;
    }
    Some(out)
}

impl From<&Settings> for SettingsRecord {
    fn from(s: &Settings) -> Self {
        SettingsRecord {
            preset: s.preset.as_str().into(),
            algorithm: s.algorithm.as_str().into(),
            population: s.population,
            max_iterations: s.max_iterations,
            velocity_limit: s.velocity_limit,
            stagnation: s.stagnation.map(|g| (g.window, g.tolerance)),
            cepso: s.cepso.map(|c| CepsoRecord {
                inertia: (c.inertia.min, c.inertia.max),
                cognitive: (c.cognitive.min, c.cognitive.max),
                social: (c.social.min, c.social.max),
                opposition: c.opposition,
                boundary_rebound: c.boundary_rebound,
            }),
            pso: s.pso.map(|p| (p.inertia, p.cognitive, p.social)),
            bounds: s.bounds,
            tolerance_deg: s.tolerance_deg,
            max_restarts: s.max_restarts,
            refine: s.refine,
            subsample: s.subsample,
            front_arm_method: s.front_arm_method.as_str().into(),
            global_objective: s.global_objective.as_str().into(),
            seed: s.seed,
        }
    }
}

impl SettingsRecord {
    /// The settings, validated again: a record this version no longer
    /// accepts is an error naming the setting.
    pub fn to_config(&self) -> Result<IdentifyConfig, String> {
        let range = |(min, max): (f64, f64)| Range { min, max };
        let settings = Settings {
            preset: Preset::parse(&self.preset).ok_or("unknown preset")?,
            algorithm: AlgorithmKind::parse(&self.algorithm).ok_or("unknown algorithm")?,
            population: self.population,
            max_iterations: self.max_iterations,
            velocity_limit: self.velocity_limit,
            stagnation: self
                .stagnation
                .map(|(w, t)| Stagnation::new(w, t))
                .transpose()
                .map_err(|e| e.to_string())?,
            cepso: self.cepso.map(|c| CepsoSettings {
                inertia: range(c.inertia),
                cognitive: range(c.cognitive),
                social: range(c.social),
                opposition: c.opposition,
                boundary_rebound: c.boundary_rebound,
            }),
            pso: self.pso.map(|(w, c1, c2)| PsoSettings {
                inertia: w,
                cognitive: c1,
                social: c2,
            }),
            bounds: self.bounds,
            tolerance_deg: self.tolerance_deg,
            max_restarts: self.max_restarts,
            refine: self.refine,
            subsample: self.subsample,
            front_arm_method: FrontArmMethod::parse(&self.front_arm_method)
                .ok_or("unknown front_arm_method")?,
            global_objective: GlobalObjective::parse(&self.global_objective)
                .ok_or("unknown global_objective")?,
            seed: self.seed,
        };
        IdentifyConfig::try_from(&settings).map_err(|e| e.to_string())
    }
}

impl From<&JobResult> for ResultRecord {
    fn from(r: &JobResult) -> Self {
        let i = &r.identification;
        ResultRecord {
            elapsed_ms: r.elapsed_ms,
            preset: i.preset.as_str().into(),
            linkage: i.linkage.to_vector(),
            front_arm: i.front_arm.as_ref().map(|f| {
                (
                    f.front_arm,
                    f.std_error,
                    f.method.as_str().into(),
                    f.bdc_excluded,
                    f.rejected,
                    f.used,
                    f.residual_std_m,
                )
            }),
            frame: (i.frame.bdc_reading_deg, i.frame.rotation.as_str().into()),
            estimated: (i.offset_estimated, i.rotation_estimated),
            uncertainty: i.uncertainty.map(|u| (u.lengths, u.front_arm, u.bdc_reading_deg)),
            horizontal_offset_std_m: i.uncertainty.and_then(|u| u.horizontal_offset),
            length_covariance_m2: i.uncertainty.and_then(|u| u.length_covariance),
            noise: i.noise.map(|n| (n.beam_angle_deg, n.crank_angle_deg)),
            quality: (i.quality.verdict.as_str().into(), i.quality.reasons.clone()),
            warnings: i.warnings.clone(),
            objective_deg: i.objective_deg,
            beam_rms_deg: i.beam_rms_deg,
            outliers: i.outliers.clone(),
            raw: i.raw.to_vector(),
            scale: i.scale,
            tolerance_met: i.tolerance_met,
            counts: (i.restarts, i.iterations, i.evaluations),
            convergence: i.convergence.iter().map(|c| best_objective(*c)).collect(),
            refined: i.refined,
            termination: i.termination.as_str().into(),
            strokes_detected: i.strokes_detected,
            turns: i.turns,
            lever: Some(LeverRecord::from(&i.lever)),
        }
    }
}

impl ResultRecord {
    fn to_result(&self) -> Result<JobResult, StoreError> {
        let front_arm = match &self.front_arm {
            Some((value, se, method, bdc, rejected, used, sd)) => Some(FrontArmEstimate {
                front_arm: *value,
                std_error: *se,
                method: parse("front arm method", method, FrontArmMethod::parse)?,
                bdc_excluded: *bdc,
                rejected: *rejected,
                used: *used,
                residual_std_m: *sd,
            }),
            None => None,
        };
        Ok(JobResult {
            elapsed_ms: self.elapsed_ms,
            identification: Identification {
                preset: parse("preset", &self.preset, Preset::parse)?,
                linkage: Linkage::from_vector(self.linkage),
                front_arm,
                frame: CrankFrame::new(self.frame.0, parse("rotation", &self.frame.1, Rotation::parse)?),
                lever: match &self.lever {
                    Some(l) => l.to_finding()?,
                    None => LeverFinding::CLASS_I,
                },
                offset_estimated: self.estimated.0,
                rotation_estimated: self.estimated.1,
                uncertainty: self
                    .uncertainty
                    .map(|(lengths, front_arm, bdc_reading_deg)| Uncertainty {
                        lengths,
                        horizontal_offset: self.horizontal_offset_std_m,
                        front_arm,
                        bdc_reading_deg,
                        length_covariance: self.length_covariance_m2,
                    }),
                noise: self.noise.map(|(t, p)| NoiseEstimate {
                    beam_angle_deg: t,
                    crank_angle_deg: p,
                }),
                quality: Quality {
                    verdict: parse("verdict", &self.quality.0, Verdict::parse)?,
                    reasons: self.quality.1.clone(),
                },
                warnings: self.warnings.clone(),
                objective_deg: self.objective_deg,
                beam_rms_deg: self.beam_rms_deg,
                outliers: self.outliers.clone(),
                raw: Linkage::from_vector(self.raw),
                scale: self.scale,
                tolerance_met: self.tolerance_met,
                restarts: self.counts.0,
                iterations: self.counts.1,
                evaluations: self.counts.2,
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

impl From<&Job> for JobRecord {
    fn from(j: &Job) -> Self {
        JobRecord {
            version: RECORD_VERSION,
            id: j.id.0,
            well_id: j.well_id.clone(),
            status: j.status.as_str().into(),
            created_at: j.created_at,
            started_at: j.started_at,
            finished_at: j.finished_at,
            settings: SettingsRecord::from(&Settings::from(&j.config)),
            progress: j.progress.map(|p| ProgressRecord {
                run: p.run,
                iteration: p.iteration,
                best_objective_deg: p.best_objective_deg,
            }),
            result: j.result.as_deref().map(ResultRecord::from),
            error: j.error.as_ref().map(|e| ErrorRecord {
                code: e.code.as_str().into(),
                message: e.message.clone(),
            }),
            fingerprint: hex(&j.fingerprint.0),
            callback: j.callback.as_ref().map(CallbackRecord::from),
        }
    }
}

impl JobRecord {
    /// The job. Its settings are validated again; should they no longer be
    /// valid, the job keeps the defaults of its preset and the error says
    /// why (a queued job is then failed by the runner, never run with
    /// settings it did not ask for).
    pub fn to_job(&self) -> Result<(Job, Option<String>), StoreError> {
        if self.version != RECORD_VERSION {
            return Err(corrupt(
                "job record",
                format!("version {}, expected {RECORD_VERSION}", self.version),
            ));
        }
        let (config, invalid) = match self.settings.to_config() {
            Ok(c) => (c, None),
            Err(e) => {
                let preset = Preset::parse(&self.settings.preset).unwrap_or(Preset::Field);
                (IdentifyConfig::for_preset(preset), Some(e))
            }
        };
        let job = Job {
            id: JobId(self.id),
            well_id: self.well_id.clone(),
            status: parse("status", &self.status, JobStatus::parse)?,
            created_at: self.created_at,
            started_at: self.started_at,
            finished_at: self.finished_at,
            config,
            progress: self.progress.map(|p| Progress {
                run: p.run,
                iteration: p.iteration,
                best_objective_deg: p.best_objective_deg,
            }),
            result: self
                .result
                .as_ref()
                .map(|r| r.to_result())
                .transpose()?
                .map(Box::new),
            error: match &self.error {
                Some(e) => Some(JobFailure {
                    code: parse("error code", &e.code, JobErrorCode::parse)?,
                    message: e.message.clone(),
                }),
                None => None,
            },
            fingerprint: Fingerprint(
                unhex(&self.fingerprint).ok_or_else(|| corrupt("fingerprint", "not 64 hex digits"))?,
            ),
            callback: self.callback.as_ref().map(|c| c.to_callback()).transpose()?,
        };
        Ok((job, invalid))
    }
}

impl From<&JobInput> for InputRecord {
    fn from(i: &JobInput) -> Self {
        let m = &i.measurements;
        InputRecord {
            version: RECORD_VERSION,
            beam_angle_deg: m.beam_angle_deg().to_vec(),
            crank_angle_deg: m.crank_angle_deg().to_vec(),
            displacement_m: m.displacement_m().map(<[f64]>::to_vec),
            up_stroke: m.stroke().map(|s| s.iter().map(|x| *x == Stroke::Up).collect()),
            crank_radius_m: m.crank_radius_m(),
            crank_radius_std_m: m.crank_radius_std_m(),
            bdc_reading_deg: m.frame().bdc_reading_deg,
            rotation: m.frame().rotation.map(|r| r.as_str().to_string()),
            unit_class: m.lever().unit_type.map(|t| t.as_str().to_string()),
            beam_angle_positive: m.lever().tilt.map(|t| t.as_str().to_string()),
        }
    }
}

impl InputRecord {
    /// The measurements, validated again (by the same rules as at
    /// submission); an error says which rule a stored record breaks.
    pub fn to_input(&self) -> Result<JobInput, String> {
        let rotation = match &self.rotation {
            Some(r) => Some(Rotation::parse(r).ok_or_else(|| format!("unknown rotation {r:?}"))?),
            None => None,
        };
        let measurements = Measurements::new(
            self.beam_angle_deg.clone(),
            self.crank_angle_deg.clone(),
            self.displacement_m.clone(),
            self.up_stroke.as_ref().map(|s| {
                s.iter()
                    .map(|up| if *up { Stroke::Up } else { Stroke::Down })
                    .collect()
            }),
            self.crank_radius_m,
        )
        .and_then(|m| m.with_crank_radius_std(self.crank_radius_std_m))
        .and_then(|m| {
            m.with_frame(FrameSpec {
                bdc_reading_deg: self.bdc_reading_deg,
                rotation,
            })
        })
        .map_err(|e| e.to_string())?;
        let unit_type = match &self.unit_class {
            Some(u) => Some(UnitType::parse(u).ok_or_else(|| format!("unknown unit class {u:?}"))?),
            None => None,
        };
        let tilt = match &self.beam_angle_positive {
            Some(t) => {
                Some(TiltConvention::parse(t).ok_or_else(|| format!("unknown tilt convention {t:?}"))?)
            }
            None => None,
        };
        let measurements = measurements.with_lever(LeverSpec { unit_type, tilt });
        Ok(JobInput { measurements })
    }
}

/// A job record as JSON bytes.
pub fn encode_job(job: &Job) -> Vec<u8> {
    serde_json::to_vec(&JobRecord::from(job)).expect("a job record serialises")
}

/// A job from JSON bytes: the job and, if its settings are no longer valid,
/// why.
pub fn decode_job(bytes: &[u8]) -> Result<(Job, Option<String>), StoreError> {
    let record: JobRecord = serde_json::from_slice(bytes).map_err(|e| corrupt("job record", e))?;
    record.to_job()
}

/// An input record as JSON bytes.
pub fn encode_input(input: &JobInput) -> Vec<u8> {
    serde_json::to_vec(&InputRecord::from(input)).expect("an input record serialises")
}

/// An input from JSON bytes.
pub fn decode_input(bytes: &[u8]) -> Result<JobInput, String> {
    let record: InputRecord = serde_json::from_slice(bytes).map_err(|e| format!("input record: {e}"))?;
    if record.version != RECORD_VERSION {
        return Err(format!(
            "input record version {}, expected {RECORD_VERSION}",
            record.version
        ));
    }
    record.to_input()
}

#[cfg(test)]
mod tests {
    use super::*;
    use bpu_ssp_core::identify::identify_quietly;
    use bpu_ssp_core::synthetic::{Noise, Synthetic};

    #[test]
    fn a_finished_job_and_its_input_round_trip_through_their_records() {
        let mut s = Synthetic::table1();
        s.noise = Noise::REALISTIC;
        let c = s.generate().unwrap();
        let measurements = c
            .measurements(true)
            .unwrap()
            .with_crank_radius_std(0.01)
            .unwrap()
            .with_frame(FrameSpec {
                bdc_reading_deg: Some(12.5),
                rotation: Some(Rotation::Clockwise),
            })
            .unwrap();
        let input = JobInput { measurements };
        assert_eq!(decode_input(&encode_input(&input)).unwrap(), input);

        let data = c.measurements(false).unwrap();
        let config = IdentifyConfig::default().with_seed(9);
        let identification = identify_quietly(&data, &config).unwrap();
        let mut job = Job::queued(Some("W-1".into()), config, Fingerprint([7; 32]));
        job.status = JobStatus::Succeeded;
        job.result = Some(Box::new(JobResult {
            identification,
            elapsed_ms: 12,
        }));
        job.progress = Some(Progress {
            run: 1,
            iteration: 3,
            best_objective_deg: Some(0.5),
        });
        let (back, invalid) = decode_job(&encode_job(&job)).unwrap();
        assert_eq!(invalid, None);
        assert_eq!(back, job);
    }

    /// A succeeded job of the Table 1 unit's clean record (seed 9).
    fn succeeded_table1_job(fingerprint: u8) -> Job {
        let c = Synthetic::table1().generate().unwrap();
        let config = IdentifyConfig::default().with_seed(9);
        let identification = identify_quietly(&c.measurements(false).unwrap(), &config).unwrap();
        let mut job = Job::queued(None, config, Fingerprint([fingerprint; 32]));
        job.status = JobStatus::Succeeded;
        job.result = Some(Box::new(JobResult {
            identification,
            elapsed_ms: 1,
        }));
        job
    }

    #[test]
    fn infinite_best_objectives_are_kept_as_nulls_and_read_back_as_infinite() {
        let mut job = succeeded_table1_job(5);
        // A run whose first iterations found no linkage that assembles.
        let convergence = &mut job.result.as_mut().unwrap().identification.convergence;
        convergence[0] = f64::INFINITY;
        convergence[1] = f64::INFINITY;
        job.progress = Some(Progress {
            run: 0,
            iteration: 1,
            best_objective_deg: None,
        });
        let bytes = encode_job(&job);
        let record: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
        assert!(record["result"]["convergence"][0].is_null());
        assert!(record["result"]["convergence"][2].is_f64());
        assert!(record["progress"]["best_objective_deg"].is_null());
        let (back, invalid) = decode_job(&bytes).unwrap();
        assert_eq!(invalid, None);
        assert_eq!(back, job);
    }

    #[test]
    fn a_result_kept_without_the_standard_error_of_i_reads_back_without_it() {
        let job = succeeded_table1_job(3);
        let identification = &job.result.as_ref().unwrap().identification;
        assert!(identification.uncertainty.unwrap().horizontal_offset.is_some());
        let mut record: serde_json::Value = serde_json::from_slice(&encode_job(&job)).unwrap();
        assert!(record["result"]["horizontal_offset_std_m"].is_f64());
        record["result"]
            .as_object_mut()
            .unwrap()
            .remove("horizontal_offset_std_m");
        let (back, _) = decode_job(&serde_json::to_vec(&record).unwrap()).unwrap();
        let u = back.result.unwrap().identification.uncertainty.unwrap();
        assert_eq!(u.horizontal_offset, None);
        assert_eq!(
            u.lengths,
            job.result.unwrap().identification.uncertainty.unwrap().lengths
        );
    }

    #[test]
    fn a_callback_and_its_delivery_round_trip_and_a_record_without_one_reads_back_without() {
        use crate::jobs::callback::{AttemptOutcome, Backoff, DELIVERY_LEASE};
        let mut job = succeeded_table1_job(4).with_callback("https://scada.example.com/hooks?well=W-17");
        let now = Utc::now();
        let c = job.callback.as_mut().unwrap();
        c.schedule(now);
        c.claim("instance-a", now, DELIVERY_LEASE).unwrap();
        let (back, _) = decode_job(&encode_job(&job)).unwrap();
        assert_eq!(back, job, "with an attempt in flight");
        let failed = AttemptOutcome {
            owner: "instance-a".into(),
            number: 1,
            error: Some("answered 503".into()),
            backoff: Backoff::STANDARD,
        };
        assert!(failed.apply(job.callback.as_mut().unwrap(), now));
        let (back, _) = decode_job(&encode_job(&job)).unwrap();
        assert_eq!(back, job, "waiting for the next attempt");

        // A record of a build before callbacks has no such field.
        let mut record: serde_json::Value = serde_json::from_slice(&encode_job(&job)).unwrap();
        record.as_object_mut().unwrap().remove("callback");
        let (back, _) = decode_job(&serde_json::to_vec(&record).unwrap()).unwrap();
        assert_eq!(back.callback, None);
        let without = succeeded_table1_job(4);
        let record: serde_json::Value = serde_json::from_slice(&encode_job(&without)).unwrap();
        assert!(
            record.get("callback").is_none(),
            "records without a callback are as before"
        );
    }

    #[test]
    fn a_record_of_another_version_or_with_unknown_names_is_corrupt() {
        let job = Job::queued(None, IdentifyConfig::paper(), Fingerprint([1; 32]));
        let mut record = JobRecord::from(&job);
        record.version = 1;
        assert!(matches!(record.to_job(), Err(StoreError::Corrupt(_))));
        let mut record = JobRecord::from(&job);
        record.status = "done".into();
        assert!(matches!(record.to_job(), Err(StoreError::Corrupt(_))));
        let mut record = JobRecord::from(&job);
        record.settings.population = 0;
        let (_, invalid) = record.to_job().unwrap();
        assert!(invalid.unwrap().contains("population"));
    }
}
