//! The well routes' wire types: a well's history.

use chrono::{DateTime, Utc};
use serde::{Deserialize, Serialize};
use utoipa::{IntoParams, ToSchema};
use uuid::Uuid;

use super::torque::CounterbalanceSourceName;
use super::{
    ChangeView, CrankAngleSourceName, CrankFrameView, IdentifiedSsp, LeverClassName, QualityName,
    SspIntervals,
};

/// Query of `GET /v1/wells/{well_id}/history`: the job list's `limit` and
/// `cursor`, by the same rules.
#[derive(Debug, Clone, Default, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
pub struct HistoryQuery {
    /// Page size (default 20).
    #[param(value_type = Option<u32>)]
    pub limit: Option<String>,
    /// `next_cursor` of the previous page (opaque).
    pub cursor: Option<String>,
}

/// One page of a well's history: its succeeded jobs, oldest first.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct WellHistory {
    /// The well, as in the path.
    #[schema(example = "W-17")]
    pub well_id: String,
    /// The jobs on this page, in the order they finished; empty for a well
    /// without a succeeded job of the caller's.
    pub entries: Vec<HistoryEntry>,
    /// Pass as `cursor` to get the next page; null on the last page.
    pub next_cursor: Option<String>,
}

/// What one succeeded job of the well found: the figures to follow over
/// time. The whole result is `GET /v1/jobs/{job_id}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct HistoryEntry {
    /// The job.
    pub job_id: Uuid,
    /// When it succeeded (RFC 3339, UTC): the order of the history.
    pub finished_at: DateTime<Utc>,
    /// The verdict of the fit, as `result.quality`: compare the figures of
    /// `good` jobs.
    pub quality: QualityName,
    /// The identified lengths (m), as `result.ssp`.
    pub ssp: IdentifiedSsp,
    /// Their 95 % intervals (m), as `result.ssp_interval_95`.
    pub ssp_interval_95: Option<SspIntervals>,
    /// As `result.lever_class`.
    pub lever_class: Option<LeverClassName>,
    /// The crank-angle sensor's frame, as `result.crank_frame`.
    pub crank_frame: CrankFrameView,
    /// How the crank angle was found, as `result.crank_angle_source`.
    pub crank_angle_source: CrankAngleSourceName,
    /// The drive ratio (motor turns per crank turn) the crank angle was
    /// found with, as `result.crank_angle.drive_ratio`: to follow the
    /// sheaves of a well without a crank sensor. Null for a measured crank
    /// angle and for `load` and `time`.
    pub drive_ratio: Option<f64>,
    /// Its 95 % interval, `[low, high]`; null when the ratio was given
    /// (`drive_ratio_source` `given`) or not measured.
    #[schema(min_items = 2, max_items = 2)]
    pub drive_ratio_interval_95: Option<[f64; 2]>,
    /// The torque figures of a job whose record had a load channel (from
    /// `result.torque`); null otherwise, or when its torque could not be
    /// computed.
    pub torque: Option<HistoryTorque>,
    /// What changed since the well's previous comparable job, as the job's
    /// `result.changes` has it, passed through unchanged; absent when the
    /// result has none (jobs of builds before it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub changes: Option<Vec<ChangeView>>,
}

/// A job's counterbalance and net torque peak, from its `result.torque`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct HistoryTorque {
    /// The counterbalance the analysis used, as
    /// `result.torque.counterbalance`.
    pub counterbalance: HistoryCounterbalance,
    /// The peak net torque (N m), as `result.torque.peak.net_torque_n_m`.
    pub peak_net_torque_n_m: f64,
    /// Its 95 % interval (N m), `[low, high]`.
    #[schema(min_items = 2, max_items = 2)]
    pub peak_net_torque_interval_95_n_m: [f64; 2],
    /// The gear reducer's loading (% of its rating), as
    /// `result.torque.gearbox.loading_percent`; null without a gearbox
    /// rating.
    pub gearbox_loading_percent: Option<f64>,
}

/// The counterbalance of one job: its moment and offset with their 95 %
/// intervals when estimated (a declared one has none).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct HistoryCounterbalance {
    /// M, the counterweights' maximum moment (N m).
    pub max_moment_n_m: f64,
    /// M's 95 % interval (N m), when estimated.
    #[schema(min_items = 2, max_items = 2)]
    pub max_moment_interval_95_n_m: Option<[f64; 2]>,
    /// tau, the counterweights' offset (deg).
    pub offset_deg: f64,
    /// tau's 95 % interval (deg), when estimated.
    #[schema(min_items = 2, max_items = 2)]
    pub offset_interval_95_deg: Option<[f64; 2]>,
    /// `declared`, `estimated` (from motor power) or `implied` (by the
    /// `load` method's fit).
    pub source: CounterbalanceSourceName,
}
