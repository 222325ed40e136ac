//! The job routes' wire types.

use chrono::{DateTime, Utc};
use serde::{Deserialize, Serialize};
use utoipa::{IntoParams, ToSchema};
use uuid::Uuid;

use super::torque::{deserialize_with_unit_data, TorqueReport, UnitData};
use super::{
    Api11eStdError, Api11eView, BeamAnglePositiveName, LeverClassName, RotationName, StrokeFlag,
    UnitClassName,
};
use crate::http::channels::{deserialize_cycle, ChannelValues};

/// One record of measurements (paper section 2.3): samples in time order,
/// starting anywhere, covering from about one turn to many (every turn adds
/// information). All arrays have one entry per sample and the same length.
#[derive(Debug, Clone, Default, PartialEq, Serialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Cycle {
    /// Beam tilt angle per sample (deg), positive above the horizontal on
    /// the side `beam_angle_positive` names: at the pitman's bearing (the
    /// paper's theta; for a conventional unit the rear arm) or at the
    /// horsehead. Either sign is welcome: undeclared, it is estimated.
    /// Inclinometers are referenced to gravity; a mounting offset of the
    /// sensor goes straight into H (about 5 mm per 0.1 deg on a unit like
    /// the paper's) and cannot be seen in the data.
    pub beam_angle_deg: Vec<f64>,
    /// Which way up the tilt sensor counts positive, if known: then it is
    /// used as it is. Undeclared, the fit finds the sign (the wrong one
    /// fits no working unit) and the result reports it with its source.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub beam_angle_positive: Option<BeamAnglePositiveName>,
    /// Crank-angle reading per sample (deg), taken modulo 360 (a sensor that
    /// counts on past 360 is welcome). Its zero may be anywhere: by default
    /// the service estimates the reading at bottom dead centre and the
    /// direction in which readings increase (see `crank_angle_at_bdc_deg`
    /// and `rotation`). The samples must cover the whole turn. Measure it:
    /// an angle interpolated from time between once-per-turn marks at
    /// constant speed is wrong by the crank's speed variation, and 5 % of
    /// variation within the turn already costs about 25 % on the lengths
    /// (measured), which the verdict reports.
    ///
    /// Optional with `time_s`: without it the crank angle is found from
    /// the motor's speed (`motor_speed_rpm`), else its power with the
    /// nameplate (`motor_power_w` and `motor`), else at constant speed
    /// between the crank switch's firings (`crank_switch_times_s`) or over
    /// the record; `result.crank_angle` says how (docs/api.md, "Wells
    /// without a crank sensor").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crank_angle_deg: Option<Vec<f64>>,
    /// Polished-rod displacement S above bottom dead centre per sample (m),
    /// rising with the horsehead. Needed for the front arm L_A (eq 14);
    /// without it `front_arm_m` in the result is null. It also tells the
    /// horsehead's side of the pivot, so the lever class.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub displacement_m: Option<Vec<f64>>,
    /// Stroke per sample, if known (must contain both): the physical
    /// stroke, `up` while the polished rod rises (the unit turning the way
    /// its crank readings increase), as `/v1/kinematics` counts it, on
    /// every lever class and rotation. When absent the service derives the
    /// strokes from the data.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stroke: Option<Vec<StrokeFlag>>,
    /// The crank-angle reading with the horsehead at bottom dead centre
    /// (deg), if known: then it is used as it is instead of being estimated
    /// (and it tells the lever class where nothing else does). The paper's
    /// idealised input has 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crank_angle_at_bdc_deg: Option<f64>,
    /// The direction in which the readings increase, seen with the well on
    /// the right, if known: then it is used as it is instead of being
    /// estimated. For a sensor whose reading grows as the unit turns, this
    /// is the unit's rotation. The paper's phi runs counterclockwise:
    /// `phi = s (reading - crank_angle_at_bdc_deg)` with s = +1
    /// counterclockwise, -1 clockwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation: Option<RotationName>,
    /// The channels beyond the angles (the load, times, motor power...),
    /// each a field of the cycle, as `crate::channels::CHANNELS` declares
    /// them; their properties are added to the schema from the table.
    #[serde(flatten)]
    #[schema(ignore)]
    pub channels: ChannelValues,
}

impl Cycle {
    /// Whether the field `name` (not a channel) is given; none if the
    /// cycle has no such field.
    pub fn given(&self, name: &str) -> Option<bool> {
        Some(match name {
            "beam_angle_deg" => true,
            "crank_angle_deg" => self.crank_angle_deg.is_some(),
            "beam_angle_positive" => self.beam_angle_positive.is_some(),
            "displacement_m" => self.displacement_m.is_some(),
            "stroke" => self.stroke.is_some(),
            "crank_angle_at_bdc_deg" => self.crank_angle_at_bdc_deg.is_some(),
            "rotation" => self.rotation.is_some(),
            _ => return None,
        })
    }
}

