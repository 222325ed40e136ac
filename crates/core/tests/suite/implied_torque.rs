//! The torque analysis of records with neither a crank sensor nor the
//! motor's power, nor a declared counterbalance or inertia: the `load`
//! method finds the crank angle, and its fit of the crank's speed implies
//! the counterbalance and the rotating inertia J that the analysis takes
//! (`crank_reading::Found::implied_drive`, `torque::analyse_record_with`).
//! Checked against the drive simulator, an implementation apart from the
//! analysis: its net torque from the true unit, counterbalance and
//! noise-free load, plus J times the crank's true acceleration, which is
//! the torque the motor turned the crank with (`J dw/dt = T_d - T_net`).

use crate::common;

use bpu_ssp_core::crank_reading::{self, CrankChannels, Method};
use bpu_ssp_core::drive::record::DriveCycle;
use bpu_ssp_core::identify::{identify_quietly, IdentifyConfig, Measurements};
use bpu_ssp_core::torque::{
    analyse_record_with, CounterbalanceFallback, RecordAnalysis, RecordTorque, UnitData,
};
use common::drive::{crank_torque, drive_record, load_and_time};
use rayon::prelude::*;

/// The Table 1 unit's records 40,000 to 40,058 of the sweep
/// (`examples/sensorless_sweep.rs`).
const RECORDS: u64 = 30;

/// What the analysis gave on one record, against the simulator.
struct Outcome {
    seed: u64,
    /// The RMS of the analysis's net torque less the simulator's torque
    /// at the crank, over the largest |torque| the simulator turned.
    relative_rms: f64,
    /// The same with the rotary-inertia term left out, as the analysis
    /// left it out without a declared J.
    relative_rms_without_j: f64,
    /// The counterbalance's source and J's, as the report names them.
    implied: (bool, bool),
    /// The polished rod's work per stroke against the net torque's (J).
    work: (f64, f64),
}

/// Record `seed` of the Table 1 unit run as the service runs a job with
/// the load, time and the switch and no unit data but the gearbox's
/// rating: the `load` method (the offset 0 of a conventional unit), the
/// identification, the torque with what the fit implies.
fn run(seed: u64) -> (DriveCycle, f64, RecordAnalysis) {
    let r = drive_record(0, seed);
    let d = r.generate().expect("a record");
    let crank_radius = r.synthetic.unit.linkage.crank_radius;
    let c = CrankChannels {
        beam_angle_deg: &d.cycle.beam_angle_deg,
        time_s: &d.time_s,
        switch_times_s: Some(&d.switch_times_s[..]),
        polished_rod_load_n: Some(&d.polished_rod_load_n[..]),
        counterbalance_offset_deg: Some(0.0),
        displacement_m: Some(&d.cycle.displacement_m[..]),
        crank_radius_m: crank_radius,
        ..CrankChannels::default()
    };
    let (found, reading) = crank_reading::find(&c).expect("a crank reading");
    assert_eq!(found.method, Method::Load, "record {seed}");
    let m = Measurements::new(
        d.cycle.beam_angle_deg.clone(),
        reading.clone(),
        Some(d.cycle.displacement_m.clone()),
        None,
        crank_radius,
    )
    .expect("measurements");
    let mut id = identify_quietly(&m, &IdentifyConfig::default().with_seed(seed)).expect("identified");
    crank_reading::add_joint_uncertainty(&mut id, found.load.as_ref().expect("the load fit"));
    let record = RecordTorque::with_fallback(
        d.time_s.len(),
        load_and_time(&d),
        UnitData {
            gearbox_rating_n_m: Some(200_000.0),
            ..UnitData::default()
        },
        CounterbalanceFallback::LoadMethod,
    )
    .expect("a record the load method serves");
    let analysed =
        analyse_record_with(&id, &reading, &record, found.implied_drive(Some(0.0))).expect("analysed");
    (d, r.drive.inertia_kg_m2, analysed)
}

fn outcomes() -> Vec<Outcome> {
    (0..RECORDS)
        .into_par_iter()
        .map(|i| {
            let seed = 40_000 + 2 * i;
            let (d, inertia, a) = run(seed);
            let truth = crank_torque(&d, inertia);
            let largest = truth.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let s = &a.analysis.samples;
            assert_eq!(s.len(), truth.len());
            let rms = |with_j: f64| {
                (s.iter()
                    .zip(&truth)
                    .map(|(x, t)| {
                        let rotary = x.rotary_inertia_torque_n_m.unwrap_or(0.0);
                        (x.net_torque_n_m - (1.0 - with_j) * rotary - t).powi(2)
                    })
                    .sum::<f64>()
                    / truth.len() as f64)
                    .sqrt()
            };
            Outcome {
                seed,
                relative_rms: rms(1.0) / largest,
                relative_rms_without_j: rms(0.0) / largest,
                implied: (
                    a.analysis.counterbalance.implied.is_some(),
                    a.analysis.rotary.is_some_and(|r| r.implied),
                ),
                work: (
                    a.analysis.work.polished_rod_work_per_stroke_j,
                    a.analysis.work.net_torque_work_per_stroke_j,
                ),
            }
        })
        .collect()
}

#[test]
fn the_implied_counterbalance_and_inertia_give_the_torque_the_simulated_motor_turned_the_crank_with() {
    // When this test was written: the RMS 1.2 % to 12.0 % of the largest
    // torque (median 3.1 %) with J, 3.5 % to 27.8 % (median 11.6 %) with
    // the rotary term left out; the work identity within 0.004 %. The
    // analysis's peak, a quadratic over +-10 deg of the turns' samples,
    // is not compared: the rotary term's once-a-turn corners put it 15 %
    // to 27 % below the largest sample on some records, with a crank
    // encoder too, and it says so in a warning.
    let out = outcomes();
    let sorted = |f: fn(&Outcome) -> f64| {
        let mut v: Vec<f64> = out.iter().map(f).collect();
        v.sort_by(f64::total_cmp);
        v
    };
    let with_j = sorted(|o| o.relative_rms);
    let without_j = sorted(|o| o.relative_rms_without_j);
    let worst_work = out
        .iter()
        .map(|o| ((o.work.1 - o.work.0) / o.work.0).abs())
        .fold(0.0f64, f64::max);
    for o in &out {
        println!(
            "record {}: RMS {:.2} % of the largest torque, {:.2} % without J",
            o.seed,
            100.0 * o.relative_rms,
            100.0 * o.relative_rms_without_j
        );
    }
    let median = |v: &[f64]| v[v.len() / 2];
    let worst = |v: &[f64]| v[v.len() - 1];
    println!(
        "{RECORDS} records: RMS median {:.2} %, worst {:.2} %; without J median {:.2} %, worst {:.2} %; work identity \
         worst {:.4} %",
        100.0 * median(&with_j),
        100.0 * worst(&with_j),
        100.0 * median(&without_j),
        100.0 * worst(&without_j),
        100.0 * worst_work
    );
    assert!(
        out.iter().all(|o| o.implied == (true, true)),
        "every analysis took both implied"
    );
    assert!(median(&with_j) < 0.04, "median RMS {} %", 100.0 * median(&with_j));
    assert!(worst(&with_j) < 0.15, "worst RMS {} %", 100.0 * worst(&with_j));
    assert!(
        median(&with_j) < 0.6 * median(&without_j),
        "J brings the torque closer: {} % against {} %",
        100.0 * median(&with_j),
        100.0 * median(&without_j)
    );
    assert!(worst_work < 0.005, "work identity {} %", 100.0 * worst_work);
}
