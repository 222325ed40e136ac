//! The net torque's peak (`torque::peak`: a quadratic over +-10 deg about
//! the top of a smoothing over +-25 deg, or a kinked quadratic over +-5 deg
//! where that quadratic does not fit: a corner) against the drive simulator's
//! largest torque on its records (`tests/common/drive.rs`: the Table 1 unit
//! and a Mark II, the encoder's angle with 0.2 deg of noise, the true
//! counterbalance declared): the static net torque (API Spec 11E's, J not
//! declared) against the simulator's, and with the true J declared against
//! the simulator's net torque plus J times the crank's true acceleration.
//! The simulator's rod-load model turns sharp corners where the valves act.
//! Also the rotary term `J epsilon` per sample, the acceleration smoothed
//! from the encoder's readings (`torque::work::crank_motion`), against J
//! times the simulator's: the RMS of the difference over the RMS of the
//! simulator's.
//!
//! Run with `cargo run --release -p bpu-ssp-sweeps --example peak_sweep -- 30`.

#[path = "../tests/common/mod.rs"]
mod common;

use bpu_ssp_core::identify::{identify_quietly, IdentifyConfig, Measurements};
use bpu_ssp_core::torque::{analyse_record, RecordTorque, UnitData};
use common::drive::{crank_torque, drive_record, load_and_time};
use rayon::prelude::*;

/// One record's figures.
struct Row {
    seed: u64,
    /// The static peak's error, relative.
    static_error: f64,
    /// The peak's error with the true J declared, relative.
    j_error: f64,
    corner: bool,
    rounded: bool,
    /// The rotary term's RMS error over its own RMS.
    rotary_error: f64,
    /// Whether the static peak's 95 % interval holds the simulator's
    /// largest torque, and its half-width, relative.
    held: bool,
    half_width: f64,
    /// The static peak's error in its own standard errors.
    z: f64,
}

fn main() {
    let n: u64 = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(30);
    let rows: Vec<Row> = (0..n)
        .into_par_iter()
        .filter_map(|i| {
            let seed = 40_000 + i;
            let r = drive_record((seed % 2) as usize, seed);
            let d = r.generate().ok()?;
            let inertia = r.drive.inertia_kg_m2;
            let m = Measurements::new(
                d.cycle.beam_angle_deg.clone(),
                d.cycle.crank_angle_deg.clone(),
                Some(d.cycle.displacement_m.clone()),
                None,
                r.synthetic.unit.linkage.crank_radius,
            )
            .ok()?;
            let id = identify_quietly(&m, &IdentifyConfig::default().with_seed(seed)).ok()?;
            let analysis = |j: Option<f64>| {
                let record = RecordTorque::new(
                    d.time_s.len(),
                    load_and_time(&d),
                    UnitData {
                        gearbox_rating_n_m: Some(200_000.0),
                        counterbalance: Some(r.load.counterbalance),
                        rotary_inertia_kg_m2: j,
                        ..UnitData::default()
                    },
                )
                .ok()?;
                analyse_record(&id, &d.cycle.crank_angle_deg, &record)
                    .ok()
                    .map(|a| a.analysis)
            };
            let largest = |v: &[f64]| v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let (without, with_j) = (analysis(None)?, analysis(Some(inertia))?);
            let truth = crank_torque(&d, inertia);
            let static_error = without.peak.net_torque_n_m / largest(&d.net_torque_n_m) - 1.0;
            let (lo, hi) = without.peak.interval_95_n_m;
            let held = (lo..=hi).contains(&largest(&d.net_torque_n_m));
            let half_width = 0.5 * (hi - lo) / largest(&d.net_torque_n_m);
            let z = (without.peak.net_torque_n_m - largest(&d.net_torque_n_m)) / without.peak.std_error_n_m;
            let j_error = with_j.peak.net_torque_n_m / largest(&truth) - 1.0;
            let (mut off, mut size) = (0.0, 0.0);
            for (i, s) in with_j.samples.iter().enumerate() {
                let rotary = truth[i] - d.net_torque_n_m[i];
                off += (s.rotary_inertia_torque_n_m.unwrap_or(0.0) - rotary).powi(2);
                size += rotary * rotary;
            }
            let rotary_error = (off / size).sqrt();
            Some(Row {
                seed,
                static_error,
                j_error,
                corner: without.peak.corner.is_some(),
                rounded: without.peak.misfit_n_m.is_some(),
                rotary_error,
                held,
                half_width,
                z,
            })
        })
        .collect();
    println!(
        "seed   static peak error %   with J error %   measured as a corner   said rounded off   rotary term RMS error %   \
         static interval half-width %   holds   error in standard errors"
    );
    for r in &rows {
        println!(
            "{}  {:>+8.1}  {:>+8.1}  {}  {}  {:>6.1}  {:>5.2}  {}  {:>+6.2}",
            r.seed,
            100.0 * r.static_error,
            100.0 * r.j_error,
            r.corner,
            r.rounded,
            100.0 * r.rotary_error,
            100.0 * r.half_width,
            r.held,
            r.z
        );
    }
    let range = |f: fn(&Row) -> f64| {
        rows.iter()
            .map(f)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            })
    };
    let (s, j, rot) = (
        range(|r| r.static_error),
        range(|r| r.j_error),
        range(|r| r.rotary_error),
    );
    let below = |k: f64| rows.iter().filter(|r| r.static_error < -k).count();
    println!(
        "{} records: static peak {:+.1} % to {:+.1} % ({} more than 5 % low, {} more than 10 %), with J {:+.1} % to \
         {:+.1} %; {} measured as a corner, {} said rounded off; the static peak's 95 % interval holds the \
         simulator's largest torque in {} (of the misses, {} within 4 standard errors and {} beyond); the rotary \
         term's RMS error {:.0} % to {:.0} % of its own",
        rows.len(),
        100.0 * s.0,
        100.0 * s.1,
        below(0.05),
        below(0.10),
        100.0 * j.0,
        100.0 * j.1,
        rows.iter().filter(|r| r.corner).count(),
        rows.iter().filter(|r| r.rounded).count(),
        rows.iter().filter(|r| r.held).count(),
        rows.iter().filter(|r| !r.held && r.z.abs() <= 4.0).count(),
        rows.iter().filter(|r| !r.held && r.z.abs() > 4.0).count(),
        100.0 * rot.0,
        100.0 * rot.1
    );
}
