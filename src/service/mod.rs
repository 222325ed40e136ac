//! The HTTP service of issue 3: a job API around the identification core,
//! with axum on tokio for HTTP and a bounded queue whose jobs run on a rayon
//! pool.
//!
//! ```text
//! client --JSON--> axum handler --validate (convert)--> Runner --queue--> rayon pool: identify()
//!                      |                                  |                  | progress, result
//!                      +---------- JobStore <-------------+------------------+
//! ```
//!
//! - [`wire`]: the JSON types; [`convert`]: wire -> core types, checked once.
//! - [`extract`]: extractors whose rejections are [`error::ApiError`]s.
//! - [`runner`]: admission, the pools, cancellation; [`store`]: job storage.
//! - [`routes`]: the handlers; [`openapi`]: the document served at
//!   `/openapi.json` and rendered at `/docs`.
//! - [`config`]: flags and environment.
//! - [`auth`]: API keys on the `/v1` routes; [`telemetry`]: `/metrics`.

pub mod auth;
pub mod config;
pub mod convert;
pub mod durable;
pub mod error;
pub mod examples;
pub mod extract;
pub mod openapi;
pub mod routes;
pub mod runner;
pub mod store;
pub mod telemetry;
pub mod wire;

use std::future::Future;
use std::sync::Arc;
use std::time::Duration;

use axum::extract::DefaultBodyLimit;
use axum::http::{header, HeaderName, Request};
use axum::middleware;
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::Router;
use tokio::net::TcpListener;
use tower::ServiceBuilder;
use tower_http::catch_panic::CatchPanicLayer;
use tower_http::request_id::{MakeRequestUuid, PropagateRequestIdLayer, SetRequestIdLayer};
use tower_http::trace::{DefaultOnResponse, TraceLayer};
use tracing::Level;
use utoipa::OpenApi;
use utoipa_swagger_ui::SwaggerUi;

use config::{LogFormat, ServiceConfig, Storage};
use durable::RedbStore;
use error::ApiError;
use runner::Runner;
use store::{JobStore, MemoryStore};

/// Everything the handlers share; cheap to clone.
#[derive(Clone)]
pub struct AppState {
    runner: Runner,
    max_body_bytes: usize,
    retention: Duration,
    api_keys: auth::ApiKeys,
}

impl AppState {
    /// The service of `config`: opens its store (the embedded database in
    /// the data directory, or memory) and puts the jobs that were unfinished
    /// when it last stopped back in the queue. A data directory that cannot
    /// be opened or read is an error: the service never starts empty over
    /// jobs it could not read.
    pub fn new(config: &ServiceConfig) -> Result<Self, String> {
        let store: Arc<dyn JobStore> = match &config.storage {
            Storage::Memory => Arc::new(MemoryStore::new(config.job_retention)),
            Storage::Directory(dir) => Arc::new(RedbStore::open(dir).map_err(|e| e.to_string())?),
        };
        let state = Self::with_store(config, store)?;
        let recovered = state
            .runner
            .recover()
            .map_err(|e| format!("cannot recover the stored jobs: {e}"))?;
        if recovered > 0 {
            tracing::info!(
                jobs = recovered,
                "unfinished jobs from the last run are queued again"
            );
        }
        Ok(state)
    }

    /// A service with the given store.
    pub fn with_store(config: &ServiceConfig, store: Arc<dyn JobStore>) -> Result<Self, String> {
        Ok(AppState {
            runner: Runner::new(config.workers, config.queue_capacity, store)?,
            max_body_bytes: config.max_body_bytes,
            retention: config.retention,
            api_keys: auth::ApiKeys::new(&config.api_keys),
        })
    }

    /// The job runner.
    pub fn runner(&self) -> &Runner {
        &self.runner
    }

    /// The job store.
    pub fn store(&self) -> &Arc<dyn JobStore> {
        self.runner.store()
    }

    /// The request body limit (bytes).
    pub fn max_body_bytes(&self) -> usize {
        self.max_body_bytes
    }
}

