//! Wells that record no crank angle: jobs whose cycle has the beam angle,
//! the displacement and time stamps, with the motor's speed, or its power
//! and nameplate, or a crank switch only. The records come from the core's
//! drive simulator (an induction motor's slip under the load's torque
//! turning the crank at a varying speed, `bpu_ssp_core::drive`), so the
//! truth behind each is known: the Table 1 unit (Class I) and a Mark II
//! (Class III), as in docs/crank-angle.md.

use bpu_ssp_core::drive::record::{
    balanced_counterbalance, mean_net_torque_n_m, sized_drive, DriveCycle, DriveRecord,
};
use bpu_ssp_core::model::{CrankFrame, LeverClass, Linkage, PumpingUnit, Rotation};
use bpu_ssp_core::synthetic::{Noise, Synthetic};
use bpu_ssp_core::torque::{LoadCurve, LoadModel, TorqueUnit};
use rand::{Rng, SeedableRng};
use serde_json::{json, Value};

use crate::common::*;
use bpu_ssp::config::{ServiceConfig, Storage};

const INCH: f64 = 0.0254;

/// The Mark II M-912D-365-168 on its longest crank hole (R 63.56 in), by
/// its API 11E letters.
fn mark_ii() -> PumpingUnit {
    let (a, c, i, h_minus_g, p, r) = (334.0, 270.0, 202.56, 295.13 - 112.13, 193.5, 63.56);
    let k = f64::hypot(i, h_minus_g);
    PumpingUnit {
        linkage: Linkage {
            crank_radius: r * INCH,
            link_length: p * INCH,
            base_length: k * INCH,
            height: h_minus_g * INCH,
            rear_arm: c * INCH,
        },
        front_arm: a * INCH,
    }
}

/// A record of the Table 1 unit (`class_iii` false) or the Mark II, drawn
/// from `seed` as the core's crank-angle tests draw theirs: 2 to 3 turns
/// of 511 samples, 5 to 9 strokes per minute, a NEMA D motor of 5 % to 8 %
/// rated slip loaded to 10 % to 35 %, J 2.5e4 to 8e4 kg m^2, the
/// counterbalance within 10 % of ideal, a field record's noise (beam 0.05
/// deg, displacement 5 mm, motor speed 0.2 %, power 2 %, switch 2 ms).
fn drive_record(class_iii: bool, seed: u64) -> (PumpingUnit, DriveCycle) {
    let (unit, d, _) = drive_record_and_counterbalance(class_iii, seed);
    (unit, d)
}

/// [`drive_record`] and its counterbalance's max moment (N m) and offset
/// (deg).
fn drive_record_and_counterbalance(class_iii: bool, seed: u64) -> (PumpingUnit, DriveCycle, (f64, f64)) {
    let (unit, record, offset) = drive_settings(class_iii, seed);
    let cb = (record.load.counterbalance.max_moment_n_m(), offset);
    (unit, record.generate().unwrap(), cb)
}

