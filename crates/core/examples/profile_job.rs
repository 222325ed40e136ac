//! One job of each of the four kinds of record the field preset serves, at
//! 511 samples with field noise (beam 0.05 deg, crank 0.2 deg, displacement
//! 5 mm) and the class, the tilt's sign, the crank zero and the rotation
//! all unknown: Class I (the paper's Table 1 unit) and Class III (a Mark II
//! M-912D-365-168 on its longest crank hole), each with and without
//! displacement. Prints each identification's wall time (median of the
//! runs) and its global-stage work, for a profiler to run under (one
//! kind, one run: `valgrind --tool=callgrind target/release/examples/profile_job class-iii 1`).
//!
//! Run with `cargo run --release -p bpu-ssp-sweeps --example profile_job -- [KIND] [RUNS] [SAMPLES]`,
//! KIND one of `class-i-displacement`, `class-i`, `class-iii-displacement`,
//! `class-iii`, or `all` (the default); RUNS 11 by default; SAMPLES over
//! the one turn, 511 by default (`benches/kinds.rs` also times 4,096).

#[path = "../tests/common/mod.rs"]
mod common;

use bpu_ssp_core::identify::{identify_quietly, IdentifyConfig, Measurements};
use bpu_ssp_core::model::{CrankFrame, LeverClass, PumpingUnit, Rotation, TiltConvention};
use bpu_ssp_core::synthetic::{Noise, Synthetic};
use std::time::Instant;

const KINDS: [(&str, LeverClass, bool); 4] = [
    ("class-i-displacement", LeverClass::I, true),
    ("class-i", LeverClass::I, false),
    ("class-iii-displacement", LeverClass::III, true),
    ("class-iii", LeverClass::III, false),
];

fn record(class: LeverClass, displacement: bool, samples: usize) -> Measurements {
    let unit: PumpingUnit = match class {
        LeverClass::I => PumpingUnit::TABLE1,
        LeverClass::III => common::MARK_II.unit(0),
    };
    let s = Synthetic {
        class,
        tilt: TiltConvention::HorseheadUp,
        frame: CrankFrame::new(40.0, Rotation::Clockwise),
        noise: Noise::REALISTIC,
        seed: 1,
        samples,
        ..Synthetic::of(unit)
    };
    let c = s.generate().expect("the record's settings are valid");
    Measurements::new(
        c.beam_angle_deg,
        c.crank_angle_deg,
        displacement.then_some(c.displacement_m),
        None,
        unit.linkage.crank_radius,
    )
    .expect("a valid record")
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let kind = args.first().map_or("all", String::as_str);
    let runs: usize = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(11);
    let samples: usize = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(511);
    for (name, class, displacement) in KINDS {
        if kind != "all" && kind != name {
            continue;
        }
        let m = record(class, displacement, samples);
        let mut times = Vec::with_capacity(runs);
        let mut last = None;
        for run in 0..runs {
            let clock = Instant::now();
            let r = identify_quietly(&m, &IdentifyConfig::default().with_seed(run as u64 + 1));
            times.push(clock.elapsed().as_secs_f64() * 1e3);
            last = Some(r);
        }
        times.sort_by(f64::total_cmp);
        match last {
            Some(Ok(r)) => println!(
                "{name:<24} median {:>7.2} ms over {runs} runs; last run: {} restarts, {} iterations, {} \
                 evaluations, verdict {}",
                times[runs / 2],
                r.restarts,
                r.iterations,
                r.evaluations,
                r.quality.verdict.as_str()
            ),
            Some(Err(e)) => println!("{name:<24} failed: {e}"),
            None => {}
        }
    }
}
