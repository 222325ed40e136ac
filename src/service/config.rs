//! Configuration: command-line flags, each also settable by an environment
//! variable (`BPU_SSP_*`), with defaults that work out of the box.

use std::net::SocketAddr;

use clap::builder::TypedValueParser;
use clap::{Parser, Subcommand, ValueEnum};

use super::auth::{ApiKey, ApiKeyParser};

/// Default body limit: 2 MiB holds 8192 samples of three arrays written
/// with full f64 precision (~25 bytes a number) with room to spare.
pub const DEFAULT_MAX_BODY_BYTES: usize = 2 * 1024 * 1024;
/// Default queue capacity.
pub const DEFAULT_QUEUE_CAPACITY: usize = 64;
/// Default number of finished jobs kept in memory.
pub const DEFAULT_JOB_RETENTION: usize = 1000;

/// Log line format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum LogFormat {
    /// Human-readable lines.
    Text,
    /// One JSON object per line, for log collectors.
    Json,
}

/// bpu-ssp: identifies the structural size parameters of a beam pumping
/// unit from one measured stroke cycle (Liu and Ye, CEPSO), as an HTTP
/// service. Interactive API docs at /docs.
#[derive(Debug, Clone, Parser)]
#[command(name = "bpu-ssp", version, about, long_about = None)]
pub struct Cli {
    /// What to do; without a command the service runs.
    #[command(subcommand)]
    pub command: Option<Command>,
    /// Service settings.
    #[command(flatten)]
    pub serve: ServeArgs,
}

/// Commands besides serving.
#[derive(Debug, Clone, Subcommand)]
pub enum Command {
    /// Print the OpenAPI document (JSON) and exit; regenerates
    /// openapi/openapi.json.
    Openapi,
    /// Exit 0 if the service at --bind answers GET /healthz with 200, else
    /// 1 (for container health checks, which then need no curl).
    Healthcheck,
}

/// Flags of the service.
#[derive(Debug, Clone, clap::Args)]
pub struct ServeArgs {
    /// Address and port to listen on.
    #[arg(long, env = "BPU_SSP_BIND", default_value = "127.0.0.1:8080")]
    pub bind: SocketAddr,
    /// Worker threads of the identification pool, which is also the most
    /// jobs that run at once [default: the number of CPU cores].
    #[arg(long, env = "BPU_SSP_WORKERS", value_parser = clap::value_parser!(u16).range(1..=1024))]
    pub workers: Option<u16>,
    /// Most jobs that may wait for a worker; beyond it POST /v1/jobs
    /// answers 503 with Retry-After.
    #[arg(long, env = "BPU_SSP_QUEUE_CAPACITY", default_value_t = DEFAULT_QUEUE_CAPACITY,
          value_parser = clap::value_parser!(u64).range(0..=100_000).map(|v| v as usize))]
    pub queue_capacity: usize,
    /// Largest accepted request body in bytes; larger ones get 413.
    #[arg(long, env = "BPU_SSP_MAX_BODY_BYTES", default_value_t = DEFAULT_MAX_BODY_BYTES,
          value_parser = clap::value_parser!(u64).range(1024..=1 << 30).map(|v| v as usize))]
    pub max_body_bytes: usize,
    /// Finished jobs kept in memory; older ones are forgotten (404).
    #[arg(long, env = "BPU_SSP_JOB_RETENTION", default_value_t = DEFAULT_JOB_RETENTION,
          value_parser = clap::value_parser!(u64).range(1..=1_000_000).map(|v| v as usize))]
    pub job_retention: usize,
    /// Log filter, e.g. `info` or `bpu_ssp=debug,tower_http=debug`;
    /// RUST_LOG, if set, takes precedence.
    #[arg(long, env = "BPU_SSP_LOG_LEVEL", default_value = "info")]
    pub log_level: String,
    /// Log format.
    #[arg(long, env = "BPU_SSP_LOG_FORMAT", value_enum, default_value_t = LogFormat::Text)]
    pub log_format: LogFormat,
    /// An API key that every /v1 route then requires as `Authorization:
    /// Bearer <key>`; repeat the flag for several keys. The environment
    /// variable takes a comma-separated list (the flag, if given, replaces
    /// it). At least 16 visible ASCII characters, no commas. Without any
    /// key the API is open: configure keys in production.
    #[arg(long = "api-key", value_name = "KEY", env = "BPU_SSP_API_KEYS", hide_env_values = true,
          value_delimiter = ',', value_parser = ApiKeyParser)]
    pub api_keys: Vec<ApiKey>,
}

