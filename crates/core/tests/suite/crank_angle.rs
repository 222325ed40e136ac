//! The crank angle of records without a crank-angle channel
//! (`bpu_ssp_core::crank_angle`), on records of units turned by an
//! induction motor (`tests/common/drive.rs`: the Table 1 unit and a Mark II,
//! 2 to 3 turns, the speed's amplitude 3 % to 15 %, a field record's noise
//! with 0.2 % on the motor's speed and 2 ms on the switch): the drive
//! ratio within its standard error, the reading true up to its zero, and
//! the identification's lengths from it within 1.5 %; the constant-speed
//! baseline between switch marks measured on the same records.

use crate::common;

use bpu_ssp_core::crank_angle::{fit_slip_scale, from_motor_speed, from_switch, RatioSource};
use bpu_ssp_core::identify::IdentifyConfig;
use bpu_ssp_core::model::PumpingUnit;
use common::drive::drive_record;
use common::errors_percent;

/// Seeds of the accuracy test: records 40,000 to 40,009 of the sweep
/// (`examples/crank_sweep.rs`), alternating the two units.
const SEEDS: std::ops::Range<u64> = 0..10;

fn worst_error(beam: &[f64], crank: &[f64], displacement: &[f64], unit: &PumpingUnit, seed: u64) -> f64 {
    common::drive::worst_error(beam, crank, displacement, unit, seed).expect("identified")
}

#[test]
fn the_reading_from_the_motor_s_speed_is_the_true_crank_angle_up_to_its_zero() {
    for which in 0..2 {
        let mut r = drive_record(which, 40_000 + which as u64);
        r.motor_speed_noise_fraction = 0.0;
        r.switch_jitter_s = 0.0;
        r.synthetic.noise = Default::default();
        let d = r.generate().unwrap();
        let rec = from_motor_speed(&d.time_s, &d.motor_speed_rpm, &d.cycle.beam_angle_deg, None).unwrap();
        assert_eq!(rec.ratio.source, RatioSource::BeamAngle);
        // The API angle travelled since the first sample, against the
        // reading's: they differ by a constant (the reading's zero).
        let worst = d
            .api_crank_angle_deg
            .iter()
            .zip(&rec.crank_reading_deg)
            .map(|(api, reading)| {
                let travelled = api - d.api_crank_angle_deg[0];
                (reading - travelled + 180.0).rem_euclid(360.0) - 180.0
            })
            .fold(0.0f64, |m, e| m.max(e.abs()));
        println!(
            "unit {which}: N {} (true {}), worst angle error {worst:.2e} deg",
            rec.ratio.ratio, d.drive.ratio
        );
        assert!(worst < 0.01, "unit {which}: {worst} deg");
        assert!((rec.ratio.ratio - d.drive.ratio).abs() < 1e-4 * d.drive.ratio);
    }
}

#[test]
fn with_a_switch_the_reading_is_zero_where_the_switch_sits() {
    let mut r = drive_record(0, 40_002);
    r.switch_jitter_s = 0.0;
    let d = r.generate().unwrap();
    let rec = from_motor_speed(
        &d.time_s,
        &d.motor_speed_rpm,
        &d.cycle.beam_angle_deg,
        Some(&d.switch_times_s),
    )
    .unwrap();
    assert!(rec.zero_at_switch);
    // reading = API angle - switch angle, up to the speed noise's walk.
    let worst = d
        .api_crank_angle_deg
        .iter()
        .zip(&rec.crank_reading_deg)
        .map(|(api, reading)| (reading - (api - r.switch_deg) + 180.0).rem_euclid(360.0) - 180.0)
        .fold(0.0f64, |m, e| m.max(e.abs()));
    println!("worst departure from API angle less the switch's: {worst:.3} deg");
    assert!(worst < 0.5, "{worst} deg");
    let s = rec.switch_ratio.expect("two firings");
    assert!(matches!(s.source, RatioSource::Switch { .. }));
}

