//! The core's integration tests, in one binary so that the test harness
//! runs them side by side on every core: as separate binaries they ran one
//! after another, and each long test left the other cores idle. Each
//! module is one subject; `cargo test --release -p bpu-ssp-core --test
//! suite MODULE::` runs one (`crank_coverage::`, say).

#[path = "../common/mod.rs"]
mod common;

mod accuracy;
mod api11e;
mod changes;
mod crank_angle;
mod crank_coverage;
mod declarations;
mod drive;
mod fleet_coverage;
mod implied_torque;
mod lever_classes;
mod load_verdicts;
mod procedure;
mod record_torque;
mod torque_cards;