deserialize_cycle!(Cycle {
    beam_angle_deg: required,
    beam_angle_positive: optional,
    crank_angle_deg: optional,
    displacement_m: optional,
    stroke: optional,
    crank_angle_at_bdc_deg: optional,
    rotation: optional,
});

/// The identification procedure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum PresetName {
    /// The service's best identification (default): R fixed at R_m, crank
    /// zero and rotation estimated unless declared, a CEPSO global stage on
    /// a subsample of the beam angles, then a robust weighted fit of the
    /// beam angles with the noise of both channels estimated from the
    /// residuals.
    Field,
    /// Exactly the paper's procedure: Table 2 CEPSO over five lengths in
    /// [0, 10] m on eq 11, restarts until f <= Delta, eq 15, L_A by eq 14
    /// with Chauvenet's criterion, no refinement, crank zero at BDC turning
    /// counterclockwise unless declared.
    Paper,
}

/// The optimiser of the global stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum AlgorithmName {
    /// The paper's comprehensive enhanced PSO (section 2.4).
    Cepso,
    /// Traditional PSO with constant coefficients w = 0.7298,
    /// c1 = c2 = 1.49618 (the paper's baseline).
    Pso,
}

/// How the front arm L_A is estimated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum FrontArmMethodName {
    /// The least-squares slope of S against the beam angle's drop from BDC
    /// over every sample, robust to spikes (the field preset's default:
    /// measured more accurate).
    LeastSquares,
    /// Eq 14 per sample away from BDC, Chauvenet's criterion, the mean (the
    /// paper's).
    Chauvenet,
}

/// What the field preset's global stage minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum GlobalObjectiveName {
    /// Mean absolute beam-angle residual of the forward model (default).
    BeamAngle,
    /// The paper's eq 11: mean absolute crank-angle residual.
    CrankAngle,
}

pub use crate::options::JobOptions;

/// Body of `POST /v1/jobs`: one record to identify and, with its load
/// channel, the gearbox torque of the unit identified.
#[derive(Debug, Clone, Default, PartialEq, Serialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct JobRequest {
    /// The caller's name for the well, without control characters; used to
    /// filter `GET /v1/jobs`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(example = "W-17")]
    pub well_id: Option<String>,
    /// Measured crank radius R_m (m): fixes the scale of the identified unit
    /// (eq 15).
    #[schema(example = 1.12)]
    pub crank_radius_m: f64,
    /// Standard uncertainty of R_m (m), if known: carried into every length
    /// that R_m scales, in the standard errors and intervals. Default 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(example = 0.005)]
    pub crank_radius_std_m: Option<f64>,
    /// The unit's type, if known: its lever class is then used as it is.
    /// Undeclared, the class is estimated where the data can tell (see
    /// `result.lever_class_source`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unit_class: Option<UnitClassName>,
    /// The measurements.
    pub cycle: Cycle,
    /// The motor's nameplate, for a cycle without `crank_angle_deg` whose
    /// crank angle is found from `motor_power_w` (see `MotorSpec`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motor: Option<MotorSpec>,
    /// Motor turns per crank turn (belts times gear reducer), for a cycle
    /// without `crank_angle_deg` whose crank angle is found from the
    /// motor's speed or power; default estimated from the beam angle's
    /// period (`result.crank_angle.drive_ratio`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub drive_ratio: Option<f64>,
    /// Settings; all default to the preset's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub options: Option<JobOptions>,
    /// Where to POST the job's view (the JSON of `GET /v1/jobs/{id}`) once
    /// it has succeeded, failed or been cancelled, instead of polling: an
    /// absolute `http` or `https` URL with a host, at most 2,048
    /// characters. Each delivery carries `Bpu-Ssp-Signature: t=<unix
    /// seconds>,v1=<hex HMAC-SHA256 of "<t>." + body>` under the service's
    /// `--callback-secret`; a 2xx answer within 10 s delivers it, anything
    /// else is retried after 1 s, 2 s, 4 s, ... (at most 1 h apart) for 24 h.
    /// Loopback, private and link-local targets are refused (at submission
    /// if the URL names one, at delivery if the host resolves to one)
    /// unless the service runs with `--allow-private-callbacks`. Refused
    /// with 422 if the service has no `--callback-secret`. Part of the
    /// request for `Idempotency-Key`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(
        max_length = 2048,
        format = "uri",
        pattern = "^[Hh][Tt][Tt][Pp][Ss]?://",
        example = "https://scada.example.com/bpu-ssp/jobs"
    )]
    pub callback_url: Option<String>,
    /// The unit's data for the torque analysis, as
    /// `crate::unit_data::UNIT_FIELDS` declares it; its properties are
    /// added to the schema from the table.
    #[serde(flatten)]
    #[schema(ignore)]
    pub unit: UnitData,
}

