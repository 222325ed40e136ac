//! Changes of a well between two of its records, on simulated wells: a
//! crank pin moved to the next hole with the declared radius unchanged, a
//! crank-angle sensor re-mounted 30 deg away and counterweights moved by
//! 10 % of the moment are each found at the first record after the
//! change, as the right kind, as are a beam-angle sensor turned around
//! (its sign flipped) and a well's id given to a unit of the other lever
//! class; and repeat records of unchanged units raise
//! no more false alarms than the significance (0.27 %) implies.

use crate::common;

use bpu_ssp_core::changes::{compare, grade, length_chi_square, ChangeKind, Snapshot, SIGNIFICANCE};
use bpu_ssp_core::identify::{identify_quietly, Identification, IdentifyConfig, Source, Verdict};
use bpu_ssp_core::model::{CrankFrame, LeverClass, PumpingUnit, Rotation, TiltConvention};
use bpu_ssp_core::synthetic::{Noise, Synthetic};
use bpu_ssp_core::torque::{
    analyse_record, LoadChannelsRecord, LoadModel, RecordTorque, TorqueAnalysis, UnitData,
};
use rand::{Rng, SeedableRng};
use rayon::prelude::*;

/// One record of `unit` in `frame` with realistic noise, 1.5 turns,
/// declared crank radius `declared_r`.
fn record(unit: PumpingUnit, frame: CrankFrame, declared_r: f64, seed: u64) -> Identification {
    let s = Synthetic::of(unit);
    record_of(s, frame, declared_r, seed)
}

/// One record of `s`'s unit, lever class and tilt sensor in `frame`, with
/// the displacement (so that the class and the sign are estimated),
/// realistic noise, 1.5 turns, declared crank radius `declared_r`.
fn record_of(mut s: Synthetic, frame: CrankFrame, declared_r: f64, seed: u64) -> Identification {
    s.frame = frame;
    s.turns = 1.5;
    s.samples = 767;
    s.start_phase_deg = (seed as f64 * 37.0) % 360.0;
    s.speed_variation = 0.04;
    s.noise = Noise::REALISTIC;
    s.seed = seed;
    let c = s.generate().unwrap();
    let m = bpu_ssp_core::identify::Measurements::new(
        c.beam_angle_deg.clone(),
        c.crank_angle_deg.clone(),
        Some(c.displacement_m.clone()),
        None,
        declared_r,
    )
    .unwrap();
    identify_quietly(&m, &IdentifyConfig::default().with_seed(seed)).unwrap()
}

fn snapshot<'a>(id: &'a Identification, torque: Option<&'a TorqueAnalysis>) -> Snapshot<'a> {
    Snapshot {
        identification: id,
        torque,
        crank_measured: true,
        implied_moment_n_m: None,
        drive_ratio: None,
    }
}

/// The kinds of change found and the lengths' chi^2.
fn kinds(earlier: &Identification, current: &Identification) -> (Vec<ChangeKind>, f64) {
    let (a, b) = (snapshot(earlier, None), snapshot(current, None));
    assert!(b.comparable_with(&a));
    (
        compare(&a, &b, None).iter().map(|c| c.kind).collect(),
        length_chi_square(&a, &b).unwrap(),
    )
}

const FRAME: CrankFrame = CrankFrame {
    bdc_reading_deg: 40.0,
    rotation: Rotation::Clockwise,
};

#[test]
fn a_crank_pin_moved_to_the_next_hole_is_a_geometry_change_with_the_radius_that_explains_it() {
    // The C-320D-256-120 of the accuracy tests on its 42.01 in hole, then
    // on the next, 37 in, with the declared radius left at 42.01 in.
    let before = common::units()[1];
    let mut after = before;
    after.linkage.crank_radius = 37.0 * 0.0254;
    let declared = before.linkage.crank_radius;
    let first = record(before, FRAME, declared, 11);
    let second = record(after, FRAME, declared, 12);
    let (a, b) = (snapshot(&first, None), snapshot(&second, None));
    let changes = compare(&a, &b, None);
    let geometry = changes
        .iter()
        .find(|c| c.kind == ChangeKind::Geometry)
        .unwrap_or_else(|| panic!("{changes:?}"));
    let r = geometry.crank_radius.expect("one factor explains a moved pin");
    let truth = after.linkage.crank_radius;
    println!(
        "explaining radius {:.4} m, interval {:.4} to {:.4}, truth {truth:.4}; p {:e}",
        r.crank_radius_m,
        r.interval_95_m.0,
        r.interval_95_m.1,
        geometry.p_value.unwrap()
    );
    assert!(
        r.interval_95_m.0 <= truth && truth <= r.interval_95_m.1,
        "{r:?} vs {truth}"
    );
    assert!(geometry.p_value.unwrap() < SIGNIFICANCE);
    assert!(geometry.check.contains("another hole"), "{}", geometry.check);
    // Nothing else moved.
    assert!(
        changes.iter().all(|c| c.kind == ChangeKind::Geometry),
        "{changes:?}"
    );
}