const REQUEST_ID: HeaderName = HeaderName::from_static("x-request-id");

fn is_json(response: &Response) -> bool {
    response
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.starts_with("application/json"))
}

/// Backstop for error answers that some layer or library made without our
/// body (e.g. a 404 for a missing Swagger asset): gives them the API's one
/// error shape, keeping `Allow` and `Retry-After`.
async fn uniform_errors(response: Response) -> Response {
    let status = response.status();
    if !(status.is_client_error() || status.is_server_error()) || is_json(&response) {
        return response;
    }
    let mut fixed = ApiError::from_status(status).into_response();
    for name in [header::ALLOW, header::RETRY_AFTER] {
        if let Some(v) = response.headers().get(&name) {
            fixed.headers_mut().insert(name, v.clone());
        }
    }
    fixed
}

fn panic_response(_: Box<dyn std::any::Any + Send + 'static>) -> Response {
    ApiError::Internal("a handler panicked".into()).into_response()
}

/// The whole HTTP application: API routes (the `/v1` ones behind the API
/// keys, if any), `/metrics`, `/openapi.json`, `/docs`, and the layers
/// (request metrics, request id, tracing, panic guard, body limit, uniform
/// errors).
pub fn app(state: AppState) -> Router {
    let max_body = state.max_body_bytes;
    telemetry::handle();
    let v1 = Router::new()
        .route("/v1/jobs", post(routes::submit_job).get(routes::list_jobs))
        .route("/v1/jobs/{id}", get(routes::get_job).delete(routes::cancel_job))
        .route("/v1/simulate", post(routes::simulate))
        .route("/v1/kinematics", post(routes::kinematics))
        .route_layer(middleware::from_fn_with_state(
            state.api_keys.clone(),
            auth::require_api_key,
        ));
    let api = v1
        .route("/healthz", get(routes::healthz))
        .route("/readyz", get(routes::readyz))
        .route("/metrics", get(telemetry::metrics))
        .with_state(state);
    Router::new()
        .merge(api)
        .merge(SwaggerUi::new("/docs").url("/openapi.json", openapi::ApiDoc::openapi()))
        .fallback(|| async { ApiError::RouteNotFound })
        .method_not_allowed_fallback(|| async { ApiError::MethodNotAllowed })
        .layer(
            ServiceBuilder::new()
                .layer(SetRequestIdLayer::new(REQUEST_ID, MakeRequestUuid))
                .layer(
                    TraceLayer::new_for_http()
                        .make_span_with(|req: &Request<_>| {
                            let id = req
                                .headers()
                                .get(REQUEST_ID)
                                .and_then(|v| v.to_str().ok())
                                .unwrap_or("-");
                            tracing::info_span!("request", request_id = %id, method = %req.method(), uri = %req.uri())
                        })
                        .on_response(DefaultOnResponse::new().level(Level::INFO)),
                )
                .layer(PropagateRequestIdLayer::new(REQUEST_ID))
                .layer(CatchPanicLayer::custom(panic_response))
                .layer(middleware::map_response(uniform_errors))
                .layer(DefaultBodyLimit::max(max_body)),
        )
        .layer(middleware::from_fn(telemetry::track_requests))
}

/// Serves `app(state)` on `listener` until `shutdown` completes, then
/// finishes the requests in flight, cancels the jobs (queued ones at once,
/// running ones within an iteration) and waits up to 10 s for them.
pub async fn serve(
    listener: TcpListener,
    state: AppState,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    let runner = state.runner.clone();
    let purger = tokio::spawn(purge_loop(runner.clone(), state.retention));
    let served = axum::serve(listener, app(state))
        .with_graceful_shutdown(shutdown)
        .await;
    purger.abort();
    served?;
    let left = tokio::task::spawn_blocking(move || runner.shutdown(Duration::from_secs(10)))
        .await
        .unwrap_or(0);
    if left > 0 {
        tracing::warn!(jobs = left, "jobs still running at exit");
    }
    Ok(())
}

