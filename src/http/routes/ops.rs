//! Probes and metrics.

use axum::extract::State;
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;

use crate::http::error::ApiError;
use crate::http::state::AppState;
use crate::http::wire::{Health, Readiness};
use crate::jobs::JobStatus;
use crate::observability::metrics::{self, Gauges};

/// Liveness: the process answers.
#[utoipa::path(
    get,
    path = "/healthz",
    tag = "operations",
    responses((status = 200, description = "Alive.", body = Health))
)]
pub async fn healthz() -> Json<Health> {
    Json(Health { status: "ok".into() })
}

/// Readiness, with the queue depth and the worker count.
#[utoipa::path(
    get,
    path = "/readyz",
    tag = "operations",
    responses(
        (status = 200, description = "Ready to accept jobs.", body = Readiness),
        (status = 503, description = "Shutting down, or the store is unavailable.", body = Readiness),
    )
)]
pub async fn readyz(State(state): State<AppState>) -> (StatusCode, Json<Readiness>) {
    let runner = state.runner();
    let store = runner.store().kind().to_string();
    match runner.stats().await {
        Ok(s) => {
            let status = if s.shutting_down {
                StatusCode::SERVICE_UNAVAILABLE
            } else {
                StatusCode::OK
            };
            (
                status,
                Json(Readiness {
                    status: if s.shutting_down { "shutting_down" } else { "ready" }.into(),
                    queue_depth: s.counts[JobStatus::Queued.index()],
                    queue_capacity: s.queue_capacity,
                    running: s.running_here,
                    workers: s.workers,
                    store,
                }),
            )
        }
        Err(e) => {
            tracing::warn!(error = %e, "readiness: the store is unavailable");
            (
                StatusCode::SERVICE_UNAVAILABLE,
                Json(Readiness {
                    status: "store_unavailable".into(),
                    queue_depth: 0,
                    queue_capacity: 0,
                    running: 0,
                    workers: 0,
                    store,
                }),
            )
        }
    }
}

/// Metrics in the Prometheus text format.
///
/// Open even when API keys are configured. Metrics (`route` is the route's
/// template, e.g. `/v1/jobs/{id}`, or `unmatched`):
///
/// - `bpu_ssp_jobs{status}` (gauge): jobs in the store by status (queued,
///   running, succeeded, failed, cancelled), read at scrape time.
/// - `bpu_ssp_queue_depth`, `bpu_ssp_queue_capacity` (gauges): jobs waiting
///   for a worker; most that may wait.
/// - `bpu_ssp_jobs_running`, `bpu_ssp_workers` (gauges): jobs this instance
///   runs now; its worker threads.
/// - `bpu_ssp_job_duration_seconds{outcome}` (histogram): start to end of
///   each job that ran, by outcome (succeeded, failed, cancelled); buckets
///   0.1 s to 30 min.
/// - `bpu_ssp_http_requests_total{method,route,status}` (counter): answered
///   requests.
/// - `bpu_ssp_http_request_duration_seconds{method,route}` (histogram): time
///   to answer; buckets 1 ms to 10 s.
///
/// Counters and histograms count since the process started.
#[utoipa::path(
    get,
    path = "/metrics",
    tag = "operations",
    responses(
        (status = 200, description = "The metrics, in the Prometheus text exposition format 0.0.4.",
         body = String, content_type = "text/plain; version=0.0.4",
         example = json!("# TYPE bpu_ssp_jobs gauge\nbpu_ssp_jobs{status=\"succeeded\"} 12\n")),
        (status = 503, description = "The store is unavailable.", body = crate::http::wire::ErrorBody,
         headers(("Retry-After" = u64, description = "Seconds to wait before retrying"))),
    )
)]
pub async fn metrics(State(state): State<AppState>) -> Result<Response, ApiError> {
    let s = state.runner().stats().await?;
    let body = metrics::render(&Gauges {
        jobs: JobStatus::ALL
            .iter()
            .map(|st| (st.as_str(), s.counts[st.index()]))
            .collect(),
        queue_depth: s.counts[JobStatus::Queued.index()],
        queue_capacity: s.queue_capacity,
        running: s.running_here,
        workers: s.workers,
    });
    Ok(([(header::CONTENT_TYPE, metrics::CONTENT_TYPE)], body).into_response())
}
