//! Probes and metrics.

use axum::extract::State;
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;

use crate::http::state::AppState;
use crate::http::wire::{Health, Readiness, StoreState};
use crate::jobs::JobStatus;
use crate::observability::metrics::{self, Gauges, StoreGauges};

/// Liveness: the process answers, and says whether its job store does.
///
/// Always 200 while the process runs, the store down or not: a liveness
/// check that failed with the database would have every instance
/// restarted at once during an outage, and an instance refuses to start
/// without its database, so the restarts would outlast the outage. The
/// store's state is in the body (`store`); `/readyz` answers 503 while it
/// is down, which takes the instance out of a load balancer instead.
#[utoipa::path(
    get,
    path = "/healthz",
    tag = "operations",
    responses((status = 200, description = "Alive; `store` says whether the job store answers.", body = Health,
               example = json!({"status": "ok", "store": "up"})))
)]
pub async fn healthz(State(state): State<AppState>) -> Json<Health> {
    let store = if state.runner().store_up().await {
        StoreState::Up
    } else {
        StoreState::Down
    };
    Json(Health {
        status: "ok".into(),
        store,
    })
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
/// - `bpu_ssp_store_up` (gauge): 1 if the store answered the scrape, 0 if
///   not; then `bpu_ssp_jobs` and `bpu_ssp_queue_depth` are left out and
///   the rest is served all the same.
/// - `bpu_ssp_store_errors_total{operation,error}` (counter): store calls
///   that failed, by call (`insert`, `get`, `list`, `claim`, `heartbeat`,
///   `finish`, `ping`, ...) and failure (`unavailable`, `corrupt`,
///   `panicked`).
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
    )
)]
pub async fn metrics(State(state): State<AppState>) -> Response {
    let runner = state.runner();
    // A scrape during a store outage still answers, without the store's
    // gauges: the counters of the failures are what an operator needs then.
    let store = match runner.counts().await {
        Ok(counts) => Some(StoreGauges {
            jobs: JobStatus::ALL
                .iter()
                .map(|st| (st.as_str(), counts[st.index()]))
                .collect(),
            queue_depth: counts[JobStatus::Queued.index()],
        }),
        Err(e) => {
            tracing::warn!(error = %e, "metrics: the store is unavailable; its gauges are left out");
            None
        }
    };
    let body = metrics::render(&Gauges {
        store,
        queue_capacity: runner.queue_capacity(),
        running: runner.running_here(),
        workers: runner.workers(),
    });
    ([(header::CONTENT_TYPE, metrics::CONTENT_TYPE)], body).into_response()
}
