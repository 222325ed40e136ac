//! Class III units (Mark II, air-balanced) and tilt sensors of either sign:
//! the kinematics against a published Mark II and an independent statics
//! formulation, and the identification of noisy records of both classes
//! against the Cramer-Rao bound, with the class and the sign found or
//! reported undetermined.

use crate::common;

use bpu_ssp_core::identify::{identify_quietly, IdentifyConfig, LeverSpec, Source, Verdict};
use bpu_ssp_core::model::api11e::inches;
use bpu_ssp_core::model::{
    CrankAngleReference, Kinematics, LeverClass, PumpingUnit, Rotation, TiltConvention, UnitMotion, UnitType,
};
use bpu_ssp_core::synthetic::{Noise, Synthetic};
use common::{cramer_rao, errors_percent, random_frame, MARK_II};

fn motion(unit: &PumpingUnit, class: LeverClass, rotation: Rotation) -> UnitMotion {
    UnitMotion::new(
        Kinematics::new(unit.linkage).unwrap(),
        unit.front_arm,
        class,
        rotation,
    )
}

#[test]
fn the_mark_ii_strokes_computed_from_its_letters_are_its_designations() {
    for (hole, (_, stroke)) in MARK_II.holes.iter().enumerate() {
        let m = motion(&MARK_II.unit(hole), LeverClass::III, Rotation::Counterclockwise);
        let computed = inches(m.stroke_length());
        println!("Mark II hole {hole}: stroke {computed:.2} in, designation {stroke} in");
        // The catalogue rounds each stroke to the inch.
        assert!(
            (computed - stroke).abs() < 1.0,
            "hole {hole}: {computed} in vs {stroke} in"
        );
    }
}

#[test]
fn a_mark_ii_turning_counterclockwise_takes_about_195_deg_up_and_165_deg_down() {
    // Manufacturers state an upstroke of about 195 deg and a downstroke of
    // about 165 deg for the Mark II, which turns counterclockwise (well on
    // the right) only: production-technology.org, "Types of rod pumping
    // units" (Mark II unit).
    for hole in 0..3 {
        let m = motion(&MARK_II.unit(hole), LeverClass::III, Rotation::Counterclockwise);
        let up = m.upstroke_crank_angle_deg();
        println!(
            "Mark II hole {hole}: upstroke {up:.1} deg, downstroke {:.1} deg",
            360.0 - up
        );
        assert!((190.0..=200.0).contains(&up), "hole {hole}: upstroke {up} deg");
        // Turned the wrong way, the same unit would be quick on the upstroke.
        let wrong = motion(&MARK_II.unit(hole), LeverClass::III, Rotation::Clockwise);
        assert!((wrong.upstroke_crank_angle_deg() - (360.0 - up)).abs() < 1e-9);
    }
}

/// API 11E's drawing of a unit with the well on the right: the crankshaft
/// at the origin; the centre bearing O at (I, H - G) for Class I (behind
/// the crankshaft, away from the well is to the left, so I counts toward
/// the crankshaft from behind) and at (-I, H - G) for Class III (the
/// bearing at the beam's rear, I measured toward the horsehead); the
/// crank pin at `theta_deg` from 12 o'clock in the direction of
/// `rotation`; the equalizer bearing B where the circles of radius C about
/// O and P about the pin meet, on the crank's side of O. Returns (pin, O,
/// B, horsehead).
fn drawing(u: &Letters, class: LeverClass, theta_deg: f64, rotation: Rotation) -> [[f64; 2]; 4] {
    let t = theta_deg.to_radians();
    let side = match rotation {
        Rotation::Clockwise => 1.0,
        Rotation::Counterclockwise => -1.0,
    };
    let pin = [side * u.r * t.sin(), u.r * t.cos()];
    let o = match class {
        LeverClass::I => [u.i, u.h_minus_g],
        LeverClass::III => [-u.i, u.h_minus_g],
    };
    let (dx, dy) = (pin[0] - o[0], pin[1] - o[1]);
    let d = dx.hypot(dy);
    let along = (u.c * u.c - u.p * u.p + d * d) / (2.0 * d);
    let across = (u.c * u.c - along * along).sqrt();
    let m = [o[0] + along * dx / d, o[1] + along * dy / d];
    let b1 = [m[0] + across * dy / d, m[1] - across * dx / d];
    let b2 = [m[0] - across * dy / d, m[1] + across * dx / d];
    // B lies on the crankshaft's side of O: behind it for Class I, ahead
    // of it for Class III.
    let b = match class {
        LeverClass::I => {
            if b1[0] < b2[0] {
                b1
            } else {
                b2
            }
        }
        LeverClass::III => {
            if b1[0] > b2[0] {
                b1
            } else {
                b2
            }
        }
    };
    let along_beam = [(b[0] - o[0]) / u.c, (b[1] - o[1]) / u.c];
    // The horsehead is across the pivot from B on Class I, beyond B on
    // Class III.
    let toward = match class {
        LeverClass::I => -1.0,
        LeverClass::III => 1.0,
    };
    let head = [
        o[0] + toward * u.a * along_beam[0],
        o[1] + toward * u.a * along_beam[1],
    ];
    [pin, o, b, head]
}

