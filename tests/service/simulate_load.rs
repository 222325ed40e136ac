//! `POST /v1/simulate` with `load`: the record's load channel, times and
//! motor power from the rod-string model (Gibbs' damped wave equation),
//! checked as an integrator would use them: one value per sample and
//! reproducible for a seed, the counterbalance that made the motor power
//! given back by `POST /v1/torque` (Rowlan, McCoy and Podio's method 2),
//! the card's work equal to the load's integral over the displacement, and
//! bad input refused with the field named.

use bpu_ssp_core::model::{CrankAngleReference, Kinematics, LeverClass, PumpingUnit, Rotation, UnitMotion};
use bpu_ssp_core::torque::{RodString, Well};
use serde_json::{json, Value};

use crate::common::*;

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("an array: {v}"))
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

async fn simulate_ok(app: &TestApp, body: &Value) -> Value {
    let r = app.post("/v1/simulate", body).await;
    let status = r.status();
    let answer: Value = r.json().await.unwrap();
    assert_eq!(status, 200, "{answer}");
    answer
}

/// The Table 1 unit of the paper as a simulate body, its sensor zeroed 40
/// deg from the horsehead's bottom and counting clockwise, with `load`.
fn body(samples: usize, seed: u64, load: Value) -> Value {
    json!({
        "ssp": table1(),
        "samples": samples,
        "crank_angle_at_bdc_deg": 40.0,
        "rotation": "clockwise",
        "seed": seed,
        "load": load,
    })
}

fn table1_unit() -> PumpingUnit {
    let s = table1();
    let l = |k: &str| s[k].as_f64().unwrap();
    PumpingUnit {
        linkage: bpu_ssp_core::model::Linkage {
            crank_radius: l("crank_radius_m"),
            link_length: l("link_length_m"),
            base_length: l("base_length_m"),
            height: l("height_m"),
            rear_arm: l("rear_arm_m"),
        },
        front_arm: l("front_arm_m"),
    }
}

/// The sensor's readings as API 11E crank angles (from 12 o'clock in the
/// direction of rotation), through the core's frames: the sensor's to the
/// paper's phi, then phi to the API frame of the same unit.
fn api_angles(readings: &[f64], class: LeverClass, rotation: Rotation, bdc_reading_deg: f64) -> Vec<f64> {
    let unit = table1_unit();
    let motion = UnitMotion::new(
        Kinematics::new(unit.linkage).unwrap(),
        unit.front_arm,
        class,
        rotation,
    );
    let sensor = motion.sensor_frame(bdc_reading_deg);
    let api = motion.crank_frame(CrankAngleReference::TwelveOClock);
    readings
        .iter()
        .map(|r| api.to_reading(sensor.to_paper(*r)))
        .collect()
}

#[tokio::test]
async fn a_simulated_record_with_load_has_the_load_the_times_and_the_motor_power_one_value_per_sample_and_the_same_seed_gives_the_same_record(
) {
    let app = spawn_app().await;
    let load = json!({"noise_n": 300.0, "power_noise_fraction": 0.02});
    let a = simulate_ok(&app, &body(256, 5, load.clone())).await;
    let cycle = &a["cycle"];
    let n = numbers(&cycle["crank_angle_deg"]).len();
    assert_eq!(n, 256);
    for channel in ["polished_rod_load_n", "time_s", "motor_power_w"] {
        assert_eq!(numbers(&cycle[channel]).len(), n, "{channel}");
    }
    let time = numbers(&cycle["time_s"]);
    assert!(time.windows(2).all(|w| w[1] > w[0]), "times rise");
    // One turn at the default 8 strokes per minute lasts 7.5 s.
    assert!(
        (time[n - 1] - 7.5 * (n - 1) as f64 / n as f64).abs() < 0.05,
        "{}",
        time[n - 1]
    );
    // The load swings between about the rods' weight in the liquid and that
    // plus the fluid load, beyond both by the dynamics.
    let w = numbers(&cycle["polished_rod_load_n"]);
    let (lo, hi) = (
        w.iter().copied().fold(f64::INFINITY, f64::min),
        w.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    );
    let (rods, well) = (RodString::example(), Well::EXAMPLE);
    let weight = rods.weight_in_fluid_n(well.fluid_density_kg_m3);
    assert!(lo < weight && hi > weight + well.fluid_load_n(), "{lo} {hi}");
    // The motor drives the unit and, somewhere in the turn, may be driven.
    assert!(numbers(&cycle["motor_power_w"]).iter().any(|p| *p > 0.0));
    // The unit's data of the default: SU 0, 0.85, a standard rating, no
    // counterbalance (the job estimates it from the power).
    assert_eq!(a["structural_unbalance_n"], 0.0);
    assert_eq!(a["motor_efficiency"], 0.85);
    assert!(
        a["gearbox_rating_n_m"].as_f64().unwrap() > 0.0,
        "{}",
        a["gearbox_rating_n_m"]
    );
    assert!(a.get("counterbalance").is_none(), "{}", a["counterbalance"]);

    assert_eq!(a, simulate_ok(&app, &body(256, 5, load.clone())).await);
    let b = simulate_ok(&app, &body(256, 6, load)).await;
    assert_ne!(cycle["polished_rod_load_n"], b["cycle"]["polished_rod_load_n"]);
    assert_ne!(cycle["motor_power_w"], b["cycle"]["motor_power_w"]);

    // Without load, the answer has none of it.
    let plain = simulate_ok(&app, &table1_simulation(256)).await;
    for field in ["polished_rod_load_n", "time_s", "motor_power_w"] {
        assert!(plain["cycle"].get(field).is_none(), "{field}");
    }
    assert!(plain.get("motor_efficiency").is_none());

    // The answer is a job body the service accepts as it is.
    let (status, job) = app.submit(&with_options(a, quick_options())).await;
    assert_eq!(status, 202, "{job}");
    app.stop().await;
}