#[test]
fn a_poor_record_is_compared_with_nothing_and_a_found_crank_angle_not_with_a_measured_one() {
    let unit = PumpingUnit::TABLE1;
    let r = unit.linkage.crank_radius;
    let good = record(unit, FRAME, r, 61);
    let mut poor = record(unit, FRAME, r, 62);
    assert!(snapshot(&poor, None).comparable_with(&snapshot(&good, None)));
    poor.quality.verdict = bpu_ssp_core::identify::Verdict::Poor;
    assert!(!snapshot(&poor, None).comparable_with(&snapshot(&good, None)));
    assert!(!snapshot(&good, None).comparable_with(&snapshot(&poor, None)));
    let found = Snapshot {
        crank_measured: false,
        ..snapshot(&good, None)
    };
    assert!(!found.comparable_with(&snapshot(&good, None)));
}

#[test]
fn lengths_moved_apart_are_a_geometry_change_without_a_radius_to_explain_them() {
    let before = PumpingUnit::TABLE1;
    let mut after = before;
    after.linkage.rear_arm *= 1.05;
    let r = before.linkage.crank_radius;
    let first = record(before, FRAME, r, 21);
    let second = record(after, FRAME, r, 22);
    let changes = compare(&snapshot(&first, None), &snapshot(&second, None), None);
    let geometry = changes
        .iter()
        .find(|c| c.kind == ChangeKind::Geometry)
        .unwrap_or_else(|| panic!("{changes:?}"));
    assert!(geometry.crank_radius.is_none(), "{geometry:?}");
}

#[test]
fn a_crank_sensor_re_mounted_30_deg_away_is_a_crank_frame_change() {
    let unit = PumpingUnit::TABLE1;
    let r = unit.linkage.crank_radius;
    let first = record(unit, FRAME, r, 31);
    let moved = CrankFrame::new(FRAME.bdc_reading_deg + 30.0, FRAME.rotation);
    let second = record(unit, moved, r, 32);
    let changes = compare(&snapshot(&first, None), &snapshot(&second, None), None);
    assert_eq!(
        changes.iter().map(|c| c.kind).collect::<Vec<_>>(),
        [ChangeKind::CrankFrame],
        "{changes:?}"
    );
    let m = &changes[0].moved[0];
    assert_eq!(m.name, "bdc_reading_deg");
    assert!((m.difference.abs() - 30.0).abs() < 1.0, "{m:?}");
}

#[test]
fn a_re_mounted_sensor_is_flagged_at_the_first_job_after_it_and_not_again() {
    let unit = PumpingUnit::TABLE1;
    let r = unit.linkage.crank_radius;
    let moved = CrankFrame::new(FRAME.bdc_reading_deg + 30.0, FRAME.rotation);
    let jobs: Vec<Identification> = [(FRAME, 71), (FRAME, 72), (moved, 73), (moved, 74)]
        .into_iter()
        .map(|(frame, seed)| record(unit, frame, r, seed))
        .collect();
    let found: Vec<Vec<ChangeKind>> = jobs.windows(2).map(|w| kinds(&w[0], &w[1]).0).collect();
    assert_eq!(found, [vec![], vec![ChangeKind::CrankFrame], vec![]]);
}

