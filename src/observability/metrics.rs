//! Prometheus metrics, served at `GET /metrics` in the text exposition
//! format.
//!
//! - Counters and histograms (requests, request latency, job durations) go
//!   through the `metrics` facade into one process-wide
//!   `metrics-exporter-prometheus` recorder, installed once ([`handle`]); the
//!   `/metrics` handler renders it. The exporter's own HTTP listener is not
//!   used.
//! - The state gauges (jobs by status, queue, workers) are taken at scrape
//!   time from the store and the runner of the app being scraped ([`Gauges`])
//!   and rendered through a recorder local to that scrape, so they are right
//!   after a restart with a durable store and never mix two apps of one
//!   process (as in tests).
//!
//! | Metric | Type | Labels | Meaning |
//! |---|---|---|---|
//! | `bpu_ssp_jobs` | gauge | `status` | Jobs in the store by status |
//! | `bpu_ssp_queue_depth` | gauge | | Jobs waiting for a worker |
//! | `bpu_ssp_queue_capacity` | gauge | | Most jobs that may wait |
//! | `bpu_ssp_jobs_running` | gauge | | Jobs this instance runs now |
//! | `bpu_ssp_workers` | gauge | | Threads of the worker pool |
//! | `bpu_ssp_job_duration_seconds` | histogram | `outcome` | Start to finish of a job that ran |
//! | `bpu_ssp_http_requests_total` | counter | `method`, `route`, `status` | Answered requests |
//! | `bpu_ssp_http_request_duration_seconds` | histogram | `method`, `route` | Time to answer |
//! | `bpu_ssp_callback_attempts_total` | counter | `outcome` | Callback attempts made here: `delivered` or `failed` |
//! | `bpu_ssp_store_errors_total` | counter | `operation`, `error` | Store calls that failed, by the call (`insert`, `get`, `list`, `claim`, `heartbeat`, `finish`, `ping`, ...) and the failure (`unavailable`, `corrupt`, `panicked`) |
//! | `bpu_ssp_store_up` | gauge | | 1 if the store answered the scrape, 0 if not |
//!
//! `route` is the route's template (`/v1/jobs/{id}`), never the raw path,
//! or `unmatched`, so that its values are bounded; `method` is one of the
//! standard methods or `other`.

use std::sync::OnceLock;
use std::time::{Duration, Instant};

use axum::extract::{MatchedPath, Request};
use axum::http::Method;
use axum::middleware::Next;
use axum::response::Response;
use metrics::{counter, describe_counter, describe_gauge, describe_histogram, gauge, histogram, Unit};
use metrics_exporter_prometheus::{Matcher, PrometheusBuilder, PrometheusHandle};

/// Jobs in the store by status (gauge, label `status`).
pub const JOBS: &str = "bpu_ssp_jobs";
/// Jobs waiting for a worker (gauge).
pub const QUEUE_DEPTH: &str = "bpu_ssp_queue_depth";
/// Most jobs that may wait (gauge).
pub const QUEUE_CAPACITY: &str = "bpu_ssp_queue_capacity";
/// Jobs on the worker pool (gauge).
pub const JOBS_RUNNING: &str = "bpu_ssp_jobs_running";
/// Threads of the worker pool (gauge).
pub const WORKERS: &str = "bpu_ssp_workers";
/// Seconds from a job's start to its end (histogram, label `outcome`).
pub const JOB_DURATION: &str = "bpu_ssp_job_duration_seconds";
/// Answered requests (counter, labels `method`, `route`, `status`).
pub const HTTP_REQUESTS: &str = "bpu_ssp_http_requests_total";
/// Seconds to answer a request (histogram, labels `method`, `route`).
pub const HTTP_DURATION: &str = "bpu_ssp_http_request_duration_seconds";
/// Callback attempts this instance made (counter, label `outcome`).
pub const CALLBACK_ATTEMPTS: &str = "bpu_ssp_callback_attempts_total";
/// Store calls that failed (counter, labels `operation`, `error`).
pub const STORE_ERRORS: &str = "bpu_ssp_store_errors_total";
/// Whether the store answered the scrape (gauge, 1 or 0).
pub const STORE_UP: &str = "bpu_ssp_store_up";