deserialize_with_unit_data!(JobRequest {
    well_id: optional,
    crank_radius_m: required,
    crank_radius_std_m: optional,
    unit_class: optional,
    cycle: required,
    motor: optional,
    drive_ratio: optional,
    options: optional,
    callback_url: optional,
});

/// An induction motor's nameplate (API TR 11L6: 1200 rpm synchronous at
/// 60 Hz, NEMA Design D with a rated slip of 5 % to 8 %): its speed is read
/// from its input power through the slip line these give.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct MotorSpec {
    /// Synchronous speed (rpm).
    #[schema(example = 1200.0)]
    pub synchronous_rpm: f64,
    /// Speed at rated power (rpm), below the synchronous speed.
    #[schema(example = 1128.0)]
    pub rated_rpm: f64,
    /// Rated shaft power (W).
    #[schema(example = 30000.0)]
    pub rated_power_w: f64,
    /// Efficiency from the line to the shaft; default 0.9.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub efficiency: Option<f64>,
}

/// Where a job is in its life. `queued` and `running` can be cancelled;
/// the other three are final.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum JobStatusName {
    /// Waiting for a worker.
    Queued,
    /// Being identified.
    Running,
    /// Finished with a result.
    Succeeded,
    /// Finished with an error.
    Failed,
    /// Cancelled before it finished.
    Cancelled,
}

/// The latest iteration a running job reported (updated a few times a
/// second).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct JobProgress {
    /// Run of the global stage over the whole job (restarts and rotations),
    /// from 0.
    pub restart: u32,
    /// Iteration within the run, from 1.
    pub iteration: u32,
    /// Best objective so far in this run (deg); null while no linkage the
    /// swarm has tried assembles.
    pub best_objective_deg: Option<f64>,
}

/// The identified structural size parameters (m); R equals R_m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct IdentifiedSsp {
    /// R, crank radius (m) [API 11E: R].
    pub crank_radius_m: f64,
    /// L, link (pitman) length (m) [API 11E: P].
    pub link_length_m: f64,
    /// P, base rod from beam pivot to crank centre (m) [API 11E: K].
    pub base_length_m: f64,
    /// H, vertical distance from beam pivot down to crank centre (m)
    /// [API 11E: H - G].
    pub height_m: f64,
    /// L_B, rear arm from pivot to link pin (m) [API 11E: C].
    pub rear_arm_m: f64,
    /// L_A, front arm from pivot to horsehead (m) [API 11E: A]; null when
    /// the record has no displacement.
    pub front_arm_m: Option<f64>,
}

/// A 95 % interval `[low, high]` (m) for each length.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct SspIntervals {
    /// R (m).
    #[schema(min_items = 2, max_items = 2)]
    pub crank_radius_m: [f64; 2],
    /// L (m).
    #[schema(min_items = 2, max_items = 2)]
    pub link_length_m: [f64; 2],
    /// P (m).
    #[schema(min_items = 2, max_items = 2)]
    pub base_length_m: [f64; 2],
    /// H (m).
    #[schema(min_items = 2, max_items = 2)]
    pub height_m: [f64; 2],
    /// L_B (m).
    #[schema(min_items = 2, max_items = 2)]
    pub rear_arm_m: [f64; 2],
    /// L_A (m); null without displacement.
    #[schema(min_items = 2, max_items = 2)]
    pub front_arm_m: Option<[f64; 2]>,
}

/// Whether a value was estimated from the data or declared by the caller,
/// or neither could settle it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum Source {
    /// Estimated from the data.
    Estimated,
    /// Declared in the request and used as it is.
    Declared,
    /// The data cannot decide it and nothing declared it (the lever class
    /// of a record without displacement, and what hangs on it): read the
    /// warnings.
    Undetermined,
}

/// The crank-angle sensor's frame: the reading with the horsehead at
/// bottom dead centre and the direction readings increase in, seen with
/// the well on the right. For a Class I unit the paper's crank angle is
/// `phi = s (reading - crank_angle_at_bdc_deg)`, s = +1 counterclockwise,
/// -1 clockwise; a Class III unit is the paper's linkage mirrored.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct CrankFrameView {
    /// The reading at bottom dead centre (deg), in [0, 360).
    pub crank_angle_at_bdc_deg: f64,
    /// Its standard error (deg); 0 when declared.
    pub crank_angle_at_bdc_std_error_deg: f64,
    /// Its 95 % interval (deg).
    #[schema(min_items = 2, max_items = 2)]
    pub crank_angle_at_bdc_interval_95_deg: [f64; 2],
    /// Estimated or declared.
    pub crank_angle_at_bdc_source: Source,
    /// The direction in which the readings increase, well on the right.
    pub rotation: RotationName,
    /// Estimated or declared.
    pub rotation_source: Source,
}

