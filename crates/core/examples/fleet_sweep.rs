//! Calibration of the 95 % intervals over a mixed fleet: identifies N
//! seeded records of Class I and Class III units (random sensor zero,
//! rotation, tilt convention and start; 0.9 to 10 turns of 90 to 5,000
//! samples; two speed harmonics; quantised sensors, realistic noise, a
//! dropout and spikes; see `tests/common/fleet.rs`) and prints how often
//! each length's interval holds the truth, overall, per class, per record
//! length, per samples per turn, per imperfection and per unit, then the
//! worst errors and the failures.
//!
//! Run with `cargo run --release -p bpu-ssp-sweeps --example fleet_sweep`
//! (300 records) or `cargo run --release -p bpu-ssp-sweeps --example
//! fleet_sweep -- 1000`; add `--verbose` to list every record, or give
//! `--record I` to see record I's settings and identification in full.

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::Instant;

use common::fleet::{identify, record, report, sweep, NAMES, RECORDS};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if let Some(i) = args.iter().position(|a| a == "--record") {
        let index = args.get(i + 1).and_then(|a| a.parse().ok()).expect("--record I");
        let rec = record(index);
        println!("{rec:#?}");
        match identify(&rec) {
            Ok(r) => {
                println!(
                    "truth {:?} L_A {}",
                    rec.unit.unit.linkage, rec.unit.unit.front_arm
                );
                println!("found {r:#?}");
            }
            Err(e) => println!("not identified: {e}"),
        }
        return;
    }
    let n = args
        .iter()
        .find_map(|a| a.parse::<usize>().ok())
        .unwrap_or(RECORDS);
    let verbose = args.iter().any(|a| a == "--verbose");
    let clock = Instant::now();
    let outcomes = sweep(n);
    let elapsed = clock.elapsed().as_secs_f64();
    if verbose {
        println!(
            "record unit             class  turns samples kept  speed  dropout spikes verdict       z: {}",
            NAMES.join("     ")
        );
        for o in &outcomes {
            let s = &o.record.synthetic;
            let z: Vec<String> = (0..5)
                .map(|j| o.z(j).map_or("   -  ".into(), |z| format!("{z:+6.2}")))
                .collect();
            println!(
                "{:>6} {:<16} {:>5} {:>6.2} {:>7} {:>5} {:>5.1}% {:>7.2} {:>6} {:<12}  {}",
                o.record.index,
                o.record.unit.name,
                o.class().as_str(),
                s.turns,
                s.samples,
                o.samples,
                100.0 * (s.speed_variation + s.imperfections.second_harmonic),
                s.imperfections.dropout.map_or(0.0, |d| d.1),
                s.spikes.count,
                o.found.as_ref().map_or("error", |f| f.verdict.as_str()),
                z.join(" ")
            );
        }
    }
    print!("{}", report(&outcomes));
    println!(
        "{n} records in {elapsed:.1} s on {} threads ({:.0} ms per record per thread)",
        rayon::current_num_threads(),
        1e3 * elapsed * rayon::current_num_threads() as f64 / n.max(1) as f64
    );
}