#[test]
fn a_beam_angle_sensor_turned_around_is_a_tilt_sign_change_and_nothing_else() {
    // The Table 1 unit read with the pitman's end up, then by the same
    // sensor turned around: it now reads the horsehead's end up, the beam
    // angle's sign flipped.
    let unit = PumpingUnit::TABLE1;
    let r = unit.linkage.crank_radius;
    let mut s = Synthetic::of(unit);
    s.tilt = TiltConvention::PitmanEndUp;
    let first = record_of(s.clone(), FRAME, r, 91);
    s.tilt = TiltConvention::HorseheadUp;
    let second = record_of(s, FRAME, r, 92);
    for (id, tilt) in [
        (&first, TiltConvention::PitmanEndUp),
        (&second, TiltConvention::HorseheadUp),
    ] {
        assert_eq!(id.lever.tilt_source, Source::Estimated, "{:?}", id.lever);
        assert_eq!(
            id.lever.beam_sign,
            tilt.beam_sign(LeverClass::I),
            "{:?}",
            id.lever
        );
    }
    let (a, b) = (snapshot(&first, None), snapshot(&second, None));
    assert!(b.comparable_with(&a));
    let changes = compare(&a, &b, None);
    assert_eq!(
        changes.iter().map(|c| c.kind).collect::<Vec<_>>(),
        [ChangeKind::TiltSign],
        "{changes:?}"
    );
    let m = &changes[0].moved[0];
    assert_eq!((m.name, m.before, m.after), ("beam_sign", 1.0, -1.0), "{m:?}");
    // The sensor's sign does not question the lengths: the verdict stays.
    let mut quality = second.quality.clone();
    assert!(grade(&mut quality, &changes).is_empty());
    assert_eq!(quality.verdict, second.quality.verdict);
}

#[test]
fn a_well_id_now_on_a_class_iii_unit_after_class_i_ones_is_a_lever_class_change_and_at_most_questionable() {
    // Two records of a conventional (Class I) unit, then the well's id
    // given to a record of a Mark II (Class III).
    let conventional = common::units()[1];
    let mark_ii = common::MARK_II.unit(0);
    let class_i: Vec<Identification> = [(101, FRAME), (102, FRAME)]
        .into_iter()
        .map(|(seed, frame)| record(conventional, frame, conventional.linkage.crank_radius, seed))
        .collect();
    let mut s = Synthetic::of(mark_ii);
    s.class = LeverClass::III;
    let class_iii = record_of(s, FRAME, mark_ii.linkage.crank_radius, 103);
    for id in &class_i {
        assert_eq!(id.lever.class, Some(LeverClass::I), "{:?}", id.lever);
    }
    assert_eq!(
        class_iii.lever.class,
        Some(LeverClass::III),
        "{:?}",
        class_iii.lever
    );
    assert_eq!(class_iii.lever.class_source, Source::Estimated);
    assert_eq!(
        class_iii.quality.verdict,
        Verdict::Good,
        "{:?}",
        class_iii.warnings
    );
    assert!(
        kinds(&class_i[0], &class_i[1]).0.is_empty(),
        "the same unit twice"
    );

    let (a, b) = (snapshot(&class_i[1], None), snapshot(&class_iii, None));
    assert!(b.comparable_with(&a));
    let changes = compare(&a, &b, Some(&snapshot(&class_i[0], None)));
    let found: Vec<ChangeKind> = changes.iter().map(|c| c.kind).collect();
    assert!(found.contains(&ChangeKind::LeverClass), "{changes:?}");
    let class = changes.iter().find(|c| c.kind == ChangeKind::LeverClass).unwrap();
    let m = &class.moved[0];
    assert_eq!((m.name, m.before, m.after), ("lever_class", 1.0, 3.0), "{m:?}");
    // Another unit's frame says nothing of the first's sensor.
    assert!(!found.contains(&ChangeKind::CrankFrame), "{changes:?}");
    let mut quality = class_iii.quality.clone();
    let reasons = grade(&mut quality, &changes);
    assert_eq!(quality.verdict, Verdict::Questionable, "{reasons:?}");
    assert!(reasons.iter().any(|r| r.contains("lever class")), "{reasons:?}");
}