/// Noise of the channels, estimated from the residuals of the fit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct NoiseView {
    /// Beam angle (deg).
    pub beam_angle_deg: f64,
    /// Crank angle (deg).
    pub crank_angle_deg: f64,
    /// Displacement (m), when the record has it.
    pub displacement_m: Option<f64>,
}

/// The fit verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum QualityName {
    /// Every rule passes.
    Good,
    /// Usable with care: read the warnings.
    Questionable,
    /// Not to be used: the data do not support the result.
    Poor,
}

/// The outcome of a succeeded job. Check `quality` before using the
/// dimensions: a job succeeds whenever the procedure ran, also when the
/// verdict is `poor`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct JobResult {
    /// The identified unit (m).
    pub ssp: IdentifiedSsp,
    /// Standard error of each length (m), from the Fisher information at the
    /// solution scaled by the estimated noise, with `crank_radius_std_m`
    /// carried through eq 15's scale; null when no working linkage could be
    /// assessed.
    pub ssp_std_error: Option<IdentifiedSsp>,
    /// 95 % interval of each length (m).
    pub ssp_interval_95: Option<SspIntervals>,
    /// The identified unit by its API Spec 11E letters (in), the same
    /// lengths as `ssp`: A = L_A (null as `front_arm_m` is), C = L_B,
    /// K = P, P = L, R = R, H - G = H and I = sqrt(K^2 - (H - G)^2).
    pub api_11e_in: Api11eView,
    /// Standard errors of the letters (in); null when `ssp_std_error` is.
    pub api_11e_std_error_in: Option<Api11eStdError>,
    /// The lengths the record does not determine, and why, when the result
    /// reports no standard errors for them (`ssp_std_error`,
    /// `ssp_interval_95` and `api_11e_std_error_in` null): a crank angle
    /// taken at constant crank speed (`crank_angle_source` `time`), whose
    /// intervals held the true length on 3 % of simulated records' lengths
    /// (docs/api.md, "Wells without a crank sensor"). Null otherwise.
    #[serde(default)]
    pub ssp_not_determined: Option<SspNotDeterminedView>,
    /// The crank-angle sensor's frame.
    pub crank_frame: CrankFrameView,
    /// The lever class, `I` or `III`; null when the record cannot tell and
    /// nothing declared it.
    pub lever_class: Option<LeverClassName>,
    /// Whether the class was declared (`unit_class`), estimated from the
    /// data, or is undetermined.
    pub lever_class_source: Source,
    /// Which way up the tilt sensor counts positive, as the fit found it or
    /// as declared.
    pub beam_angle_positive: BeamAnglePositiveName,
    /// Whether the sign was declared or estimated.
    pub beam_angle_positive_source: Source,
    /// The verdict: `good`, `questionable` or `poor`, by the rules in
    /// docs/api.md; every reason is a sentence in `warnings`.
    pub quality: QualityName,
    /// Things to know about the result, the verdict's reasons first.
    pub warnings: Vec<String>,
    /// Noise estimated from the residuals; null when not assessed.
    pub noise: Option<NoiseView>,
    /// The procedure that ran.
    pub preset: PresetName,
    /// RMS of the beam-angle residuals of the samples kept (deg).
    pub beam_rms_deg: Option<f64>,
    /// f of eq 11 at the result over every sample (deg).
    pub objective_deg: f64,
    /// Samples rejected as outliers (spikes), by index.
    pub outliers: Vec<usize>,
    /// Whether the restart criterion was met: `f <= tolerance_deg` (paper
    /// preset), or a fit as close as a smooth curve's (field preset).
    pub tolerance_met: bool,
    /// Runs of the global stage after the first (restarts and rotations).
    pub restarts: u32,
    /// Iterations of the global stage over all runs.
    pub iterations: u64,
    /// Objective evaluations of the global stage over all runs.
    pub evaluations: u64,
    /// Wall time of the identification (ms).
    pub elapsed_ms: u64,
    /// Best objective after each iteration of the run that gave the result
    /// (deg): the convergence curve; null where no linkage the swarm had
    /// tried by then assembled.
    pub convergence: Vec<Option<f64>>,
    /// Whether the beam-angle fit refined the global stage's result.
    pub refined: bool,
    /// Whether the strokes were derived from the data (no `cycle.stroke`).
    pub strokes_detected: bool,
    /// k = R_m / R_if of eq 15 (1 for the field preset, which fixes R).
    pub scale_factor: f64,
    /// Turns of the crank the record covers.
    pub turns: f64,
    /// How L_A was estimated; null without displacement.
    pub front_arm_method: Option<FrontArmMethodName>,
    /// The gearbox torque of the identified unit from the record's load
    /// channel (API Spec 11E's convention, SI with inch-pound twins), its
    /// peak's uncertainty carried from the identified lengths' covariance
    /// and the load's noise; null without a load channel, or when it could
    /// not be computed (`torque_unavailable` says why).
    pub torque: Option<TorqueReport>,
    /// Why a record with a load channel has no `torque` (the lever class
    /// undetermined, say); null otherwise.
    pub torque_unavailable: Option<String>,
    /// How the crank angle was found: `measured` (the cycle's
    /// `crank_angle_deg`), `motor_speed`, `motor_power`, `load` or `time`
    /// (docs/api.md, "Wells without a crank sensor").
    pub crank_angle_source: CrankAngleSourceName,
    /// How the crank angle of a cycle without `crank_angle_deg` was found;
    /// null for a measured one.
    pub crank_angle: Option<CrankAngleView>,
    /// The units of the unit library (the built-in one, extended by
    /// `--unit-library`) nearest the identified geometry, by a distance in
    /// standard errors; null when the result has no standard errors to
    /// judge by, and for jobs kept by builds before the library.
    pub unit_match: Option<UnitMatchView>,
    /// What changed on the well since its last comparable job (docs/api.md,
    /// "Changes"): an empty list when it was compared and nothing changed;
    /// absent when the job has no `well_id`, no earlier comparable job of
    /// its well among the last 100 that succeeded (same tenant, submitted
    /// before it, lengths identified, crank angle measured or found alike),
    /// or was kept by a build before the comparison.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub changes: Option<Vec<ChangeView>>,
}

