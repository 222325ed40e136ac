//! The crank-reading stage of a job without a crank angle
//! (`bpu_ssp_core::crank_reading`) on seeded drive records
//! (`tests/common/drive.rs`: the Table 1 unit and a Mark II, 2 to 3 turns,
//! a field record's noise), by method:
//!
//! - `speed`: the motor's speed, N from the beam angle, the zero at the
//!   switch;
//! - `power`: the motor's power through its true nameplate, with the
//!   switch;
//! - `fitted`: the same with the nameplate's slip fitted
//!   (`crank_angle::fit_slip_scale`, about twelve identifications);
//! - `switch`: constant speed between the switch's firings;
//! - `time`: constant speed over the record, at the beam angle's period;
//! - `load` (only with `--only load`, as it costs seconds a record): the
//!   load, the displacement and the switch, the counterbalance's offset
//!   declared as simulated (0 deg for Class I, 180 deg for the Mark II),
//!   the lengths' covariance the joint fit's
//!   (`crank_reading::add_joint_uncertainty`); it prints the stage's wall
//!   time, and that of the joint fit and of its Cramer-Rao bounds
//!   (`LoadFit::bounds`) run again alone.
//!
//! For each record and method it prints the worst length error (%) of L,
//! P, H and L_B, and the largest error in standard errors without and with
//! the drive ratio's share (`crank_reading::add_ratio_uncertainty`), or
//! for `load` the joint fit's covariance.
//!
//! `cargo run --release -p bpu-ssp-sweeps --example crank_methods -- 10`
//! sweeps 10 records; `-- 1 --only speed` runs one method on one record
//! (for `valgrind --tool=callgrind`); `-- --csv SEED` prints record SEED
//! as a controller without a crank sensor exports it (time, beam angle,
//! displacement, motor speed, a 0/1 crank switch column marking the
//! sample nearest each firing), rounded as a historian would: the file
//! `examples/no-crank-sensor.csv` of docs/api.md is `-- --csv 40000`.

#[path = "../tests/common/mod.rs"]
mod common;

use bpu_ssp_core::crank_angle::fit_slip_scale;
use bpu_ssp_core::crank_reading::{self, CrankChannels};
use bpu_ssp_core::identify::{identify_quietly, Identification, IdentifyConfig, Measurements};
use bpu_ssp_core::model::PumpingUnit;
use bpu_ssp_core::sensorless::crb::SensorNoise;
use bpu_ssp_core::sensorless::load::{from_load, LoadSettings};
use bpu_ssp_core::sensorless::Record;
use common::drive::{drive_record, drive_units, power_record};

/// The worst relative error (%) and the worst error in standard errors of
/// L, P, H and L_B.
fn worst(id: &Identification, unit: &PumpingUnit) -> (f64, f64) {
    let (t, f) = (unit.linkage.to_vector(), id.linkage.to_vector());
    let se = id.uncertainty.map(|u| u.lengths).unwrap_or([f64::NAN; 5]);
    (1..5).fold((0.0f64, 0.0f64), |(p, z), j| {
        let e = (f[j] - t[j]).abs();
        (p.max(100.0 * e / t[j]), z.max(e / se[j]))
    })
}