/// A record of the Table 1 unit with a load channel and motor power from
/// the rod-string model, counterbalance moment `moment_n_m`, and its
/// identification and torque analysis.
fn torque_record(moment_n_m: f64, seed: u64) -> (Identification, TorqueAnalysis) {
    let mut s = Synthetic::table1();
    s.samples = 720;
    s.turns = 2.0;
    s.noise = Noise::REALISTIC;
    s.frame = FRAME;
    s.seed = seed;
    let cycle = s.generate().unwrap();
    let model = LoadModel {
        load_noise_n: 300.0,
        ..LoadModel::example(moment_n_m, 4.0).unwrap()
    };
    let l = common::shared_load_channels(&cycle, &model, seed).unwrap();
    let measurements = cycle.measurements(false).unwrap();
    let record = RecordTorque::new(
        measurements.len(),
        LoadChannelsRecord {
            polished_rod_load_n: l.polished_rod_load_n,
            time_s: Some(l.time_s),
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
    (id, a)
}

#[test]
fn counterweights_moved_by_a_tenth_of_the_moment_are_a_counterbalance_change() {
    let (id1, t1) = torque_record(60_000.0, 41);
    let (id2, t2) = torque_record(66_000.0, 42);
    let changes = compare(&snapshot(&id1, Some(&t1)), &snapshot(&id2, Some(&t2)), None);
    let kinds: Vec<ChangeKind> = changes.iter().map(|c| c.kind).collect();
    assert!(kinds.contains(&ChangeKind::Counterbalance), "{changes:?}");
    assert!(
        !kinds.contains(&ChangeKind::Geometry) && !kinds.contains(&ChangeKind::CrankFrame),
        "{changes:?}"
    );
    let cb = changes
        .iter()
        .find(|c| c.kind == ChangeKind::Counterbalance)
        .unwrap();
    let m = &cb.moved[0];
    assert_eq!(m.name, "max_moment_n_m");
    assert!((m.difference - 6_000.0).abs() < 1_500.0, "{m:?}");
}

#[test]
fn a_gearbox_loading_grown_since_the_first_job_is_a_loading_change() {
    // This card is balanced best below 60 kN m: weights added up to
    // 80 kN m overbalance it, and the loading grows.
    let (id1, t1) = torque_record(60_000.0, 81);
    let (id2, t2) = torque_record(80_000.0, 82);
    let (first, current) = (snapshot(&id1, Some(&t1)), snapshot(&id2, Some(&t2)));
    let changes = compare(&first, &current, Some(&first));
    let loading = changes
        .iter()
        .find(|c| c.kind == ChangeKind::Loading)
        .unwrap_or_else(|| panic!("{changes:?}"));
    let m = &loading.moved[0];
    assert!(m.after > m.before && m.std_errors.unwrap() > 3.0, "{m:?}");
    // Compared the other way, the loading fell: no change of it.
    let back = compare(&current, &first, Some(&current));
    assert!(back.iter().all(|c| c.kind != ChangeKind::Loading), "{back:?}");
}

#[test]
fn a_loading_grown_is_not_told_between_a_torque_with_the_rotary_term_and_one_without() {
    // The first job's torque as a build without the rotary term, or a
    // record without a J, gave it.
    let (id1, mut t1) = torque_record(60_000.0, 81);
    let (id2, t2) = torque_record(80_000.0, 82);
    assert!(t1.rotary.is_some() && t2.rotary.is_some());
    t1.rotary = None;
    let (first, current) = (snapshot(&id1, Some(&t1)), snapshot(&id2, Some(&t2)));
    let changes = compare(&first, &current, Some(&first));
    assert!(
        changes.iter().all(|c| c.kind != ChangeKind::Loading),
        "{changes:?}"
    );
}

#[test]
fn a_loading_is_not_told_where_either_job_had_no_gearbox_rating() {
    let (id1, t1) = torque_record(60_000.0, 81);
    let (id2, t2) = torque_record(80_000.0, 82);
    for unrated_first in [true, false] {
        let (mut a, mut b) = (t1.clone(), t2.clone());
        if unrated_first {
            a.loading = None;
        } else {
            b.loading = None;
        }
        let (first, current) = (snapshot(&id1, Some(&a)), snapshot(&id2, Some(&b)));
        let changes = compare(&first, &current, Some(&first));
        assert!(
            changes.iter().all(|c| c.kind != ChangeKind::Loading),
            "{changes:?}"
        );
    }
}

#[test]
fn the_same_counterbalance_on_a_second_record_is_no_counterbalance_change() {
    let (id1, t1) = torque_record(60_000.0, 51);
    let (id2, t2) = torque_record(60_000.0, 52);
    let changes = compare(
        &snapshot(&id1, Some(&t1)),
        &snapshot(&id2, Some(&t2)),
        Some(&snapshot(&id1, Some(&t1))),
    );
    assert!(changes.is_empty(), "{changes:?}");
}

/// The largest count `k` with `P(X >= k) >= tail` for `X ~ Bin(n, p)`:
/// more alarms than this are unlikely (below `tail`) if the rate is `p`.
fn binomial_upper(n: usize, p: f64, tail: f64) -> usize {
    let mut pmf = (1.0 - p).powi(n as i32);
    let mut cdf = pmf;
    let mut k = 0;
    while 1.0 - cdf >= tail {
        pmf *= (n - k) as f64 / (k + 1) as f64 * p / (1.0 - p);
        cdf += pmf;
        k += 1;
    }
    k
}

#[test]
fn repeat_records_of_unchanged_units_raise_no_more_false_alarms_than_the_significance_implies() {
    let n = 200;
    let units = common::units();
    let found: Vec<(Vec<ChangeKind>, f64)> = (0..n as u64)
        .into_par_iter()
        .map(|i| {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7_000 + i);
            let unit = units[(i as usize) % units.len()];
            let frame = common::random_frame(&mut rng);
            let r = unit.linkage.crank_radius;
            let seed = rng.random::<u32>() as u64;
            let a = record(unit, frame, r, seed);
            let b = record(unit, frame, r, seed + 1);
            kinds(&a, &b)
        })
        .collect();
    let alarms: Vec<&Vec<ChangeKind>> = found.iter().map(|f| &f.0).collect();
    let mean_chi2 = found.iter().map(|f| f.1).sum::<f64>() / n as f64;
    let count = |k: ChangeKind| alarms.iter().filter(|a| a.contains(&k)).count();
    let (geometry, frame) = (count(ChangeKind::Geometry), count(ChangeKind::CrankFrame));
    let discrete = count(ChangeKind::TiltSign) + count(ChangeKind::LeverClass);
    // Per numeric kind, at the 0.1 % tail of Bin(200, 0.0027).
    let allowed = binomial_upper(n, SIGNIFICANCE, 1e-3);
    println!(
        "{n} pairs of unchanged records: geometry {geometry}, crank_frame {frame}, tilt/class {discrete} \
         false alarms; {allowed} allowed per kind; the lengths' chi^2 averages {mean_chi2:.2} (4 if the \
         covariances are right)"
    );
    // Intervals far too wide would raise no alarm and find no change
    // either: the mean of chi^2 with 4 degrees of freedom is 4, and that
    // of 200 draws has a standard error of 0.2.
    assert!((2.5..6.0).contains(&mean_chi2), "{mean_chi2}");
    assert!(geometry <= allowed, "{geometry} > {allowed}");
    assert!(frame <= allowed, "{frame} > {allowed}");
    assert_eq!(discrete, 0);
}

#[test]
fn repeat_torque_records_of_an_unchanged_well_raise_no_more_counterbalance_or_loading_alarms_than_implied() {
    let n = 200;
    let alarms: Vec<Vec<ChangeKind>> = (0..n as u64)
        .into_par_iter()
        .map(|i| {
            let (id1, t1) = torque_record(60_000.0, 9_000 + 2 * i);
            let (id2, t2) = torque_record(60_000.0, 9_001 + 2 * i);
            let (a, b) = (snapshot(&id1, Some(&t1)), snapshot(&id2, Some(&t2)));
            compare(&a, &b, Some(&a)).iter().map(|c| c.kind).collect()
        })
        .collect();
    let count = |k: ChangeKind| alarms.iter().filter(|a| a.contains(&k)).count();
    let (cb, loading) = (count(ChangeKind::Counterbalance), count(ChangeKind::Loading));
    let allowed = binomial_upper(n, SIGNIFICANCE, 1e-3);
    println!("{n} pairs of unchanged torque records: counterbalance {cb}, loading {loading} false alarms; {allowed} allowed per kind");
    assert!(cb <= allowed, "{cb} > {allowed}");
    assert!(loading <= allowed, "{loading} > {allowed}");
}

#[test]
fn the_binomial_tolerance_is_the_count_the_significance_makes_unlikely() {
    // Bin(200, 0.0027): mean 0.54; P(X >= 4) = 0.0022, P(X >= 5) = 0.00026.
    assert_eq!(binomial_upper(200, 0.0027, 1e-3), 4);
}