/// Lengths fitted but not determined by the record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct SspNotDeterminedView {
    /// The lengths, by their names in `ssp`.
    pub lengths: Vec<String>,
    /// Why, as a sentence (also among `warnings`).
    pub reason: String,
}

/// How the crank angle was found, best first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum CrankAngleSourceName {
    /// The cycle's `crank_angle_deg`.
    Measured,
    /// The motor's speed over the drive ratio.
    MotorSpeed,
    /// The motor's speed read from its power through the nameplate.
    MotorPower,
    /// The crank's speed tied to the net torque of the polished-rod load
    /// through the motor's slip line, fitted jointly with the lengths.
    Load,
    /// Constant crank speed (between the switch's firings, or over the
    /// record): always `poor`.
    Time,
}

/// Where the drive ratio came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum DriveRatioSourceName {
    /// The request's `drive_ratio`.
    Given,
    /// The beam angle's period in motor revolutions.
    BeamAngle,
    /// Motor revolutions between the crank switch's firings.
    Switch,
}

/// The crank angle of a cycle without `crank_angle_deg`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct CrankAngleView {
    /// The method, as `crank_angle_source`.
    pub method: CrankAngleSourceName,
    /// Motor turns per crank turn used; null for `time`.
    pub drive_ratio: Option<f64>,
    /// Its standard error (0 when given), carried into the lengths'
    /// standard errors and intervals; null when not measured.
    pub drive_ratio_std_error: Option<f64>,
    /// Where the drive ratio came from.
    pub drive_ratio_source: Option<DriveRatioSourceName>,
    /// The crank's period (s) of `time` without two switch firings: the
    /// beam angle's.
    pub period_s: Option<f64>,
    /// The crank speed's variation within the turn (%): (largest -
    /// smallest) / (2 mean) of its Fourier series in the crank angle; null
    /// for `time`, which assumes none.
    pub speed_variation_pct: Option<f64>,
    /// The speed model's residual: the RMS of the motor's speed about its
    /// Fourier series in the crank angle (rpm); null for `time` and
    /// `load`.
    pub speed_residual_rpm: Option<f64>,
    /// The speed model's residual of `load`: the RMS of the joint fit's
    /// beam-angle residuals (deg); null for the other methods.
    #[serde(default)]
    pub beam_residual_deg: Option<f64>,
    /// The drive's coefficients the `load` method fitted; null for the
    /// other methods.
    #[serde(default)]
    pub drive: Option<LoadDriveView>,
    /// The 95 % half-width of each length (% of it), from the covariance
    /// that carries the crank angle's uncertainty (the drive ratio's, or
    /// the `load` method's joint fit): a record without a crank sensor is
    /// `good` only when every one is within 1.5 %; null without standard
    /// errors, and for `time`, whose covariance cannot carry the speed's
    /// variation that it assumes away.
    #[serde(default)]
    pub length_half_width_pct: Option<LengthsPctView>,
    /// Whether every `length_half_width_pct` is within 1.5 %: always false
    /// for `time`; null without half-widths otherwise (no standard
    /// errors, or a result kept by a build before them).
    #[serde(default)]
    pub lengths_pinned: Option<bool>,
    /// The Cramer-Rao bound of the lengths at the `load` method's estimate
    /// for each set of channels a controller may record, best informed
    /// first (sets the record cannot have, such as the switch's without
    /// firings, are left out): which channels would pin them. Null for the
    /// other methods.
    #[serde(default)]
    pub length_bounds: Option<Vec<LengthBoundView>>,
    /// Whether a crank switch firing set the crank angle's zero (else the
    /// identification estimates the zero, as for any sensor).
    pub zero_at_switch: bool,
    /// The crank angle per sample (deg, the reading the identification
    /// used): in the job shown by `GET /v1/jobs/{id}` only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub samples_deg: Option<Vec<f64>>,
}

