//! `POST /v1/torque` and its plot as an engineer with the nameplate uses
//! them: a known unit (in metres or by its API 11E letters, Class I or
//! III) and a card from the rod-string model, the analysis checked by
//! physics (the net torque's integral is the card's area) and against the
//! one torque factor `/v1/kinematics` answers, and bad input refused with
//! the field named.

use bpu_ssp_core::model::{LeverClass, Linkage, PumpingUnit, Rotation};
use bpu_ssp_core::torque::rod_string::motor_power_from_torque;
use bpu_ssp_core::torque::units::{newtons, pounds};
use bpu_ssp_core::torque::{
    crank_motion, net_torque, simulate, Counterbalance, RodString, SimulatedCard, Simulation, TorqueUnit,
    Well,
};
use serde_json::{json, Value};

use crate::common::*;

const INCH: f64 = 0.0254;

/// Lufkin's C-320D-256-120 by its API 11E letters (in), as a
/// manufacturer's catalogue quotes them.
fn c320_letters() -> Value {
    json!({"A": 155.0, "C": 111.06, "I": 111.02, "P": 132.01, "R": 42.01, "H_minus_G": 135.99})
}

/// A Lufkin Mark II M-912D-365-168 on its 168 in hole, by the letters of
/// the unit file `M-912D-365-168.json` of mhunkeler/AIB-DIGITAL-TWIN
/// (commit dbb6f1a), which cites Lufkin's catalogue.
fn mark_ii_letters() -> Value {
    json!({"A": 334.0, "C": 270.0, "I": 202.56, "P": 193.5, "R": 63.56, "H_minus_G": 183.0})
}

fn unit_of(letters: &Value) -> PumpingUnit {
    let l = |k: &str| letters[k].as_f64().unwrap() * INCH;
    let (i, hg) = (l("I"), l("H_minus_G"));
    PumpingUnit {
        linkage: Linkage {
            crank_radius: l("R"),
            link_length: l("P"),
            base_length: i.hypot(hg),
            height: hg,
            rear_arm: l("C"),
        },
        front_arm: l("A"),
    }
}

/// The card of the rod-string model (Gibbs' damped wave equation) for a
/// string of 1,200 m lifting from 1,000 m, at 7 strokes per minute.
fn card(unit: &TorqueUnit) -> SimulatedCard {
    let (rods, well) = (RodString::example(), Well::EXAMPLE);
    let sim = Simulation {
        strokes_per_minute: 7.0,
        samples_per_stroke: 256,
        settle_strokes: 6,
    };
    simulate(unit, &rods, &well, &sim).unwrap()
}

struct Case {
    letters: Value,
    class: LeverClass,
    unit_class: &'static str,
    rotation: Rotation,
    offset_deg: f64,
}

fn cases() -> [Case; 2] {
    [
        Case {
            letters: c320_letters(),
            class: LeverClass::I,
            unit_class: "conventional",
            rotation: Rotation::Clockwise,
            offset_deg: 0.0,
        },
        Case {
            letters: mark_ii_letters(),
            class: LeverClass::III,
            unit_class: "mark_ii",
            rotation: Rotation::Counterclockwise,
            offset_deg: -160.0,
        },
    ]
}

fn rotation_name(r: Rotation) -> &'static str {
    match r {
        Rotation::Clockwise => "clockwise",
        Rotation::Counterclockwise => "counterclockwise",
    }
}

fn body(case: &Case, sim: &SimulatedCard, moment_n_m: f64) -> Value {
    json!({
        "api_11e_in": case.letters,
        "unit_class": case.unit_class,
        "rotation": rotation_name(case.rotation),
        "gearbox_rating_n_m": 60_000.0,
        "counterbalance": {"max_moment_n_m": moment_n_m, "offset_deg": case.offset_deg},
        "cycle": {
            "crank_angle_deg": sim.crank_angle_deg,
            "polished_rod_load_n": sim.polished_rod_load_n,
            "time_s": sim.time_s,
        }
    })
}

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

