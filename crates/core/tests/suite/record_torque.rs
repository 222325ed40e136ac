//! The torque of a record's own load channel on the unit identified from
//! it, over many seeded records of a Table 1 unit (realistic sensor noise,
//! two turns, readings 40 deg off and rotation unknown), with the load and
//! motor power of the rod-string model (Gibbs' damped wave equation):
//! the counterbalance estimated from the power (Rowlan, McCoy and Podio's
//! second method) and the peak net torque are judged against the truth the
//! records were made from, and their 95 % intervals by how often they hold
//! it. The identified lengths' errors are in both: the peak's through its
//! geometry term, the counterbalance's through the delta method.

use bpu_ssp_core::identify::{identify_quietly, IdentifyConfig};
use bpu_ssp_core::model::{CrankAngleReference, CrankFrame, LeverClass, Rotation};
use bpu_ssp_core::synthetic::{Noise, Synthetic};
use bpu_ssp_core::torque::{
    analyse, analyse_record, Card, Counterbalance, CounterbalanceSource, LoadChannelsRecord, LoadModel,
    RecordTorque, TorqueInput, TorqueUnit, UnitData,
};

const MOMENT_N_M: f64 = 60_000.0;
const OFFSET_DEG: f64 = 4.0;

fn model(load_noise_n: f64) -> LoadModel {
    LoadModel {
        load_noise_n,
        ..LoadModel::example(MOMENT_N_M, OFFSET_DEG).unwrap()
    }
}

struct Outcome {
    moment: (f64, (f64, f64)),
    offset: (f64, (f64, f64)),
    peak: (f64, (f64, f64)),
    /// Whether a corner's fit measured the peak.
    peak_corner: bool,
    /// The noiseless card's peak, measured by the corner's fit.
    true_peak: f64,
    /// The noiseless card's peak as the quadratic over +-10 deg measures
    /// it, rounding the corner off.
    true_quadratic_peak: f64,
    /// Whether the noiseless card's peak was found to be a corner, and
    /// said so.
    corner_warned: bool,
}

fn one(seed: u64) -> Outcome {
    let mut s = Synthetic::table1();
    s.samples = 720;
    s.turns = 2.0;
    s.noise = Noise::REALISTIC;
    s.frame = CrankFrame::new(40.0, Rotation::Clockwise);
    s.seed = seed;
    let cycle = s.generate().unwrap();
    let l = common::shared_load_channels(&cycle, &model(300.0), seed).unwrap();
    let measurements = cycle.measurements(false).unwrap();
    let record = RecordTorque::new(
        measurements.len(),
        LoadChannelsRecord {
            polished_rod_load_n: l.polished_rod_load_n,
            time_s: Some(l.time_s.clone()),
            motor_power_w: Some(l.motor_power_w),
        },
        UnitData {
            gearbox_rating_n_m: Some(120_000.0),
            motor_efficiency: Some(0.9),
            ..UnitData::default()
        },
    )
    .unwrap();
    let id = identify_quietly(&measurements, &IdentifyConfig::default().with_seed(seed)).unwrap();
    let a = analyse_record(&id, measurements.crank_angle_deg(), &record)
        .unwrap()
        .analysis;
    let fit = a.counterbalance.fit.clone().unwrap();

    // The truth: the true unit, the noiseless load at the true crank
    // angles, the counterbalance as simulated.
    let clean = common::shared_load_channels(&cycle, &model(0.0), seed).unwrap();
    let rotation = LeverClass::I.named_rotation(cycle.frame.rotation);
    let unit = TorqueUnit::new(cycle.unit, LeverClass::I, rotation, 0.0).unwrap();
    let api = unit.motion().crank_frame(CrankAngleReference::TwelveOClock);
    let mut angles: Vec<f64> = Vec::new();
    for phi in &cycle.true_crank_angle_deg {
        let a = api.to_reading(phi.to_radians());
        let next = match angles.last() {
            None => a,
            Some(&p) => p + (a - p + 180.0).rem_euclid(360.0) - 180.0,
        };
        angles.push(next);
    }
    let truth = analyse(&TorqueInput {
        gearbox_rating_n_m: Some(120_000.0),
        load_noise_n: Some(0.0),
        ..TorqueInput::new(
            unit,
            Card::new(clean.polished_rod_load_n, angles, Some(l.time_s)).unwrap(),
            CounterbalanceSource::Declared(Counterbalance::new(MOMENT_N_M, OFFSET_DEG).unwrap()),
        )
    })
    .unwrap();
    Outcome {
        moment: (fit.counterbalance.max_moment_n_m(), fit.interval_moment_n_m),
        offset: (fit.counterbalance.offset_deg(), fit.interval_offset_deg),
        peak: (a.peak.net_torque_n_m, a.peak.interval_95_n_m),
        peak_corner: a.peak.corner.is_some(),
        true_peak: truth.peak.net_torque_n_m,
        true_quadratic_peak: truth.peak.corner.map_or(f64::NAN, |c| c.quadratic_n_m),
        corner_warned: truth.peak.corner.is_some() && truth.warnings.iter().any(|w| w.contains("a corner")),
    }
}

