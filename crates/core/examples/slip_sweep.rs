//! The crank angle from motor power when the nameplate's rated slip is
//! off by a factor: on seeded records of `tests/common/drive.rs`, the
//! worst length error with the nameplate taken as it is, and with its slip
//! scaled to fit the beam angle (`crank_angle::fit_slip_scale`).
//!
//! Run with `cargo run --release -p bpu-ssp-sweeps --example slip_sweep -- 20 1.2`
//! (records, the nameplate's slip over the true one).

#[path = "../tests/common/mod.rs"]
mod common;

use bpu_ssp_core::crank_angle::fit_slip_scale;
use bpu_ssp_core::identify::IdentifyConfig;
use common::drive::{drive_record, drive_units};
use common::errors_percent;

fn main() {
    let args: Vec<f64> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let n = args.first().copied().unwrap_or(20.0) as u64;
    let factor = args.get(1).copied().unwrap_or(1.2);
    println!("record unit             var%  scale_true scale_fit  as_is%  fitted%");
    let (mut worst_as_is, mut worst_fitted) = (0.0f64, 0.0f64);
    for seed in 0..n {
        let which = (seed % 2) as usize;
        let r = drive_record(which, 40_000 + seed);
        let d = r.generate().expect("a record");
        let mut nameplate = d.drive.motor;
        nameplate.rated_rpm = nameplate.synchronous_rpm * (1.0 - factor * nameplate.rated_slip());
        let record = common::drive::power_record(&r, &d, nameplate);
        let config = IdentifyConfig::default().with_seed(seed);
        let worst = |id: &bpu_ssp_core::identify::Identification| {
            errors_percent(id, &r.synthetic.unit)
                .iter()
                .map(|(_, e)| *e)
                .fold(0.0, f64::max)
        };
        let as_is = worst(&record.misfit(1.0, &config).expect("identified").2);
        let fit = fit_slip_scale(&record, &config).expect("fitted");
        let fitted = worst(&fit.identification);
        worst_as_is = worst_as_is.max(as_is);
        worst_fitted = worst_fitted.max(fitted);
        println!(
            "{seed:>6} {:<16} {:>5.1} {:>10.3} {:>9.3} {:>7.3} {:>8.3}",
            drive_units()[which].0,
            100.0 * d.speed_variation,
            1.0 / factor,
            fit.slip_scale,
            as_is,
            fitted
        );
    }
    println!("{n} records, nameplate slip x{factor}: worst {worst_as_is:.3} % as it is, {worst_fitted:.3} % with the slip fitted");
}