async fn torque(app: &TestApp, body: &Value) -> Value {
    let r = app.post("/v1/torque", body).await;
    let status = r.status();
    let answer: Value = r.json().await.unwrap();
    assert_eq!(status, 200, "{answer}");
    answer
}

fn torque_unit(case: &Case) -> TorqueUnit {
    TorqueUnit::new(unit_of(&case.letters), case.class, case.rotation, 0.0).unwrap()
}

#[tokio::test]
async fn the_net_torque_over_a_stroke_does_the_cards_work_within_half_a_percent_on_both_lever_classes() {
    let app = spawn_app().await;
    for case in cases() {
        let sim = card(&torque_unit(&case));
        let t = torque(&app, &body(&case, &sim, 40_000.0)).await;
        let w = &t["work"];
        let (card_work, torque_work) = (
            w["polished_rod_work_per_stroke_j"].as_f64().unwrap(),
            w["net_torque_work_per_stroke_j"].as_f64().unwrap(),
        );
        assert!(card_work > 1_000.0, "{w}");
        assert!(
            (torque_work - card_work).abs() <= 0.005 * card_work,
            "{}: integral of net torque {torque_work} J against the card's area {card_work} J",
            case.unit_class
        );
        assert_eq!(
            t["lever_class"],
            if case.class == LeverClass::I { "I" } else { "III" }
        );
        assert_eq!(t["table"].as_array().unwrap().len(), 24);
        assert_eq!(t["samples"].as_array().unwrap().len(), sim.crank_angle_deg.len());
    }
    app.stop().await;
}

#[tokio::test]
async fn the_torque_factor_of_the_analysis_is_the_one_kinematics_answers_at_every_angle_on_both_lever_classes(
) {
    let app = spawn_app().await;
    for case in cases() {
        let sim = card(&torque_unit(&case));
        let t = torque(&app, &body(&case, &sim, 40_000.0)).await;
        let samples = t["samples"].as_array().unwrap();
        let angles: Vec<f64> = samples
            .iter()
            .map(|s| s["crank_angle_deg"].as_f64().unwrap())
            .collect();
        let r = app
            .post(
                "/v1/kinematics",
                &json!({
                    "api_11e_in": case.letters, "unit_class": case.unit_class,
                    "rotation": rotation_name(case.rotation), "crank_angle_reference": "api",
                    "crank_angle_deg": angles,
                }),
            )
            .await;
        assert_eq!(r.status(), 200);
        let k: Value = r.json().await.unwrap();
        let api_in = numbers(&k["torque_factor_api_in"]);
        for (s, tf_in) in samples.iter().zip(api_in) {
            let tf = s["torque_factor_m"].as_f64().unwrap();
            assert!(
                (tf - tf_in * INCH).abs() <= 1e-9,
                "{} at {}: {tf} m against {} m",
                case.unit_class,
                s["crank_angle_deg"],
                tf_in * INCH
            );
        }
    }
    app.stop().await;
}

#[tokio::test]
async fn a_load_in_pounds_gives_the_analysis_of_the_same_load_in_newtons() {
    let app = spawn_app().await;
    let case = &cases()[0];
    let sim = card(&torque_unit(case));
    let newtons_body = body(case, &sim, 40_000.0);
    let mut pounds_body = newtons_body.clone();
    let cycle = pounds_body["cycle"].as_object_mut().unwrap();
    cycle.remove("polished_rod_load_n");
    cycle.insert(
        "polished_rod_load_lbf".into(),
        json!(sim
            .polished_rod_load_n
            .iter()
            .map(|w| pounds(*w))
            .collect::<Vec<_>>()),
    );
    let (a, b) = (
        torque(&app, &newtons_body).await,
        torque(&app, &pounds_body).await,
    );
    let peak = |t: &Value| t["peak"]["net_torque_n_m"].as_f64().unwrap();
    assert!(
        (peak(&a) - peak(&b)).abs() <= 1e-6 * peak(&a).abs(),
        "{} against {}",
        peak(&a),
        peak(&b)
    );
    assert!((newtons(pounds(1234.5)) - 1234.5).abs() < 1e-9);
    app.stop().await;
}