/// The unit, the drive simulator's settings and the counterbalance's
/// offset of [`drive_record_and_counterbalance`]'s record.
fn drive_settings(class_iii: bool, seed: u64) -> (PumpingUnit, DriveRecord, f64) {
    let (unit, class) = if class_iii {
        (mark_ii(), LeverClass::III)
    } else {
        (PumpingUnit::TABLE1, LeverClass::I)
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut s = Synthetic::of(unit);
    s.class = class;
    let rotation = if rng.random::<bool>() {
        Rotation::Clockwise
    } else {
        Rotation::Counterclockwise
    };
    s.frame = CrankFrame::new(rng.random_range(0.0..360.0), rotation);
    s.start_phase_deg = rng.random_range(0.0..360.0);
    s.turns = rng.random_range(2.0..3.0);
    s.samples = (511.0 * s.turns).round() as usize;
    s.noise = Noise::REALISTIC;
    s.seed = seed;
    let spm = rng.random_range(5.0..9.0);
    let offset = if class_iii { 180.0 } else { 0.0 };
    let mut load = LoadModel::example(0.0, offset).unwrap();
    load.strokes_per_minute = spm;
    let torque_unit = TorqueUnit::new(unit, class, class.named_rotation(s.frame.rotation), 0.0).unwrap();
    let curve = LoadCurve::new(&torque_unit, &load).unwrap();
    let ideal = balanced_counterbalance(&torque_unit, &curve, offset).unwrap();
    load.counterbalance = ideal.with_moment(ideal.max_moment_n_m() * rng.random_range(0.9..1.1));
    let mean = mean_net_torque_n_m(&torque_unit, &curve, &load.counterbalance);
    let drive = sized_drive(
        mean,
        spm,
        rng.random_range(0.1..0.35),
        rng.random_range(0.05..0.08),
        rng.random_range(2.5e4..8.0e4),
        rng.random_range(0.93..0.97),
    );
    let record = DriveRecord {
        synthetic: s,
        load,
        drive,
        motor_speed_noise_fraction: 0.002,
        switch_jitter_s: 0.002,
        switch_deg: rng.random_range(0.0..360.0),
        settle_turns: 4.0,
    };
    (unit, record, offset)
}

/// The channels a record's body may carry.
#[derive(Clone, Copy)]
struct Sensors {
    speed: bool,
    power: bool,
    switch: bool,
    load: bool,
}

const SPEED: Sensors = Sensors {
    speed: true,
    power: false,
    switch: false,
    load: false,
};

/// The motor's power with the nameplate, without a switch.
const POWER: Sensors = Sensors {
    speed: false,
    power: true,
    switch: false,
    load: false,
};

/// The polished-rod load and a switch, no motor channel.
const LOAD_AND_SWITCH: Sensors = Sensors {
    speed: false,
    power: false,
    switch: true,
    load: true,
};

/// The motor's power with the nameplate, and a switch.
const POWER_AND_SWITCH: Sensors = Sensors {
    switch: true,
    ..POWER
};

/// A job's body of record `d` without a crank angle, with `sensors`.
fn body(unit: &PumpingUnit, d: &DriveCycle, sensors: Sensors, seed: u64) -> Value {
    let mut cycle = json!({
        "beam_angle_deg": d.cycle.beam_angle_deg,
        "displacement_m": d.cycle.displacement_m,
        "time_s": d.time_s,
    });
    let last = d.time_s[d.time_s.len() - 1];
    if sensors.speed {
        cycle["motor_speed_rpm"] = json!(d.motor_speed_rpm);
    }
    if sensors.power {
        cycle["motor_power_w"] = json!(d.motor_power_w);
    }
    if sensors.load {
        cycle["polished_rod_load_n"] = json!(d.polished_rod_load_n);
    }
    if sensors.switch {
        let within: Vec<f64> = d
            .switch_times_s
            .iter()
            .copied()
            .filter(|t| (0.0..=last).contains(t))
            .collect();
        cycle["crank_switch_times_s"] = json!(within);
    }
    let mut b = json!({
        "crank_radius_m": unit.linkage.crank_radius,
        "cycle": cycle,
        "options": {"seed": seed},
    });
    if sensors.load {
        // The reducer's rating gives the torque's loading; 912 in-klb, the
        // Mark II's, serves both units.
        b["gearbox_rating_n_m"] = json!(103_000.0);
    }
    if sensors.power {
        let m = d.drive.motor;
        b["motor"] = json!({
            "synchronous_rpm": m.synchronous_rpm,
            "rated_rpm": m.rated_rpm,
            "rated_power_w": m.rated_power_w,
            "efficiency": m.efficiency,
        });
    }
    b
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

const LENGTHS: [&str; 4] = ["link_length_m", "base_length_m", "height_m", "rear_arm_m"];

/// The relative error (%) and the error in standard errors of L, P, H and
/// L_B of a job's result against `unit`.
fn errors(result: &Value, unit: &PumpingUnit) -> Vec<(f64, f64)> {
    let t = unit.linkage.to_vector();
    LENGTHS
        .iter()
        .enumerate()
        .map(|(j, name)| {
            let v = f(&result["ssp"][name]);
            let se = f(&result["ssp_std_error"][name]);
            (100.0 * (v - t[j + 1]).abs() / t[j + 1], (v - t[j + 1]).abs() / se)
        })
        .collect()
}

/// The relative error (%) of L, P, H and L_B of a job's result against
/// `unit`, for a result without standard errors too.
fn percent_errors(result: &Value, unit: &PumpingUnit) -> Vec<f64> {
    let t = unit.linkage.to_vector();
    LENGTHS
        .iter()
        .enumerate()
        .map(|(j, name)| 100.0 * (f(&result["ssp"][name]) - t[j + 1]).abs() / t[j + 1])
        .collect()
}

/// Submits every body, waits for every job, and gives the jobs in order.
async fn run_all(app: &TestApp, bodies: &[Value]) -> Vec<Value> {
    let mut ids = Vec::new();
    for b in bodies {
        ids.push(app.submit_ok(b).await);
    }
    let mut out = Vec::new();
    for id in ids {
        let job = app.wait_finished(&id).await;
        assert_eq!(job["status"], "succeeded", "{job}");
        out.push(app.job(&id).await);
    }
    out
}

#[tokio::test]
async fn records_with_the_motor_s_speed_or_its_power_give_every_length_within_1_5_percent() {
    let app = spawn_app().await;
    let records = [(false, 40_001), (true, 40_002)];
    let mut bodies = Vec::new();
    let mut truth = Vec::new();
    for (class_iii, seed) in records {
        let (unit, d) = drive_record(class_iii, seed);
        bodies.push(body(&unit, &d, SPEED, seed));
        let power = Sensors {
            speed: false,
            power: true,
            switch: true,
            load: false,
        };
        bodies.push(body(&unit, &d, power, seed));
        truth.push((unit, d.drive.ratio, d.cycle.beam_angle_deg.len()));
        truth.push((unit, d.drive.ratio, d.cycle.beam_angle_deg.len()));
    }
    let jobs = run_all(&app, &bodies).await;
    let mut worst_z: f64 = 0.0;
    for (k, (job, (unit, ratio, samples))) in jobs.iter().zip(&truth).enumerate() {
        let r = &job["result"];
        let method = if k % 2 == 0 { "motor_speed" } else { "motor_power" };
        assert_eq!(r["crank_angle_source"], method, "{r}");
        let c = &r["crank_angle"];
        assert_eq!(c["method"], method);
        assert_eq!(c["drive_ratio_source"], "beam_angle");
        let (n, se) = (f(&c["drive_ratio"]), f(&c["drive_ratio_std_error"]));
        assert!((n - ratio).abs() < 4.0 * se + 1e-9, "N {n} +- {se}, true {ratio}");
        assert!(f(&c["speed_variation_pct"]) > 1.0, "{c}");
        assert!(f(&c["speed_residual_rpm"]) > 0.0, "{c}");
        assert_eq!(c["zero_at_switch"], k % 2 == 1, "{c}");
        // The job shown whole has the crank angle per sample.
        assert_eq!(c["samples_deg"].as_array().map(Vec::len), Some(*samples), "{c}");
        let e = errors(r, unit);
        for (name, (pct, z)) in LENGTHS.iter().zip(&e) {
            assert!(*pct < 1.5, "job {k} ({method}): {name} off by {pct:.3} %: {r}");
            worst_z = worst_z.max(*z);
        }
        if method == "motor_speed" {
            assert_eq!(r["quality"], "good", "{r}");
        }
        eprintln!(
            "job {k} {method}: errors {:?} %, in standard errors {:?}, quality {}",
            e.iter()
                .map(|x| (x.0 * 1000.0).round() / 1000.0)
                .collect::<Vec<_>>(),
            e.iter()
                .map(|x| (x.1 * 100.0).round() / 100.0)
                .collect::<Vec<_>>(),
            r["quality"]
        );
    }
    // The intervals carry the drive ratio's share: the lengths' errors stay
    // within a few of their standard errors.
    assert!(worst_z < 4.0, "an error of {worst_z:.2} standard errors");
    // A list page does not carry the samples.
    let page: Value = app.get("/v1/jobs").await.json().await.unwrap();
    assert_eq!(
        page["jobs"][0]["result"]["crank_angle"]["samples_deg"],
        Value::Null
    );
    app.stop().await;
}

#[tokio::test]
async fn time_or_a_switch_alone_is_poor_and_names_the_channel_that_would_pin_the_lengths() {
    let app = spawn_app().await;
    let (unit, d) = drive_record(false, 40_003);
    let none = Sensors {
        speed: false,
        power: false,
        switch: false,
        load: false,
    };
    let switch = Sensors { switch: true, ..none };
    let jobs = run_all(&app, &[body(&unit, &d, none, 3), body(&unit, &d, switch, 3)]).await;
    for (job, zero_at_switch) in jobs.iter().zip([false, true]) {
        let r = &job["result"];
        assert_eq!(r["crank_angle_source"], "time", "{r}");
        assert_eq!(r["quality"], "poor", "{r}");
        assert_eq!(r["crank_angle"]["zero_at_switch"], zero_at_switch);
        assert_eq!(r["crank_angle"]["period_s"].is_number(), !zero_at_switch, "{r}");
        // Its covariance assumes the speed constant: no half-widths, and
        // the lengths are not pinned.
        assert_eq!(r["crank_angle"]["length_half_width_pct"], Value::Null, "{r}");
        assert_eq!(r["crank_angle"]["lengths_pinned"], false, "{r}");
        let warnings = r["warnings"].as_array().unwrap();
        assert!(
            warnings.iter().any(|w| {
                let w = w.as_str().unwrap();
                w.contains("cycle.motor_speed_rpm") && w.contains("cycle.motor_power_w with motor")
            }),
            "{r}"
        );
        // Nor standard errors or intervals of the lengths, which its
        // covariance cannot carry either: the lengths are not determined.
        assert_eq!(r["ssp_std_error"], Value::Null, "{r}");
        assert_eq!(r["ssp_interval_95"], Value::Null, "{r}");
        assert_eq!(r["ssp_not_determined"]["lengths"], json!(LENGTHS), "{r}");
        eprintln!(
            "time, switch {zero_at_switch}: errors {:?} %",
            percent_errors(r, &unit)
        );
    }
    app.stop().await;
}

#[tokio::test]
async fn a_time_job_reports_its_lengths_as_not_determined_rather_than_intervals_that_miss_them() {
    let app = spawn_app().await;
    let (unit, d) = drive_record(false, 40_003);
    let time = Sensors {
        speed: false,
        power: false,
        switch: true,
        load: false,
    };
    let jobs = run_all(&app, &[body(&unit, &d, time, 3), body(&unit, &d, SPEED, 3)]).await;
    let r = &jobs[0]["result"];
    assert_eq!(r["crank_angle_source"], "time", "{r}");
    // What the rule is for: the lengths fitted at constant speed are far
    // off, so an interval from the fit's covariance would miss them.
    let off = percent_errors(r, &unit);
    assert!(off.iter().any(|e| *e > 1.5), "{off:?}");
    for field in [
        "ssp_std_error",
        "ssp_interval_95",
        "api_11e_std_error_in",
        "unit_match",
    ] {
        assert_eq!(r[field], Value::Null, "{field}: {r}");
    }
    let not = &r["ssp_not_determined"];
    assert_eq!(not["lengths"], json!(LENGTHS), "{r}");
    let reason = not["reason"].as_str().unwrap();
    assert!(reason.contains("not determined"), "{reason}");
    assert!(warned(r, &[reason]), "{r}");
    // The BDC reading keeps its standard error, and the plot draws the
    // lengths without intervals.
    assert!(
        f(&r["crank_frame"]["crank_angle_at_bdc_std_error_deg"]) > 0.0,
        "{r}"
    );
    let svg = app
        .get(&format!("/v1/jobs/{}/plot.svg", jobs[0]["id"].as_str().unwrap()))
        .await;
    assert_eq!(svg.status(), 200);
    let svg = svg.text().await.unwrap();
    assert!(svg.contains("no interval"), "the plot's lengths");
    // The motor's speed determines them: intervals, and no such flag.
    let r = &jobs[1]["result"];
    assert_eq!(r["crank_angle_source"], "motor_speed", "{r}");
    assert_eq!(r["ssp_not_determined"], Value::Null, "{r}");
    assert!(r["ssp_interval_95"].is_object(), "{r}");
    app.stop().await;
}

/// The 95 % half-widths (%) of `result.crank_angle.length_half_width_pct`.
fn half_widths(c: &Value) -> Vec<f64> {
    ["link_length", "base_length", "height", "rear_arm"]
        .iter()
        .map(|k| f(&c["length_half_width_pct"][*k]))
        .collect()
}

/// Whether some warning of `r` says every piece of `says`.
fn warned(r: &Value, says: &[&str]) -> bool {
    r["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .any(|w| says.iter().all(|s| w.as_str().unwrap().contains(s)))
}

#[tokio::test]
async fn a_load_and_switch_record_of_the_table_1_unit_finds_its_crank_angle_by_the_load_with_every_length_within_its_interval(
) {
    let app = spawn_app().await;
    let (unit, d, (moment, offset)) = drive_record_and_counterbalance(false, 40_006);
    let mut b = body(&unit, &d, LOAD_AND_SWITCH, 6);
    b["counterbalance"] = json!({"max_moment_n_m": moment, "offset_deg": offset});
    let jobs = run_all(&app, &[b]).await;
    let r = &jobs[0]["result"];
    assert_eq!(r["crank_angle_source"], "load", "{r}");
    let c = &r["crank_angle"];
    assert_eq!(c["method"], "load");
    assert_eq!(c["zero_at_switch"], true, "{c}");
    assert_eq!(c["drive_ratio"], Value::Null, "{c}");
    assert!(f(&c["speed_variation_pct"]) > 1.0, "{c}");
    assert!(f(&c["beam_residual_deg"]) > 0.0, "{c}");
    assert!(f(&c["drive"]["zero_torque_crank_rpm"]["value"]) > 0.0, "{c}");
    assert_eq!(
        c["samples_deg"].as_array().map(Vec::len),
        Some(d.time_s.len()),
        "{c}"
    );
    // The lengths' intervals carry the joint fit's covariance: each holds
    // the true length, and the half-widths reported are theirs.
    let t = unit.linkage.to_vector();
    let widths = half_widths(c);
    for (j, name) in LENGTHS.iter().enumerate() {
        let [lo, hi] = [0, 1].map(|i| f(&r["ssp_interval_95"][name][i]));
        assert!(
            (lo..=hi).contains(&t[j + 1]),
            "{name}: {} not in [{lo}, {hi}]: {r}",
            t[j + 1]
        );
        let reported = 100.0 * (hi - lo) / 2.0 / f(&r["ssp"][name]);
        assert!(
            (reported - widths[j]).abs() < 1e-6 * widths[j].max(1.0),
            "{name}: {reported} against {widths:?}"
        );
    }
    // The information sets' bounds at the estimate: the motor's speed pins
    // every length, time alone none.
    let bounds = c["length_bounds"].as_array().unwrap();
    let pinned = |set: &str| {
        bounds
            .iter()
            .find(|b| b["information_set"] == set)
            .map(|b| b["pinned"].as_bool().unwrap())
    };
    assert_eq!(pinned("motor_speed"), Some(true), "{c}");
    assert_eq!(pinned("time_only"), Some(false), "{c}");
    // With the counterbalance's offset declared the load pins the Table 1
    // unit's lengths (docs/crank-angle.md), and the record can be good.
    assert!(widths.iter().all(|w| *w <= 1.5), "{widths:?}");
    assert_eq!(c["lengths_pinned"], true, "{c}");
    assert_eq!(r["quality"], "good", "{r}");
    assert!(!warned(r, &["at most questionable"]), "{r}");
    eprintln!(
        "load + switch, Table 1: errors {:?} %, half-widths {widths:?} %, quality {}",
        errors(r, &unit),
        r["quality"]
    );
    app.stop().await;
}

#[tokio::test]
async fn a_conventional_designation_gives_the_load_method_a_counterbalance_offset_of_zero_and_says_so() {
    // API Spec 11E's type C carries its counterweights in line with the
    // crank pin: a record naming it fits as one declaring the offset 0.
    let app = spawn_app().await;
    let (unit, d, (moment, _)) = drive_record_and_counterbalance(false, 40_006);
    let mut named = body(&unit, &d, LOAD_AND_SWITCH, 6);
    // The motor's power without its nameplate: the torque's counterbalance
    // from it, the crank angle still from the load.
    named["cycle"]["motor_power_w"] = json!(d.motor_power_w);
    named["api_designation"] = json!("C-320D-256-120");
    let mut declared = named.clone();
    declared["counterbalance"] = json!({"max_moment_n_m": moment, "offset_deg": 0.0});
    let mut phased = named.clone();
    phased["api_designation"] = json!("M-912D-365-168");
    let jobs = run_all(&app, &[named, declared, phased]).await;
    let [n, dec, ph] = [0, 1, 2].map(|i| &jobs[i]["result"]);
    for r in [n, dec, ph] {
        assert_eq!(r["crank_angle_source"], "load", "{r}");
    }
    assert_eq!(n["ssp"], dec["ssp"], "{n}\n{dec}");
    assert_eq!(
        n["crank_angle"]["length_half_width_pct"],
        dec["crank_angle"]["length_half_width_pct"]
    );
    let says = ["counterbalance's offset as 0 deg", "api_designation"];
    assert!(warned(n, &says), "{n}");
    assert!(!warned(dec, &says), "{dec}");
    // A Mark II's offset is its own, so the load method estimates it.
    assert!(!warned(ph, &says), "{ph}");
    assert_ne!(ph["ssp"], n["ssp"]);
    app.stop().await;
}

#[tokio::test]
async fn a_load_record_pinned_by_its_95_percent_intervals_but_not_its_99_percent_ones_is_questionable_and_says_why(
) {
    let app = spawn_app().await;
    let (unit, d, (moment, offset)) = drive_record_and_counterbalance(false, 40_042);
    let mut b = body(&unit, &d, LOAD_AND_SWITCH, 42);
    b["counterbalance"] = json!({"max_moment_n_m": moment, "offset_deg": offset});
    let jobs = run_all(&app, &[b]).await;
    let r = &jobs[0]["result"];
    let c = &r["crank_angle"];
    assert_eq!(c["method"], "load", "{c}");
    let widths = half_widths(c);
    eprintln!(
        "load, Table 1 40,042: errors {:?} %, half-widths {widths:?} %",
        errors(r, &unit)
    );
    // Within 1.5 % at 95 %, not within 1.14 % (1.5 % at 99 %).
    assert!(widths.iter().all(|w| *w <= 1.5), "{widths:?}");
    assert!(widths.iter().any(|w| *w > 1.14), "{widths:?}");
    assert_eq!(c["lengths_pinned"], true, "{c}");
    assert_eq!(r["quality"], "questionable", "{r}");
    assert!(warned(r, &["99 % intervals", "Class III"]), "{r}");
    app.stop().await;
}

/// The results of two `load` jobs on record `seed` (of the Mark II when
/// `class_iii`): one declaring the simulated counterbalance, one with
/// `wrong` applied to that declaration; with the simulated moment and
/// offset.
async fn declared_right_and_wrong(
    class_iii: bool,
    seed: u64,
    wrong: impl Fn(&mut Value),
) -> (Value, Value, (f64, f64)) {
    let app = spawn_app().await;
    let (unit, d, (moment, offset)) = drive_record_and_counterbalance(class_iii, seed);
    let mut right = body(&unit, &d, LOAD_AND_SWITCH, seed % 1000);
    right["counterbalance"] = json!({"max_moment_n_m": moment, "offset_deg": offset});
    let mut off = right.clone();
    wrong(&mut off["counterbalance"]);
    let jobs = run_all(&app, &[right, off]).await;
    app.stop().await;
    (
        jobs[0]["result"].clone(),
        jobs[1]["result"].clone(),
        (moment, offset),
    )
}

#[tokio::test]
async fn a_declared_counterbalance_the_load_contradicts_makes_the_result_questionable_and_says_what_the_record_implies(
) {
    // The load method's fit implies the counterbalance's moment (its term
    // of the slip line over the load's): the simulated moment lies within
    // its interval, a declaration 10 % off does not, and the lengths do
    // not depend on the declared moment.
    let (r, w, (moment, _)) = declared_right_and_wrong(false, 40_006, |c| {
        c["max_moment_n_m"] = json!(1.1 * c["max_moment_n_m"].as_f64().unwrap())
    })
    .await;
    let implied = &r["crank_angle"]["drive"]["counterbalance_max_moment_n_m"];
    let (m, se) = (
        implied["value"].as_f64().unwrap(),
        implied["std_error"].as_f64().unwrap(),
    );
    eprintln!("implied moment {m:.0} +- {se:.0} N m, simulated {moment:.0}");
    assert!((m - moment).abs() < 3.0 * se, "{implied} against {moment}");
    assert!(se < 0.03 * moment, "{implied}");
    // The offset was declared: it is not estimated.
    assert!(
        r["crank_angle"]["drive"]["counterbalance_offset_deg"].is_null(),
        "{r}"
    );
    let says = [
        "implies a counterbalance",
        "counterbalance.max_moment_n_m declares",
    ];
    assert!(!warned(&r, &says), "{r}");
    assert!(warned(&w, &says), "{w}");
    assert_eq!(r["quality"], "good", "{r}");
    assert_eq!(w["quality"], "questionable", "{w}");
    assert_eq!(r["ssp"], w["ssp"]);
}

#[tokio::test]
async fn an_offset_declared_half_a_turn_off_is_named_as_such() {
    // Class III's usual offset on a Class I unit: the declared model is
    // the same with its term's sign reversed, so the lengths are the same
    // and the moment comes out negative.
    let (r, w, _) = declared_right_and_wrong(false, 40_006, |c| c["offset_deg"] = json!(180.0)).await;
    let says = ["counterbalance.offset_deg declares 180", "half a turn"];
    assert!(!warned(&r, &says), "{r}");
    assert!(warned(&w, &says), "{w}");
    assert_eq!(w["quality"], "questionable", "{w}");
    // The same minimum, reached along another path.
    for (k, v) in r["ssp"].as_object().unwrap() {
        let (a, b) = (f(v), f(&w["ssp"][k]));
        assert!((a - b).abs() < 1e-5 * a, "{k}: {a} against {b}");
    }
}

#[tokio::test]
async fn counterweights_moved_between_two_load_jobs_of_a_well_are_a_counterbalance_change() {
    // The same unit recorded again (other noise) with its counterweights'
    // moment 15 % up; both jobs declare the old counterbalance, as a
    // well's stale data would.
    let app = spawn_app().await;
    let (unit, mut rec, offset) = drive_settings(false, 40_006);
    let moment = rec.load.counterbalance.max_moment_n_m();
    let before = rec.generate().unwrap();
    rec.load.counterbalance = rec.load.counterbalance.with_moment(1.15 * moment);
    rec.synthetic.seed += 1;
    let after = rec.generate().unwrap();
    let job = |d: &DriveCycle| {
        let mut b = body(&unit, d, LOAD_AND_SWITCH, 6);
        b["counterbalance"] = json!({"max_moment_n_m": moment, "offset_deg": offset});
        b["well_id"] = json!("moved-weights");
        b
    };
    let first = run_all(&app, &[job(&before)]).await;
    let again = run_all(&app, &[job(&before)]).await;
    let moved = run_all(&app, &[job(&after)]).await;
    let kinds = |j: &Value| -> Vec<String> {
        j["result"]["changes"]
            .as_array()
            .unwrap_or_else(|| panic!("changes in {j}"))
            .iter()
            .map(|c| c["kind"].as_str().unwrap().to_string())
            .collect()
    };
    assert!(first[0]["result"]["changes"].is_null(), "{}", first[0]);
    assert!(
        !kinds(&again[0]).contains(&"counterbalance".to_string()),
        "{}",
        again[0]
    );
    assert!(
        kinds(&moved[0]).contains(&"counterbalance".to_string()),
        "{}",
        moved[0]
    );
    let change = moved[0]["result"]["changes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["kind"] == "counterbalance")
        .unwrap();
    eprintln!("{change}");
    let m = &change["moved"][0];
    assert_eq!(m["name"], "max_moment_n_m", "{change}");
    let ratio = f(&m["after"]) / f(&m["before"]);
    assert!((ratio - 1.15).abs() < 0.05, "{change}");
    app.stop().await;
}

#[tokio::test]
async fn a_class_iii_fit_whose_offset_is_far_from_the_declared_one_says_so() {
    // On a Class III lever the load method estimates the offset even when
    // declared: a declaration 30 deg off the simulated 180 deg is told
    // apart, the right one is not questioned.
    let (r, w, (_, offset)) = declared_right_and_wrong(true, 40_001, |c| {
        c["offset_deg"] = json!(c["offset_deg"].as_f64().unwrap() - 30.0)
    })
    .await;
    let implied = &r["crank_angle"]["drive"]["counterbalance_offset_deg"]["value"];
    eprintln!("implied offset {implied}, simulated {offset}");
    let says = ["implies a counterbalance", "counterbalance.offset_deg declares"];
    assert!(!warned(&r, &says), "{r}");
    assert!(warned(&w, &says), "{w}");
    assert_eq!(r["ssp"], w["ssp"]);
}

#[tokio::test]
async fn a_load_record_sent_twice_with_the_same_seed_gives_the_same_result_on_two_workers_and_on_one() {
    let app = spawn_app().await;
    let (unit, d, (moment, offset)) = drive_record_and_counterbalance(false, 40_014);
    // The job's seed reaches the load method's joint fit (its start's
    // identification) as well as the identification after it; the fit
    // makes its first two starts ready side by side on the workers' pool,
    // so one worker must give what two do.
    let mut b = body(&unit, &d, LOAD_AND_SWITCH, 11);
    b["counterbalance"] = json!({"max_moment_n_m": moment, "offset_deg": offset});
    let mut jobs = run_all(&app, &[b.clone(), b.clone()]).await;
    app.stop().await;
    let one_worker = spawn_app_with(ServiceConfig {
        workers: 1,
        ..ServiceConfig::default()
    })
    .await;
    jobs.extend(run_all(&one_worker, &[b]).await);
    one_worker.stop().await;
    // Everything but the wall time.
    let [first, second, alone] = [0, 1, 2].map(|i| {
        let mut r = jobs[i]["result"].clone();
        r.as_object_mut().unwrap().remove("elapsed_ms");
        r
    });
    assert_eq!(first["crank_angle_source"], "load", "{first}");
    for (name, other) in [("the same job again", &second), ("one worker's", &alone)] {
        let differing: Vec<&String> = first
            .as_object()
            .unwrap()
            .iter()
            .filter(|(k, v)| other.get(k.as_str()) != Some(v))
            .map(|(k, _)| k)
            .collect();
        assert!(differing.is_empty(), "{name} differs in {differing:?}");
    }
}

#[tokio::test]
async fn a_mark_ii_load_record_whose_bound_does_not_pin_the_lengths_is_not_good_and_names_the_motor_s_speed()
{
    let app = spawn_app().await;
    let (unit, d, (moment, offset)) = drive_record_and_counterbalance(true, 40_007);
    let load = Sensors {
        switch: false,
        ..LOAD_AND_SWITCH
    };
    let mut b = body(&unit, &d, load, 7);
    b["counterbalance"] = json!({"max_moment_n_m": moment, "offset_deg": offset});
    let jobs = run_all(&app, &[b]).await;
    let r = &jobs[0]["result"];
    assert_eq!(r["crank_angle_source"], "load", "{r}");
    let c = &r["crank_angle"];
    assert_eq!(c["zero_at_switch"], false, "{c}");
    assert_eq!(c["lengths_pinned"], false, "{c}");
    assert!(half_widths(c).iter().any(|w| *w > 1.5), "{c}");
    let bounds = c["length_bounds"].as_array().unwrap();
    let set = |name: &str| bounds.iter().find(|b| b["information_set"] == name).unwrap();
    assert_eq!(set("load_time")["pinned"], false, "{c}");
    assert_eq!(set("motor_speed")["pinned"], true, "{c}");
    // Without the switch the record cannot have the switch's sets.
    assert!(
        bounds.iter().all(|b| b["information_set"] != "load_switch"),
        "{c}"
    );
    assert_eq!(r["quality"], "questionable", "{r}");
    assert!(
        warned(
            r,
            &[
                "at most questionable",
                "cycle.motor_speed_rpm",
                "would pin the lengths"
            ]
        ),
        "{r}"
    );
    // The offset declared (180 deg) is not taken on a Class III lever,
    // and the result says so.
    assert!(
        warned(r, &["estimated the counterbalance's offset", "Class III"]),
        "{r}"
    );
    eprintln!(
        "load, Mark II: errors {:?} %, half-widths {:?} %",
        errors(r, &unit),
        half_widths(c)
    );
    app.stop().await;
}

#[tokio::test]
async fn a_load_cell_that_reads_nothing_is_refused_before_the_load_method_can_fall_back() {
    // A load of zero throughout cannot tie the crank's speed to the
    // torque (the core's `crank_reading` falls back to constant speed for
    // such a fit, saying why): the service refuses the record instead,
    // naming the channel, and keeps nothing.
    let app = spawn_app().await;
    let (unit, d, (moment, offset)) = drive_record_and_counterbalance(false, 40_006);
    let mut b = body(&unit, &d, LOAD_AND_SWITCH, 6);
    b["counterbalance"] = json!({"max_moment_n_m": moment, "offset_deg": offset});
    b["cycle"]["polished_rod_load_n"] = json!(vec![0.0; d.time_s.len()]);
    let r = app.post("/v1/jobs", &b).await;
    let e = assert_error(r, 422, "invalid_field", Some("cycle.polished_rod_load_n")).await;
    assert!(error_message(&e).contains("stuck or disconnected"), "{e}");
    let page: Value = app.get("/v1/jobs").await.json().await.unwrap();
    assert_eq!(page["jobs"].as_array().unwrap().len(), 0, "{page}");
    app.stop().await;
}

#[tokio::test]
async fn a_motor_speed_record_whose_lengths_are_pinned_can_be_good() {
    let app = spawn_app().await;
    let (unit, d) = drive_record(false, 40_001);
    let jobs = run_all(&app, &[body(&unit, &d, SPEED, 1)]).await;
    let r = &jobs[0]["result"];
    let c = &r["crank_angle"];
    assert_eq!(c["method"], "motor_speed", "{c}");
    assert_eq!(c["lengths_pinned"], true, "{c}");
    assert!(half_widths(c).iter().all(|w| *w <= 1.5), "{c}");
    assert_eq!(c["length_bounds"], Value::Null, "{c}");
    assert_eq!(r["quality"], "good", "{r}");
    assert!(!warned(r, &["at most questionable"]), "{r}");
    app.stop().await;
}

#[tokio::test]
async fn a_csv_record_with_motor_speed_or_power_and_crank_switch_columns_finds_its_crank_angle() {
    let app = spawn_app().await;
    let (unit, d) = drive_record(true, 40_004);
    let last = d.time_s[d.time_s.len() - 1];
    // The switch marks the sample nearest each firing.
    let marked: Vec<usize> = d
        .switch_times_s
        .iter()
        .filter(|t| (0.0..=last).contains(*t))
        .map(|t| {
            (0..d.time_s.len())
                .min_by(|a, b| (d.time_s[*a] - t).abs().total_cmp(&(d.time_s[*b] - t).abs()))
                .unwrap()
        })
        .collect();
    let csv = |motor: &[f64], column: &str| {
        let mut out = format!("time_s,beam_angle_deg,displacement_m,{column},crank_switch\n");
        for (i, v) in motor.iter().enumerate() {
            out.push_str(&format!(
                "{},{},{},{v},{}\n",
                d.time_s[i],
                d.cycle.beam_angle_deg[i],
                d.cycle.displacement_m[i],
                u8::from(marked.contains(&i))
            ));
        }
        out
    };
    let r_m = unit.linkage.crank_radius;
    let speed = app
        .submit_csv_ok(
            &format!("/v1/jobs?crank_radius_m={r_m}&seed=4"),
            csv(&d.motor_speed_rpm, "motor_speed_rpm"),
        )
        .await;
    // The nameplate and the drive ratio as query parameters.
    let m = d.drive.motor;
    let power = app
        .submit_csv_ok(
            &format!(
                "/v1/jobs?crank_radius_m={r_m}&seed=4&motor_synchronous_rpm={}&motor_rated_rpm={}\
                 &motor_rated_power_w={}&drive_ratio={}",
                m.synchronous_rpm, m.rated_rpm, m.rated_power_w, d.drive.ratio
            ),
            csv(&d.motor_power_w, "motor_power_w"),
        )
        .await;
    for (id, method) in [(speed, "motor_speed"), (power, "motor_power")] {
        let job = app.wait_finished(&id).await;
        let r = &job["result"];
        assert_eq!(r["crank_angle_source"], method, "{job}");
        assert_eq!(r["crank_angle"]["zero_at_switch"], true, "{r}");
        for (name, (pct, _)) in LENGTHS.iter().zip(errors(r, &unit)) {
            assert!(pct < 1.5, "{method}: {name} off by {pct:.3} %");
        }
    }
    app.stop().await;
}

#[tokio::test]
async fn a_measured_crank_angle_is_used_as_it_is_and_the_warnings_name_what_only_finds_one() {
    let app = spawn_app().await;
    let (unit, d) = drive_record(false, 40_005);
    let mut plain = json!({
        "crank_radius_m": unit.linkage.crank_radius,
        "cycle": {
            "beam_angle_deg": d.cycle.beam_angle_deg,
            "crank_angle_deg": d.cycle.crank_angle_deg,
            "displacement_m": d.cycle.displacement_m,
        },
        "options": quick_options(),
    });
    plain["options"]["seed"] = json!(5);
    let mut more = plain.clone();
    more["cycle"]["time_s"] = json!(d.time_s);
    more["cycle"]["motor_speed_rpm"] = json!(d.motor_speed_rpm);
    // Everything else that only finds a crank angle: the power without a
    // load (so not for the torque), the switch, the nameplate, the ratio.
    let mut all = body(
        &unit,
        &d,
        Sensors {
            speed: true,
            power: true,
            switch: true,
            load: false,
        },
        5,
    );
    all["cycle"]["crank_angle_deg"] = json!(d.cycle.crank_angle_deg);
    all["drive_ratio"] = json!(d.drive.ratio);
    all["options"] = plain["options"].clone();
    let jobs = run_all(&app, &[plain, more, all]).await;
    for job in &jobs {
        assert_eq!(job["result"]["crank_angle_source"], "measured");
        assert_eq!(job["result"]["crank_angle"], Value::Null);
    }
    let said = |job: &Value| -> Vec<String> {
        job["result"]["warnings"]
            .as_array()
            .unwrap()
            .iter()
            .filter_map(Value::as_str)
            .filter(|w| w.contains("used as it is"))
            .map(str::to_string)
            .collect()
    };
    assert!(said(&jobs[0]).is_empty(), "{:?}", jobs[0]["result"]["warnings"]);
    assert_eq!(
        said(&jobs[1]),
        [
            "The crank angle is the cycle's measured crank_angle_deg, used as it is: cycle.motor_speed_rpm, \
          which only find the crank angle of a record without one, was not used."
        ]
    );
    let warning = said(&jobs[2]).join(" ");
    for name in [
        "cycle.motor_speed_rpm",
        "cycle.motor_power_w",
        "cycle.crank_switch_times_s",
        "motor",
        "drive_ratio",
    ] {
        assert!(warning.contains(name), "{name}: {warning}");
    }
    // The times are welcome alone (historians export them): not named.
    assert!(!warning.contains("cycle.time_s"), "{warning}");
    // Bit for bit the same dimensions and standard errors.
    assert_eq!(jobs[0]["result"]["ssp"], jobs[1]["result"]["ssp"]);
    assert_eq!(
        jobs[0]["result"]["ssp_std_error"],
        jobs[1]["result"]["ssp_std_error"]
    );
    app.stop().await;
}

#[tokio::test]
async fn a_switch_that_fires_twice_a_turn_misses_a_turn_or_never_fires_is_left_out_and_named() {
    // A three-turn record with the motor's speed, its switch's firings as
    // a bouncing contact or a missed firing leave them: the switch would
    // set the zero and the drive ratio.
    let app = spawn_app().await;
    let (unit, d) = drive_record(false, 40_006);
    let marks = &d.switch_times_s;
    assert!(
        marks.len() == 3 && marks[2] <= d.time_s[d.time_s.len() - 1],
        "{marks:?}"
    );
    let sent = body(
        &unit,
        &d,
        Sensors {
            switch: true,
            ..SPEED
        },
        6,
    );
    let mut bodies = Vec::new();
    for bad in [
        vec![marks[0], marks[0] + 0.01, marks[1], marks[2]],
        vec![marks[0], marks[2]],
    ] {
        let mut b = sent.clone();
        b["cycle"]["crank_switch_times_s"] = json!(bad);
        bodies.push(b);
    }
    // A switch that never fired, as a disconnected one leaves the column.
    let mut silent = sent.clone();
    silent["cycle"]["crank_switch_times_s"] = json!([]);
    bodies.push(sent);
    bodies.push(silent);
    let jobs = run_all(&app, &bodies).await;
    let missed = format!("{:.3} s", marks[2] - marks[0]);
    for (job, interval) in jobs[..2].iter().zip(["0.010 s", &missed]) {
        let r = &job["result"];
        assert_eq!(job["status"], "succeeded", "{job}");
        assert_eq!(r["crank_angle"]["method"], "motor_speed", "{r}");
        assert_eq!(r["crank_angle"]["zero_at_switch"], false, "{r}");
        assert_eq!(r["quality"], "questionable", "{r}");
        assert!(
            warned(r, &["cycle.crank_switch_times_s[1] fired", interval, "left out"]),
            "{r}"
        );
        assert!(percent_errors(r, &unit).iter().all(|e| e.abs() < 1.5), "{r}");
    }
    // A switch that fires once a turn is used, and says nothing.
    let r = &jobs[2]["result"];
    assert_eq!(r["crank_angle"]["zero_at_switch"], true, "{r}");
    assert!(!warned(r, &["left out"]), "{r}");
    assert!(!warned(r, &["holds no firing"]), "{r}");
    // One that never fired is named, and the crank angle found without it.
    let r = &jobs[3]["result"];
    assert_eq!(r["crank_angle"]["zero_at_switch"], false, "{r}");
    assert!(
        warned(r, &["cycle.crank_switch_times_s holds no firing", "wiring"]),
        "{r}"
    );
    assert!(percent_errors(r, &unit).iter().all(|e| e.abs() < 1.5), "{r}");
    app.stop().await;
}

/// The record of `a_motor_speed_record_whose_lengths_are_pinned_can_be_good`
/// with its motor speed sent as `sent` makes it, and as measured: the
/// unit, and the two jobs' results in that order.
async fn with_speed_sent_as(sent: impl Fn(&[f64]) -> Vec<f64>) -> (PumpingUnit, Value, Value) {
    let app = spawn_app().await;
    let (unit, d) = drive_record(false, 40_001);
    let measured = body(&unit, &d, SPEED, 1);
    let mut changed = measured.clone();
    changed["cycle"]["motor_speed_rpm"] = json!(sent(&d.motor_speed_rpm));
    let jobs = run_all(&app, &[changed, measured]).await;
    app.stop().await;
    (unit, jobs[0]["result"].clone(), jobs[1]["result"].clone())
}

#[tokio::test]
async fn a_motor_speed_that_holds_still_while_the_crank_slows_is_poor_and_named_as_a_drive_s_reference() {
    // The speed sent as its mean throughout, as a drive logging its speed
    // reference leaves it.
    let mean = |v: &[f64]| vec![v.iter().sum::<f64>() / v.len() as f64; v.len()];
    let (_, steady, measured) = with_speed_sent_as(mean).await;
    assert_eq!(steady["quality"], "poor", "{steady}");
    assert!(
        warned(
            &steady,
            &["cycle.motor_speed_rpm varies only 0.00 %", "speed reference"]
        ),
        "{steady}"
    );
    assert_eq!(measured["quality"], "good", "{measured}");
    assert!(!warned(&measured, &["speed reference"]), "{measured}");
}

#[tokio::test]
async fn a_motor_speed_sent_in_hz_gives_the_same_lengths_and_is_warned_of_its_unit() {
    // The speed as a 4-pole motor's drive reports its frequency: rpm / 30.
    let (unit, hz, rpm) = with_speed_sent_as(|v| v.iter().map(|v| v / 30.0).collect()).await;
    assert!(warned(&hz, &["cycle.motor_speed_rpm averages", "in Hz"]), "{hz}");
    assert!(!warned(&rpm, &["in Hz"]), "{rpm}");
    assert_eq!(hz["quality"], rpm["quality"], "{hz}");
    for (a, b) in percent_errors(&hz, &unit).iter().zip(percent_errors(&rpm, &unit)) {
        assert!((a - b).abs() < 0.01, "{a} % against {b} %");
    }
}

#[tokio::test]
async fn a_declared_drive_ratio_the_record_contradicts_is_named_with_the_record_s_own() {
    // The record of `a_motor_speed_record_whose_lengths_are_pinned_can_be_good`
    // with its drive ratio declared: the true one, then 3 % off (a wrong
    // sheave), which drifts the crank angle by 3 % of a turn each turn.
    let app = spawn_app().await;
    let (unit, d) = drive_record(false, 40_001);
    let n = d.drive.ratio;
    let mut bodies = Vec::new();
    for declared in [n, 1.03 * n] {
        let mut b = body(&unit, &d, SPEED, 1);
        b["drive_ratio"] = json!(declared);
        bodies.push(b);
    }
    let jobs = run_all(&app, &bodies).await;
    let (right, wrong) = (&jobs[0]["result"], &jobs[1]["result"]);
    assert_eq!(right["quality"], "good", "{right}");
    assert!(!warned(right, &["drive_ratio declares"]), "{right}");
    assert_ne!(wrong["quality"], "good", "{wrong}");
    // The record's own ratio, to its whole turns, and the drift.
    let own = format!("the record's beam angle gives {}", n.trunc());
    assert!(warned(wrong, &["drive_ratio declares", &own, "3.0 %"]), "{wrong}");
    app.stop().await;
}

#[tokio::test]
async fn bad_crank_angle_inputs_are_refused_naming_the_field_and_the_rule() {
    let app = spawn_app().await;
    let (unit, d) = drive_record(false, 40_006);
    let speed = body(&unit, &d, SPEED, 6);
    let cases: Vec<(Value, &str, &str)> = vec![
        {
            let mut b = speed.clone();
            b["cycle"].as_object_mut().unwrap().remove("time_s");
            b["cycle"].as_object_mut().unwrap().remove("motor_speed_rpm");
            (b, "cycle.crank_angle_deg", "cycle.time_s")
        },
        {
            let mut b = speed.clone();
            b["cycle"].as_object_mut().unwrap().remove("time_s");
            b["cycle"]["crank_angle_deg"] = json!(d.cycle.crank_angle_deg);
            (b, "cycle.motor_speed_rpm", "needs the times")
        },
        {
            // Without a crank angle the beam angle sets the samples.
            let mut b = speed.clone();
            b["cycle"]["motor_speed_rpm"] = json!(vec![1150.0; 10]);
            (
                b,
                "cycle.motor_speed_rpm",
                "one value per sample of cycle.beam_angle_deg",
            )
        },
        {
            let mut b = speed.clone();
            b["cycle"]["motor_speed_rpm"][9] = json!(0.0);
            (b, "cycle.motor_speed_rpm[9]", "above 0")
        },
        {
            let mut b = speed.clone();
            b["cycle"]["motor_speed_rpm"][3] = json!(9000.0);
            (b, "cycle.motor_speed_rpm[3]", "between -4000 and 4000 rpm")
        },
        {
            let mut b = speed.clone();
            b["cycle"]["crank_switch_times_s"] = json!([2.0, 1.0]);
            (b, "cycle.crank_switch_times_s[1]", "increase")
        },
        {
            let mut b = speed.clone();
            b["cycle"]["crank_switch_times_s"] = json!([1.0, 1e4]);
            (b, "cycle.crank_switch_times_s[1]", "within the record")
        },
        {
            let mut b = body(&unit, &d, POWER, 6);
            b.as_object_mut().unwrap().remove("motor");
            (b, "cycle.motor_power_w", "motor")
        },
        {
            let mut b = body(&unit, &d, POWER, 6);
            b["motor"]["rated_rpm"] = json!(1300.0);
            (b, "motor.rated_rpm", "below it")
        },
        {
            let mut b = body(&unit, &d, POWER, 6);
            b["cycle"]["motor_power_w"][5] = json!(5e6);
            (b, "cycle.motor_power_w[5]", "slip line")
        },
        {
            let mut b = speed.clone();
            b["drive_ratio"] = json!(0.5);
            (b, "drive_ratio", "between 1 and 1000")
        },
        {
            // A historian's outage within the record: the crank angle
            // found from the time stamps would miss part of the turn, and
            // the user sent time stamps, not a crank angle.
            let mut b = speed.clone();
            let t: Vec<f64> = d
                .time_s
                .iter()
                .enumerate()
                .map(|(i, t)| if i < 300 { *t } else { t + 1000.0 })
                .collect();
            b["cycle"]["time_s"] = json!(t);
            b["cycle"].as_object_mut().unwrap().remove("crank_switch_times_s");
            (b, "cycle.time_s[300]", "covers a whole turn")
        },
        {
            let mut b = speed.clone();
            b["cycle"].as_object_mut().unwrap().remove("motor_speed_rpm");
            b["drive_ratio"] = json!(120.0);
            (b, "drive_ratio", "cycle.motor_speed_rpm")
        },
        {
            // A historian's export in milliseconds: the beam would nod
            // thousands of times a minute.
            let mut b = speed.clone();
            let t: Vec<f64> = d.time_s.iter().map(|t| t * 1000.0).collect();
            b["cycle"]["time_s"] = json!(t);
            b["cycle"].as_object_mut().unwrap().remove("crank_switch_times_s");
            (b, "cycle.time_s", "(in milliseconds")
        },
        {
            let mut b = body(&unit, &d, POWER, 6);
            let t: Vec<f64> = d.time_s.iter().map(|t| t / 60.0).collect();
            b["cycle"]["time_s"] = json!(t);
            b["cycle"].as_object_mut().unwrap().remove("crank_switch_times_s");
            (b, "cycle.time_s", "(in minutes")
        },
    ];
    for (b, field, rule) in cases {
        let r = app.post("/v1/jobs", &b).await;
        let e = assert_error(r, 422, "invalid_field", Some(field)).await;
        let message = error_message(&e);
        assert!(message.contains(rule), "{field}: {message}");
    }
    // A CSV's unknown column is told what is required: the beam angle,
    // and the crank angle or the time stamps.
    let r = app
        .post_raw(
            "/v1/jobs?crank_radius_m=1.12",
            Some("text/csv"),
            b"time_s,beam_angle_deg,crank\n0,1,2\n".to_vec(),
        )
        .await;
    let e = assert_error(r, 400, "malformed_csv", Some("crank")).await;
    let message = error_message(&e);
    assert!(
        message.contains("beam_angle_deg (required), crank_angle_deg (or, without it, time_s"),
        "{message}"
    );
    assert!(
        message.contains("motor_speed_rpm") && message.contains("crank_switch"),
        "{message}"
    );
    // A card of POST /v1/torque has its crank angle, and takes no channel
    // that only finds one.
    let mut card: Value = serde_json::from_str(include_str!("../../examples/c320-torque.json")).unwrap();
    card["cycle"]["motor_speed_rpm"] = json!(vec![1150.0; 36]);
    let r = app.post("/v1/torque", &card).await;
    let e = assert_error(r, 422, "invalid_field", Some("cycle.motor_speed_rpm")).await;
    assert!(error_message(&e).contains("leave it out"), "{e}");
    app.stop().await;
}

#[tokio::test]
async fn a_durable_store_keeps_a_job_without_a_crank_angle_and_serves_it_the_same_after_a_restart() {
    let dir = tempfile::tempdir().unwrap();
    let config = || ServiceConfig {
        workers: 1,
        storage: Storage::Directory(dir.path().to_path_buf()),
        ..ServiceConfig::default()
    };
    let (unit, d) = drive_record(true, 40_007);
    let mut b = body(&unit, &d, POWER_AND_SWITCH, 7);
    b["drive_ratio"] = json!(d.drive.ratio);
    let app = spawn_app_with(config()).await;
    let id = app.submit_ok(&b).await;
    app.wait_finished(&id).await;
    let before = app.job(&id).await;
    app.stop().await;
    let app = spawn_app_with(config()).await;
    let after = app.job(&id).await;
    assert_eq!(before, after);
    let c = &after["result"]["crank_angle"];
    assert_eq!(c["method"], "motor_power", "{c}");
    assert_eq!(c["drive_ratio_source"], "given");
    assert_eq!(f(&c["drive_ratio_std_error"]), 0.0);
    assert_eq!(c["samples_deg"].as_array().map(Vec::len), Some(d.time_s.len()));
    for (name, (pct, _)) in LENGTHS.iter().zip(errors(&after["result"], &unit)) {
        assert!(pct < 1.5, "{name} off by {pct:.3} %");
    }
    // The plots draw on the crank angle found.
    let svg = app.get(&format!("/v1/jobs/{id}/plot.svg")).await;
    assert_eq!(svg.status(), 200);
    app.stop().await;
}

#[tokio::test]
async fn a_durable_store_keeps_a_load_job_and_serves_its_crank_angle_and_torque_the_same_after_a_restart() {
    let dir = tempfile::tempdir().unwrap();
    let config = || ServiceConfig {
        workers: 1,
        storage: Storage::Directory(dir.path().to_path_buf()),
        ..ServiceConfig::default()
    };
    let (unit, d, (moment, offset)) = drive_record_and_counterbalance(false, 40_006);
    let mut b = body(&unit, &d, LOAD_AND_SWITCH, 6);
    b["counterbalance"] = json!({"max_moment_n_m": moment, "offset_deg": offset});
    let app = spawn_app_with(config()).await;
    let id = app.submit_ok(&b).await;
    app.wait_finished(&id).await;
    let before = app.job(&id).await;
    app.stop().await;
    let app = spawn_app_with(config()).await;
    let after = app.job(&id).await;
    assert_eq!(before, after);
    let r = &after["result"];
    assert_eq!(r["crank_angle_source"], "load", "{r}");
    // The crank angle shown is the joint fit's, kept with the result, and
    // the torque is computed on it.
    assert_eq!(
        r["crank_angle"]["samples_deg"].as_array().map(Vec::len),
        Some(d.time_s.len())
    );
    assert!(r["torque"].is_object(), "{r}");
    let svg = app.get(&format!("/v1/jobs/{id}/plot.svg")).await;
    assert_eq!(svg.status(), 200);
    app.stop().await;
}

#[test]
fn a_stored_record_without_a_crank_angle_reads_back_as_it_was_and_leaves_earlier_builds_no_crank_angle() {
    use bpu_ssp::http::convert::job_request::submission;
    use bpu_ssp::http::wire::JobRequest;
    use bpu_ssp::jobs::callback::CallbackPolicy;
    use bpu_ssp::storage::record::{decode_input, encode_input, InputRecord};

    let (unit, d) = drive_record(false, 40_008);
    let mut b = body(&unit, &d, POWER_AND_SWITCH, 8);
    b["drive_ratio"] = json!(d.drive.ratio);
    let request: JobRequest = serde_json::from_value(b).unwrap();
    let input = submission(&request, None, CallbackPolicy::default())
        .unwrap()
        .new
        .input;
    assert!(input.crank.is_some());
    let bytes = encode_input(&input);
    assert_eq!(decode_input(&bytes).unwrap(), input);
    // The builds before it find no crank angle and refuse the record
    // rather than identify the stand-in.
    let stored = InputRecord::from_bytes(&bytes).unwrap();
    assert!(stored.crank_angle_deg.is_empty());
    assert_eq!(
        stored.channels.iter().map(|(n, _)| n).collect::<Vec<_>>(),
        ["time_s", "motor_power_w", "crank_switch_times_s"]
    );
}

#[tokio::test]
async fn a_well_with_only_the_load_time_and_a_switch_and_no_nameplate_gets_its_lengths_and_torque_without_the_loading(
) {
    // The usual field record of a unit whose nameplate is lost: beam
    // angle, displacement, load, time and a switch, no rating, no
    // counterbalance. The rating bounds only the loading and the envelope,
    // so the job answers everything else, the same as with a rating.
    let app = spawn_app().await;
    let (unit, rec, _) = drive_settings(false, 40_006);
    let d = rec.generate().unwrap();
    let rated = body(&unit, &d, LOAD_AND_SWITCH, 6);
    let mut unrated = rated.clone();
    unrated.as_object_mut().unwrap().remove("gearbox_rating_n_m");
    let jobs = run_all(&app, &[rated, unrated]).await;
    let (with, without) = (&jobs[0]["result"], &jobs[1]["result"]);
    assert_eq!(without["crank_angle_source"], "load", "{without}");
    assert_eq!(without["ssp"], with["ssp"]);
    assert_eq!(without["quality"]["verdict"], with["quality"]["verdict"]);
    let t = &without["torque"];
    assert_eq!(t["gearbox"], Value::Null, "{t}");
    assert_eq!(t["envelope"], Value::Null, "{t}");
    assert!(with["torque"]["gearbox"]["loading_percent"].is_f64());
    for k in ["peak", "minimum", "counterbalance", "work"] {
        assert_eq!(t[k], with["torque"][k], "{k}");
    }
    assert!(
        warned(
            t,
            &[
                "No gearbox rating was given",
                "gearbox_rating_n_m",
                "api_designation"
            ]
        ),
        "{t}"
    );
    let id = jobs[1]["id"].as_str().unwrap();
    let plot = app.get(&format!("/v1/jobs/{id}/torque.svg")).await;
    assert_eq!(plot.status(), 200);
    let svg = plot.text().await.unwrap();
    assert!(
        svg.contains("No gearbox rating given"),
        "the plot says why it has no loading"
    );
    app.stop().await;
}

#[tokio::test]
async fn a_record_with_the_load_and_no_counterbalance_takes_the_counterbalance_and_inertia_the_load_method_implies(
) {
    // Most wells' controllers record the load, time and a switch, and
    // their counterbalance is seldom measured: the load method's fit of
    // the crank's speed implies the counterbalance (its slip-line term
    // over the load's) and the rotating inertia (its lag's time
    // constant), and the torque takes both, their uncertainty in its
    // intervals. With the motor's speed the crank angle is not the load
    // method's, and the counterbalance is still asked for.
    let app = spawn_app().await;
    let (unit, rec, _) = drive_settings(false, 40_006);
    let (moment, inertia) = (rec.load.counterbalance.max_moment_n_m(), rec.drive.inertia_kg_m2);
    let d = rec.generate().unwrap();
    let with_speed = body(
        &unit,
        &d,
        Sensors {
            speed: true,
            ..LOAD_AND_SWITCH
        },
        6,
    );
    let (status, e) = app.submit(&with_speed).await;
    assert_eq!(status, 422, "{e}");
    assert_eq!(e["error"]["field"], "counterbalance", "{e}");
    let jobs = run_all(&app, &[body(&unit, &d, LOAD_AND_SWITCH, 6)]).await;
    let r = &jobs[0]["result"];
    assert_eq!(r["crank_angle_source"], "load", "{r}");
    let cb = &r["torque"]["counterbalance"];
    assert_eq!(cb["source"], "implied", "{cb}");
    let [lo, hi] = [0, 1].map(|i| f(&cb["max_moment_interval_95_n_m"][i]));
    assert!(lo <= moment && moment <= hi, "{moment} outside {cb}");
    assert!(
        (f(&cb["max_moment_n_m"]) / moment - 1.0).abs() < 0.02,
        "{moment}: {cb}"
    );
    assert_eq!(
        f(&cb["max_moment_n_m"]),
        f(&r["crank_angle"]["drive"]["counterbalance_max_moment_n_m"]["value"])
    );
    let j = &r["torque"]["rotary_inertia"];
    assert_eq!(j["source"], "implied", "{j}");
    let (value, se) = (f(&j["inertia_kg_m2"]), f(&j["std_error_kg_m2"]));
    // The crank's speed varies 2.6 % here: J is told to about half of it.
    assert!((value - inertia).abs() <= 1.96 * se, "{inertia}: {j}");
    assert!(se > 0.0 && se < inertia, "{j}");
    for says in [
        ["No counterbalance was declared", "implies"],
        ["No rotary_inertia_kg_m2 was declared", "implies"],
    ] {
        assert!(warned(&r["torque"], &says), "{says:?}: {}", r["torque"]);
    }
    // The torque plot analyses the record again, with the same.
    let id = jobs[0]["id"].as_str().unwrap();
    let plot = app.get(&format!("/v1/jobs/{id}/torque.svg")).await;
    assert_eq!(plot.status(), 200);
    let svg = plot.text().await.unwrap();
    assert!(
        svg.contains("implied by the load method"),
        "the plot names the counterbalance's source"
    );
    app.stop().await;
}

#[tokio::test]
async fn a_record_stamped_in_unix_time_gives_the_answer_of_the_same_record_stamped_from_zero() {
    let app = spawn_app().await;
    let (unit, d) = drive_record(false, 40_006);
    // Historians export Unix time: 2026-12-25 in seconds. The switch's
    // firings count from the first time stamp. A double holds
    // such a stamp to 0.24 microseconds, so the two records differ by
    // that rounding, far below any sensor's noise: the answers may differ
    // by a hundredth of their standard errors at most.
    let epoch = 1_798_156_800.0;
    let mut bodies = Vec::new();
    for sensors in [SPEED, LOAD_AND_SWITCH] {
        let zero = body(&unit, &d, sensors, 6);
        let mut unix = zero.clone();
        let t: Vec<f64> = d.time_s.iter().map(|t| t + epoch).collect();
        unix["cycle"]["time_s"] = json!(t);
        bodies.push(zero);
        bodies.push(unix);
    }
    // The switch's firings on the same clock, as a historian exports
    // them beside the stamps.
    let mut both = bodies[3].clone();
    let firings: Vec<f64> = serde_json::from_value(both["cycle"]["crank_switch_times_s"].clone()).unwrap();
    both["cycle"]["crank_switch_times_s"] = json!(firings.iter().map(|t| t + epoch).collect::<Vec<f64>>());
    bodies.push(bodies[2].clone());
    bodies.push(both);
    let jobs = run_all(&app, &bodies).await;
    for pair in jobs.chunks(2) {
        let (zero, unix) = (&pair[0]["result"], &pair[1]["result"]);
        assert_eq!(zero["crank_angle_source"], unix["crank_angle_source"]);
        assert_eq!(zero["quality"], unix["quality"], "{unix}");
        for (name, (pct, _)) in LENGTHS.iter().zip(errors(unix, &unit)) {
            let (a, b) = (f(&zero["ssp"][name]), f(&unix["ssp"][name]));
            let se = f(&zero["ssp_std_error"][name]);
            assert!(
                (a - b).abs() < 0.01 * se,
                "{name}: {a} from zero, {b} in Unix time, standard error {se}"
            );
            assert!(pct < 1.5, "{name} off by {pct} %");
        }
    }
    // Milliseconds since 1970 are past any plausible clock in seconds.
    let mut ms = bodies[0].clone();
    let t: Vec<f64> = d.time_s.iter().map(|t| (t + epoch) * 1000.0).collect();
    ms["cycle"]["time_s"] = json!(t);
    let r = app.post("/v1/jobs", &ms).await;
    let e = assert_error(r, 422, "invalid_field", Some("cycle.time_s[0]")).await;
    assert!(error_message(&e).contains("Unix time in seconds"), "{e}");
    app.stop().await;
}

#[tokio::test]
async fn motor_power_sent_without_the_nameplate_is_named_as_the_channel_the_nameplate_would_use() {
    // The motor's power gives the crank's speed only through the
    // nameplate's slip line: without `motor` the load finds the crank
    // angle, and the answer says what the nameplate would add.
    let app = spawn_app().await;
    let (unit, d) = drive_record(false, 40_006);
    let everything = Sensors {
        load: true,
        ..POWER_AND_SWITCH
    };
    let mut b = body(&unit, &d, everything, 6);
    b.as_object_mut().unwrap().remove("motor");
    let jobs = run_all(&app, &[b, body(&unit, &d, everything, 6)]).await;
    let (without, with) = (&jobs[0]["result"], &jobs[1]["result"]);
    assert_eq!(without["crank_angle_source"], "load", "{without}");
    assert!(
        warned(
            without,
            &["cycle.motor_power_w came without motor", "the polished-rod load"]
        ),
        "{without}"
    );
    assert_eq!(with["crank_angle_source"], "motor_power", "{with}");
    assert!(!warned(with, &["came without motor"]), "{with}");
    app.stop().await;
}

#[tokio::test]
async fn a_record_too_short_to_find_its_crank_angle_fails_saying_so_in_the_words_of_a_record_without_one() {
    // Accepted (nothing at submission tells a short record from a long
    // one until its crank angle is found), then failed with the reason in
    // the user's terms: no field `cycle.crank_angle_deg` was sent, so the
    // rule is named as the found crank angle's, or the beam angle's when
    // it gives no period at all.
    let app = spawn_app().await;
    let (unit, d) = drive_record(false, 40_006);
    // The drive records' samples a turn.
    let turn = 511;
    let cut = |b: &mut Value, n: usize| {
        for channel in ["beam_angle_deg", "displacement_m", "time_s", "motor_speed_rpm"] {
            let values = b["cycle"][channel].as_array_mut().unwrap();
            values.truncate(n);
        }
    };
    let mut most_of_a_turn = body(&unit, &d, SPEED, 1);
    cut(&mut most_of_a_turn, turn * 4 / 5);
    let mut a_third = body(&unit, &d, SPEED, 1);
    cut(&mut a_third, turn / 3);
    for (b, words) in [
        (
            most_of_a_turn,
            &[
                "the crank angle found from them must cover a whole crank turn",
                "0.9 turns",
            ][..],
        ),
        (
            a_third,
            &["no period to measure", "less than about half a turn"][..],
        ),
    ] {
        let id = app.submit_ok(&b).await;
        let job = app.wait_finished(&id).await;
        assert_eq!(job["status"], "failed", "{job}");
        assert_eq!(job["error"]["code"], "crank_angle_not_found", "{job}");
        let message = job["error"]["message"].as_str().unwrap();
        for w in words {
            assert!(message.contains(w), "{message}");
        }
        assert!(!message.contains("cycle.crank_angle_deg"), "{message}");
    }
    app.stop().await;
}

#[tokio::test]
async fn a_load_record_too_short_to_be_good_says_how_many_samples_would_make_it_good_and_that_many_do() {
    // The half-widths shrink as one over the square root of the samples,
    // so the warning's count, drawn again at the same noise over the same
    // turns, is good; a Mark II record, which the load never makes good,
    // gets no such count.
    let app = spawn_app().await;
    let (unit, record, _) = drive_settings(false, 40_010);
    let d = record.generate().unwrap();
    let short = &run_all(&app, &[body(&unit, &d, LOAD_AND_SWITCH, 10)]).await[0]["result"];
    assert_eq!(short["crank_angle_source"], "load", "{short}");
    assert_eq!(short["quality"], "questionable", "{short}");
    let warning = short["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(Value::as_str)
        .find(|w| w.contains("A longer record would narrow them enough for a good verdict"))
        .unwrap_or_else(|| panic!("no longer-record hint: {short}"));
    let needed: usize = warning
        .split("about ")
        .nth(1)
        .and_then(|rest| rest.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no sample count in {warning}"));
    assert!(needed > d.time_s.len() && needed <= 16_384, "{needed}: {warning}");
    let mut longer = record.clone();
    longer.synthetic.samples = needed;
    let d_longer = longer.generate().unwrap();
    let long = &run_all(&app, &[body(&unit, &d_longer, LOAD_AND_SWITCH, 10)]).await[0]["result"];
    assert_eq!(long["crank_angle_source"], "load", "{long}");
    assert_eq!(long["quality"], "good", "{long}");
    eprintln!(
        "Table 1 record 40,010: {} samples questionable, half-widths {:?} %; {needed} samples good, {:?} %",
        d.time_s.len(),
        half_widths(&short["crank_angle"]),
        half_widths(&long["crank_angle"])
    );
    // Four times the beam noise: no job is long enough, and it says so.
    let mut noisy = record.clone();
    noisy.synthetic.noise.beam_angle_deg *= 4.0;
    let d_noisy = noisy.generate().unwrap();
    let too_noisy = &run_all(&app, &[body(&unit, &d_noisy, LOAD_AND_SWITCH, 10)]).await[0]["result"];
    assert!(
        warned(
            too_noisy,
            &["even a job's largest record, 16384 samples, would leave"]
        ),
        "{too_noisy}"
    );
    assert!(!warned(too_noisy, &["A longer record"]), "{too_noisy}");
    let (mk2, d3) = drive_record(true, 40_011);
    let class_iii = &run_all(&app, &[body(&mk2, &d3, LOAD_AND_SWITCH, 11)]).await[0]["result"];
    assert_ne!(class_iii["quality"], "good", "{class_iii}");
    assert!(!warned(class_iii, &["A longer record"]), "{class_iii}");
    assert!(!warned(class_iii, &["largest record"]), "{class_iii}");
    app.stop().await;
}
