//! Accuracy, efficiency, coverage and seed independence of the field
//! preset on seeded field-like records of five units (random sensor zero,
//! both rotations, 1 to 3 turns, speed variation, realistic noise and
//! beam-angle spikes), judged against the truth and against the
//! Cramer-Rao bound of each record. Every seed is fixed.

use crate::common;

use bpu_ssp_core::identify::{identify_quietly, FrontArmMethod, IdentifyConfig, Verdict};
use bpu_ssp_core::synthetic::Noise;
use common::{cramer_rao, errors_percent, field_record, units};

const NAMES: [&str; 5] = ["L", "P", "H", "L_B", "L_A"];

#[test]
fn noisy_field_records_of_five_units_are_identified_within_one_and_a_half_percent() {
    let units = units();
    for seed in 0..25u64 {
        let unit = units[seed as usize % units.len()];
        let (s, c) = field_record(unit, 1000 + seed, true);
        let r = identify_quietly(
            &c.measurements(false).unwrap(),
            &IdentifyConfig::default().with_seed(seed),
        )
        .unwrap();
        assert_eq!(r.frame.rotation, s.frame.rotation, "seed {seed}: rotation");
        let d = (r.frame.bdc_reading_deg - s.frame.bdc_reading_deg + 540.0).rem_euclid(360.0) - 180.0;
        assert!(d.abs() < 0.2, "seed {seed}: crank zero off by {d} deg");
        for (name, err) in errors_percent(&r, &unit) {
            assert!(err < 1.5, "seed {seed}: {name} off by {err:.3} %");
        }
        // The five spikes, and rarely a sample of the noise's far tail.
        assert!(
            (5..=7).contains(&r.outliers.len()),
            "seed {seed}: {} outliers",
            r.outliers.len()
        );
        assert_eq!(
            r.quality.verdict,
            Verdict::Good,
            "seed {seed}: {:?}",
            r.quality.reasons
        );
    }
}

#[test]
fn clean_field_records_are_identified_within_a_hundredth_of_a_percent() {
    let units = units();
    for seed in 0..10u64 {
        let unit = units[seed as usize % units.len()];
        let (s, c) = field_record(unit, 2000 + seed, false);
        let r = identify_quietly(
            &c.measurements(false).unwrap(),
            &IdentifyConfig::default().with_seed(seed),
        )
        .unwrap();
        assert_eq!(r.frame.rotation, s.frame.rotation, "seed {seed}");
        for (name, err) in errors_percent(&r, &unit) {
            assert!(err < 0.01, "seed {seed}: {name} off by {err:.5} %");
        }
        assert_eq!(
            r.quality.verdict,
            Verdict::Good,
            "seed {seed}: {:?}",
            r.quality.reasons
        );
    }
}

#[test]
fn every_length_is_within_three_cramer_rao_deviations_of_the_truth() {
    let units = units();
    let mut ratios = Vec::new();
    for seed in 0..20u64 {
        let unit = units[seed as usize % units.len()];
        let (s, c) = field_record(unit, 3000 + seed, true);
        let bound = cramer_rao(&s, &c);
        let r = identify_quietly(
            &c.measurements(false).unwrap(),
            &IdentifyConfig::default().with_seed(seed),
        )
        .unwrap();
        let f = r.linkage.to_vector();
        let t = unit.linkage.to_vector();
        let mut errors: Vec<f64> = (0..4).map(|j| f[j + 1] - t[j + 1]).collect();
        errors.push(r.front_arm.as_ref().unwrap().front_arm - unit.front_arm);
        for j in 0..5 {
            let z = errors[j] / bound[j];
            ratios.push(z.abs());
            assert!(
                z.abs() < 3.0,
                "seed {seed}: {} off by {z:.2} Cramer-Rao deviations",
                NAMES[j]
            );
        }
    }
    let rms = (ratios.iter().map(|z| z * z).sum::<f64>() / ratios.len() as f64).sqrt();
    eprintln!(
        "RMS error over the Cramer-Rao bound: {rms:.3} ({} lengths)",
        ratios.len()
    );
    // An efficient estimator has an RMS of 1; this one stays near it.
    assert!(rms < 1.5, "{rms}");
}