#[tokio::test]
async fn the_default_counterbalance_holds_the_rods_weight_in_the_liquid_and_half_the_fluid_load_at_90_deg_and_is_declared_when_asked(
) {
    let app = spawn_app().await;
    let a = simulate_ok(
        &app,
        &body(
            128,
            1,
            json!({"declare_counterbalance": true, "structural_unbalance_n": 2000.0}),
        ),
    )
    .await;
    let cb = &a["counterbalance"];
    assert_eq!(cb["offset_deg"], 0.0, "{cb}");
    // By hand: M = (CBE - SU) TF(90 deg), with CBE = W_rf + F_o / 2 and
    // TF from /v1/kinematics at API 11E's 90 deg.
    let k = app
        .post(
            "/v1/kinematics",
            &json!({"ssp": table1(), "rotation": "clockwise", "crank_angle_reference": "api",
                    "crank_angle_deg": [90.0]}),
        )
        .await;
    let k: Value = k.json().await.unwrap();
    let tf_m = numbers(&k["torque_factor_api_in"])[0] * 0.0254;
    let (rods, well) = (RodString::example(), Well::EXAMPLE);
    let effect = rods.weight_in_fluid_n(well.fluid_density_kg_m3) + 0.5 * well.fluid_load_n();
    let expected = (effect - 2000.0) * tf_m;
    let m = cb["max_moment_n_m"].as_f64().unwrap();
    assert!((m - expected).abs() < 1e-6 * expected, "{m} against {expected}");
    assert_eq!(a["structural_unbalance_n"], 2000.0);
    app.stop().await;
}

struct Case {
    unit_class: &'static str,
    class: LeverClass,
    moment_n_m: f64,
    offset_deg: f64,
}

