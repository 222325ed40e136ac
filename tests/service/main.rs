//! The service end to end, as an integrator sees it: the real HTTP API on
//! 127.0.0.1 with a real client (and, for crashes and start-up failures,
//! the real binary). One test binary, so that the suite links once; the
//! tests that need PostgreSQL are the `postgres` binary's
//! (`tests/postgres/main.rs`), whose harness reports them ignored when no
//! server answers, and their files' `postgres` modules are compiled here
//! but run there.

mod common;

mod api;
mod auth;
mod callbacks;
mod changes;
mod crank_angle;
mod crash;
mod doc_links;
mod durable;
mod edge;
mod examples;
mod failures;
mod fleet;
mod formats;
mod healthcheck;
mod history;
mod job_torque;
mod kinematics;
mod layout;
mod load;
mod manual;
mod metrics;
mod openapi;
mod plot;
mod robustness;
mod simulate_drive;
mod simulate_load;
mod slow_clients;
mod stores;
mod tenants;
mod torque;
mod unit_library;
mod upgrades;
