//! Observability: metrics ([`metrics`]), logging set-up ([`init_tracing`])
//! and the health check the container runs ([`healthcheck`]).

pub mod metrics;

use std::net::SocketAddr;
use std::time::Duration;

/// Log line format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LogFormat {
    /// Human-readable lines.
    Text,
    /// One JSON object per line, for log collectors.
    Json,
}

/// Why logging could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum TracingError {
    /// A log filter does not parse; `origin` says where it came from.
    #[error("{origin}{value:?}: {source}")]
    Filter {
        /// `RUST_LOG=` or `--log-level `.
        origin: &'static str,
        /// The filter as given.
        value: String,
        /// What is wrong with it.
        source: <tracing_subscriber::filter::Targets as std::str::FromStr>::Err,
    },
    /// A global subscriber is set already.
    #[error("cannot set up logging: {0}")]
    Install(#[from] tracing_subscriber::util::TryInitError),
}

/// Why `GET /healthz` did not say the service is healthy, in one line for
/// the operator (the container's health log keeps it).
#[derive(Debug, thiserror::Error)]
pub enum HealthError {
    /// No HTTP client could be made.
    #[error("cannot set up an HTTP client: {0}")]
    Client(#[source] reqwest::Error),
    /// The service answered, but not 200.
    #[error("GET {url} answered {status}")]
    Status {
        /// What was asked.
        url: String,
        /// What it answered.
        status: reqwest::StatusCode,
    },
    /// No answer in time.
    #[error("GET {url} had no answer within {} s", .timeout.as_secs_f64())]
    Timeout {
        /// What was asked.
        url: String,
        /// How long it waited.
        timeout: Duration,
        /// The client's error.
        source: reqwest::Error,
    },
    /// Nothing listens there.
    #[error("cannot connect to {addr}: {}", root_cause(.source))]
    Connect {
        /// Where it tried.
        addr: SocketAddr,
        /// The client's error.
        source: reqwest::Error,
    },
    /// Anything else that failed the request.
    #[error("GET {url} failed: {}", root_cause(.source))]
    Failed {
        /// What was asked.
        url: String,
        /// The client's error.
        source: reqwest::Error,
    },
}

/// Sets up logging: `RUST_LOG` if set, else `level`; text or JSON lines.
///
/// A filter is a default level and `target=level` pairs, comma-separated
/// (`info`, `warn,bpu_ssp=debug`); a target matches its module paths by
/// prefix.
pub fn init_tracing(level: &str, format: LogFormat) -> Result<(), TracingError> {
    use tracing_subscriber::layer::SubscriberExt;
    use tracing_subscriber::util::SubscriberInitExt;
    use tracing_subscriber::Layer;

    let filter = match std::env::var("RUST_LOG") {
        Ok(v) if !v.is_empty() => log_filter("RUST_LOG=", &v)?,
        _ => log_filter("--log-level ", level)?,
    };
    // Colours only on a terminal: log files and collectors get plain text.
    let ansi = std::io::IsTerminal::is_terminal(&std::io::stdout());
    let lines = tracing_subscriber::fmt::layer().with_ansi(ansi);
    let lines = match format {
        LogFormat::Text => lines.with_filter(filter).boxed(),
        LogFormat::Json => lines.json().with_filter(filter).boxed(),
    };
    Ok(tracing_subscriber::registry().with(lines).try_init()?)
}

/// Parses a log filter; an error names where it came from (`source`).
fn log_filter(
    origin: &'static str,
    value: &str,
) -> Result<tracing_subscriber::filter::Targets, TracingError> {
    value.parse().map_err(|source| TracingError::Filter {
        origin,
        value: value.to_string(),
        source,
    })
}

/// The address to reach a service listening on `bind`: an unspecified
/// address (0.0.0.0, ::) means this host.
pub fn local_address(bind: SocketAddr) -> SocketAddr {
    let mut addr = bind;
    if addr.ip().is_unspecified() {
        addr.set_ip(match addr {
            SocketAddr::V4(_) => std::net::Ipv4Addr::LOCALHOST.into(),
            SocketAddr::V6(_) => std::net::Ipv6Addr::LOCALHOST.into(),
        });
    }
    addr
}

/// Whether the service listening on `bind` answers `GET /healthz` with 200
/// within `timeout`; if not, why, in one line for the operator (the
/// container's health log keeps it): nothing listens, the status it
/// answered, or no answer in time.
pub async fn healthcheck(bind: SocketAddr, timeout: Duration) -> Result<(), HealthError> {
    let addr = local_address(bind);
    let url = format!("http://{addr}/healthz");
    let client = reqwest::Client::builder()
        .timeout(timeout)
        .build()
        .map_err(HealthError::Client)?;
    match client.get(&url).send().await {
        Ok(r) if r.status() == reqwest::StatusCode::OK => Ok(()),
        Ok(r) => Err(HealthError::Status {
            url,
            status: r.status(),
        }),
        Err(source) if source.is_timeout() => Err(HealthError::Timeout { url, timeout, source }),
        Err(source) if source.is_connect() => Err(HealthError::Connect { addr, source }),
        Err(source) => Err(HealthError::Failed { url, source }),
    }
}

/// The innermost error of a chain: for a refused connection, the
/// operating system's "Connection refused" rather than reqwest's "error
/// sending request".
fn root_cause(e: &(dyn std::error::Error + 'static)) -> String {
    let mut inner = e;
    while let Some(next) = inner.source() {
        inner = next;
    }
    inner.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;
    use tracing::Level;

    #[test]
    fn a_log_filter_sets_a_default_level_and_levels_per_target() {
        let f = log_filter("--log-level ", "warn,bpu_ssp=debug").unwrap();
        assert!(f.would_enable("bpu_ssp::http", &Level::DEBUG));
        assert!(!f.would_enable("tower_http::trace", &Level::INFO));
        assert!(f.would_enable("tower_http::trace", &Level::WARN));
    }

    #[test]
    fn a_log_filter_with_an_unknown_level_is_refused_naming_its_source() {
        let e = log_filter("RUST_LOG=", "bpu_ssp=loud").unwrap_err().to_string();
        assert!(e.starts_with("RUST_LOG=\"bpu_ssp=loud\""), "{e}");
    }
}
