//! The drive's simulation checked by physics, not by its own numbers: the
//! integral of the crank's speed is the angle it turned; the motor's shaft
//! work, through the drive ratio and the efficiency, is the net torque's
//! work plus the change of kinetic energy; the motion repeats turn after
//! turn; with little inertia the speed lies on the slip line; and the
//! speed varies less with more inertia and with less slip.

use crate::common;

use bpu_ssp_core::drive::record::{DriveCycle, DriveRecord};
use common::drive::drive_record;
use std::f64::consts::TAU;

/// Record 7 of unit `which`, two turns sampled finely (the checks read
/// the true channels, which carry no noise).
fn fine(which: usize) -> DriveRecord {
    let mut r = drive_record(which, 7);
    r.synthetic.samples = 8_000;
    r.synthetic.turns = 2.0;
    r
}

fn generate(r: &DriveRecord) -> DriveCycle {
    r.generate().expect("a record")
}

fn trapezoid(t: &[f64], y: &[f64]) -> f64 {
    (1..t.len())
        .map(|i| 0.5 * (y[i] + y[i - 1]) * (t[i] - t[i - 1]))
        .sum()
}

#[test]
fn the_integral_of_the_crank_speed_is_the_angle_turned() {
    for which in 0..2 {
        let d = generate(&fine(which));
        let turned = (d.api_crank_angle_deg.last().unwrap() - d.api_crank_angle_deg[0]).to_radians();
        let integral = trapezoid(&d.time_s, &d.crank_speed_rad_s);
        println!(
            "unit {which}: relative difference {:.2e}",
            (integral - turned).abs() / turned
        );
        assert!(
            (integral - turned).abs() < 1e-8 * turned,
            "unit {which}: {integral} vs {turned}"
        );
    }
}

#[test]
fn the_motor_s_shaft_work_is_the_net_torque_s_work_plus_the_kinetic_energy_gained() {
    for which in 0..2 {
        let r = fine(which);
        let d = generate(&r);
        let drive = d.drive;
        // The motor's shaft power from its own speed and slip line, passed
        // to the crank through eta one way and 1 / eta the other.
        let to_crank: Vec<f64> = d
            .crank_speed_rad_s
            .iter()
            .map(|w| {
                let rpm = drive.motor_rpm(*w);
                let shaft = drive.motor.torque_n_m(rpm) * rpm * TAU / 60.0;
                if shaft >= 0.0 {
                    drive.efficiency * shaft
                } else {
                    shaft / drive.efficiency
                }
            })
            .collect();
        let net: Vec<f64> = d
            .net_torque_n_m
            .iter()
            .zip(&d.crank_speed_rad_s)
            .map(|(t, w)| t * w)
            .collect();
        let (w0, w1) = (d.crank_speed_rad_s[0], *d.crank_speed_rad_s.last().unwrap());
        let kinetic = 0.5 * drive.inertia_kg_m2 * (w1 * w1 - w0 * w0);
        let supplied = trapezoid(&d.time_s, &to_crank);
        let used = trapezoid(&d.time_s, &net) + kinetic;
        let scale = trapezoid(&d.time_s, &net.iter().map(|p| p.abs()).collect::<Vec<_>>());
        println!(
            "unit {which}: supplied {supplied:.1} J, used {used:.1} J, difference {:.2e} of {scale:.0} J",
            (supplied - used).abs() / scale
        );
        assert!(
            (supplied - used).abs() < 1e-5 * scale,
            "unit {which}: supplied {supplied} J, net work plus kinetic energy {used} J (scale {scale} J)"
        );
    }
}

#[test]
fn the_motion_repeats_from_turn_to_turn_once_settled() {
    let mut r = fine(1);
    r.synthetic.turns = 4.0;
    r.synthetic.samples = 16_000;
    r.switch_jitter_s = 0.0;
    let d = generate(&r);
    // The speed at each switch firing, interpolated.
    let at = |t: f64| {
        let k = d.time_s.partition_point(|v| *v <= t);
        let u = (t - d.time_s[k - 1]) / (d.time_s[k] - d.time_s[k - 1]);
        d.crank_speed_rad_s[k - 1] + u * (d.crank_speed_rad_s[k] - d.crank_speed_rad_s[k - 1])
    };
    let clean: Vec<f64> = d.switch_times_s.clone();
    assert!(clean.len() >= 3, "{clean:?}");
    let speeds: Vec<f64> = clean.iter().map(|t| at(*t)).collect();
    let periods: Vec<f64> = clean.windows(2).map(|w| w[1] - w[0]).collect();
    for s in &speeds {
        assert!((s - speeds[0]).abs() < 1e-6 * speeds[0], "{speeds:?}");
    }
    println!("speeds at the firings {speeds:?}, periods {periods:?}");
    for p in &periods {
        assert!((p - periods[0]).abs() < 1e-6, "{periods:?}");
    }
}

#[test]
fn with_little_inertia_the_crank_speed_lies_on_the_motor_s_slip_line() {
    let mut r = fine(0);
    r.drive.inertia_kg_m2 = 200.0;
    let d = generate(&r);
    let worst = d
        .crank_speed_rad_s
        .iter()
        .zip(&d.net_torque_n_m)
        .map(|(w, t)| (w - d.drive.slip_line_speed(*t)).abs() / w)
        .fold(0.0, f64::max);
    println!("largest departure from the slip line: {worst:.2e}");
    assert!(worst < 1e-3, "{worst}");
}

#[test]
fn the_speed_varies_less_with_more_inertia_and_with_less_slip() {
    let base = fine(0);
    let variation = |j: f64, slip: f64| {
        let mut r = base.clone();
        r.drive.inertia_kg_m2 = j;
        r.drive.motor.rated_rpm = r.drive.motor.synchronous_rpm * (1.0 - slip);
        generate(&r).speed_variation
    };
    let by_inertia: Vec<f64> = [2e4, 2e5, 2e6].iter().map(|j| variation(*j, 0.06)).collect();
    assert!(by_inertia.windows(2).all(|w| w[1] < w[0]), "{by_inertia:?}");
    let by_slip: Vec<f64> = [0.12, 0.08, 0.04].iter().map(|s| variation(5e4, *s)).collect();
    println!("amplitude by J 2e4, 2e5, 2e6: {by_inertia:?}; by slip 12, 8, 4 %: {by_slip:?}");
    assert!(by_slip.windows(2).all(|w| w[1] < w[0]), "{by_slip:?}");
}

#[test]
fn a_record_made_on_its_own_load_curve_is_the_record_made_from_scratch_and_another_curve_is_refused() {
    use common::drive::drive_record_on_curve;
    for which in 0..2 {
        let (r, curve) = drive_record_on_curve(which, 7);
        let (on, anew) = (r.generate_on(&curve).expect("a record"), generate(&r));
        assert_eq!(on.polished_rod_load_n, anew.polished_rod_load_n, "unit {which}");
        assert_eq!(on.cycle.beam_angle_deg, anew.cycle.beam_angle_deg, "unit {which}");
        assert_eq!(on.motor_power_w, anew.motor_power_w, "unit {which}");
        // The curve of the other unit, and of this one at another speed.
        let (_, other) = drive_record_on_curve(1 - which, 7);
        let mut faster = r.clone();
        faster.load.strokes_per_minute += 1.0;
        for (wrong, what) in [(&r, &other), (&faster, &curve)] {
            let e = wrong
                .generate_on(what)
                .expect_err("another unit's or speed's curve");
            assert!(e.to_string().starts_with("load_curve: must be"), "{e}");
        }
    }
}