#[derive(Clone, Copy)]
struct Letters {
    a: f64,
    c: f64,
    i: f64,
    h_minus_g: f64,
    p: f64,
    r: f64,
}

fn letters(unit: &PumpingUnit) -> Letters {
    let l = unit.linkage;
    Letters {
        a: inches(unit.front_arm),
        c: inches(l.rear_arm),
        i: inches(l.horizontal_offset()),
        h_minus_g: inches(l.height),
        p: inches(l.link_length),
        r: inches(l.crank_radius),
    }
}

fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

/// The torque factor (in) by statics in the drawing, sharing nothing with
/// the core but the letters: a unit load at the horsehead is held about O
/// by the pitman's force along the pitman (tension in Class I, thrust in
/// Class III), which acts on the crank pin; the torque factor is the
/// torque the gearbox must supply against it in the direction of rotation,
/// per unit load.
fn statics_torque_factor(u: &Letters, class: LeverClass, theta_deg: f64, rotation: Rotation) -> f64 {
    let [pin, o, b, head] = drawing(u, class, theta_deg, rotation);
    let along = [(b[0] - pin[0]) / u.p, (b[1] - pin[1]) / u.p];
    // The rod hangs from the horsehead's arc, so a unit load acts with arm
    // A about O, turning the beam horsehead-down. The moments of it and of
    // the force f * along at B balance: f = -M_load / (r_B x along).
    let m_load = u.a * cross([head[0] - o[0], head[1] - o[1]], [0.0, -1.0]).signum();
    let f = -m_load / cross([b[0] - o[0], b[1] - o[1]], along);
    // The pitman pushes the pin with -f along; its torque about the
    // crankshaft, counterclockwise positive.
    let on_crank = cross(pin, [-f * along[0], -f * along[1]]);
    let ccw = match rotation {
        Rotation::Counterclockwise => 1.0,
        Rotation::Clockwise => -1.0,
    };
    -ccw * on_crank
}

#[test]
fn the_torque_factor_is_the_statics_one_every_15_deg_in_both_classes_and_rotations() {
    let units = [
        ("Mark II M-912D-365-168", MARK_II.unit(0), LeverClass::III),
        ("Table 1 mirrored", PumpingUnit::TABLE1, LeverClass::III),
        ("Table 1", PumpingUnit::TABLE1, LeverClass::I),
    ];
    for (name, unit, class) in units {
        let u = letters(&unit);
        for rotation in Rotation::BOTH {
            let m = motion(&unit, class, rotation);
            let frame = m.crank_frame(CrankAngleReference::TwelveOClock);
            for step in 0..24 {
                let theta = 15.0 * f64::from(step);
                let phi = frame.to_paper(theta);
                let tf = inches(m.torque_factor(phi));
                let want = statics_torque_factor(&u, class, theta, rotation);
                assert!(
                    (tf - want).abs() < 1e-6 * u.a,
                    "{name} {rotation:?} at {theta} deg: {tf} in vs statics {want} in"
                );
                // And the beam angle of arm C above the horizontal.
                let [_, o, b, _] = drawing(&u, class, theta, rotation);
                let beam = (b[1] - o[1]).atan2((b[0] - o[0]).abs()).to_degrees();
                let model = m.kinematics().beam_angle(phi).to_degrees();
                assert!(
                    (beam - model).abs() < 1e-9,
                    "{name} {rotation:?} at {theta}: {beam} vs {model}"
                );
            }
        }
    }
}