#[test]
fn the_95_percent_intervals_hold_the_truth_in_at_least_90_percent_of_60_records() {
    let units = units();
    let mut held = [0usize; 5];
    let cases = 60;
    for seed in 0..cases as u64 {
        let unit = units[seed as usize % units.len()];
        let (_, c) = field_record(unit, 4000 + seed, true);
        let r = identify_quietly(
            &c.measurements(false).unwrap(),
            &IdentifyConfig::default().with_seed(seed),
        )
        .unwrap();
        let u = r.uncertainty.unwrap();
        let f = r.linkage.to_vector();
        let t = unit.linkage.to_vector();
        for j in 0..4 {
            if (f[j + 1] - t[j + 1]).abs() <= 1.96 * u.lengths[j + 1] {
                held[j] += 1;
            }
        }
        let la = r.front_arm.unwrap();
        if (la.front_arm - unit.front_arm).abs() <= 1.96 * la.std_error {
            held[4] += 1;
        }
    }
    eprintln!("intervals holding the truth, of {cases}: {held:?}");
    for (j, h) in held.iter().enumerate() {
        assert!(*h as f64 >= 0.9 * cases as f64, "{}: {h} of {cases}", NAMES[j]);
    }
}

#[test]
fn ten_seeds_give_the_same_answer_to_a_tenth_of_its_standard_error() {
    let unit = units()[2];
    let (_, c) = field_record(unit, 5000, true);
    let data = c.measurements(false).unwrap();
    let results: Vec<_> = (0..10)
        .map(|seed| identify_quietly(&data, &IdentifyConfig::default().with_seed(seed)).unwrap())
        .collect();
    let se = results[0].uncertainty.unwrap().lengths;
    for r in &results[1..] {
        let (a, b) = (results[0].linkage.to_vector(), r.linkage.to_vector());
        for j in 1..5 {
            assert!(
                (a[j] - b[j]).abs() < 0.1 * se[j],
                "{}: {} vs {} (standard error {})",
                NAMES[j - 1],
                a[j],
                b[j],
                se[j]
            );
        }
    }
}

#[test]
fn the_least_squares_front_arm_beats_eq_14_with_chauvenet_over_twenty_records() {
    let units = units();
    let (mut ls, mut ch) = (0.0, 0.0);
    for seed in 0..20u64 {
        let unit = units[seed as usize % units.len()];
        let (_, c) = field_record(unit, 6000 + seed, true);
        let data = c.measurements(false).unwrap();
        let config = IdentifyConfig::default().with_seed(seed);
        let a = identify_quietly(&data, &config).unwrap();
        let b = identify_quietly(&data, &config.with_front_arm_method(FrontArmMethod::Chauvenet)).unwrap();
        let e = |r: &bpu_ssp_core::identify::Identification| {
            let la = r.front_arm.as_ref().unwrap().front_arm;
            ((la - unit.front_arm) / unit.front_arm).powi(2)
        };
        ls += e(&a);
        ch += e(&b);
    }
    let (ls, ch) = ((ls / 20.0).sqrt() * 100.0, (ch / 20.0).sqrt() * 100.0);
    eprintln!("RMS relative error of L_A: least squares {ls:.4} %, eq 14 with Chauvenet {ch:.4} %");
    assert!(ls < ch, "least squares {ls} % vs Chauvenet {ch} %");
}

#[test]
fn a_declared_crank_zero_and_rotation_are_used_as_given() {
    use bpu_ssp_core::identify::FrameSpec;
    let unit = units()[1];
    let (s, c) = field_record(unit, 7000, true);
    let declared = c
        .measurements(false)
        .unwrap()
        .with_frame(FrameSpec {
            bdc_reading_deg: Some(s.frame.bdc_reading_deg),
            rotation: Some(s.frame.rotation),
        })
        .unwrap();
    let r = identify_quietly(&declared, &IdentifyConfig::default()).unwrap();
    assert!(!r.offset_estimated && !r.rotation_estimated);
    assert_eq!(r.frame, s.frame);
    assert_eq!(r.uncertainty.unwrap().bdc_reading_deg, 0.0);
    for (name, err) in errors_percent(&r, &unit) {
        assert!(err < 1.5, "{name} off by {err:.3} %");
    }
    // A wrong declaration is used too, and the fit says it does not fit.
    let wrong = c
        .measurements(false)
        .unwrap()
        .with_frame(FrameSpec {
            bdc_reading_deg: Some(s.frame.bdc_reading_deg + 20.0),
            rotation: Some(s.frame.rotation),
        })
        .unwrap();
    let r = identify_quietly(&wrong, &IdentifyConfig::default()).unwrap();
    assert!((r.frame.bdc_reading_deg - (s.frame.bdc_reading_deg + 20.0).rem_euclid(360.0)).abs() < 1e-9);
    assert_ne!(r.quality.verdict, Verdict::Good, "{:?}", r.quality.reasons);
}

