//! A succeeded job to its entry in the well's history: the figures of its
//! wire result that a history follows, taken from the one conversion of
//! the result ([`super::job_view::result`]) so that they read as in
//! `GET /v1/jobs/{id}`.

use bpu_ssp_core::identify::uncertainty::interval_95;

use super::job_view::result;
use crate::http::wire::wells::{HistoryCounterbalance, HistoryEntry, HistoryTorque};
use crate::jobs::model::Job;

/// The entry of `job`, if it has a result (a succeeded job always has).
/// CPU work (the torque's report): call it on the runner's pool.
pub fn history_entry(job: &Job) -> Option<HistoryEntry> {
    let mut r = result(job.result.as_deref()?);
    // What the result says changed, as it travels in the result.
    let changes = r.changes.take();
    let iv = |value: f64, se: Option<f64>| {
        se.map(|s| {
            let (lo, hi) = interval_95(value, s);
            [lo, hi]
        })
    };
    let ratio = job
        .result
        .as_deref()
        .and_then(|r| r.crank_angle.as_ref()?.drive_ratio);
    Some(HistoryEntry {
        job_id: job.id.0,
        finished_at: job.finished_at.unwrap_or(job.created_at),
        quality: r.quality,
        ssp: r.ssp,
        ssp_interval_95: r.ssp_interval_95,
        lever_class: r.lever_class,
        crank_frame: r.crank_frame,
        crank_angle_source: r.crank_angle_source,
        drive_ratio: ratio.map(|n| n.ratio),
        drive_ratio_interval_95: ratio
            .and_then(|n| n.measured())
            .and_then(|(n, se)| iv(n, Some(se))),
        torque: r.torque.as_ref().map(|t| {
            let cb = &t.counterbalance;
            HistoryTorque {
                counterbalance: HistoryCounterbalance {
                    max_moment_n_m: cb.max_moment_n_m,
                    max_moment_interval_95_n_m: cb.max_moment_interval_95_n_m,
                    offset_deg: cb.offset_deg,
                    offset_interval_95_deg: iv(cb.offset_deg, cb.offset_std_error_deg),
                    source: cb.source,
                },
                peak_net_torque_n_m: t.peak.net_torque_n_m,
                peak_net_torque_interval_95_n_m: t.peak.interval_95_n_m,
                gearbox_loading_percent: t.gearbox.as_ref().map(|g| g.loading_percent),
            }
        }),
        changes,
    })
}