#[test]
fn the_torque_factor_integrates_to_the_stroke_on_a_class_iii_upstroke() {
    let unit = MARK_II.unit(1);
    let m = motion(&unit, LeverClass::III, Rotation::Counterclockwise);
    let frame = m.crank_frame(CrankAngleReference::BottomDeadCentre);
    let up = m.upstroke_crank_angle_deg();
    let n = 4000;
    let h = up / n as f64;
    let f = |i: usize| m.torque_factor(frame.to_paper(h * i as f64));
    let mut sum = f(0) + f(n);
    for i in 1..n {
        sum += if i % 2 == 1 { 4.0 } else { 2.0 } * f(i);
    }
    let rise = sum * h.to_radians() / 3.0;
    assert!(
        (rise - m.stroke_length()).abs() < 1e-9,
        "{rise} vs {}",
        m.stroke_length()
    );
}

/// A noisy record (beam 0.05 deg, crank 0.2 deg, displacement 5 mm) of
/// `unit`, its sensor zero, rotation and start drawn from `seed`, 1 to 2
/// turns.
fn noisy(unit: PumpingUnit, class: LeverClass, tilt: TiltConvention, seed: u64) -> Synthetic {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut s = Synthetic::of(unit);
    s.class = class;
    s.tilt = tilt;
    s.frame = random_frame(&mut rng);
    s.start_phase_deg = rng.random_range(0.0..360.0);
    s.turns = rng.random_range(1.0..2.0);
    s.samples = (511.0 * s.turns).round() as usize;
    s.speed_variation = rng.random_range(0.0..0.08);
    s.noise = Noise::REALISTIC;
    s.seed = seed;
    s
}

#[test]
fn noisy_class_iii_records_are_identified_within_1_5_percent_and_3_cramer_rao_bounds() {
    let mut worst_ratio: f64 = 0.0;
    let mut worst_error: f64 = 0.0;
    for (k, seed) in (100..112).enumerate() {
        let unit = MARK_II.unit(k % 3);
        let tilt = TiltConvention::BOTH[k % 2];
        let s = noisy(unit, LeverClass::III, tilt, seed);
        let c = s.generate().unwrap();
        let m = c.measurements(false).unwrap();
        let r = identify_quietly(&m, &IdentifyConfig::default().with_seed(seed)).unwrap();
        assert_eq!(r.lever.class, Some(LeverClass::III), "seed {seed}: {:?}", r.lever);
        assert_eq!(r.lever.class_source, Source::Estimated);
        assert_eq!(r.lever.beam_sign, 1.0, "seed {seed}");
        let named = LeverClass::III.named_rotation(s.frame.rotation);
        assert_eq!(r.unit_frame().rotation, named, "seed {seed}");
        assert_eq!(r.quality.verdict, Verdict::Good, "seed {seed}: {:?}", r.warnings);
        let crb = cramer_rao(&s, &c);
        let t = unit.linkage.to_vector();
        let f = r.linkage.to_vector();
        let la = r.front_arm.as_ref().expect("displacement given").front_arm;
        for (j, e) in errors_percent(&r, &unit).iter().enumerate() {
            assert!(e.1 < 1.5, "seed {seed}: {} off by {:.3} %", e.0, e.1);
            let abs = if j < 4 {
                (f[j + 1] - t[j + 1]).abs()
            } else {
                (la - unit.front_arm).abs()
            };
            let ratio = abs / crb[j];
            assert!(ratio < 3.0, "seed {seed}: {} is {ratio:.2} bounds off", e.0);
            worst_ratio = worst_ratio.max(ratio);
            worst_error = worst_error.max(e.1);
        }
    }
    println!("Class III: worst error {worst_error:.3} %, worst error / Cramer-Rao bound {worst_ratio:.2}");
}