#[test]
fn the_counterbalance_from_motor_power_and_the_peak_of_identified_units_have_intervals_that_hold_the_truth() {
    let n = 40;
    let (mut m_in, mut t_in, mut p_in) = (0, 0, 0);
    let (mut corners, mut corners_in, mut hidden_in_true) = (0, 0, 0);
    let (mut m_worst, mut t_worst): (f64, f64) = (0.0, 0.0);
    for seed in 0..n {
        let o = one(1000 + seed);
        let holds = |(_, (lo, hi)): (f64, (f64, f64)), truth: f64| lo <= truth && truth <= hi;
        m_in += holds(o.moment, MOMENT_N_M) as usize;
        t_in += holds(o.offset, OFFSET_DEG) as usize;
        // Where the record's noise hides the corner, the estimate is the
        // quadratic's, and its interval is judged against what the
        // quadratic gives without noise; elsewhere against the corner.
        if o.peak_corner {
            corners += 1;
            corners_in += holds(o.peak, o.true_peak) as usize;
            p_in += holds(o.peak, o.true_peak) as usize;
        } else {
            hidden_in_true += holds(o.peak, o.true_peak) as usize;
            p_in += holds(o.peak, o.true_quadratic_peak) as usize;
        }
        m_worst = m_worst.max((o.moment.0 / MOMENT_N_M - 1.0).abs());
        t_worst = t_worst.max((o.offset.0 - OFFSET_DEG).abs());
        // The model's load turns a corner at the peak (the travelling
        // valve's): the +-10 deg quadratic rounds it, and a corner's fit
        // measures it instead, and says so.
        assert!(o.corner_warned, "seed {seed}");
    }
    let cover = |k: usize| k as f64 / n as f64;
    println!(
        "{n} identified records: M coverage {:.3}, tau {:.3}, peak {:.3}; worst M error {:.2} %, tau {:.2} deg; the \
         peak measured as a corner in {corners} (true peak {:.0} N m held by {corners_in}), the quadratic's in the \
         rest (its noiseless {:.0} N m; the true peak held by {hidden_in_true})",
        cover(m_in),
        cover(t_in),
        cover(p_in),
        100.0 * m_worst,
        t_worst,
        one(1000).true_peak,
        one(1000).true_quadratic_peak,
    );
    // Most records' noise leaves the corner to be seen: at 300 N of load
    // noise, the quadratic's rounding (4 % of the peak) is plain in more
    // than half of them.
    assert!(corners >= 20, "{corners} of {n}");
    // The bar: within 2 % and 1 deg; 95 % intervals, judged at
    // 40 records by the 1 % lower tail of the binomial (34 of 40).
    assert!(m_worst < 0.02, "{m_worst}");
    assert!(t_worst < 1.0, "{t_worst}");
    for (what, k) in [("M", m_in), ("tau", t_in), ("peak", p_in)] {
        assert!(k >= 34, "{what}: {k} of {n}");
    }
}

use crate::common;

use common::drive::{drive_outcome, drive_outcome_of, drive_record, stiff_record};

