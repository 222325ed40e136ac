//! The JSON types of the API, exactly as they travel. Lengths are in metres
//! and angles in degrees; every name ends in its unit (`_m`, `_deg`, `_ms`).
//! Conversion into the numeric core's types happens once, in
//! [`super::convert`]; nothing here validates beyond what serde checks.
//!
//! Paper symbols and their JSON names (API Spec 11E letters in brackets):
//! R = `crank_radius_m` [R], L = `link_length_m` [P, pitman],
//! P = `base_length_m` [K], H = `height_m` [H - G], L_B = `rear_arm_m` [C],
//! L_A = `front_arm_m` [A].
//!
//! Request bodies reject unknown fields (`deny_unknown_fields`): a misspelt
//! option would otherwise be ignored silently and the job would run with the
//! default instead.

use chrono::{DateTime, Utc};
use serde::{Deserialize, Serialize};
use utoipa::{IntoParams, ToSchema};
use uuid::Uuid;

use super::examples;

/// One stroke cycle of measurements (paper section 2.3). All arrays have one
/// entry per sample, in time order, and the same length n, with
/// 32 <= n <= 8192.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Cycle {
    /// Beam tilt angle theta per sample (deg): the rear arm's angle to the
    /// horizontal, positive above it. Each within +-80 deg, swinging at least
    /// 1 deg over the cycle.
    pub beam_angle_deg: Vec<f64>,
    /// Measured crank angle phi_ref per sample (deg), in [0, 360], measured
    /// from bottom dead centre. The samples must cover the whole turn: no gap
    /// between neighbouring angles (sorted round the circle) over 45 deg.
    pub crank_angle_deg: Vec<f64>,
    /// Polished-rod displacement S above bottom dead centre per sample (m),
    /// each within +-50 m. Needed for the front arm L_A (eq 14); without it
    /// `front_arm_m` in the result is null.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub displacement_m: Option<Vec<f64>>,
    /// Stroke per sample, if known (must contain both). When absent the
    /// service detects the strokes from the data.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stroke: Option<Vec<StrokeFlag>>,
}

/// Half of the crank turn a sample lies on: `up` from bottom dead centre
/// (crank angle 0) to top dead centre, `down` back again.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum StrokeFlag {
    /// Crank from BDC to TDC, horsehead rising (eq 5).
    Up,
    /// Crank from TDC back to BDC (eq 6).
    Down,
}

/// The optimiser.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum AlgorithmName {
    /// The paper's comprehensive enhanced PSO (section 2.4).
    Cepso,
    /// Traditional PSO with constant coefficients w = 0.7298,
    /// c1 = c2 = 1.49618 (the paper's baseline).
    Pso,
}

/// A `[min, max]` pair with `min < max`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct MinMax {
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
}