/// A value for each of the four lengths identified (%).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct LengthsPctView {
    /// L.
    pub link_length: f64,
    /// P.
    pub base_length: f64,
    /// H.
    pub height: f64,
    /// L_B.
    pub rear_arm: f64,
}

/// A set of channels a controller may record beside the beam angle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum InformationSetName {
    /// A crank encoder: `cycle.crank_angle_deg`.
    CrankEncoder,
    /// `cycle.motor_speed_rpm`.
    MotorSpeed,
    /// `cycle.motor_power_w` with the nameplate `motor`.
    MotorPowerNameplate,
    /// `cycle.polished_rod_load_n` and `cycle.crank_switch_times_s`.
    LoadSwitch,
    /// `cycle.polished_rod_load_n` and time.
    LoadTime,
    /// `cycle.crank_switch_times_s`, the speed free (2 harmonics).
    SwitchOnly,
    /// Time alone, the speed free (2 harmonics).
    TimeOnly,
}

/// The Cramer-Rao bound of the lengths for one set of channels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct LengthBoundView {
    /// The set.
    pub information_set: InformationSetName,
    /// The 95 % half-width (1.96 times the bound's standard deviation) of
    /// each length, % of it.
    pub half_width_pct: LengthsPctView,
    /// Whether every half-width is within 1.5 %.
    pub pinned: bool,
}

/// A coefficient with its standard error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct EstimateView {
    /// The value.
    pub value: f64,
    /// Its standard error.
    pub std_error: f64,
}

/// The drive's coefficients of the `load` method: the crank turns at
/// `w0 (1 + c1 dtheta/dphi (W - SU) / W_ref + counterbalance term)` on the
/// motor's slip line, lagged by the rotating inertia's time constant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct LoadDriveView {
    /// w0: the crank's speed with no net torque (rpm).
    pub zero_torque_crank_rpm: EstimateView,
    /// c1: the relative speed change per unit of `dtheta/dphi (W - SU) /
    /// W_ref`.
    pub load_coefficient: EstimateView,
    /// tau (s): the inertia's lag.
    pub time_constant_s: Option<EstimateView>,
    /// W_ref (N): the mean of |W - SU|.
    pub reference_load_n: f64,
    /// M, the counterbalance's maximum moment (N m, API Spec 11E's) that
    /// the fit implies: its term of the slip line over the load's is `M /
    /// (L_A W_ref)`. A declared `counterbalance.max_moment_n_m` more than
    /// 6 standard errors from it makes the result questionable. Null
    /// without `cycle.displacement_m` (no L_A).
    pub counterbalance_max_moment_n_m: Option<EstimateView>,
    /// tau, the counterbalance's offset (deg, API Spec 11E's) that the fit
    /// implies, when estimated (no offset declared, or a Class III lever);
    /// null when declared. A declared `counterbalance.offset_deg` more than
    /// 10 deg from it makes the result questionable.
    pub counterbalance_offset_deg: Option<EstimateView>,
    /// J, the rotating inertia reduced to the crank (kg m^2: cranks,
    /// counterweights, and the sheaves and rotor through the drive ratio
    /// squared) that the fit implies: the lag's time constant is `J w0 k`,
    /// k the slip per unit torque. Without a declared
    /// `rotary_inertia_kg_m2` or the motor's power, the torque analysis
    /// takes it. Null without `cycle.displacement_m`.
    pub rotary_inertia_kg_m2: Option<EstimateView>,
}

/// The units and crank holes of the unit library nearest an identified
/// unit (docs/api.md, "Unit library").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct UnitMatchView {
    /// Whether the nearest is within 3 standard errors; false: no unit and
    /// hole of the library fits (none within 3).
    pub fits: bool,
    /// The identified lengths compared, by API 11E letter: `P`, `K`,
    /// `H_minus_G` and `C` (the four-bar at each hole's scale), and `A` when
    /// the front arm was estimated.
    pub lengths: Vec<String>,
    /// The nearest units and holes, nearest first (at most 5), whether or
    /// not they fit.
    pub candidates: Vec<UnitCandidateView>,
}