#[test]
fn on_drive_simulated_records_the_counterbalance_from_motor_power_with_the_rotary_inertia_is_within_one_percent(
) {
    let (mut n, mut held, mut worst, mut worst_energy, mut balanced) = (0, 0, 0.0_f64, 0.0_f64, 0);
    let mut seed = 60_000;
    while n < 24 {
        seed += 1;
        let Some(o) = drive_outcome((seed % 2) as usize, seed) else {
            continue;
        };
        n += 1;
        held += o.holds as usize;
        worst = worst.max(o.moment_error.abs());
        worst_energy = worst_energy.max(o.energy_misfit);
        balanced += (o.energy_misfit < 0.005) as usize;
        println!(
            "seed {seed}: speed varies {:.1} %, M off {:+.3} %, held {}, energy misfit {:.2e}, J {:.0} +- {:.0} (true {:.0})",
            100.0 * o.speed_variation,
            100.0 * o.moment_error,
            o.holds,
            o.energy_misfit,
            o.inertia.0,
            o.inertia.1,
            o.inertia.2
        );
    }
    println!(
        "{n} drive records: worst M error {:.3} %, energy misfit within 0.5 % on {balanced} (worst {:.2e}), M's \
         interval held {held} of {n}",
        100.0 * worst,
        worst_energy
    );
    assert!(worst < 0.01, "{worst}");
    // The energy identity over the record, its kinetic energy from the
    // smoothed speed at the first and the last sample: where either falls
    // on a corner of the speed that the smoother rounds, the change of
    // kinetic energy is off by J w^2 times the speed's error there (1.2 %
    // at seed 60018 moves it by 2 % of the work), so the bar is on most.
    // Of `examples/rotary_sweep.rs`'s 120 records 12 miss 0.5 %, and 1
    // with the simulator's speeds at the two ends in the kinetic term
    // (`examples/energy_noise.rs --measured`).
    assert!(balanced >= n - 4, "{balanced} of {n}");
    assert!(worst_energy < 0.025, "{worst_energy}");
    // The 1 % lower tail of the binomial at 95 %: 20 of 24.
    assert!(held >= 20, "{held} of {n}");
}

#[test]
fn a_record_just_short_of_three_whole_turns_gives_the_efficiency_and_the_energy_identity_of_its_turns() {
    // Records 40,146 and 40,147 end less than a step and a half short of
    // their third turn, so the card's path is closed by the first sample:
    // the motor's energy must be counted to the path's end in time, not
    // back to the first time stamp (the efficiency came out 1.0 and the
    // identity 25 % and 34 % off).
    for seed in [40_146, 40_147] {
        let d = drive_record((seed % 2) as usize, seed).generate().unwrap();
        let o = drive_outcome((seed % 2) as usize, seed).unwrap();
        println!(
            "seed {seed}: {} samples over {:.4} s, M off {:+.3} %, energy misfit {:.2e}, J {:.0} (true {:.0})",
            d.time_s.len(),
            d.time_s[d.time_s.len() - 1],
            100.0 * o.moment_error,
            o.energy_misfit,
            o.inertia.0,
            o.inertia.2
        );
        assert!(o.energy_misfit < 0.005, "{seed}: {}", o.energy_misfit);
        assert!(o.moment_error.abs() < 0.005, "{seed}: {}", o.moment_error);
        assert!(o.holds, "{seed}");
    }
}

#[test]
fn below_one_percent_of_speed_variation_the_counterbalance_interval_carries_the_rotary_inertia_s_prior_range()
{
    // Stiff motors (rated slip 0.5 % to 1.5 %): the record cannot tell J,
    // so it is taken from its prior range, whose uncertainty the
    // counterbalance's interval carries. Left out instead, the same
    // records' intervals held the true moment in 72 of 120 (examples/
    // rotary_sweep.rs --stiff with the range made 0).
    let (mut n, mut held, mut worst, mut z2) = (0, 0, 0.0_f64, 0.0);
    let mut seed = 70_000;
    while n < 100 {
        seed += 1;
        let (rec, curve) = stiff_record((seed % 2) as usize, seed);
        let Some(o) = drive_outcome_of(&rec, &curve, seed, 0.0..=0.01) else {
            continue;
        };
        n += 1;
        held += o.holds as usize;
        worst = worst.max(o.moment_error.abs());
        z2 += (o.moment_error / o.relative_std_error).powi(2);
    }
    println!(
        "{n} stiff records: M's interval held {held}, worst M error {:.3} %, rms of error over standard error {:.2}",
        100.0 * worst,
        (z2 / n as f64).sqrt()
    );
    // The 1 % lower tail of the binomial at 95 % of 100: 90.
    assert!(held >= 90, "{held} of {n}");
    assert!(worst < 0.005, "{worst}");
}