/// Settings of one identification. Every field is optional and defaults to
/// the paper's Table 2 (CEPSO: m = 100, t_max = 200, v_max = 1,
/// w 0.8 -> 0.5, c1 3 -> 2, c2 1 -> 2, opposition and boundary rebound on),
/// bounds [0, 10] m, Delta = 1 deg, 10 restarts, least-squares refinement on.
///
/// In a job's answer this object holds the *effective* options, the seed
/// included; posting it back as `options` reproduces the job. With
/// `algorithm: "pso"` the CEPSO-only settings (`inertia`, `cognitive`,
/// `social`, `opposition`, `boundary_rebound`) are rejected with 422 and left
/// out of the effective options: PSO uses its constant coefficients.
///
/// Size limits, so that no job can exhaust memory or run for hours:
/// population <= 1000, max_iterations <= 5000, max_restarts <= 50, and the
/// job's largest possible work, (1 + max_restarts) x evaluations per run x
/// samples, at most 4e9 model evaluations (a minute or so on two cores).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct JobOptions {
    /// Optimiser; default `cepso`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub algorithm: Option<AlgorithmName>,
    /// Swarm size m, 2..=1000 (Table 2: 100).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(minimum = 2, maximum = 1000, example = 100)]
    pub population: Option<u32>,
    /// Iterations per run t_max, 1..=5000 (Table 2: 200).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(minimum = 1, maximum = 5000, example = 200)]
    pub max_iterations: Option<u32>,
    /// Delta (deg): a fresh run is started while the best objective (eq 11)
    /// is above it and restarts remain. Greater than 0; default 1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(example = 1.0)]
    pub tolerance_deg: Option<f64>,
    /// Restarts allowed after the first run, 0..=50 (default 10). 0 makes
    /// exactly one run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(maximum = 50, example = 10)]
    pub max_restarts: Option<u32>,
    /// Search box of eq 13 for all five lengths (m), `0 <= min < max <= 100`;
    /// default [0, 10].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bounds_m: Option<MinMax>,
    /// v_max, velocities are kept in [-v_max, v_max] (m per iteration);
    /// in (0, 100], default 1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(example = 1.0)]
    pub velocity_limit: Option<f64>,
    /// CEPSO only: w_min and w_max of eq 18, `0 <= min < max <= 10`;
    /// default [0.5, 0.8].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inertia: Option<MinMax>,
    /// CEPSO only: c1_min and c1_max of eq 19, `0 <= min < max <= 10`;
    /// default [2, 3].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cognitive: Option<MinMax>,
    /// CEPSO only: c2_min and c2_max of eq 20, `0 <= min < max <= 10`;
    /// default [1, 2].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub social: Option<MinMax>,
    /// CEPSO only: opposition-based learning (eq 21); default true.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub opposition: Option<bool>,
    /// CEPSO only: boundary rebound of positions and velocities (eqs 22-23)
    /// instead of clamping; default true.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub boundary_rebound: Option<bool>,
    /// Least-squares polish of each run's best point before the Delta check
    /// (not in the paper); default true. Without it CEPSO at Table 2 is only
    /// accurate to a few per cent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refine: Option<bool>,
    /// Seed of every random draw. When absent the service draws one (below
    /// 2^53, so that JavaScript clients keep it exactly) and reports it here.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(example = 42)]
    pub seed: Option<u64>,
}

/// Body of `POST /v1/jobs`: one cycle to identify.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = examples::job_request)]
pub struct JobRequest {
    /// The caller's name for the well, 1 to 128 characters without control
    /// characters; used to filter `GET /v1/jobs`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(example = "W-17")]
    pub well_id: Option<String>,
    /// Measured crank radius R_m (m), in (0, 10]: fixes the scale of the
    /// identified unit (eq 15).
    #[schema(example = 1.12)]
    pub crank_radius_m: f64,
    /// The measurements.
    pub cycle: Cycle,
    /// Optimiser settings; all default to the paper's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub options: Option<JobOptions>,
}

/// Where a job is in its life. `queued` and `running` can be cancelled;
/// the other three are final.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum JobStatus {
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

impl JobStatus {
    /// Whether the status is final.
    pub fn is_finished(self) -> bool {
        matches!(
            self,
            JobStatus::Succeeded | JobStatus::Failed | JobStatus::Cancelled
        )
    }

    /// The wire name.
    pub fn as_str(self) -> &'static str {
        match self {
            JobStatus::Queued => "queued",
            JobStatus::Running => "running",
            JobStatus::Succeeded => "succeeded",
            JobStatus::Failed => "failed",
            JobStatus::Cancelled => "cancelled",
        }
    }

    /// Parses the wire name.
    pub fn parse(s: &str) -> Option<Self> {
        [
            JobStatus::Queued,
            JobStatus::Running,
            JobStatus::Succeeded,
            JobStatus::Failed,
            JobStatus::Cancelled,
        ]
        .into_iter()
        .find(|v| v.as_str() == s)
    }
}

/// The latest iteration a running job reported (updated a few times a
/// second).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct JobProgress {
    /// Run number, 0 for the first run, 1 for the first restart...
    pub restart: u32,
    /// Iteration within the run, from 1.
    pub iteration: u32,
    /// Best objective f of eq 11 so far in this run (deg).
    pub best_objective_deg: f64,
}