/// One unit and crank hole of the library.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct UnitCandidateView {
    /// Its designation, as the library gives it.
    #[schema(example = "C-320D-256-120")]
    pub designation: String,
    /// Its lever class, `I` or `III`.
    pub class: LeverClassName,
    /// The crank hole: 1 for R1, the library's first (longest-stroke) hole.
    pub crank_hole: u32,
    /// That hole's radius (in).
    pub crank_radius_in: f64,
    /// The distance in standard errors: the normal deviate with the tail
    /// probability of `chi_square`; null beyond about 38, where that tail
    /// is below the smallest number.
    pub distance_se: Option<f64>,
    /// The squared Mahalanobis distance over `lengths`.
    pub chi_square: f64,
    /// How many lengths it sums over.
    pub degrees_of_freedom: u32,
}

/// What kind of change of a well (docs/api.md, "Changes").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum ChangeKindName {
    /// The lengths moved beyond their combined uncertainty (makes the
    /// verdict at least `questionable`).
    Geometry,
    /// The crank-angle reading at the horsehead's bottom, or the rotation,
    /// moved: the sensor was re-mounted or replaced.
    CrankFrame,
    /// The tilt sensor's sign flipped.
    TiltSign,
    /// The lever class changed (makes the verdict at least
    /// `questionable`).
    LeverClass,
    /// The counterbalance fitted from motor power, or implied by the
    /// `load` method, moved: weights moved.
    Counterbalance,
    /// The drive ratio that the motor's speed or power measured moved by
    /// more than 2 %: the sheaves, belts or gear reducer were changed.
    DriveRatio,
    /// The gearbox loading grew since the well's first comparable job.
    Loading,
}

/// A change of the well since an earlier job of it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct ChangeView {
    /// What kind of change.
    pub kind: ChangeKindName,
    /// The earlier job compared with: the well's last comparable job, or
    /// its first for `loading`.
    pub compared_with: Uuid,
    /// The quantities tested, with their values before and after.
    pub moved: Vec<MovedView>,
    /// The test statistic: chi^2 for several quantities, z for one; null
    /// for a discrete change (rotation, tilt sign, class).
    pub statistic: Option<f64>,
    /// Its degrees of freedom; null for a discrete change.
    pub degrees_of_freedom: Option<u32>,
    /// The probability of a statistic this large if nothing moved; below
    /// `significance`. Null for a discrete change.
    pub p_value: Option<f64>,
    /// The significance the test is made at: 0.0027, the two-sided tail of
    /// three standard errors.
    pub significance: f64,
    /// For `geometry` where the lengths moved together by one factor (a
    /// crank pin moved to another hole with `crank_radius_m` unchanged):
    /// the crank radius that explains it; null otherwise.
    pub crank_radius: Option<ChangeCrankRadiusView>,
    /// What it means and what to check in the field.
    pub check: String,
}

/// One quantity a change compares.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct MovedView {
    /// Its name, its unit the suffix: `link_length_m`, `base_length_m`,
    /// `height_m`, `rear_arm_m`, `bdc_reading_deg`, `rotation` (1
    /// clockwise, -1 counterclockwise), `beam_sign` (1 or -1),
    /// `lever_class` (1 or 3), `max_moment_n_m`, `offset_deg`,
    /// `drive_ratio`, `loading_percent`.
    #[schema(example = "link_length_m")]
    pub name: String,
    /// The earlier job's value.
    pub before: f64,
    /// This job's value.
    pub after: f64,
    /// `after - before` (an angle's wrapped to (-180, 180] deg).
    pub difference: f64,
    /// The difference's standard error, from both jobs' (with their
    /// covariance where several quantities are tested together); null for
    /// a discrete quantity.
    pub std_error: Option<f64>,
    /// The difference in standard errors; null for a discrete quantity.
    pub std_errors: Option<f64>,
}

/// The crank radius that explains lengths moved together by one factor s
/// (every angle of the model is unchanged when all lengths scale together,
/// and the identification holds R at the declared `crank_radius_m`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct ChangeCrankRadiusView {
    /// s of `lengths_now = s lengths_before`.
    pub scale: f64,
    /// Its standard error.
    pub scale_std_error: f64,
    /// The one-factor model's residual chi^2 (3 degrees of freedom).
    pub residual_chi_square: f64,
    /// Its tail probability (at least the significance: the model fits).
    pub residual_p_value: f64,
    /// The declared crank radius of this job (m).
    pub declared_m: f64,
    /// `declared_m / s` (m): the radius the crank pin is at, if that is
    /// what changed.
    pub crank_radius_m: f64,
    /// Its standard error (m), with the declared radius' own.
    pub std_error_m: f64,
    /// Its 95 % interval (m): `[low, high]`.
    #[schema(min_items = 2, max_items = 2)]
    pub interval_95_m: [f64; 2],
}

/// Why a job failed (or was cancelled by a shutdown).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct JobError {
    /// Stable machine-readable code, one of `JobErrorCode`.
    #[schema(example = "stroke_detection_failed")]
    pub code: String,
    /// What happened, in words.
    pub message: String,
}

