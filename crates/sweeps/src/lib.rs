//! The numeric core's sweeps and profiles, as examples of this package:
//! the programs that print, record by record, the figures the documents
//! quote (`cargo run --release -p bpu-ssp-sweeps --example NAME`). Their
//! sources sit in `crates/core/examples/`, beside the core's tests, whose
//! helpers they share. A package of their own so that the workspace's
//! `cargo test`, which builds every example of the packages it tests,
//! leaves them out; `.ci/run` lints them with the rest.