/// The identified structural size parameters, scaled by eq 15 so that the
/// crank radius equals the measured one.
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
    /// L_A, front arm from pivot to horsehead (m) by eq 14 [API 11E: A];
    /// null when the cycle has no displacement.
    pub front_arm_m: Option<f64>,
}

/// The outcome of a succeeded job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct JobResult {
    /// The identified unit.
    pub ssp: IdentifiedSsp,
    /// f of eq 11 at the result: mean absolute crank-angle error (deg).
    pub objective_deg: f64,
    /// Whether `objective_deg <= tolerance_deg`.
    pub tolerance_met: bool,
    /// Restarts made after the first run.
    pub restarts: u32,
    /// Iterations over all runs.
    pub iterations: u64,
    /// Objective evaluations over all runs.
    pub evaluations: u64,
    /// Wall time of the identification (ms).
    pub elapsed_ms: u64,
    /// Best objective after each iteration of the best run (deg), before the
    /// refinement: the convergence curve of the paper's Fig 5.
    pub convergence: Vec<f64>,
    /// Whether the least-squares refinement improved the best run.
    pub refined: bool,
    /// Whether the strokes were detected from the data (no `cycle.stroke`).
    pub strokes_detected: bool,
    /// k = R_m / R_if of eq 15.
    pub scale_factor: f64,
    /// Things to know about the result, e.g. that the identified linkage
    /// cannot turn a full circle.
    pub warnings: Vec<String>,
}

/// Why a job failed (or was cancelled by shutdown).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct JobError {
    /// Stable machine-readable code: `stroke_detection_failed`,
    /// `degenerate_scale`, `internal` or `shutdown`.
    #[schema(example = "stroke_detection_failed")]
    pub code: String,
    /// What happened, in words.
    pub message: String,
}

/// One identification job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[schema(example = examples::job_succeeded)]
pub struct Job {
    /// The job's id.
    pub id: Uuid,
    /// The well, as submitted.
    pub well_id: Option<String>,
    /// Where the job is.
    pub status: JobStatus,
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
    /// Only jobs in this status: queued, running, succeeded, failed or
    /// cancelled.
    #[param(value_type = Option<JobStatus>)]
    pub status: Option<String>,
    /// Page size, 1..=100 (default 20).
    #[param(value_type = Option<u32>, minimum = 1, maximum = 100)]
    pub limit: Option<String>,
    /// `next_cursor` of the previous page (opaque).
    pub cursor: Option<String>,
}

/// The dimensions of a unit, all six (m). Paper symbols and API 11E letters
/// as in [`IdentifiedSsp`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = examples::table1_ssp)]
pub struct Ssp {
    /// R, crank radius (m), in (0, 100].
    pub crank_radius_m: f64,
    /// L, link (pitman) length (m), in (0, 100].
    pub link_length_m: f64,
    /// P, base rod, beam pivot to crank centre (m), in (0, 100].
    pub base_length_m: f64,
    /// H, vertical distance from beam pivot down to crank centre (m),
    /// `0 <= H < P`.
    pub height_m: f64,
    /// L_B, rear arm (m), in (0, 100].
    pub rear_arm_m: f64,
    /// L_A, front arm (m), in (0, 20].
    pub front_arm_m: f64,
}

/// Standard deviations of Gaussian sensor noise.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct NoiseSpec {
    /// On the beam angle (deg), 0..=5; default 0.
    #[serde(default)]
    #[schema(example = 0.05)]
    pub beam_angle_deg: f64,
    /// On the crank angle (deg), 0..=20; default 0.
    #[serde(default)]
    #[schema(example = 0.2)]
    pub crank_angle_deg: f64,
    /// On the displacement (m), 0..=1; default 0.
    #[serde(default)]
    #[schema(example = 0.005)]
    pub displacement_m: f64,
}