/// Buckets of [`HTTP_DURATION`] (s): from 1 ms (a poll, a probe) to 10 s;
/// a 2 MiB job body parses in tens of milliseconds, and a simulation or
/// kinematics request takes up to a few hundred.
pub const HTTP_BUCKETS: [f64; 13] = [
    0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0,
];
/// Buckets of [`JOB_DURATION`] (s): from 0.1 s (a small job) to 30 min; a
/// job at the default options takes about half a second, one at the limit
/// of 4e9 model evaluations about a minute on two cores, longer on slower
/// machines or behind a busy pool.
pub const JOB_BUCKETS: [f64; 14] = [
    0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0, 30.0, 60.0, 120.0, 300.0, 600.0, 1200.0, 1800.0,
];

/// The content type of the text exposition format.
pub const CONTENT_TYPE: &str = "text/plain; version=0.0.4; charset=utf-8";

/// How often histogram samples are folded into their buckets between
/// scrapes, which bounds their memory.
const UPKEEP_INTERVAL: Duration = Duration::from_secs(5);

fn builder() -> PrometheusBuilder {
    PrometheusBuilder::new()
        .set_buckets_for_metric(Matcher::Full(HTTP_DURATION.into()), &HTTP_BUCKETS)
        .and_then(|b| b.set_buckets_for_metric(Matcher::Full(JOB_DURATION.into()), &JOB_BUCKETS))
        .expect("the bucket lists are not empty")
}

/// The process-wide recorder's handle. The first call installs the
/// recorder (a process has only one) and starts its upkeep thread; if the
/// embedding program has installed another recorder already, the service
/// renders an empty set of process-wide metrics and says so in the log.
pub fn handle() -> &'static PrometheusHandle {
    static HANDLE: OnceLock<PrometheusHandle> = OnceLock::new();
    HANDLE.get_or_init(|| {
        let handle = match builder().install_recorder() {
            Ok(h) => h,
            Err(e) => {
                tracing::warn!(error = %e, "cannot install the metrics recorder; /metrics shows the job gauges only");
                return builder().build_recorder().handle();
            }
        };
        describe_counter!(HTTP_REQUESTS, "Answered HTTP requests by method, route template and status.");
        describe_histogram!(
            HTTP_DURATION,
            Unit::Seconds,
            "Time to answer an HTTP request, by method and route template."
        );
        describe_histogram!(
            JOB_DURATION,
            Unit::Seconds,
            "Time from a job's start to its end, by outcome (succeeded, failed, cancelled)."
        );
        describe_counter!(
            CALLBACK_ATTEMPTS,
            "Callback attempts made by this instance, by outcome (delivered: a 2xx answer; failed: any other)."
        );
        describe_counter!(
            STORE_ERRORS,
            "Job store calls that failed, by operation and by error (unavailable: the store could not be reached or refused the write; corrupt: a record could not be read; panicked: a bug)."
        );
        let upkeep = handle.clone();
        let spawned = std::thread::Builder::new()
            .name("bpu-ssp-metrics".into())
            .spawn(move || loop {
                std::thread::sleep(UPKEEP_INTERVAL);
                upkeep.run_upkeep();
            });
        if let Err(e) = spawned {
            tracing::warn!(error = %e, "cannot start the metrics upkeep thread; histograms are folded at scrape time only");
        }
        handle
    })
}

/// Records the duration of a job that ran, from its start to its end, with
/// its outcome (`succeeded`, `failed` or `cancelled`).
pub fn record_job_duration(outcome: &'static str, elapsed: Duration) {
    histogram!(JOB_DURATION, "outcome" => outcome).record(elapsed);
}

/// Counts a callback attempt by its outcome (`delivered` or `failed`).
pub fn record_callback_attempt(outcome: &'static str) {
    counter!(CALLBACK_ATTEMPTS, "outcome" => outcome).increment(1);
}