#[test]
fn the_crank_radius_uncertainty_is_carried_into_every_length_it_scales() {
    let unit = units()[0];
    let (_, c) = field_record(unit, 8000, true);
    let data = c.measurements(false).unwrap();
    let sigma = 0.01;
    let a = identify_quietly(&data, &IdentifyConfig::default()).unwrap();
    let b = identify_quietly(
        &data.clone().with_crank_radius_std(sigma).unwrap(),
        &IdentifyConfig::default(),
    )
    .unwrap();
    let (ua, ub) = (a.uncertainty.unwrap(), b.uncertainty.unwrap());
    assert_eq!(ub.lengths[0], sigma);
    let x = a.linkage.to_vector();
    for j in 1..5 {
        let expected = (ua.lengths[j].powi(2) + (x[j] * sigma / x[0]).powi(2)).sqrt();
        assert!((ub.lengths[j] - expected).abs() < 1e-12 * expected, "{j}");
    }
    assert_eq!(
        ua.front_arm, ub.front_arm,
        "L_A is fixed in metres by the displacement"
    );
}

#[test]
fn records_of_ten_turns_and_of_0_9_turns_are_identified() {
    let unit = units()[3];
    for (turns, samples) in [(10.0, 4000), (0.95, 480)] {
        let (mut s, _) = field_record(unit, 9000, true);
        s.turns = turns;
        s.samples = samples;
        let c = s.generate().unwrap();
        let r = identify_quietly(&c.measurements(false).unwrap(), &IdentifyConfig::default()).unwrap();
        assert!((r.turns - turns).abs() < 0.01, "{}", r.turns);
        for (name, err) in errors_percent(&r, &unit) {
            assert!(err < 1.5, "{turns} turns: {name} off by {err:.3} %");
        }
    }
}

#[test]
fn heavier_noise_widens_the_intervals_rather_than_the_errors_past_them() {
    let unit = units()[0];
    let (mut s, _) = field_record(unit, 9100, true);
    s.noise = Noise {
        beam_angle_deg: 0.2,
        crank_angle_deg: 0.8,
        displacement_m: 0.02,
    };
    let c = s.generate().unwrap();
    let r = identify_quietly(&c.measurements(false).unwrap(), &IdentifyConfig::default()).unwrap();
    let u = r.uncertainty.unwrap();
    let f = r.linkage.to_vector();
    let t = unit.linkage.to_vector();
    for j in 1..5 {
        assert!((f[j] - t[j]).abs() < 3.0 * u.lengths[j], "{}", NAMES[j - 1]);
    }
    let n = r.noise.unwrap();
    assert!(
        (n.beam_angle_deg - 0.2).abs() < 0.04 && (n.crank_angle_deg - 0.8).abs() < 0.2,
        "{n:?}"
    );
}

/// A noisy field record (as [`field_record`]) of `unit`, a unit of `class`.
fn library_record(
    unit: bpu_ssp_core::model::PumpingUnit,
    class: bpu_ssp_core::model::LeverClass,
    seed: u64,
) -> bpu_ssp_core::synthetic::SyntheticCycle {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut s = bpu_ssp_core::synthetic::Synthetic::of(unit);
    s.class = class;
    s.frame = common::random_frame(&mut rng);
    s.start_phase_deg = rng.random_range(0.0..360.0);
    s.turns = rng.random_range(1.0..2.0);
    s.samples = (511.0 * s.turns).round() as usize;
    s.speed_variation = rng.random_range(0.0..0.08);
    s.noise = Noise::REALISTIC;
    s.seed = seed;
    s.generate().expect("valid settings")
}

/// A library unit on its crank hole `hole` (0-based) as a pumping unit.
fn library_unit(u: &LibraryUnit, hole: usize) -> bpu_ssp_core::model::PumpingUnit {
    bpu_ssp_core::model::PumpingUnit {
        linkage: u.linkage(hole).unwrap(),
        front_arm: bpu_ssp_core::model::api11e::metres(u.a.value_in),
    }
}

use bpu_ssp_core::unit_library::{LibraryUnit, UnitLibrary};

