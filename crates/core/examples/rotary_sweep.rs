//! The counterbalance from motor power with the rotary inertia's term over
//! many drive-simulated records (`tests/common/drive.rs`: the Table 1 unit
//! and a Mark II turned by an induction motor on its slip line, the
//! crank's speed varying 3 % to 15 % within the turn, the encoder's angle
//! with 0.2 deg of noise, 2 % power noise, 200 N load noise, J and the
//! efficiency not declared): how often M's 95 % interval holds the true
//! moment, the worst error, and the energy identity.
//!
//! Run with `cargo run --release -p bpu-ssp-sweeps --example rotary_sweep -- 120`.
//! With `--stiff`, stiff motors' records instead (`common::drive::stiff_record`:
//! rated slip 0.5 % to 1.5 %, the crank's speed varying by less than 1 %),
//! where J is taken from its prior range and the range's uncertainty carried.

#[path = "../tests/common/mod.rs"]
mod common;

use common::drive::{drive_outcome, drive_outcome_of, stiff_record};

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(120);
    let stiff = std::env::args().any(|a| a == "--stiff");
    let (mut count, mut held, mut balanced) = (0, 0, 0);
    let (mut worst, mut worst_energy, mut lo, mut hi) = (0.0_f64, 0.0_f64, f64::INFINITY, 0.0_f64);
    let mut worst_without = 0.0_f64;
    let mut z2 = 0.0;
    let mut seed = 70_000u64;
    println!("seed   unit     var%   M err%  held  energy   J fitted (true)  M err% without the term");
    while count < n {
        seed += 1;
        let which = (seed % 2) as usize;
        let outcome = if stiff {
            let (rec, curve) = stiff_record(which, seed);
            drive_outcome_of(&rec, &curve, seed, 0.0..=0.01)
        } else {
            drive_outcome(which, seed)
        };
        let Some(o) = outcome else {
            continue;
        };
        count += 1;
        held += o.holds as usize;
        balanced += (o.energy_misfit < 0.005) as usize;
        worst = worst.max(o.moment_error.abs());
        worst_without = worst_without.max(o.moment_error_without.abs());
        worst_energy = worst_energy.max(o.energy_misfit);
        lo = lo.min(o.speed_variation);
        hi = hi.max(o.speed_variation);
        z2 += (o.moment_error / o.relative_std_error).powi(2);
        println!(
            "{seed} {} {:6.2} {:+8.3} {:5} {:.2e} {:8.0} +- {:6.0} ({:.0}) {:+8.3}",
            if which == 0 { "Table 1 " } else { "Mark II " },
            100.0 * o.speed_variation,
            100.0 * o.moment_error,
            o.holds,
            o.energy_misfit,
            o.inertia.0,
            o.inertia.1,
            o.inertia.2,
            100.0 * o.moment_error_without
        );
    }
    println!(
        "{count} records (speed varying {:.1} to {:.1} %): M's 95 % interval held the truth in {held} ({:.3}); \
         rms of error over standard error {:.2}; worst M error {:.3} %; energy identity within 0.5 % on {balanced} \
         (worst {:.2e}); without the rotary term at an efficiency of 0.85, worst M error {:.3} %",
        100.0 * lo,
        100.0 * hi,
        held as f64 / count as f64,
        (z2 / count as f64).sqrt(),
        100.0 * worst,
        worst_energy,
        100.0 * worst_without
    );
}