#[test]
fn class_and_sign_are_right_with_displacement_or_with_one_of_the_two_declared() {
    // Every combination of class, sensor convention and what is known.
    let units = [
        (PumpingUnit::TABLE1, LeverClass::I),
        (MARK_II.unit(0), LeverClass::III),
    ];
    let mut seed = 200;
    for (unit, class) in units {
        for tilt in TiltConvention::BOTH {
            let declared_type = match class {
                LeverClass::I => UnitType::Conventional,
                LeverClass::III => UnitType::MarkII,
            };
            let cases: [(&str, bool, LeverSpec); 3] = [
                ("displacement", true, LeverSpec::default()),
                (
                    "class declared",
                    false,
                    LeverSpec {
                        unit_type: Some(declared_type),
                        tilt: None,
                    },
                ),
                (
                    "sign declared",
                    false,
                    LeverSpec {
                        unit_type: None,
                        tilt: Some(TiltConvention::HorseheadUp),
                    },
                ),
            ];
            for (what, with_displacement, spec) in cases {
                seed += 1;
                // A declared convention is the sensor's: make the record so.
                let tilt = spec.tilt.unwrap_or(tilt);
                let s = noisy(unit, class, tilt, seed);
                let c = s.generate().unwrap();
                let m = bpu_ssp_core::identify::Measurements::new(
                    c.beam_angle_deg.clone(),
                    c.crank_angle_deg.clone(),
                    with_displacement.then(|| c.displacement_m.clone()),
                    None,
                    unit.linkage.crank_radius,
                )
                .unwrap()
                .with_lever(spec);
                let r = identify_quietly(&m, &IdentifyConfig::default().with_seed(seed)).unwrap();
                let label = format!("{class:?} {tilt:?} {what}");
                assert_eq!(r.lever.class, Some(class), "{label}: {:?}", r.lever);
                assert_eq!(r.lever.beam_sign, tilt.beam_sign(class), "{label}");
                assert_eq!(r.lever.tilt.beam_sign(class), tilt.beam_sign(class), "{label}");
                assert_eq!(r.quality.verdict, Verdict::Good, "{label}: {:?}", r.warnings);
                let bottom = r.unit_frame().bdc_reading_deg;
                let truth = s.motion(Kinematics::new(unit.linkage).unwrap());
                let truth_bottom = s.frame.to_reading(truth.bdc_crank_angle());
                let gap = (bottom - truth_bottom + 180.0).rem_euclid(360.0) - 180.0;
                assert!(gap.abs() < 0.5, "{label}: BDC at {bottom} vs {truth_bottom}");
            }
        }
    }
}

#[test]
fn a_record_with_no_displacement_and_nothing_declared_leaves_the_class_undetermined_with_a_warning() {
    for (unit, class) in [
        (PumpingUnit::TABLE1, LeverClass::I),
        (MARK_II.unit(2), LeverClass::III),
    ] {
        let s = noisy(unit, class, TiltConvention::PitmanEndUp, 300);
        let c = s.generate().unwrap();
        let m = bpu_ssp_core::identify::Measurements::new(
            c.beam_angle_deg.clone(),
            c.crank_angle_deg.clone(),
            None,
            None,
            unit.linkage.crank_radius,
        )
        .unwrap();
        let r = identify_quietly(&m, &IdentifyConfig::default().with_seed(3)).unwrap();
        assert_eq!(r.lever.class, None, "{class:?}");
        assert_eq!(r.lever.class_source, Source::Undetermined);
        assert!(
            r.warnings
                .iter()
                .any(|w| w.contains("lever class cannot be told") && w.contains("unit_class")),
            "{:?}",
            r.warnings
        );
        // The four-bar lengths are the same under both readings: still given.
        for e in errors_percent(&r, &unit) {
            assert!(e.1 < 1.5, "{class:?}: {} off by {:.3} %", e.0, e.1);
        }
    }
}

#[test]
fn a_conventional_unit_read_positive_with_the_horsehead_up_is_identified() {
    // The natural mounting of a tilt sensor: positive toward the well.
    let s = noisy(
        PumpingUnit::TABLE1,
        LeverClass::I,
        TiltConvention::HorseheadUp,
        400,
    );
    let c = s.generate().unwrap();
    let r = identify_quietly(
        &c.measurements(false).unwrap(),
        &IdentifyConfig::default().with_seed(4),
    )
    .unwrap();
    assert_eq!(r.lever.class, Some(LeverClass::I));
    assert_eq!(r.lever.tilt, TiltConvention::HorseheadUp);
    assert_eq!(r.quality.verdict, Verdict::Good, "{:?}", r.warnings);
    for e in errors_percent(&r, &PumpingUnit::TABLE1) {
        assert!(e.1 < 1.0, "{} off by {:.3} %", e.0, e.1);
    }
}