#[tokio::test]
async fn the_counterbalance_comes_back_from_motor_power_as_estimated_with_an_interval_that_holds_it() {
    let app = spawn_app().await;
    let case = &cases()[0];
    let unit = torque_unit(case);
    let sim = card(&unit);
    let truth = Counterbalance::new(42_000.0, 0.0).unwrap();
    let c = sim.card().unwrap();
    let speed = crank_motion(&c).unwrap().speed_rad_s;
    let net: Vec<f64> = net_torque(&unit, &c, &truth, None)
        .iter()
        .map(|s| s.net_torque_n_m)
        .collect();
    let power = motor_power_from_torque(&net, &speed, 0.9);
    let mut b = body(case, &sim, 0.0);
    b.as_object_mut().unwrap().remove("counterbalance");
    b["motor_efficiency"] = json!(0.9);
    b["cycle"]["motor_power_w"] = json!(power);
    let t = torque(&app, &b).await;
    let cb = &t["counterbalance"];
    assert_eq!(cb["source"], "estimated", "{cb}");
    let m = cb["max_moment_n_m"].as_f64().unwrap();
    assert!((m - 42_000.0).abs() <= 0.02 * 42_000.0, "{cb}");
    let interval = numbers(&cb["max_moment_interval_95_n_m"]);
    assert!(
        interval[0] <= 42_000.0 + 1.0 && 42_000.0 - 1.0 <= interval[1],
        "{cb}"
    );
    let mismatch = |t: &Value| t["warnings"].to_string().contains("not of one unit");
    assert!(!mismatch(&t), "{t}");
    // The same power in kilowatts: the energy's check names the units.
    let kilowatts: Vec<f64> = power.iter().map(|p| p / 1000.0).collect();
    b["cycle"]["motor_power_w"] = json!(kilowatts);
    let t = torque(&app, &b).await;
    assert!(mismatch(&t), "{t}");
    app.stop().await;
}

