//! The kinematics in API Spec 11E's terms (crank angle from 12 o'clock in
//! the direction of rotation, torque factor positive while the rod rises,
//! inches), checked against an independent formulation: API 11E's own
//! torque-factor formula `TF = (A R / C) sin(alpha) / sin(beta)` (alpha
//! between crank and pitman, beta between pitman and beam), evaluated here
//! in API 11E's drawing by code that shares nothing with the core's model
//! but the unit's letters.

use std::f64::consts::TAU;

use bpu_ssp_core::model::api11e::{inches, metres};
use bpu_ssp_core::model::{
    CrankAngleReference, Kinematics, LeverClass, Linkage, Rotation, Stroke, UnitMotion,
};

/// A conventional unit by its API 11E letters (in).
#[derive(Debug, Clone, Copy)]
struct Letters {
    a: f64,
    c: f64,
    i: f64,
    h_minus_g: f64,
    p: f64,
    r: f64,
}

/// A C-320D-256-120 in its longest-stroke crank hole, by the API 11E
/// geometry quoted from SLB's "Conventional Pumping Units" catalogue
/// (2019): A 155, C 111.06, I 111.02, H 231.97 and G 95.98 (so H - G
/// 135.99), P 132.01, R 42.01 in.
const C320: Letters = Letters {
    a: 155.0,
    c: 111.06,
    i: 111.02,
    h_minus_g: 135.99,
    p: 132.01,
    r: 42.01,
};

/// The paper's Table 1 unit, in inches.
fn table1() -> Letters {
    let l = Linkage::TABLE1;
    Letters {
        a: inches(3.640),
        c: inches(l.rear_arm),
        i: inches(l.horizontal_offset()),
        h_minus_g: inches(l.height),
        p: inches(l.link_length),
        r: inches(l.crank_radius),
    }
}