#[test]
fn the_drive_ratio_and_the_speed_s_variation_are_found_within_their_errors() {
    for seed in SEEDS {
        let r = drive_record((seed % 2) as usize, 40_000 + seed);
        let d = r.generate().unwrap();
        let rec = from_motor_speed(
            &d.time_s,
            &d.motor_speed_rpm,
            &d.cycle.beam_angle_deg,
            Some(&d.switch_times_s),
        )
        .unwrap();
        let se = rec.ratio.std_error.expect("a standard error");
        let z = (rec.ratio.ratio - d.drive.ratio) / se;
        println!(
            "seed {seed}: N {:.4} (true {:.4}, se {se:.4}, z {z:.2}); amplitude {:.2} % (true {:.2} %); speed noise {:.2} rpm (true {:.2})",
            rec.ratio.ratio,
            d.drive.ratio,
            100.0 * rec.speed_variation,
            100.0 * d.speed_variation,
            rec.speed_noise_rpm,
            r.motor_speed_noise_fraction * d.motor_speed_rpm.iter().sum::<f64>() / d.motor_speed_rpm.len() as f64
        );
        assert!(z.abs() < 3.0, "seed {seed}: z = {z}");
        assert!(
            (rec.speed_variation - d.speed_variation).abs() < 0.05 * d.speed_variation,
            "seed {seed}: {} vs {}",
            rec.speed_variation,
            d.speed_variation
        );
    }
}

#[test]
fn lengths_from_the_motor_s_speed_are_within_one_and_a_half_percent_where_constant_speed_between_switch_marks_is_not(
) {
    let (mut speed_worst, mut switch_worst) = (0.0f64, 0.0f64);
    let mut amplitudes = (f64::INFINITY, 0.0f64);
    for seed in SEEDS {
        let r = drive_record((seed % 2) as usize, 40_000 + seed);
        let d = r.generate().unwrap();
        amplitudes = (
            amplitudes.0.min(d.speed_variation),
            amplitudes.1.max(d.speed_variation),
        );
        let c = &d.cycle;
        let unit = r.synthetic.unit;
        let rec = from_motor_speed(
            &d.time_s,
            &d.motor_speed_rpm,
            &c.beam_angle_deg,
            Some(&d.switch_times_s),
        )
        .unwrap();
        let e = worst_error(
            &c.beam_angle_deg,
            &rec.crank_reading_deg,
            &c.displacement_m,
            &unit,
            seed,
        );
        let baseline = from_switch(&d.time_s, &d.switch_times_s).unwrap();
        let b = worst_error(&c.beam_angle_deg, &baseline, &c.displacement_m, &unit, seed);
        println!(
            "seed {seed}: amplitude {:.1} %, worst length error from motor speed {e:.3} %, constant speed {b:.2} %",
            100.0 * d.speed_variation
        );
        speed_worst = speed_worst.max(e);
        switch_worst = switch_worst.max(b);
    }
    println!(
        "amplitude {:.1} % to {:.1} %: worst {speed_worst:.3} % from motor speed, {switch_worst:.2} % at constant speed",
        100.0 * amplitudes.0,
        100.0 * amplitudes.1
    );
    assert!(amplitudes.0 >= 0.03 && amplitudes.1 <= 0.15, "{amplitudes:?}");
    assert!(speed_worst < 1.5, "{speed_worst} %");
    assert!(switch_worst > 5.0, "{switch_worst} %");
}

#[test]
fn constant_speed_between_switch_marks_identifies_a_unit_whose_speed_is_held_by_a_large_inertia() {
    // J of 1e7 kg m^2 holds the crank's speed within a fraction of a
    // percent: the baseline is then as good as the motor's speed, which
    // shows that its errors above come from the speed's variation.
    let mut r = drive_record(0, 40_000);
    r.drive.inertia_kg_m2 = 1.0e7;
    let d = r.generate().unwrap();
    let c = &d.cycle;
    let baseline = from_switch(&d.time_s, &d.switch_times_s).unwrap();
    let b = worst_error(
        &c.beam_angle_deg,
        &baseline,
        &c.displacement_m,
        &r.synthetic.unit,
        1,
    );
    println!(
        "amplitude {:.3} %: worst length error {b:.3} %",
        100.0 * d.speed_variation
    );
    assert!(d.speed_variation < 0.005, "{}", d.speed_variation);
    assert!(b < 1.5, "{b} %");
}

