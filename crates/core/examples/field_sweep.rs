//! Identifies N seeded field-like records (five units, random sensor zero
//! and rotation, 1 to 3 turns, speed variation, realistic noise and five
//! beam-angle spikes) with the field preset and prints how many came out
//! wrong, the worst length error, and the time per record.
//!
//! Run with `cargo run --release -p bpu-ssp-sweeps --example field_sweep -- 300`.

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::Instant;

use bpu_ssp_core::identify::{identify_quietly, IdentifyConfig};
use common::{errors_percent, field_record, units};

fn main() {
    let n: u64 = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(100);
    let units = units();
    let (mut wrong_rotation, mut over_limit, mut worst) = (0, 0, 0.0f64);
    let mut times = Vec::new();
    for seed in 0..n {
        let unit = units[seed as usize % units.len()];
        let (s, c) = field_record(unit, 20_000 + seed, true);
        let data = c.measurements(false).expect("a valid record");
        let clock = Instant::now();
        let r = identify_quietly(&data, &IdentifyConfig::default().with_seed(seed)).expect("identified");
        times.push(clock.elapsed().as_secs_f64() * 1e3);
        let e = errors_percent(&r, &unit)
            .iter()
            .map(|(_, e)| *e)
            .fold(0.0, f64::max);
        worst = worst.max(e);
        wrong_rotation += usize::from(r.frame.rotation != s.frame.rotation);
        over_limit += usize::from(e > 1.5);
    }
    times.sort_by(f64::total_cmp);
    let at = |q: f64| times[((times.len() - 1) as f64 * q) as usize];
    println!("{n} records: wrong rotation {wrong_rotation}, a length over 1.5 % off {over_limit}, worst {worst:.3} %");
    println!(
        "time per record: median {:.1} ms, 90th percentile {:.1} ms, max {:.1} ms",
        at(0.5),
        at(0.9),
        at(1.0)
    );
}