/// Body of `POST /v1/simulate`: a unit and how to sample one cycle of it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = examples::simulate_request)]
pub struct SimulateRequest {
    /// The unit.
    pub ssp: Ssp,
    /// Samples n, evenly spaced in time, 32..=8192; default 511 (the
    /// paper's).
    #[serde(default)]
    #[schema(minimum = 32, maximum = 8192, example = 511)]
    pub samples: Option<u32>,
    /// Crank angle of the first sample (deg), in [0, 360]; default 0, at
    /// BDC.
    #[serde(default)]
    pub start_phase_deg: Option<f64>,
    /// Relative amplitude a of the crank speed variation
    /// `omega(t) = omega0 (1 + a sin(2 pi t / T))`, 0..=0.9; default 0.
    #[serde(default)]
    pub speed_variation: Option<f64>,
    /// Sensor noise; default none.
    #[serde(default)]
    pub noise: Option<NoiseSpec>,
    /// Seed of the noise; default 0.
    #[serde(default)]
    pub seed: Option<u64>,
    /// Copied into the answer, so the job is filed under this well.
    #[serde(default)]
    pub well_id: Option<String>,
}

/// Body of `POST /v1/kinematics`. Give `ssp` alone (crank angles 0, 15, ...,
/// 345 deg), `ssp` with `crank_angle_deg` (forward model), or `ssp` with
/// `beam_angle_deg` and `stroke` (the inverse model of eq 10). At most 8192
/// angles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = examples::kinematics_request)]
pub struct KinematicsRequest {
    /// The unit.
    pub ssp: Ssp,
    /// Crank angles (deg), each in [0, 360].
    #[serde(default)]
    pub crank_angle_deg: Option<Vec<f64>>,
    /// Beam angles (deg), each within +-80; with `stroke`. Angles beyond the
    /// unit's swing are clamped to the nearer dead centre (eq 12).
    #[serde(default)]
    pub beam_angle_deg: Option<Vec<f64>>,
    /// Stroke of each beam angle.
    #[serde(default)]
    pub stroke: Option<Vec<StrokeFlag>>,
}

/// The unit's motion at each angle, arrays in the order of the request.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct KinematicsResponse {
    /// Crank angle phi (deg): as given, or from eq 10 in the inverse mode.
    pub crank_angle_deg: Vec<f64>,
    /// Beam angle theta (deg): from the forward model, or as given.
    pub beam_angle_deg: Vec<f64>,
    /// Stroke at each angle.
    pub stroke: Vec<StrokeFlag>,
    /// Polished-rod position above BDC, `S = L_A (theta_BDC - theta)` (m).
    pub polished_rod_position_m: Vec<f64>,
    /// Torque factor dS/dphi (m per radian of crank, API 11E): peak gearbox
    /// torque = torque factor x net polished-rod load.
    pub torque_factor_m: Vec<f64>,
    /// Polished-rod stroke `L_A (theta_BDC - theta_TDC)` (m).
    pub stroke_length_m: f64,
    /// Crank angle of top dead centre (deg).
    pub tdc_crank_angle_deg: f64,
}

/// Body of the error answers (every 4xx and 5xx).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[schema(example = json!({"error": {"code": "invalid_field", "field": "cycle.crank_angle_deg[12]",
    "message": "cycle.crank_angle_deg[12]: must be between 0 and 360 deg, got 400"}}))]
pub struct ErrorBody {
    /// What went wrong.
    pub error: ErrorDetail,
}

/// One error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct ErrorDetail {
    /// Stable machine-readable code, e.g. `invalid_field`, `malformed_json`,
    /// `payload_too_large`, `unsupported_media_type`, `invalid_job_id`,
    /// `invalid_query`, `job_not_found`, `job_finished`, `queue_full`.
    pub code: String,
    /// What went wrong, in words.
    pub message: String,
    /// The offending field as a path into the request, e.g.
    /// `cycle.beam_angle_deg[3]` or `options.population`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub field: Option<String>,
}

/// Answer of `GET /healthz`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Health {
    /// Always `ok`.
    #[schema(example = "ok")]
    pub status: String,
}

/// Answer of `GET /readyz`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Readiness {
    /// `ready`, or `shutting_down` (with status 503).
    #[schema(example = "ready")]
    pub status: String,
    /// Jobs waiting for a worker.
    pub queue_depth: usize,
    /// Most jobs that may wait.
    pub queue_capacity: usize,
    /// Jobs being identified.
    pub running: usize,
    /// Threads of the worker pool, and most jobs run at once.
    pub workers: usize,
}