#[tokio::test]
async fn a_declared_rotary_inertia_is_reported_as_used_and_a_crank_at_constant_speed_cannot_tell_an_undeclared_one(
) {
    let app = spawn_app().await;
    let case = &cases()[0];
    let unit = torque_unit(case);
    let sim = card(&unit);
    let mut declared = body(case, &sim, 40_000.0);
    declared["rotary_inertia_kg_m2"] = json!(50_000.0);
    let t = torque(&app, &declared).await;
    let r = &t["rotary_inertia"];
    assert_eq!(r["source"], "declared", "{r}");
    assert_eq!(r["inertia_kg_m2"], 50_000.0, "{r}");
    assert!(r["std_error_kg_m2"].is_null(), "{r}");
    // The simulated card turns at constant speed: the term is there, and
    // small.
    assert!(r["share_percent"].as_f64().unwrap() < 1.0, "{r}");
    let row = &t["samples"][10];
    let parts = [
        "rod_torque_n_m",
        "counterbalance_torque_n_m",
        "rotary_inertia_torque_n_m",
    ];
    let sum: f64 = parts.iter().map(|p| row[*p].as_f64().unwrap()).sum();
    assert!(
        (sum - row["net_torque_n_m"].as_f64().unwrap()).abs() < 1e-6,
        "{row}"
    );

    // Motor power at constant speed and no J: the record cannot tell it,
    // so J is its prior range's middle with the range's uncertainty.
    let truth = Counterbalance::new(42_000.0, 0.0).unwrap();
    let c = sim.card().unwrap();
    let speed = crank_motion(&c).unwrap().speed_rad_s;
    let net: Vec<f64> = net_torque(&unit, &c, &truth, None)
        .iter()
        .map(|s| s.net_torque_n_m)
        .collect();
    let mut b = body(case, &sim, 0.0);
    b.as_object_mut().unwrap().remove("counterbalance");
    b["motor_efficiency"] = json!(0.9);
    b["cycle"]["motor_power_w"] = json!(motor_power_from_torque(&net, &speed, 0.9));
    let t = torque(&app, &b).await;
    let (lo, hi) = bpu_ssp_core::torque::rotary::ROTARY_INERTIA_PRIOR_KG_M2;
    let j = &t["rotary_inertia"];
    assert_eq!(j["inertia_kg_m2"].as_f64(), Some(0.5 * (lo + hi)), "{j}");
    assert!(
        (j["std_error_kg_m2"].as_f64().unwrap() - (hi - lo) / 12f64.sqrt()).abs() < 1e-6,
        "{j}"
    );
    assert!(j["speed_variation"].as_f64().unwrap() < 0.01, "{j}");
    let warned = t["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .any(|w| w.as_str().unwrap().contains("cannot tell the rotary inertia"));
    assert!(warned, "{}", t["warnings"]);
    assert_eq!(t["counterbalance"]["motor_efficiency"], 0.9);
    app.stop().await;
}

#[tokio::test]
async fn bad_torque_input_is_refused_with_the_field_named() {
    let app = spawn_app().await;
    let case = &cases()[0];
    let sim = card(&torque_unit(case));
    let good = body(case, &sim, 40_000.0);
    let mut short = good.clone();
    short["cycle"]["polished_rod_load_n"] = json!(&sim.polished_rod_load_n[..100]);
    let mut heavy = good.clone();
    heavy["cycle"]["polished_rod_load_n"][7] = json!(2.5e6);
    let mut designation = good.clone();
    designation["api_designation"] = json!("C-32OD-256-120");
    let mut no_counterbalance = good.clone();
    no_counterbalance
        .as_object_mut()
        .unwrap()
        .remove("counterbalance");
    let mut both_loads = good.clone();
    both_loads["cycle"]["polished_rod_load_lbf"] = json!(sim.polished_rod_load_n);
    let mut negative_inertia = good.clone();
    negative_inertia["rotary_inertia_kg_m2"] = json!(-5.0);
    let mut huge_inertia = good.clone();
    huge_inertia["rotary_inertia_kg_m2"] = json!(1.0e9);
    for (bad, field) in [
        (negative_inertia, "rotary_inertia_kg_m2"),
        (huge_inertia, "rotary_inertia_kg_m2"),
        (short, "cycle.polished_rod_load_n"),
        (heavy, "cycle.polished_rod_load_n[7]"),
        (designation, "api_designation"),
        (no_counterbalance, "counterbalance"),
        (both_loads, "cycle.polished_rod_load_lbf"),
    ] {
        let r = app.post("/v1/torque", &bad).await;
        let status = r.status();
        let e: Value = r.json().await.unwrap();
        assert_eq!(status, 422, "{e}");
        assert_eq!(e["error"]["field"], field, "{e}");
    }
    // Time stamps in milliseconds or minutes would scale the rotary
    // inertia term by a millionth or 3,600: the rule names the unit.
    for (scale, unit) in [(1000.0, "(in milliseconds"), (1.0 / 60.0, "(in minutes")] {
        let mut bad = good.clone();
        let t: Vec<f64> = sim.time_s.as_ref().unwrap().iter().map(|t| t * scale).collect();
        bad["cycle"]["time_s"] = json!(t);
        let r = app.post("/v1/torque", &bad).await;
        let e = assert_error(r, 422, "invalid_field", Some("cycle.time_s")).await;
        assert!(error_message(&e).contains(unit), "{e}");
    }
    app.stop().await;
}

#[tokio::test]
async fn the_torque_plot_is_an_svg_page_naming_the_designation_and_its_curves() {
    let app = spawn_app().await;
    let case = &cases()[0];
    let sim = card(&torque_unit(case));
    let mut b = body(case, &sim, 40_000.0);
    b["api_designation"] = json!("C-320D-256-120");
    let r = app.post("/v1/torque/plot.svg", &b).await;
    assert_eq!(r.status(), 200);
    assert_eq!(r.headers()["content-type"], "image/svg+xml");
    let svg = r.text().await.unwrap();
    assert!(svg.starts_with("<svg"), "{}", &svg[..100.min(svg.len())]);
    for text in [
        "C-320D-256-120",
        "net torque",
        "permissible load",
        "Gearbox loading",
    ] {
        assert!(svg.contains(text), "the plot shows {text:?}");
    }
    app.stop().await;
}