/// Counts a store call that failed: `operation` is the call (`insert`,
/// `claim`, ...), `error` the failure (`unavailable`, `corrupt`,
/// `panicked`).
pub fn record_store_error(operation: &'static str, error: &'static str) {
    counter!(STORE_ERRORS, "operation" => operation, "error" => error).increment(1);
}

fn method_label(method: &Method) -> &'static str {
    match *method {
        Method::GET => "GET",
        Method::POST => "POST",
        Method::PUT => "PUT",
        Method::DELETE => "DELETE",
        Method::PATCH => "PATCH",
        Method::HEAD => "HEAD",
        Method::OPTIONS => "OPTIONS",
        Method::TRACE => "TRACE",
        Method::CONNECT => "CONNECT",
        _ => "other",
    }
}

/// Middleware over every route (and the fallback): counts each answer and
/// times it, labelled by the route's template.
pub async fn track_requests(request: Request, next: Next) -> Response {
    let route = request
        .extensions()
        .get::<MatchedPath>()
        .map_or_else(|| "unmatched".to_string(), |p| p.as_str().to_string());
    let method = method_label(request.method());
    let start = Instant::now();
    let response = next.run(request).await;
    let elapsed = start.elapsed();
    let status = response.status().as_str().to_string();
    counter!(HTTP_REQUESTS, "method" => method, "route" => route.clone(), "status" => status).increment(1);
    histogram!(HTTP_DURATION, "method" => method, "route" => route).record(elapsed);
    response
}

/// What the store said at scrape time: jobs by status name, and how many
/// wait for a worker.
#[derive(Debug, Clone, PartialEq)]
pub struct StoreGauges {
    /// Jobs in the store by status name.
    pub jobs: Vec<(&'static str, usize)>,
    /// Jobs waiting for a worker.
    pub queue_depth: usize,
}

/// The state of one app at scrape time.
#[derive(Debug, Clone, PartialEq)]
pub struct Gauges {
    /// The store's gauges; `None` if it did not answer, so that a scrape
    /// during an outage still has the counters (the store's failures among
    /// them) and the instance's own gauges, rather than nothing.
    pub store: Option<StoreGauges>,
    /// Most jobs that may wait.
    pub queue_capacity: usize,
    /// Jobs this instance runs now.
    pub running: usize,
    /// Threads of the worker pool.
    pub workers: usize,
}

/// The state gauges of one app, rendered on their own.
fn render_gauges(g: &Gauges) -> String {
    let recorder = PrometheusBuilder::new().build_recorder();
    let handle = recorder.handle();
    metrics::with_local_recorder(&recorder, || {
        describe_gauge!(JOBS, "Jobs in the store by status.");
        describe_gauge!(QUEUE_DEPTH, "Jobs waiting for a worker.");
        describe_gauge!(
            QUEUE_CAPACITY,
            "Most jobs that may wait for a worker (--queue-capacity)."
        );
        describe_gauge!(JOBS_RUNNING, "Jobs this instance runs now.");
        describe_gauge!(
            WORKERS,
            "Threads of the worker pool, the most jobs this instance runs at once."
        );
        describe_gauge!(STORE_UP, "1 if the job store answered this scrape, 0 if not.");
        gauge!(STORE_UP).set(if g.store.is_some() { 1.0 } else { 0.0 });
        if let Some(store) = &g.store {
            for (status, n) in &store.jobs {
                gauge!(JOBS, "status" => *status).set(*n as f64);
            }
            gauge!(QUEUE_DEPTH).set(store.queue_depth as f64);
        }
        gauge!(QUEUE_CAPACITY).set(g.queue_capacity as f64);
        gauge!(JOBS_RUNNING).set(g.running as f64);
        gauge!(WORKERS).set(g.workers as f64);
    });
    // Descriptions become visible to the render at upkeep.
    handle.run_upkeep();
    handle.render()
}

/// The whole exposition: the process-wide counters and histograms, then
/// the app's gauges.
pub fn render(gauges: &Gauges) -> String {
    let process = handle();
    process.run_upkeep();
    let mut body = process.render();
    body.push_str(&render_gauges(gauges));
    body
}