/// How often the retention purge runs: a quarter of the retention, between
/// 1 s and 1 h, so that a job outlives its retention by at most that much.
pub fn purge_interval(retention: Duration) -> Duration {
    (retention / 4).clamp(Duration::from_secs(1), Duration::from_secs(3600))
}

/// Deletes jobs finished more than `retention` ago, now and then, until
/// aborted. The store's I/O runs on the blocking pool, not on the runtime.
async fn purge_loop(runner: Runner, retention: Duration) {
    let mut tick = tokio::time::interval(purge_interval(retention));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tick.tick().await;
        let r = runner.clone();
        match tokio::task::spawn_blocking(move || r.purge(retention)).await {
            Ok(Ok(0)) => {}
            Ok(Ok(n)) => tracing::info!(jobs = n, "purged jobs past their retention"),
            Ok(Err(e)) => tracing::error!(error = %e, "retention purge failed"),
            Err(e) => tracing::error!(error = %e, "retention purge task failed"),
        }
    }
}

/// Completes on Ctrl-C or SIGTERM.
pub async fn shutdown_signal() {
    let ctrl_c = async {
        if let Err(e) = tokio::signal::ctrl_c().await {
            tracing::error!(error = %e, "cannot listen for Ctrl-C");
            std::future::pending::<()>().await;
        }
    };
    #[cfg(unix)]
    let terminate = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(e) => {
                tracing::error!(error = %e, "cannot listen for SIGTERM");
                std::future::pending::<()>().await;
            }
        }
    };
    #[cfg(not(unix))]
    let terminate = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => {},
        _ = terminate => {},
    }
    tracing::info!("shutdown signal received");
}

/// `GET /healthz` on the service listening at `bind` (an unspecified
/// address such as 0.0.0.0 means this host), with plain HTTP/1.0 over a
/// socket so that the check needs no client library: whether it answered
/// 200 within `timeout`.
pub fn healthcheck(bind: std::net::SocketAddr, timeout: Duration) -> bool {
    use std::io::{Read, Write};
    let mut addr = bind;
    if addr.ip().is_unspecified() {
        addr.set_ip(match addr {
            std::net::SocketAddr::V4(_) => std::net::Ipv4Addr::LOCALHOST.into(),
            std::net::SocketAddr::V6(_) => std::net::Ipv6Addr::LOCALHOST.into(),
        });
    }
    let check = || -> std::io::Result<bool> {
        let mut stream = std::net::TcpStream::connect_timeout(&addr, timeout)?;
        stream.set_read_timeout(Some(timeout))?;
        stream.set_write_timeout(Some(timeout))?;
        stream.write_all(b"GET /healthz HTTP/1.0\r\nHost: localhost\r\n\r\n")?;
        let mut head = [0u8; 12];
        stream.read_exact(&mut head)?;
        Ok(head.starts_with(b"HTTP/1.") && &head[8..12] == b" 200")
    };
    check().unwrap_or(false)
}

/// Sets up logging: `RUST_LOG` if set, else `level`; text or JSON lines.
pub fn init_tracing(level: &str, format: LogFormat) -> Result<(), String> {
    use tracing_subscriber::EnvFilter;
    let filter = match std::env::var("RUST_LOG") {
        Ok(v) if !v.is_empty() => EnvFilter::try_new(&v).map_err(|e| format!("RUST_LOG={v:?}: {e}"))?,
        _ => EnvFilter::try_new(level).map_err(|e| format!("--log-level {level:?}: {e}"))?,
    };
    // Colours only on a terminal: log files and collectors get plain text.
    let ansi = std::io::IsTerminal::is_terminal(&std::io::stdout());
    let builder = tracing_subscriber::fmt().with_env_filter(filter).with_ansi(ansi);
    let result = match format {
        LogFormat::Text => builder.try_init(),
        LogFormat::Json => builder.json().try_init(),
    };
    result.map_err(|e| e.to_string())
}