fn units() -> [(&'static str, Letters); 2] {
    [("C-320D-256-120", C320), ("Table 1", table1())]
}

fn kinematics(u: &Letters) -> Kinematics {
    Kinematics::new(Linkage {
        crank_radius: metres(u.r),
        link_length: metres(u.p),
        base_length: metres(u.i.hypot(u.h_minus_g)),
        height: metres(u.h_minus_g),
        rear_arm: metres(u.c),
    })
    .unwrap()
}

/// The conventional unit `u` turning `rotation`.
fn motion(u: &Letters, rotation: Rotation) -> UnitMotion {
    UnitMotion::new(kinematics(u), metres(u.a), LeverClass::I, rotation)
}

/// API 11E's drawing, well on the right: the crankshaft at the origin, the
/// centre bearing O at (I, H - G), the crank pin at `theta` (deg) from 12
/// o'clock in the direction of `rotation`, and the equalizer bearing B
/// where the circles of radius C about O and P about the crank pin meet,
/// behind the centre bearing. Returns (crank pin, B).
fn api_drawing(u: &Letters, theta_deg: f64, rotation: Rotation) -> ([f64; 2], [f64; 2]) {
    let t = theta_deg.to_radians();
    let side = match rotation {
        Rotation::Clockwise => 1.0,
        Rotation::Counterclockwise => -1.0,
    };
    let pin = [side * u.r * t.sin(), u.r * t.cos()];
    let o = [u.i, u.h_minus_g];
    let (dx, dy) = (pin[0] - o[0], pin[1] - o[1]);
    let d = dx.hypot(dy);
    let along = (u.c * u.c - u.p * u.p + d * d) / (2.0 * d);
    let across = (u.c * u.c - along * along).sqrt();
    let m = [o[0] + along * dx / d, o[1] + along * dy / d];
    let b1 = [m[0] + across * dy / d, m[1] - across * dx / d];
    let b2 = [m[0] - across * dy / d, m[1] + across * dx / d];
    (pin, if b1[0] < b2[0] { b1 } else { b2 })
}

fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

/// API 11E's torque factor (in) at `theta_deg`: `(A R / C) sin(alpha) /
/// sin(beta)`, the sines signed by the cross products of crank and pitman
/// and of beam and pitman, so that it is positive while the load resists
/// the turning crank. It is the balance of moments: the load W at the
/// horsehead (arm A about O) is held by the pitman's tension T at B (arm
/// C sin(beta)), which acts on the crank pin with arm R sin(alpha).
fn api_torque_factor(u: &Letters, theta_deg: f64, rotation: Rotation) -> f64 {
    let (pin, b) = api_drawing(u, theta_deg, rotation);
    let pitman = [(b[0] - pin[0]) / u.p, (b[1] - pin[1]) / u.p];
    let sin_alpha = cross(pin, pitman) / u.r;
    let sin_beta = cross([b[0] - u.i, b[1] - u.h_minus_g], pitman) / u.c;
    // The torque the gearbox must supply, counted in the direction of
    // rotation (counterclockwise is the positive sense of the cross product).
    rotation.sign() * u.a * u.r * sin_alpha / (u.c * sin_beta)
}

/// The beam angle (deg) in API 11E's drawing: the rear arm O-B to the
/// horizontal, positive above it.
fn api_beam_angle(u: &Letters, theta_deg: f64, rotation: Rotation) -> f64 {
    let (_, b) = api_drawing(u, theta_deg, rotation);
    (b[1] - u.h_minus_g).atan2(u.i - b[0]).to_degrees()
}

#[test]
fn the_torque_factor_is_api_11e_s_every_15_deg_for_both_rotations() {
    for (name, u) in units() {
        let k = kinematics(&u);
        for rotation in Rotation::BOTH {
            let m = motion(&u, rotation);
            let frame = m.crank_frame(CrankAngleReference::TwelveOClock);
            for step in 0..24 {
                let theta = 15.0 * f64::from(step);
                let phi = frame.to_paper(theta);
                let tf = inches(m.torque_factor(phi));
                let want = api_torque_factor(&u, theta, rotation);
                assert!(
                    (tf - want).abs() < 1e-6 * u.a,
                    "{name} {rotation:?} at {theta} deg: {tf} in vs API 11E's {want} in"
                );
                let beam = k.beam_angle(phi).to_degrees();
                let want = api_beam_angle(&u, theta, rotation);
                assert!(
                    (beam - want).abs() < 1e-9,
                    "{name} {rotation:?} at {theta} deg: beam {beam} vs {want}"
                );
            }
        }
    }
}

#[test]
fn the_c320_torque_factors_are_those_the_api_formula_gave_in_a_separate_script() {
    // The API 11E formula for this unit turning clockwise, evaluated by a
    // separate script (and by a numerical derivative of the position
    // there): 0 to 90 deg in steps of 15. (The service's tests check the
    // factor at 90 deg against published factors of thirteen units.)
    let by_script = [-3.07, 18.45, 38.67, 53.74, 61.27, 61.63, 57.08];
    let m = motion(&C320, Rotation::Clockwise);
    let frame = m.crank_frame(CrankAngleReference::TwelveOClock);
    for (step, want) in by_script.iter().enumerate() {
        let theta = 15.0 * step as f64;
        let tf = inches(m.torque_factor(frame.to_paper(theta)));
        assert!((tf - want).abs() < 0.005, "at {theta} deg: {tf} vs {want}");
        assert!((api_torque_factor(&C320, theta, Rotation::Clockwise) - want).abs() < 0.005);
    }
}

#[test]
fn turning_the_other_way_mirrors_the_torque_factor() {
    // A unit seen turning counterclockwise at theta is at the position it
    // has at 360 - theta turning clockwise, and its rod moves the other way.
    for (name, u) in units() {
        let (cw, ccw) = (
            motion(&u, Rotation::Clockwise),
            motion(&u, Rotation::Counterclockwise),
        );
        let cw_frame = cw.crank_frame(CrankAngleReference::TwelveOClock);
        let ccw_frame = ccw.crank_frame(CrankAngleReference::TwelveOClock);
        for step in 0..24 {
            let theta = 15.0 * f64::from(step);
            let a = ccw.torque_factor(ccw_frame.to_paper(theta));
            let b = cw.torque_factor(cw_frame.to_paper(360.0 - theta));
            assert!((a + b).abs() < 1e-12, "{name} at {theta}: {a} vs {b}");
        }
    }
}

#[test]
fn the_torque_factor_vanishes_at_both_dead_centres() {
    for (name, u) in units() {
        let k = kinematics(&u);
        for rotation in Rotation::BOTH {
            for phi in [0.0, k.tdc_crank_angle()] {
                let tf = motion(&u, rotation).torque_factor(phi);
                assert!(tf.abs() < 1e-9, "{name} {rotation:?} at phi = {phi}: {tf}");
            }
        }
    }
}

/// The unit's crank angle (deg) of BDC and TDC.
fn dead_centres(m: &UnitMotion, reference: CrankAngleReference) -> (f64, f64) {
    let frame = m.crank_frame(reference);
    (
        frame.to_reading(m.bdc_crank_angle()),
        frame.to_reading(m.tdc_crank_angle()),
    )
}

#[test]
fn the_torque_factor_integrates_to_the_stroke_over_the_up_stroke() {
    for (name, u) in units() {
        for rotation in Rotation::BOTH {
            let m = motion(&u, rotation);
            for reference in [
                CrankAngleReference::BottomDeadCentre,
                CrankAngleReference::TwelveOClock,
            ] {
                let frame = m.crank_frame(reference);
                let (bdc, tdc) = dead_centres(&m, reference);
                // Simpson's rule over the crank angle from BDC to TDC in
                // the direction of rotation, then on round to BDC.
                let up = (tdc - bdc).rem_euclid(360.0);
                let integral = |from: f64, span: f64| {
                    let n = 2000;
                    let h = span / n as f64;
                    let f = |i: usize| m.torque_factor(frame.to_paper(from + h * i as f64));
                    let mut sum = f(0) + f(n);
                    for i in 1..n {
                        sum += if i % 2 == 1 { 4.0 } else { 2.0 } * f(i);
                    }
                    sum * h.to_radians() / 3.0
                };
                let stroke = m.stroke_length();
                let rise = integral(bdc, up);
                let fall = integral(tdc, 360.0 - up);
                assert!(
                    (rise - stroke).abs() < 1e-9,
                    "{name} {rotation:?} {reference:?}: {rise} vs {stroke}"
                );
                assert!(
                    (fall + stroke).abs() < 1e-9,
                    "{name} {rotation:?} {reference:?}: {fall}"
                );
                // The rod rises exactly where the stroke says up.
                let mid = frame.to_paper(bdc + up / 2.0);
                assert_eq!(m.stroke_at(mid), Stroke::Up);
                assert!(m.torque_factor(mid) > 0.0);
            }
        }
    }
}

#[test]
fn velocity_is_the_torque_factor_times_the_crank_speed_and_the_derivative_of_position() {
    let spm = 8.5;
    let omega = spm * TAU / 60.0;
    for (name, u) in units() {
        let k = kinematics(&u);
        for rotation in Rotation::BOTH {
            let m = motion(&u, rotation);
            let frame = m.crank_frame(CrankAngleReference::TwelveOClock);
            // The rod's position at time t (s), the crank turning at
            // constant speed from 12 o'clock.
            let position = |t: f64| {
                let theta = (omega * t).to_degrees();
                m.displacement(k.beam_angle(frame.to_paper(theta)))
            };
            for step in 0..24 {
                let t = f64::from(step) * TAU / 24.0 / omega + 0.013;
                let phi = frame.to_paper((omega * t).to_degrees());
                let v = m.velocity(phi, omega);
                let h = 1e-4;
                let dv = (position(t + h) - position(t - h)) / (2.0 * h);
                assert!(
                    (v - dv).abs() < 1e-6,
                    "{name} {rotation:?} t = {t}: v {v} vs {dv}"
                );
                let h = 1e-3;
                let da = (position(t + h) - 2.0 * position(t) + position(t - h)) / (h * h);
                let a = m.acceleration(phi, omega);
                assert!(
                    (a - da).abs() < 1e-4,
                    "{name} {rotation:?} t = {t}: a {a} vs {da}"
                );
            }
        }
    }
}

#[test]
fn api_angles_are_bdc_angles_shifted_by_where_bdc_lies_from_12_oclock() {
    for (name, u) in units() {
        for rotation in Rotation::BOTH {
            let m = motion(&u, rotation);
            let api = m.crank_frame(CrankAngleReference::TwelveOClock);
            let bdc = m.crank_frame(CrankAngleReference::BottomDeadCentre);
            // In the drawing BDC is where the pitman and crank are in line:
            // the crank pin on the segment from the crankshaft to B, with
            // |O1 B| = P + R, found here by the circles about O and O1.
            let o = [u.i, u.h_minus_g];
            let d = o[0].hypot(o[1]);
            let q = u.p + u.r;
            let along = (q * q - u.c * u.c + d * d) / (2.0 * d);
            let across = (q * q - along * along).sqrt();
            let (ux, uy) = (o[0] / d, o[1] / d);
            let b1 = [along * ux - across * uy, along * uy + across * ux];
            let b2 = [along * ux + across * uy, along * uy - across * ux];
            let b = if b1[0] < b2[0] { b1 } else { b2 };
            // Its angle from 12 o'clock in the direction of rotation.
            let from_twelve = match rotation {
                Rotation::Clockwise => b[0].atan2(b[1]),
                Rotation::Counterclockwise => (-b[0]).atan2(b[1]),
            }
            .to_degrees()
            .rem_euclid(360.0);
            let shift = api.to_reading(0.0);
            let gap = (shift - from_twelve + 180.0).rem_euclid(360.0) - 180.0;
            assert!(
                gap.abs() < 1e-9,
                "{name} {rotation:?}: BDC at {shift} vs {from_twelve} deg"
            );
            for a in [0.0, 15.0, 100.0, 359.0] {
                let p1 = bdc.to_paper(a);
                let p2 = api.to_paper(a + shift);
                let gap = (p1 - p2 + TAU / 2.0).rem_euclid(TAU) - TAU / 2.0;
                assert!(gap.abs() < 1e-12, "{name} {rotation:?} at {a}");
            }
        }
    }
    // A conventional unit's pitman leans a little towards the well at BDC,
    // so turning clockwise it passes 12 o'clock just before BDC: its
    // torque factor at 0 deg is slightly negative, the rod still falling.
    let shift = motion(&C320, Rotation::Clockwise)
        .crank_frame(CrankAngleReference::TwelveOClock)
        .to_reading(0.0);
    assert!(shift > 0.0 && shift < 10.0, "{shift}");
}