#[tokio::test]
async fn the_motor_power_of_a_simulated_record_gives_back_its_counterbalance_within_2_percent_and_1_deg_and_the_card_does_the_work_of_its_load_over_the_displacement(
) {
    let app = spawn_app().await;
    let cases = [
        Case {
            unit_class: "conventional",
            class: LeverClass::I,
            moment_n_m: 30_000.0,
            offset_deg: 0.0,
        },
        Case {
            unit_class: "mark_ii",
            class: LeverClass::III,
            moment_n_m: 25_000.0,
            offset_deg: -160.0,
        },
    ];
    for case in cases {
        let mut b = body(
            511,
            11,
            json!({
                "strokes_per_minute": 7.0,
                "counterbalance": {"max_moment_n_m": case.moment_n_m, "offset_deg": case.offset_deg},
                "motor_efficiency": 0.9,
                "noise_n": 100.0,
                "power_noise_fraction": 0.02,
                "structural_unbalance_n": 1500.0,
            }),
        );
        b["unit_class"] = json!(case.unit_class);
        let job = simulate_ok(&app, &b).await;
        let cycle = &job["cycle"];
        let readings = numbers(&cycle["crank_angle_deg"]);
        let angles = api_angles(&readings, case.class, Rotation::Clockwise, 40.0);
        // The true unit, no counterbalance, the motor's power.
        let torque_body = json!({
            "ssp": table1(),
            "unit_class": case.unit_class,
            "rotation": "clockwise",
            "crank_angle_reference": "api",
            "structural_unbalance_n": job["structural_unbalance_n"],
            "motor_efficiency": job["motor_efficiency"],
            "gearbox_rating_n_m": job["gearbox_rating_n_m"],
            "cycle": {
                "crank_angle_deg": angles,
                "polished_rod_load_n": cycle["polished_rod_load_n"],
                "time_s": cycle["time_s"],
                "motor_power_w": cycle["motor_power_w"],
            }
        });
        let r = app.post("/v1/torque", &torque_body).await;
        let status = r.status();
        let t: Value = r.json().await.unwrap();
        assert_eq!(status, 200, "{t}");
        let cb = &t["counterbalance"];
        assert_eq!(cb["source"], "estimated", "{cb}");
        let (m, tau) = (
            cb["max_moment_n_m"].as_f64().unwrap(),
            cb["offset_deg"].as_f64().unwrap(),
        );
        let (m_true, tau_true) = (case.moment_n_m, case.offset_deg);
        println!(
            "{}: M {m:.0} N m against {m_true}, tau {tau:.3} deg against {tau_true}",
            case.unit_class
        );
        assert!((m - m_true).abs() <= 0.02 * m_true, "{}: {cb}", case.unit_class);
        let tau_error = (tau - tau_true + 180.0).rem_euclid(360.0) - 180.0;
        assert!(tau_error.abs() <= 1.0, "{}: {cb}", case.unit_class);
        let interval = numbers(&cb["max_moment_interval_95_n_m"]);
        assert!(
            interval[0] <= m_true && m_true <= interval[1],
            "{}: {cb}",
            case.unit_class
        );
        let tau_se = cb["offset_std_error_deg"].as_f64().unwrap();
        assert!(tau_error.abs() <= 1.96 * tau_se, "{}: {cb}", case.unit_class);

        // The polished rod's work per stroke: the load's integral over the
        // displacement the same record carries, closed over the turn.
        let (s, w) = (
            numbers(&cycle["displacement_m"]),
            numbers(&cycle["polished_rod_load_n"]),
        );
        let n = s.len();
        let area: f64 = (0..n)
            .map(|i| 0.5 * (w[i] + w[(i + 1) % n]) * (s[(i + 1) % n] - s[i]))
            .sum();
        let work = t["work"]["polished_rod_work_per_stroke_j"].as_f64().unwrap();
        println!("{}: work {work:.0} J, area {area:.0} J", case.unit_class);
        assert!(area > 1_000.0, "{area}");
        assert!(
            (work - area).abs() <= 0.005 * area,
            "{}: {work} against {area}",
            case.unit_class
        );
    }
    app.stop().await;
}

#[tokio::test]
async fn bad_load_input_is_refused_naming_the_field() {
    let app = spawn_app().await;
    let rods = |d: f64| json!({"rods": [{"length_m": 400.0, "diameter_in": 0.875}, {"length_m": 800.0, "diameter_in": d}]});
    for (load, field) in [
        (rods(0.0), "load.rods[1].diameter_in"),
        (rods(-0.75), "load.rods[1].diameter_in"),
        (json!({"motor_efficiency": 0.0}), "load.motor_efficiency"),
        (json!({"motor_efficiency": 1.2}), "load.motor_efficiency"),
        // The default string is 1,200 m long: the pump is at 1,200 m.
        (
            json!({"well": {"plunger_diameter_in": 1.25, "fluid_level_m": 1_500.0}}),
            "load.well.fluid_level_m",
        ),
        (json!({"strokes_per_minute": 0.0}), "load.strokes_per_minute"),
        (json!({"power_noise_fraction": 0.8}), "load.power_noise_fraction"),
        (
            json!({"api_designation": "C-32OD-256-120"}),
            "load.api_designation",
        ),
        (json!({"rods": []}), "load.rods"),
    ] {
        let r = app.post("/v1/simulate", &body(128, 1, load.clone())).await;
        let e = assert_error(r, 422, "invalid_field", Some(field)).await;
        println!("{load}: {}", error_message(&e));
    }
    // A rule only the rod-string model checks, the string's whole length
    // (at most 6,000 m), names the field as sent too.
    let long = json!({"rods": [{"length_m": 4_000.0, "diameter_in": 1.0}, {"length_m": 4_000.0, "diameter_in": 0.875}]});
    let r = app.post("/v1/simulate", &body(128, 1, long)).await;
    assert_error(r, 422, "invalid_field", Some("load.rods")).await;
    app.stop().await;
}