/// What the service itself needs (tests build it directly).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServiceConfig {
    /// Pool threads and most concurrent jobs.
    pub workers: usize,
    /// Most waiting jobs.
    pub queue_capacity: usize,
    /// Body limit (bytes).
    pub max_body_bytes: usize,
    /// Finished jobs kept.
    pub job_retention: usize,
    /// Keys that `/v1` routes require; none: open (their `Debug` is
    /// redacted).
    pub api_keys: Vec<ApiKey>,
}

impl Default for ServiceConfig {
    fn default() -> Self {
        ServiceConfig {
            workers: default_workers(),
            queue_capacity: DEFAULT_QUEUE_CAPACITY,
            max_body_bytes: DEFAULT_MAX_BODY_BYTES,
            job_retention: DEFAULT_JOB_RETENTION,
            api_keys: Vec::new(),
        }
    }
}

/// The number of CPU cores (1 if unknown).
pub fn default_workers() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

impl From<&ServeArgs> for ServiceConfig {
    fn from(a: &ServeArgs) -> Self {
        ServiceConfig {
            workers: a.workers.map_or_else(default_workers, usize::from),
            queue_capacity: a.queue_capacity,
            max_body_bytes: a.max_body_bytes,
            job_retention: a.job_retention,
            api_keys: a.api_keys.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_flags_are_consistent_and_default_to_localhost_8080() {
        use clap::CommandFactory;
        Cli::command().debug_assert();
        let cli = Cli::try_parse_from(["bpu-ssp"]).unwrap();
        assert_eq!(cli.serve.bind.to_string(), "127.0.0.1:8080");
        let c = ServiceConfig::from(&cli.serve);
        assert_eq!(c.queue_capacity, DEFAULT_QUEUE_CAPACITY);
        assert!(c.workers >= 1);
        assert!(Cli::try_parse_from(["bpu-ssp", "--workers", "0"]).is_err());
        let cli = Cli::try_parse_from(["bpu-ssp", "openapi"]).unwrap();
        assert!(matches!(cli.command, Some(Command::Openapi)));
        let cli = Cli::try_parse_from(["bpu-ssp", "--bind", "0.0.0.0:9000", "healthcheck"]).unwrap();
        assert!(matches!(cli.command, Some(Command::Healthcheck)));
        assert_eq!(cli.serve.bind.port(), 9000);
    }

    #[test]
    fn api_keys_repeat_split_on_commas_and_never_show_in_debug_or_errors() {
        let (a, b, c) = (
            "key-aaaaaaaaaaaaaaaa",
            "key-bbbbbbbbbbbbbbbb",
            "key-cccccccccccccccc",
        );
        let cli = Cli::try_parse_from(["bpu-ssp", "--api-key", a, "--api-key", &format!("{b},{c}")]).unwrap();
        let config = ServiceConfig::from(&cli.serve);
        assert_eq!(config.api_keys.len(), 3);
        let shown = format!("{cli:?} {config:?}");
        for key in [a, b, c] {
            assert!(!shown.contains(key), "{shown}");
        }
        assert!(ServiceConfig::default().api_keys.is_empty(), "open by default");
        let secret = "tooshort-secret";
        let e = Cli::try_parse_from(["bpu-ssp", "--api-key", secret]).unwrap_err();
        let message = e.to_string();
        assert!(message.contains("at least 16 characters"), "{message}");
        assert!(!message.contains(secret), "{message}");
    }
}
