//! Identifies seeded records of units turned by an induction motor
//! (`tests/common/drive.rs`: the Table 1 unit and a Mark II, 2 to 3 turns,
//! the crank's speed varying with the motor's slip, a field record's
//! noise) three ways and prints each record's worst length error:
//!
//! - `encoder`: the crank encoder's reading (0.2 deg noise), the reference;
//! - `speed`: the crank angle from the motor's speed (0.2 % noise), the
//!   drive ratio from the beam angle's period, the zero at the switch (or
//!   at the first sample with `--no-switch`);
//! - `power`: the same from the motor's input power (2 % noise of its
//!   largest), the speed read from it through the motor's nameplate
//!   (`InductionMotor::speed_from_power`);
//! - `switch`: the crank angle at constant speed between switch marks, what
//!   field packages do.
//!
//! Run with `cargo run --release -p bpu-ssp-sweeps --example crank_sweep -- 50`
//! (add `--no-switch` to leave the switch out of the reconstruction).

#[path = "../tests/common/mod.rs"]
mod common;

use bpu_ssp_core::crank_angle::{from_motor_speed, from_switch};
use bpu_ssp_core::model::PumpingUnit;
use common::drive::{drive_record, drive_units};

fn worst(beam: &[f64], crank: &[f64], displacement: &[f64], unit: &PumpingUnit, seed: u64) -> f64 {
    common::drive::worst_error(beam, crank, displacement, unit, seed).unwrap_or(f64::INFINITY)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: u64 = args.iter().skip(1).find_map(|a| a.parse().ok()).unwrap_or(50);
    let use_switch = !args.iter().any(|a| a == "--no-switch");
    println!("record unit             turns  var%   N_true    N_est     N_se   N_switch N_switch_se  encoder%  speed%  power%  switch%");
    let mut worst_of = [0.0f64; 4];
    let mut over = [0usize; 4];
    let mut variations = Vec::new();
    for seed in 0..n {
        let which = (seed % 2) as usize;
        let rec = drive_record(which, 40_000 + seed);
        let d = rec.generate().expect("a record");
        let c = &d.cycle;
        let unit = rec.synthetic.unit;
        let switch = use_switch.then_some(d.switch_times_s.as_slice());
        let r = from_motor_speed(&d.time_s, &d.motor_speed_rpm, &c.beam_angle_deg, switch)
            .expect("reconstructed");
        let from_power: Vec<f64> = d
            .motor_power_w
            .iter()
            .map(|p| d.drive.motor.speed_from_power(*p).expect("within the slip line"))
            .collect();
        let rp = from_motor_speed(&d.time_s, &from_power, &c.beam_angle_deg, switch).expect("reconstructed");
        let baseline = from_switch(&d.time_s, &d.switch_times_s).expect("two switch marks");
        let e = [
            worst(
                &c.beam_angle_deg,
                &c.crank_angle_deg,
                &c.displacement_m,
                &unit,
                seed,
            ),
            worst(
                &c.beam_angle_deg,
                &r.crank_reading_deg,
                &c.displacement_m,
                &unit,
                seed,
            ),
            worst(
                &c.beam_angle_deg,
                &rp.crank_reading_deg,
                &c.displacement_m,
                &unit,
                seed,
            ),
            worst(&c.beam_angle_deg, &baseline, &c.displacement_m, &unit, seed),
        ];
        for j in 0..4 {
            worst_of[j] = worst_of[j].max(e[j]);
            over[j] += usize::from(e[j] > 1.5);
        }
        variations.push(d.speed_variation);
        println!(
            "{seed:>6} {:<16} {:>5.2} {:>5.1} {:>8.3} {:>8.3} {:>8.4} {:>8.3} {:>9.4} {:>9.3} {:>7.3} {:>7.3} {:>8.3}",
            drive_units()[which].0,
            rec.synthetic.turns,
            100.0 * d.speed_variation,
            d.drive.ratio,
            r.ratio.ratio,
            r.ratio.std_error.unwrap_or(f64::NAN),
            r.switch_ratio.map_or(f64::NAN, |b| b.ratio),
            r.switch_ratio.and_then(|b| b.std_error).unwrap_or(f64::NAN),
            e[0],
            e[1],
            e[2],
            e[3]
        );
    }
    let (lo, hi) = variations
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), v| (lo.min(*v), hi.max(*v)));
    println!(
        "{n} records, speed's amplitude {:.1} % to {:.1} %, {}",
        100.0 * lo,
        100.0 * hi,
        if use_switch {
            "zero at the switch"
        } else {
            "no switch"
        }
    );
    for (j, name) in ["encoder", "motor speed", "motor power", "switch, constant speed"]
        .iter()
        .enumerate()
    {
        println!(
            "{name:>24}: worst length error {:.3} %, {} of {n} records over 1.5 %",
            worst_of[j], over[j]
        );
    }
}
