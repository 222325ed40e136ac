//! The `bpu-ssp` binary: parses the flags, sets up logging and serves the
//! HTTP API until Ctrl-C or SIGTERM. Everything else is in the library.

use std::process::ExitCode;
use std::time::Duration;

use bpu_ssp::config::{Cli, Command, ServiceConfig};
use bpu_ssp::{http, observability, server};
use clap::Parser;
use tokio::net::TcpListener;

/// How long `bpu-ssp healthcheck` waits for `/healthz`: less than a
/// container runtime's usual check timeout, so that the line saying why is
/// printed before the runtime kills the check.
const HEALTHCHECK_TIMEOUT_SECS: u64 = 3;

#[tokio::main]
async fn main() -> ExitCode {
    let cli = Cli::parse();
    let args = cli.serve;
    match cli.command {
        Some(Command::Openapi) => {
            print!("{}", http::openapi::openapi_json());
            return ExitCode::SUCCESS;
        }
        Some(Command::Healthcheck) => {
            return match observability::healthcheck(args.bind, Duration::from_secs(HEALTHCHECK_TIMEOUT_SECS))
                .await
            {
                Ok(()) => ExitCode::SUCCESS,
                Err(why) => {
                    eprintln!("bpu-ssp healthcheck: {why}");
                    ExitCode::FAILURE
                }
            };
        }
        None => {}
    }
    if let Err(e) = observability::init_tracing(&args.log_level, args.log_format) {
        eprintln!("bpu-ssp: {e}");
        return ExitCode::from(2);
    }
    let config = ServiceConfig::from(&args);
    let opened = {
        let config = config.clone();
        tokio::task::spawn_blocking(move || {
            server::open_store(&config).and_then(|store| server::start(&config, store))
        })
        .await
        .unwrap_or_else(|e| Err(e.into()))
    };
    let state = match opened {
        Ok(s) => s,
        Err(e) => {
            // Also on stderr, plainly: this is what an operator must read
            // (a corrupt or unreadable data directory, most likely).
            tracing::error!(error = %e, "cannot start");
            eprintln!("bpu-ssp: cannot start: {e}");
            return ExitCode::FAILURE;
        }
    };
    let listener = match TcpListener::bind(args.bind).await {
        Ok(l) => l,
        Err(e) => {
            tracing::error!(bind = %args.bind, error = %e, "cannot listen");
            eprintln!("bpu-ssp: cannot listen on {}: {e}", args.bind);
            return ExitCode::FAILURE;
        }
    };
    let addr = listener.local_addr().map_or(args.bind, |a| a);
    tracing::info!(
        addr = %addr,
        store = state.runner().store().kind(),
        retention_s = config.retention.as_secs(),
        workers = config.workers,
        queue_capacity = config.queue_capacity,
        max_body_bytes = config.max_body_bytes,
        api_keys = config.api_keys.len(),
        cors_allow_origins = config.cors_allow_origins.len(),
        header_read_timeout_s = config.header_read_timeout.as_secs(),
        body_read_timeout_s = config.body_read_timeout.as_secs(),
        max_connections = config.max_connections,
        "bpu-ssp listening; API docs at /docs/"
    );
    match server::serve(listener, state, (&config).into(), server::shutdown_signal()).await {
        Ok(()) => {
            tracing::info!("stopped");
            ExitCode::SUCCESS
        }
        Err(e) => {
            tracing::error!(error = %e, "server failed");
            ExitCode::FAILURE
        }
    }
}