#[test]
fn every_built_in_unit_is_named_with_its_crank_hole_from_a_noisy_field_record() {
    let library = UnitLibrary::built_in();
    // Entries of one geometry (a catalogue lists a structure under several
    // gearboxes) cannot be told apart by any record: one record a geometry,
    // its hole taken in turn.
    let mut geometries: Vec<&LibraryUnit> = Vec::new();
    for u in library.units() {
        if !geometries.iter().any(|g| g.same_geometry(u)) {
            geometries.push(u);
        }
    }
    // 14 of Guo's table (the last two rows differ by their second hole
    // alone), the C-320D and the Mark II.
    assert_eq!(geometries.len(), 16);
    for (n, truth) in geometries.iter().enumerate() {
        let hole = n % truth.holes.len();
        let c = library_record(library_unit(truth, hole), truth.class, 7000 + n as u64);
        let id = identify_quietly(
            &c.measurements(false).unwrap(),
            &IdentifyConfig::default().with_seed(n as u64),
        )
        .unwrap();
        let m = library.match_identification(&id, None).unwrap();
        let best = m
            .best()
            .unwrap_or_else(|| panic!("{}: nothing within 3: {:?}", truth.designation, m));
        let found = &library.units()[best.unit_index];
        assert!(
            found.same_geometry(truth) && best.hole == hole + 1,
            "{} on R{}: matched {} on R{} at {:.2} se",
            truth.designation,
            hole + 1,
            best.designation,
            best.hole,
            best.distance_se
        );
        assert_eq!(m.lengths, ["P", "K", "H_minus_G", "C", "A"]);
        assert!(m.warnings.is_empty(), "{:?}", m.warnings);
    }
}

#[test]
fn a_geometry_that_is_no_unit_of_the_library_fits_none_within_3() {
    // The paper's Table 1 unit: A 143.3, C 108.1 in, no catalogued unit.
    let library = UnitLibrary::built_in();
    let (_, c) = field_record(bpu_ssp_core::model::PumpingUnit::TABLE1, 7100, true);
    let id = identify_quietly(&c.measurements(false).unwrap(), &IdentifyConfig::default()).unwrap();
    let m = library.match_identification(&id, None).unwrap();
    assert!(!m.fits && m.best().is_none(), "{m:?}");
    assert!(m.candidates[0].distance_se > 3.0);
    assert!(m.to_string().contains("no unit of the library within 3"), "{m}");
}

#[test]
fn a_declared_designation_the_geometry_contradicts_warns_naming_both() {
    let library = UnitLibrary::built_in();
    let c320 = library
        .units()
        .iter()
        .find(|u| u.designation == "C-320D-256-120")
        .unwrap();
    let c = library_record(library_unit(c320, 0), c320.class, 7200);
    let id = identify_quietly(&c.measurements(false).unwrap(), &IdentifyConfig::default()).unwrap();
    let m = library.match_identification(&id, Some("C-114D-133-54")).unwrap();
    assert_eq!(m.best().unwrap().designation, "C-320D-256-120");
    assert_eq!(m.warnings.len(), 1, "{:?}", m.warnings);
    let w = &m.warnings[0];
    assert!(
        w.contains("declared api_designation C-114D-133-54") && w.contains("nearest unit is C-320D-256-120"),
        "{w}"
    );
    // The right designation, or one of the same geometry, says nothing.
    assert!(library
        .match_identification(&id, Some("C-320D-256-120"))
        .unwrap()
        .warnings
        .is_empty());
    // A Class III designation on a Class I unit is named too.
    let w = library
        .match_identification(&id, Some("M-912D-365-168"))
        .unwrap()
        .warnings;
    assert!(
        w.len() == 1 && w[0].contains("M-912D-365-168") && w[0].contains("C-320D-256-120"),
        "{w:?}"
    );
}

#[test]
fn a_wrong_declared_crank_hole_is_found_from_the_shape_and_named() {
    // A C-114D-133-54 on its middle hole (20 in) declared on its longest
    // (24 in): every length comes out 20 % long, but the shape and the
    // front arm (measured in metres) name the hole it is on.
    let library = UnitLibrary::built_in();
    let u = &library.units()[0];
    assert_eq!(u.designation, "C-114D-133-54");
    let c = library_record(library_unit(u, 1), u.class, 7300);
    let data = bpu_ssp_core::identify::Measurements::new(
        c.beam_angle_deg.clone(),
        c.crank_angle_deg.clone(),
        Some(c.displacement_m.clone()),
        None,
        bpu_ssp_core::model::api11e::metres(24.0),
    )
    .unwrap();
    let id = identify_quietly(&data, &IdentifyConfig::default()).unwrap();
    let m = library.match_identification(&id, None).unwrap();
    let best = m.best().unwrap_or_else(|| panic!("{m:?}"));
    assert!(
        library.units()[best.unit_index].same_geometry(u) && best.hole == 2,
        "{m:?}"
    );
    assert!(
        m.warnings
            .iter()
            .any(|w| w.contains("R2 = 20 in") && w.contains("declared is 24.00 in")),
        "{:?}",
        m.warnings
    );
}