/// Where a callback's delivery is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum CallbackStateName {
    /// Not delivered yet: the job has not ended, or an attempt is due or
    /// waiting for its time.
    Pending,
    /// A receiver answered 2xx.
    Delivered,
    /// No attempt succeeded for 24 h after the job ended.
    Failed,
}

/// How a job's callback delivery stands.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
pub struct CallbackView {
    /// `pending`, `delivered` or `failed`.
    pub state: CallbackStateName,
    /// Attempts made so far; in the body of a delivery, that attempt is
    /// counted.
    pub attempts: u32,
    /// Why the latest attempt failed (the receiver's status, a time-out, a
    /// connection error, a refused address); null once one succeeded or
    /// before the first.
    pub last_error: Option<String>,
    /// When the next attempt is due (RFC 3339, UTC), while pending and the
    /// job has ended.
    pub next_attempt_at: Option<DateTime<Utc>>,
}

/// One identification job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Job {
    /// The job's id.
    pub id: Uuid,
    /// The well, as submitted.
    pub well_id: Option<String>,
    /// Where the job is.
    pub status: JobStatusName,
    /// When it was accepted (RFC 3339, UTC).
    pub created_at: DateTime<Utc>,
    /// When a worker started it.
    pub started_at: Option<DateTime<Utc>>,
    /// When it succeeded, failed or was cancelled.
    pub finished_at: Option<DateTime<Utc>>,
    /// The effective options, seed included.
    pub options: JobOptions,
    /// The latest progress of a started job.
    pub progress: Option<JobProgress>,
    /// The result of a succeeded job.
    pub result: Option<JobResult>,
    /// The error of a failed job.
    pub error: Option<JobError>,
    /// The delivery to `callback_url`; null for a job without one.
    pub callback: Option<CallbackView>,
}

/// One page of jobs, newest first.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct JobList {
    /// The jobs on this page.
    pub jobs: Vec<Job>,
    /// Pass as `cursor` to get the next page; null on the last page.
    pub next_cursor: Option<String>,
}

/// Query of `GET /v1/jobs`.
#[derive(Debug, Clone, Default, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
pub struct ListQuery {
    /// Only jobs of this well.
    pub well_id: Option<String>,
    /// Only jobs in this status.
    #[param(value_type = Option<JobStatusName>)]
    pub status: Option<String>,
    /// Page size (default 20).
    #[param(value_type = Option<u32>)]
    pub limit: Option<String>,
    /// `next_cursor` of the previous page (opaque).
    pub cursor: Option<String>,
}

/// Query of `POST /v1/jobs`: the fields of a [`JobRequest`] that a CSV body
/// cannot hold, named as in the JSON body (options by their name in
/// `options`). With a JSON body they override its fields. Documented here;
/// read by the job body's extractor; its parameters are listed by
/// `http::options`, from the options' table.
#[derive(Debug, Clone, Default)]
pub struct JobQuery;

/// The query parameters of `POST /v1/jobs` that are not options, nor
/// numbers of the unit's data (which `http::options` adds from
/// `crate::unit_data::UNIT_FIELDS`, in its order).
#[derive(Debug, Clone, Default, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
#[allow(dead_code)]
pub struct JobRecordQuery {
    /// `well_id` of the request.
    pub well_id: Option<String>,
    /// `crank_radius_m` (m); required with a CSV body.
    #[param(example = 1.12)]
    pub crank_radius_m: Option<f64>,
    /// `crank_radius_std_m` (m).
    pub crank_radius_std_m: Option<f64>,
    /// `cycle.crank_angle_at_bdc_deg` (deg).
    pub crank_angle_at_bdc_deg: Option<f64>,
    /// `cycle.rotation`.
    pub rotation: Option<RotationName>,
    /// `unit_class`.
    pub unit_class: Option<UnitClassName>,
    /// `cycle.beam_angle_positive`.
    pub beam_angle_positive: Option<BeamAnglePositiveName>,
    /// `drive_ratio` (motor turns per crank turn).
    pub drive_ratio: Option<f64>,
    /// `motor.synchronous_rpm` (rpm).
    pub motor_synchronous_rpm: Option<f64>,
    /// `motor.rated_rpm` (rpm).
    pub motor_rated_rpm: Option<f64>,
    /// `motor.rated_power_w` (W).
    pub motor_rated_power_w: Option<f64>,
    /// `api_designation`, e.g. `C-320D-256-120`.
    pub api_designation: Option<String>,
    /// `counterbalance.max_moment_n_m` (N m).
    pub counterbalance_max_moment_n_m: Option<f64>,
    /// `counterbalance.offset_deg` (deg).
    pub counterbalance_offset_deg: Option<f64>,
    /// `callback_url`.
    #[param(max_length = 2048, format = "uri", pattern = "^[Hh][Tt][Tt][Pp][Ss]?://")]
    pub callback_url: Option<String>,
}