/// Prints record `seed` as CSV (see the module's documentation).
fn print_csv(seed: u64) {
    let r = drive_record((seed % 2) as usize, seed);
    let d = r.generate().expect("a record");
    let last = d.time_s[d.time_s.len() - 1];
    let marked: Vec<usize> = d
        .switch_times_s
        .iter()
        .filter(|t| (0.0..=last).contains(*t))
        .map(|t| {
            (0..d.time_s.len())
                .min_by(|a, b| (d.time_s[*a] - t).abs().total_cmp(&(d.time_s[*b] - t).abs()))
                .expect("samples")
        })
        .collect();
    println!("time_s,beam_angle_deg,displacement_m,motor_speed_rpm,crank_switch");
    for i in 0..d.time_s.len() {
        println!(
            "{:.3},{:.3},{:.4},{:.1},{}",
            d.time_s[i],
            d.cycle.beam_angle_deg[i],
            d.cycle.displacement_m[i],
            d.motor_speed_rpm[i],
            u8::from(marked.contains(&i))
        );
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(seed) = args
        .iter()
        .position(|a| a == "--csv")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok())
    {
        print_csv(seed);
        return;
    }
    let n: u64 = args.iter().skip(1).find_map(|a| a.parse().ok()).unwrap_or(10);
    let only = args
        .iter()
        .position(|a| a == "--only")
        .and_then(|i| args.get(i + 1).cloned());
    let methods: &[&str] = if only.as_deref() == Some("load") {
        &["load"]
    } else {
        &["speed", "power", "fitted", "switch", "time"]
    };
    println!("record unit             method   worst%   z_without  z_with   N         N_se");
    let mut summary = vec![(0.0f64, 0.0f64, 0.0f64); methods.len()];
    for seed in 0..n {
        let which = (seed % 2) as usize;
        let r = drive_record(which, 40_000 + seed);
        let d = r.generate().expect("a record");
        let (name, unit, _) = drive_units()[which];
        let config = IdentifyConfig::default().with_seed(40_000 + seed);
        for (k, method) in methods.iter().enumerate() {
            if only.as_deref().is_some_and(|o| o != *method) {
                continue;
            }
            let c = CrankChannels {
                beam_angle_deg: &d.cycle.beam_angle_deg,
                time_s: &d.time_s,
                motor_speed_rpm: (*method == "speed").then_some(&d.motor_speed_rpm[..]),
                motor_power_w: (*method == "power").then_some(&d.motor_power_w[..]),
                switch_times_s: (*method != "time").then_some(&d.switch_times_s[..]),
                motor: (*method == "power").then_some(d.drive.motor),
                drive_ratio: None,
                ..CrankChannels::default()
            };
            if *method == "load" {
                let offset = if which == 0 { 0.0 } else { 180.0 };
                let c = CrankChannels {
                    switch_times_s: Some(&d.switch_times_s[..]),
                    polished_rod_load_n: Some(&d.polished_rod_load_n[..]),
                    displacement_m: Some(&d.cycle.displacement_m[..]),
                    crank_radius_m: unit.linkage.crank_radius,
                    counterbalance_offset_deg: Some(offset),
                    ..c
                };
                let clock = std::time::Instant::now();
                let (found, reading) = crank_reading::find(&c).expect("a reading");
                let stage_s = clock.elapsed().as_secs_f64();
                let m = Measurements::new(
                    d.cycle.beam_angle_deg.clone(),
                    reading,
                    Some(d.cycle.displacement_m.clone()),
                    None,
                    unit.linkage.crank_radius,
                )
                .expect("measurements");
                let mut id = identify_quietly(&m, &config).expect("an identification");
                let (_, z0) = worst(&id, &unit);
                if let Some(load) = &found.load {
                    crank_reading::add_joint_uncertainty(&mut id, load);
                }
                let (p, z) = worst(&id, &unit);
                let half = crank_reading::relative_half_widths(&id).unwrap_or([f64::NAN; 4]);
                let rec = Record {
                    time_s: c.time_s,
                    beam_angle_deg: c.beam_angle_deg,
                    displacement_m: c.displacement_m,
                    polished_rod_load_n: c.polished_rod_load_n,
                    switch_times_s: c.switch_times_s,
                    crank_radius_m: c.crank_radius_m,
                };
                let settings = LoadSettings {
                    counterbalance_offset_deg: Some(offset),
                    ..LoadSettings::default()
                };
                let clock = std::time::Instant::now();
                let fit = from_load(&rec, &settings).expect("a fit");
                let fit_s = clock.elapsed().as_secs_f64();
                let clock = std::time::Instant::now();
                let bounds = fit.bounds(&SensorNoise::default()).map_or(0, |b| b.len());
                let bounds_s = clock.elapsed().as_secs_f64();
                println!(
                    "{:>6} {name:<17} {:<7} {p:>7.3} {z0:>10.2} {z:>7.2}   half-widths {:?} %, stage {stage_s:.2} s, \
                     fit {fit_s:.2} s, {bounds} bounds {bounds_s:.3} s",
                    40_000 + seed,
                    found.method.as_str(),
                    half.map(|h| (1000.0 * h).round() / 10.0),
                );
                summary[k] = (summary[k].0.max(p), summary[k].1.max(z0), summary[k].2.max(z));
                continue;
            }
            let (id, ratio) = if *method == "fitted" {
                let fit = fit_slip_scale(&power_record(&r, &d, d.drive.motor), &config).expect("a fit");
                (fit.identification, fit.reconstruction.ratio)
            } else {
                let (found, reading) = crank_reading::find(&c).expect("a reading");
                let m = Measurements::new(
                    d.cycle.beam_angle_deg.clone(),
                    reading,
                    Some(d.cycle.displacement_m.clone()),
                    None,
                    unit.linkage.crank_radius,
                )
                .expect("measurements");
                let mut id = identify_quietly(&m, &config).expect("an identification");
                let (_, z0) = worst(&id, &unit);
                if let Some(shift) = crank_reading::ratio_sensitivity(&c, &found, &id) {
                    crank_reading::add_ratio_uncertainty(&mut id, &shift);
                }
                let (p, z) = worst(&id, &unit);
                let se = found.drive_ratio.and_then(|r| r.std_error);
                println!(
                    "{:>6} {name:<17} {method:<7} {p:>7.3} {z0:>10.2} {z:>7.2}   {:<9} {}",
                    40_000 + seed,
                    found
                        .drive_ratio
                        .map_or("-".into(), |r| format!("{:.5}", r.ratio)),
                    se.map_or("-".into(), |s| format!("{s:.4}"))
                );
                summary[k] = (summary[k].0.max(p), summary[k].1.max(z0), summary[k].2.max(z));
                continue;
            };
            let (p, z) = worst(&id, &unit);
            println!(
                "{:>6} {name:<17} {method:<7} {p:>7.3} {:>10} {z:>7.2}   {:<9} {}",
                40_000 + seed,
                "-",
                format!("{:.5}", ratio.ratio),
                ratio.std_error.map_or("-".into(), |s| format!("{s:.4}"))
            );
            summary[k] = (summary[k].0.max(p), summary[k].1.max(z), summary[k].2.max(z));
        }
    }
    for (method, (p, z0, z)) in methods.iter().zip(summary) {
        let share = if *method == "load" {
            "the joint covariance"
        } else {
            "the ratio's share"
        };
        println!("worst {method:<7} {p:>7.3} % ; in standard errors {z0:.2} without {share}, {z:.2} with");
    }
}