#[test]
fn a_mark_ii_crank_speed_is_a_whole_turn_per_stroke() {
    // A sanity check of the frames: one turn of the crank is one stroke.
    let m = motion(&MARK_II.unit(0), LeverClass::III, Rotation::Counterclockwise);
    let frame = m.crank_frame(CrankAngleReference::BottomDeadCentre);
    let at = |deg: f64| m.displacement(m.kinematics().beam_angle(frame.to_paper(deg)));
    assert!(at(0.0).abs() < 1e-9 && at(360.0).abs() < 1e-9);
    assert!((at(m.upstroke_crank_angle_deg()) - m.stroke_length()).abs() < 1e-9);
}

/// Stroke flags mean the physical stroke (`up` while the rod rises as the
/// readings increase), as `/v1/kinematics` counts them, on every class and
/// rotation: the paper preset, whose crank-angle objective takes the flags
/// as given, identifies each unit from its physical flags, and the same
/// flags read as the paper's branches (what records of earlier builds
/// hold) fit the units turning against the paper's way far worse.
#[test]
fn physical_stroke_flags_identify_every_class_and_rotation_with_the_paper_preset() {
    use bpu_ssp_core::identify::{FrameSpec, StrokeMeaning};
    use bpu_ssp_core::model::{CrankFrame, Stroke};
    for (unit, class) in [
        (PumpingUnit::TABLE1, LeverClass::I),
        (MARK_II.unit(0), LeverClass::III),
    ] {
        for rotation in Rotation::BOTH {
            let mut s = Synthetic::of(unit);
            s.class = class;
            s.frame = CrankFrame::new(0.0, rotation);
            s.noise = Noise {
                beam_angle_deg: 0.01,
                crank_angle_deg: 0.05,
                displacement_m: 0.001,
            };
            s.seed = 5;
            let c = s.generate().unwrap();
            let spec = LeverSpec {
                unit_type: Some(if class == LeverClass::I {
                    UnitType::Conventional
                } else {
                    UnitType::MarkII
                }),
                tilt: Some(TiltConvention::PitmanEndUp),
            };
            let m = c
                .measurements(true)
                .unwrap()
                .with_lever(spec)
                .with_frame(FrameSpec {
                    bdc_reading_deg: None,
                    rotation: Some(class.named_rotation(rotation)),
                })
                .unwrap();
            let config = IdentifyConfig::paper().with_seed(5);
            let r = identify_quietly(&m, &config).unwrap();
            let worst = errors_percent(&r, &unit)
                .into_iter()
                .fold(0.0_f64, |m, (_, e)| m.max(e.abs()));
            // The paper preset's own precision on this record: its single
            // run lands within 10 % of the lengths and 1 deg of f (eq 11)
            // on the unit the paper studies, and the same on the others.
            assert!(
                worst < 12.0 && r.objective_deg < 1.0,
                "{class:?} {rotation:?}: {worst:.3} %, f = {} deg",
                r.objective_deg
            );
            // The physical flags hold both strokes where the rod rises and falls.
            assert!(c.stroke.contains(&Stroke::Up) && c.stroke.contains(&Stroke::Down));
            // A physical stroke is its paper branch on a Class I unit read
            // the paper's way and on a Class III unit read against it (the
            // two flips cancel): nothing to compare there. On the others,
            // the branches are wrong.
            let same = (class == LeverClass::I) == (rotation == Rotation::Counterclockwise);
            if !same {
                let as_branches = m.clone().with_stroke_meaning(StrokeMeaning::PaperBranch);
                let old = identify_quietly(&as_branches, &config).unwrap();
                assert!(
                    old.objective_deg > 10.0 * r.objective_deg.max(1e-3),
                    "{class:?} {rotation:?}: {} against {}",
                    old.objective_deg,
                    r.objective_deg
                );
            }
        }
    }
}
