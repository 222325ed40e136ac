//! The declarations property of `tests/suite/declarations.rs` over many more
//! cases: every combination of `unit_class`, `cycle.beam_angle_positive`,
//! `rotation`, `crank_angle_at_bdc_deg` (absent, true or false), stroke
//! flags, displacement and the load channels, on records of both lever classes with noise,
//! spikes, dropouts and short records. Prints how many cases ran and how
//! they ended; exits non-zero at the first case that breaks the property
//! (after shrinking it).
//!
//! Run with `cargo run --release -p bpu-ssp-sweeps --example
//! declarations_sweep` (2,000 cases, seed 23) or `... -- 10000 7` for
//! 10,000 cases of seed 7.

#[path = "../tests/common/mod.rs"]
mod common;

use common::declarations::{case, check, Ending};
use proptest::test_runner::{Config, RngAlgorithm, TestCaseError, TestRng, TestRunner};
use std::cell::RefCell;
use std::collections::BTreeMap;
use std::time::Instant;

fn main() {
    let args: Vec<u64> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let cases = args.first().copied().unwrap_or(2000) as u32;
    let seed = args.get(1).copied().unwrap_or(23);
    let mut bytes = [0u8; 32];
    bytes[..8].copy_from_slice(&seed.to_le_bytes());
    let mut runner = TestRunner::new_with_rng(
        Config {
            cases,
            failure_persistence: None,
            rng_algorithm: RngAlgorithm::ChaCha,
            ..Config::default()
        },
        TestRng::from_seed(RngAlgorithm::ChaCha, &bytes),
    );
    let tally: RefCell<BTreeMap<String, usize>> = RefCell::new(BTreeMap::new());
    let clock = Instant::now();
    let outcome = runner.run(&case(), |c| {
        let ending = check(&c).map_err(TestCaseError::fail)?;
        let key = match ending {
            Ending::Refused(_) => "refused by name".to_string(),
            Ending::Failed(e) => format!("typed error: {}", e.to_string().split(':').next().unwrap_or("")),
            Ending::Identified(r, torque) => format!(
                "identified, {}{}",
                r.quality.verdict.as_str(),
                match torque {
                    None => "",
                    Some(Ok(())) => ", torque analysed",
                    Some(Err(_)) => ", no torque (a typed reason)",
                }
            ),
        };
        *tally.borrow_mut().entry(key).or_default() += 1;
        Ok(())
    });
    let ran: usize = tally.borrow().values().sum();
    println!(
        "{ran} cases (seed {seed}) in {:.1} s, shrinking included:",
        clock.elapsed().as_secs_f64()
    );
    for (k, n) in tally.borrow().iter() {
        println!("  {n:>6}  {k}");
    }
    if let Err(e) = outcome {
        println!("property broken: {e}");
        std::process::exit(1);
    }
    println!("property held in every case");
}