/// The worst length error over [`SEEDS`] with the speed read from the
/// motor's input power through a nameplate whose rated slip is `slip_factor`
/// times the true one.
fn worst_from_power(slip_factor: f64) -> f64 {
    let mut worst = 0.0f64;
    for seed in SEEDS {
        let r = drive_record((seed % 2) as usize, 40_000 + seed);
        let d = r.generate().unwrap();
        let mut nameplate = d.drive.motor;
        let s = nameplate.rated_slip() * slip_factor;
        nameplate.rated_rpm = nameplate.synchronous_rpm * (1.0 - s);
        let speed: Vec<f64> = d
            .motor_power_w
            .iter()
            .map(|p| nameplate.speed_from_power(*p).expect("within the slip line"))
            .collect();
        let c = &d.cycle;
        let rec = from_motor_speed(&d.time_s, &speed, &c.beam_angle_deg, Some(&d.switch_times_s)).unwrap();
        let e = worst_error(
            &c.beam_angle_deg,
            &rec.crank_reading_deg,
            &c.displacement_m,
            &r.synthetic.unit,
            seed,
        );
        println!("slip x{slip_factor}, seed {seed}: worst length error {e:.3} %");
        worst = worst.max(e);
    }
    worst
}

#[test]
fn lengths_from_the_motor_s_power_and_a_true_nameplate_are_within_one_and_a_half_percent() {
    let worst = worst_from_power(1.0);
    println!("worst {worst:.3} %");
    assert!(worst < 1.5, "{worst} %");
}

#[test]
fn a_nameplate_slip_a_fifth_high_puts_the_lengths_from_the_motor_s_power_percents_off() {
    // The slip's scale shapes the speed's two humps a turn, the second
    // harmonic the linkage's own cannot be told from: the power's reading
    // is only as good as the nameplate's slip.
    let worst = worst_from_power(1.2);
    println!("worst {worst:.3} %");
    assert!(worst > 1.5, "{worst} %");
}

#[test]
fn the_slip_scale_fitted_to_the_beam_angle_undoes_a_nameplate_slip_a_fifth_high() {
    let mut worst = 0.0f64;
    for seed in 0..6u64 {
        let r = drive_record((seed % 2) as usize, 40_000 + seed);
        let d = r.generate().unwrap();
        let mut nameplate = d.drive.motor;
        nameplate.rated_rpm = nameplate.synchronous_rpm * (1.0 - 1.2 * nameplate.rated_slip());
        let record = common::drive::power_record(&r, &d, nameplate);
        let fit = fit_slip_scale(&record, &IdentifyConfig::default().with_seed(seed)).unwrap();
        let e = errors_percent(&fit.identification, &r.synthetic.unit)
            .iter()
            .map(|(_, e)| *e)
            .fold(0.0, f64::max);
        // The true scale is 1 / 1.2 of the nameplate's.
        println!(
            "seed {seed}: slip scale {:.3} (true {:.3}), worst length error {e:.3} %",
            fit.slip_scale,
            1.0 / 1.2
        );
        worst = worst.max(e);
    }
    println!("worst {worst:.3} %");
    assert!(worst < 1.5, "{worst} %");
}

mod sensorless {
    //! The crank angle from the beam angle, time, the load and the switch
    //! (`bpu_ssp_core::sensorless`): the load method's lengths against the
    //! truth and their Cramer-Rao bound, the time method's honesty about
    //! what it cannot pin.

    use super::common::drive::{drive_record, load_switch_record as record};
    use bpu_ssp_core::drive::record::DriveRecord;
    use bpu_ssp_core::identify::uncertainty::Z_95;
    use bpu_ssp_core::optimize::lm::LeastSquares;
    use bpu_ssp_core::sensorless::crb::{InformationSet, SensorNoise};
    use bpu_ssp_core::sensorless::load::{from_load, LoadFit, LoadSettings};
    use bpu_ssp_core::sensorless::time::{from_time, TimeSettings};
    use bpu_ssp_core::sensorless::{Record, SensorlessError};

    /// Relative errors of `[L, P, H, L_B]`.
    fn errors(fit: &LoadFit, truth: &[f64; 5]) -> [f64; 4] {
        length_errors(&fit.estimate.linkage.to_vector()[1..], truth)
    }

    /// Relative errors of `lengths`, `[L, P, H, L_B]` (the first four of
    /// the joint model's parameters), against `truth`, `[R, L, P, H, L_B]`.
    fn length_errors(lengths: &[f64], truth: &[f64; 5]) -> [f64; 4] {
        std::array::from_fn(|j| (lengths[j] - truth[j + 1]) / truth[j + 1])
    }

    /// Drive record `seed` of unit `which` (`drive_units`) and the load
    /// method's fit of it with the default settings, made once for the
    /// tests that read it: a Class III fit costs seconds, and each is a
    /// pure function of its record.
    fn default_fit(which: usize, seed: u64) -> &'static (DriveRecord, LoadFit) {
        use std::collections::BTreeMap;
        use std::sync::{Mutex, OnceLock};
        type Cell = &'static OnceLock<(DriveRecord, LoadFit)>;
        static FITS: Mutex<BTreeMap<(usize, u64), Cell>> = Mutex::new(BTreeMap::new());
        // The map's lock is held only to find the record's cell, so that
        // fits of different records run side by side.
        let cell: Cell = *FITS
            .lock()
            .unwrap()
            .entry((which, seed))
            .or_insert_with(|| Box::leak(Box::new(OnceLock::new())));
        cell.get_or_init(|| {
            let r = drive_record(which, seed);
            let d = r.generate().unwrap();
            let fit = from_load(
                &record(&d, r.synthetic.unit.linkage.crank_radius),
                &LoadSettings::default(),
            )
            .unwrap();
            (r, fit)
        })
    }

    #[test]
    fn the_load_method_with_a_switch_puts_every_length_of_class_i_records_within_one_and_a_half_percent() {
        // The Table 1 unit's cranks are not phased: the counterbalance's
        // offset, 0, is declared.
        for seed in [0u64, 2, 4] {
            let r = drive_record(0, 40_000 + seed);
            let d = r.generate().unwrap();
            let settings = LoadSettings {
                counterbalance_offset_deg: Some(0.0),
                ..LoadSettings::default()
            };
            let fit = from_load(&record(&d, r.synthetic.unit.linkage.crank_radius), &settings).unwrap();
            let e = errors(&fit, &r.synthetic.unit.linkage.to_vector());
            let se = fit.estimate.length_std_errors;
            let v = fit.estimate.linkage.to_vector();
            println!(
                "seed {seed}: amplitude {:.1} % (fitted {:.1} %), errors {:?} %, z {:?}",
                100.0 * d.speed_variation,
                100.0 * fit.estimate.speed_variation,
                e.map(|x| 100.0 * x),
                std::array::from_fn::<f64, 4, _>(|j| e[j] * v[j + 1] / se[j])
            );
            for j in 0..4 {
                assert!(e[j].abs() < 0.015, "seed {seed}: length {j} {} %", 100.0 * e[j]);
                assert!(
                    e[j].abs() * v[j + 1] < 3.0 * se[j],
                    "seed {seed}: length {j} beyond 3 se"
                );
            }
        }
    }

    #[test]
    fn the_load_method_s_lengths_are_within_three_times_their_cramer_rao_bound_on_both_classes() {
        // The counterbalance's offset estimated. Class III records whose fit
        // reaches the truth's valley (seeds 7 and 19 of the sweep; others
        // stop in the constant-speed solution's, see docs/crank-angle.md).
        for (which, seed) in [(0usize, 8u64), (1, 7), (1, 19)] {
            let (r, fit) = default_fit(which, 40_000 + seed);
            let e = errors(fit, &r.synthetic.unit.linkage.to_vector());
            let bounds = fit.bounds(&SensorNoise::default()).unwrap();
            let b = bounds
                .iter()
                .find(|b| b.set == InformationSet::LoadSwitch)
                .unwrap();
            println!(
                "seed {seed}: errors {:?} %, bound {:?} %",
                e.map(|x| 100.0 * x),
                b.relative.map(|x| 100.0 * x)
            );
            for (j, (e, bound)) in e.iter().zip(&b.relative).enumerate() {
                assert!(
                    e.abs() < 3.0 * bound,
                    "seed {seed}: length {j} {} % against a bound of {} %",
                    100.0 * e,
                    100.0 * bound
                );
            }
        }
    }

    /// A record with the moment and the inertia the load method implies.
    type Fitted = (
        DriveRecord,
        bpu_ssp_core::sensorless::load::Estimate,
        bpu_ssp_core::sensorless::load::Estimate,
    );

    /// The load method's implied moment and inertia on record `r`, the
    /// counterbalance's offset declared (0 deg, as the unit data would).
    fn implied_moment_and_inertia(
        r: &DriveRecord,
    ) -> (
        bpu_ssp_core::sensorless::load::Estimate,
        bpu_ssp_core::sensorless::load::Estimate,
    ) {
        let d = r.generate().unwrap();
        let settings = LoadSettings {
            counterbalance_offset_deg: Some(0.0),
            ..LoadSettings::default()
        };
        let fit = from_load(&record(&d, r.synthetic.unit.linkage.crank_radius), &settings).unwrap();
        (
            fit.drive.counterbalance_moment_n_m.expect("an implied moment"),
            fit.drive.rotary_inertia_kg_m2.expect("an implied inertia"),
        )
    }

    /// The 60 Table 1 records of the sweep (40,000 to 40,118, even seeds)
    /// with [`implied_moment_and_inertia`], fitted once for the tests that
    /// read them.
    fn offset_declared_table1_fits() -> &'static [Fitted] {
        use rayon::prelude::*;
        use std::sync::OnceLock;
        static FITS: OnceLock<Vec<Fitted>> = OnceLock::new();
        FITS.get_or_init(|| {
            (0..60u64)
                .into_par_iter()
                .map(|i| {
                    let r = drive_record(0, 40_000 + 2 * i);
                    let (m, j) = implied_moment_and_inertia(&r);
                    (r, m, j)
                })
                .collect()
        })
    }

    #[test]
    fn the_counterbalance_and_the_inertia_the_load_method_implies_are_the_simulated_ones_within_their_intervals(
    ) {
        // The slip line's counterbalance term over the load's is M / (L_A
        // W_ref), and its lag's time constant is J w0 k with k = |c1| /
        // (L_A W_ref): the 60 Table 1 records of the sweep (40,000 to
        // 40,118), the offset declared as the unit data would, against the
        // moment and the inertia the drive simulator turned. For the
        // moment 55 of 60 intervals held when this test was written, the
        // worst error 4.25 standard errors: a declared moment is questioned
        // beyond 6 (`load::DECLARED_MOMENT_Z`).
        use bpu_ssp_core::sensorless::load::DECLARED_MOMENT_Z;
        let out: Vec<[(f64, f64); 2]> = offset_declared_table1_fits()
            .iter()
            .map(|(r, m, j)| {
                let off = |e: bpu_ssp_core::sensorless::load::Estimate, truth: f64| {
                    ((e.value - truth) / truth, (e.value - truth) / e.std_error)
                };
                [
                    off(*m, r.load.counterbalance.max_moment_n_m()),
                    off(*j, r.drive.inertia_kg_m2),
                ]
            })
            .collect();
        let summary = |k: usize| {
            let held = out.iter().filter(|o| o[k].1.abs() <= Z_95).count();
            let mut errors: Vec<f64> = out.iter().map(|o| o[k].0.abs()).collect();
            errors.sort_by(f64::total_cmp);
            let worst_z = out.iter().fold(0.0f64, |m, o| m.max(o[k].1.abs()));
            (held, errors[30], errors[59], worst_z)
        };
        for (k, what) in [(0, "moment"), (1, "inertia")] {
            let (held, median, worst, worst_z) = summary(k);
            println!(
                "implied {what}: {held} of 60 intervals hold, median error {:.2} %, worst {:.2} %, worst {worst_z:.2} \
                 standard errors",
                100.0 * median,
                100.0 * worst
            );
        }
        let (held, median, _, worst_z) = summary(0);
        assert!(held >= 54, "moment: {held} of 60");
        assert!(median < 0.01, "moment: median {} %", 100.0 * median);
        assert!(worst_z < DECLARED_MOMENT_Z, "moment: {worst_z}");
        let (held, median, _, _) = summary(1);
        assert!(held >= 54, "inertia: {held} of 60");
        assert!(median < 0.15, "inertia: median {} %", 100.0 * median);
    }

    #[test]
    fn the_implied_moments_of_two_records_of_an_unchanged_unit_are_within_six_standard_errors() {
        // The well history's rule for a `counterbalance` change between
        // two load jobs (`changes::compare`): 40 Table 1 units, each
        // recorded twice with its own noise, the offset declared.
        use bpu_ssp_core::sensorless::load::DECLARED_MOMENT_Z;
        use rayon::prelude::*;
        // The first record of each pair is the first 40 of
        // `offset_declared_table1_fits`; the second, the same unit with the
        // noise drawn again.
        let z: Vec<f64> = offset_declared_table1_fits()[..40]
            .par_iter()
            .map(|(r, a, _)| {
                let mut again = r.clone();
                again.synthetic.seed += 1_000_000;
                let (b, _) = implied_moment_and_inertia(&again);
                (b.value - a.value) / a.std_error.hypot(b.std_error)
            })
            .collect();
        let worst = z.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let beyond_3 = z.iter().filter(|v| v.abs() > 3.0).count();
        println!("unchanged pairs: worst {worst:.2} standard errors, {beyond_3} of 40 beyond 3");
        assert!(worst < DECLARED_MOMENT_Z, "{worst}");
    }

    #[test]
    fn time_only_never_claims_a_pinned_length_it_does_not_have() {
        let mut claimed = 0;
        for seed in [0u64, 1, 3] {
            let r = drive_record((seed % 2) as usize, 40_000 + seed);
            let d = r.generate().unwrap();
            let rec = Record {
                polished_rod_load_n: None,
                switch_times_s: None,
                ..record(&d, r.synthetic.unit.linkage.crank_radius)
            };
            let fit = from_time(&rec, &TimeSettings::default()).unwrap();
            let truth = r.synthetic.unit.linkage.to_vector();
            let f = fit.estimate.linkage.to_vector();
            println!(
                "seed {seed}: K = {}, not pinned {:?}, half-widths {:?}",
                fit.harmonics,
                fit.not_pinned(),
                fit.relative_half_width
            );
            assert_eq!(fit.criterion.len(), TimeSettings::default().max_harmonics + 1);
            for j in 0..4 {
                if fit.pinned[j] {
                    claimed += 1;
                    let e = (f[j + 1] - truth[j + 1]).abs() / truth[j + 1];
                    assert!(
                        e < 0.015,
                        "seed {seed}: length {j} claimed pinned, {} % off",
                        100.0 * e
                    );
                }
            }
            if fit.harmonics >= 2 {
                // A free second harmonic of speed is the linkage's own: no
                // length is pinned then.
                assert!(fit.pinned.iter().all(|p| !p), "seed {seed}: {:?}", fit.pinned);
                assert_eq!(fit.not_pinned().len(), 4);
            }
        }
        println!("{claimed} lengths claimed pinned");
    }

    #[test]
    fn the_cramer_rao_bounds_pin_the_lengths_with_a_crank_encoder_and_not_with_time_alone() {
        let (_, fit) = default_fit(0, 40_002);
        let bounds = fit.bounds(&SensorNoise::default()).unwrap();
        let of = |s: InformationSet| bounds.iter().find(|b| b.set == s).unwrap();
        for b in &bounds {
            println!("{}: {:?} %", b.set.as_str(), b.relative.map(|x| 100.0 * x));
        }
        assert!(of(InformationSet::CrankEncoder).pinned.iter().all(|p| *p));
        assert!(!of(InformationSet::TimeOnly).pinned.iter().all(|p| *p));
        for j in 0..4 {
            assert!(of(InformationSet::LoadSwitch).relative[j] < of(InformationSet::SwitchOnly).relative[j]);
            assert!(
                of(InformationSet::CrankEncoder).relative[j] < of(InformationSet::LoadSwitch).relative[j]
            );
        }
    }

    #[test]
    fn a_class_iii_record_whose_speed_varies_by_15_percent_ends_within_three_times_its_bound() {
        // Seed 11 of the sweep (speed varying 14.7 %): every start ended
        // 96 % off in a length before the first sample's lag off the slip
        // line was a parameter and the larger humps were tried; now the
        // walk along the valley takes it there from the fifth start.
        let (r, fit) = default_fit(1, 40_011);
        let e = errors(fit, &r.synthetic.unit.linkage.to_vector());
        let bounds = fit.bounds(&SensorNoise::default()).unwrap();
        let b = bounds
            .iter()
            .find(|b| b.set == InformationSet::LoadSwitch)
            .unwrap();
        println!(
            "starts {}: errors {:?} %, bound {:?} %",
            fit.starts_tried,
            e.map(|x| 100.0 * x),
            b.relative.map(|x| 100.0 * x)
        );
        for (j, (e, bound)) in e.iter().zip(&b.relative).enumerate() {
            assert!(
                e.abs() < 3.0 * bound,
                "length {j} {} % against a bound of {} %",
                100.0 * e,
                100.0 * bound
            );
        }
    }

    #[test]
    fn a_class_iii_fit_stopped_short_along_the_valley_is_walked_to_the_lower_minimum_near_the_truth() {
        // Seeds 11 and 35 of the sweep (`examples/sensorless_sweep.rs
        // --class-iii --no-walk`): every start stops along one valley, 88 %
        // and 23 % off in a length, at a cost 89 and 24 above a minimum
        // within 1.5 % of every length.
        for seed in [11u64, 35] {
            let (r, walked) = default_fit(1, 40_000 + seed);
            let truth = r.synthetic.unit.linkage.to_vector();
            // Where the starts ended, before the walk: the fit with
            // `valley_walks: 0`.
            let before = &walked.searched;
            let cost = |x: &[f64]| walked.joint.cost(x).unwrap();
            let e = errors(walked, &truth);
            let e0 = length_errors(before, &truth);
            let v = walked.estimate.linkage.to_vector();
            let se = walked.estimate.length_std_errors;
            println!(
                "seed {seed}: {} walks, cost {:.3} from {:.3}, errors {:?} % from {:?} %",
                walked.valley_walks,
                cost(&walked.estimate.parameters),
                cost(before),
                e.map(|x| 100.0 * x),
                e0.map(|x| 100.0 * x)
            );
            assert!(walked.valley_walks >= 1, "seed {seed}: no walk");
            assert!(
                cost(&walked.estimate.parameters) < cost(before) - 10.0,
                "seed {seed}"
            );
            assert!(
                e0.iter().any(|e| e.abs() > 0.1),
                "seed {seed}: {e0:?} without the walk"
            );
            within_2_percent_and_their_intervals(&e, &v, &se, &format!("seed {seed}"));
        }
    }

    /// Every length of `[L, P, H, L_B]` within 2 % (`errors`, relative) and
    /// within its 95 % interval (`se`, m), `v` the fitted `[R, L, P, H, L_B]`.
    fn within_2_percent_and_their_intervals(errors: &[f64; 4], v: &[f64; 5], se: &[f64; 4], record: &str) {
        for j in 0..4 {
            assert!(
                errors[j].abs() < 0.02,
                "{record}: length {j} {} %",
                100.0 * errors[j]
            );
            assert!(
                errors[j].abs() * v[j + 1] < Z_95 * se[j],
                "{record}: length {j} outside its 95 % interval"
            );
        }
    }

    #[test]
    fn a_walk_from_a_fit_whose_time_constant_sits_at_its_bound_stays_in_the_model_and_reaches_the_truth() {
        // Seed 13 of the sweep: the best start is 14 % off in L
        // (`examples/sensorless_sweep.rs --class-iii --no-walk`); its time
        // constant was at its bound, 0, when this test was written, where a
        // step along the valley would take it below 0, out of the model,
        // unless held at the bound.
        let (r, fit) = default_fit(1, 40_013);
        let e = errors(fit, &r.synthetic.unit.linkage.to_vector());
        let v = fit.estimate.linkage.to_vector();
        let se = fit.estimate.length_std_errors;
        println!("{} walks: errors {:?} %", fit.valley_walks, e.map(|x| 100.0 * x));
        assert!(fit.valley_walks >= 1);
        within_2_percent_and_their_intervals(&e, &v, &se, "seed 40,013");
    }

    #[test]
    fn the_walk_along_the_valley_leaves_a_class_i_fit_where_it_is() {
        // On the Table 1 unit's records every start reaches one minimum:
        // no step along its valley lowers the cost.
        let (_, fit) = default_fit(0, 40_000);
        assert_eq!(fit.valley_walks, 0);
        assert_eq!(fit.searched, fit.estimate.parameters);
    }

    #[test]
    fn two_agreeing_starts_that_do_not_fit_the_noise_leave_the_search_going() {
        // Seed 23 of the sweep's quasi-static records (J = 500 kg m^2, a
        // drive efficiency of 1, fitted without the lag): the first two
        // starts agree at a chi-square 2.6 times the residuals' degrees of
        // freedom, 78 % off in L; a later start reaches the truth's basin.
        let mut r = drive_record(1, 40_023);
        r.drive.inertia_kg_m2 = 500.0;
        r.drive.efficiency = 1.0;
        let d = r.generate().unwrap();
        let settings = LoadSettings {
            inertia: false,
            generating_slope: 1.0,
            ..LoadSettings::default()
        };
        let fit = from_load(&record(&d, r.synthetic.unit.linkage.crank_radius), &settings).unwrap();
        let e = errors(&fit, &r.synthetic.unit.linkage.to_vector());
        println!("starts {}: errors {:?} %", fit.starts_tried, e.map(|x| 100.0 * x));
        assert!(fit.starts_tried > 2, "{} starts", fit.starts_tried);
        assert!(e.iter().all(|e| e.abs() < 0.05), "{e:?}");
    }

    #[test]
    fn a_fit_outside_the_identification_s_search_box_is_never_the_answer() {
        // Seed 9 of the sweep with the Mark II's offset (180 deg) declared:
        // the 50 % start's fit has the least cost at L = 262 m, 160 R_m.
        let r = drive_record(1, 40_009);
        let d = r.generate().unwrap();
        let settings = LoadSettings {
            counterbalance_offset_deg: Some(180.0),
            ..LoadSettings::default()
        };
        let radius = r.synthetic.unit.linkage.crank_radius;
        let fit = from_load(&record(&d, radius), &settings).unwrap();
        let f = fit.estimate.linkage.to_vector();
        let (lo, hi) = settings.identify.bounds();
        println!("starts {}: lengths {:?} m", fit.starts_tried, &f[1..]);
        for j in 0..4 {
            let low = if j == 2 { 0.0 } else { lo * radius };
            assert!(
                (low..=hi * radius).contains(&f[j + 1]),
                "length {j}: {} m",
                f[j + 1]
            );
        }
    }

    #[test]
    fn two_starts_that_agree_end_the_search_on_a_class_i_record() {
        // Every start reaches one minimum on the Table 1 unit's records, so
        // the second agreeing with the first ends the search.
        let (r, fit) = default_fit(0, 40_000);
        let e = errors(fit, &r.synthetic.unit.linkage.to_vector());
        println!("starts {}: errors {:?} %", fit.starts_tried, e.map(|x| 100.0 * x));
        assert_eq!(fit.starts_tried, 2);
        assert!(e.iter().all(|e| e.abs() < 0.02), "{e:?}");
    }

    #[test]
    fn a_load_fit_asks_its_observer_within_the_fit_and_stops_when_told() {
        use bpu_ssp_core::identify::IdentifyError;
        use bpu_ssp_core::sensorless::load::from_load_observed;
        let r = drive_record(0, 40_000);
        let d = r.generate().unwrap();
        let rec = record(&d, r.synthetic.unit.linkage.crank_radius);
        let settings = LoadSettings::default();
        let mut asked = 0;
        let whole = from_load_observed(&rec, &settings, &mut || {
            asked += 1;
            true
        })
        .unwrap();
        // Asked at each start and walk, and answering on changes nothing.
        assert!(asked >= 2, "asked {asked} times");
        assert_eq!(&whole, &default_fit(0, 40_000).1);
        let mut calls = 0;
        let stopped = from_load_observed(&rec, &settings, &mut || {
            calls += 1;
            calls < 2
        });
        assert!(
            matches!(stopped, Err(SensorlessError::Identify(IdentifyError::Cancelled))),
            "{stopped:?}"
        );
        assert_eq!(calls, 2, "asked again after it said stop");
    }

    #[test]
    fn the_load_method_without_a_load_channel_is_a_typed_error() {
        let r = drive_record(0, 40_000);
        let d = r.generate().unwrap();
        let rec = Record {
            polished_rod_load_n: None,
            ..record(&d, r.synthetic.unit.linkage.crank_radius)
        };
        assert!(matches!(
            from_load(&rec, &LoadSettings::default()),
            Err(SensorlessError::Channel {
                channel: "polished_rod_load_n",
                ..
            })
        ));
        let short = Record {
            polished_rod_load_n: Some(&d.polished_rod_load_n[1..]),
            ..record(&d, r.synthetic.unit.linkage.crank_radius)
        };
        assert!(matches!(
            from_load(&short, &LoadSettings::default()),
            Err(SensorlessError::Channel { .. })
        ));
    }
}
