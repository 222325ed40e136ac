//! API 11E letters and the complete kinematics over HTTP: a unit given in
//! metres or by its letters in inches, crank angles from BDC or from 12
//! o'clock either way round, the API torque factor, the polished rod's
//! velocity and acceleration, the torque-factor table, and the letters of
//! an identified unit with their standard errors.

use std::f64::consts::TAU;

use crate::common::*;
use serde_json::{json, Value};

const METRES_PER_INCH: f64 = 0.0254;

/// Lufkin's C-320D-256-120 by its API 11E letters (in), with I and no K.
fn c320_letters() -> Value {
    json!({"A": 155.0, "C": 111.06, "I": 111.02, "P": 132.01, "R": 42.01, "H_minus_G": 135.99})
}

/// The same unit in metres, converted here.
fn c320_ssp() -> Value {
    let m = |x: f64| x * METRES_PER_INCH;
    json!({
        "crank_radius_m": m(42.01), "link_length_m": m(132.01),
        "base_length_m": m(f64::hypot(111.02, 135.99)), "height_m": m(135.99),
        "rear_arm_m": m(111.06), "front_arm_m": m(155.0)
    })
}

/// The Table 1 unit's letters (in), with both K and I.
fn table1_letters() -> Value {
    let s = table1();
    let i = |f: &str| s[f].as_f64().unwrap() / METRES_PER_INCH;
    let (k, hg) = (i("base_length_m"), i("height_m"));
    json!({
        "A": i("front_arm_m"), "C": i("rear_arm_m"), "I": (k * k - hg * hg).sqrt(), "K": k,
        "P": i("link_length_m"), "R": i("crank_radius_m"), "H_minus_G": hg
    })
}

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

async fn kinematics(app: &TestApp, body: Value) -> Value {
    let r = app.post("/v1/kinematics", &body).await;
    let status = r.status();
    let answer: Value = r.json().await.unwrap();
    assert_eq!(status, 200, "{body} -> {answer}");
    answer
}

fn assert_close(a: &[f64], b: &[f64], tolerance: f64, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= tolerance * (1.0 + y.abs()),
            "{what}[{i}]: {x} vs {y}"
        );
    }
}

#[tokio::test]
async fn a_unit_given_by_its_letters_moves_exactly_as_the_same_unit_in_metres() {
    let app = spawn_app().await;
    for (letters, ssp) in [(table1_letters(), table1()), (c320_letters(), c320_ssp())] {
        for extra in [
            json!({}),
            json!({"rotation": "clockwise", "crank_angle_reference": "api", "strokes_per_minute": 8.5}),
            json!({"beam_angle_deg": [-4.0, 6.3], "stroke": ["up", "down"], "rotation": "clockwise"}),
        ] {
            let mut by_letters = extra.clone();
            by_letters["api_11e_in"] = letters.clone();
            let mut by_metres = extra.clone();
            by_metres["ssp"] = ssp.clone();
            let a = kinematics(&app, by_letters).await;
            let b = kinematics(&app, by_metres).await;
            for field in [
                "crank_angle_deg",
                "beam_angle_deg",
                "polished_rod_position_m",
                "torque_factor_m",
                "torque_factor_api_in",
            ] {
                assert_close(&numbers(&a[field]), &numbers(&b[field]), 1e-9, field);
            }
            assert_eq!(a["stroke"], b["stroke"]);
            assert_eq!(
                a["polished_rod_velocity_m_per_s"].is_null(),
                extra.get("strokes_per_minute").is_none()
            );
            for field in ["stroke_length_m", "tdc_crank_angle_deg", "bdc_crank_angle_deg"] {
                assert!(
                    (a[field].as_f64().unwrap() - b[field].as_f64().unwrap()).abs() < 1e-9,
                    "{field}: {a} vs {b}"
                );
            }
        }
    }
    // A simulated record of the unit by its letters is the record of the
    // unit in metres.
    let a = app
        .simulate(json!({"api_11e_in": c320_letters(), "samples": 64, "rotation": "clockwise"}))
        .await;
    let b = app
        .simulate(json!({"ssp": c320_ssp(), "samples": 64, "rotation": "clockwise"}))
        .await;
    for field in ["beam_angle_deg", "crank_angle_deg", "displacement_m"] {
        assert_close(
            &numbers(&a["cycle"][field]),
            &numbers(&b["cycle"][field]),
            1e-9,
            field,
        );
    }
}

#[tokio::test]
async fn the_default_answer_counts_from_bdc_counterclockwise_and_has_no_speed() {
    let app = spawn_app().await;
    let k = kinematics(&app, json!({"ssp": table1()})).await;
    assert_eq!(k["rotation"], "counterclockwise");
    assert_eq!(k["crank_angle_reference"], "bdc");
    assert_eq!(k["bdc_crank_angle_deg"], 0.0);
    let phi = numbers(&k["crank_angle_deg"]);
    assert_eq!(phi, (0..24).map(|i| 15.0 * f64::from(i)).collect::<Vec<_>>());
    // Counterclockwise, the API torque factor is the paper's in inches.
    let paper: Vec<f64> = numbers(&k["torque_factor_m"])
        .iter()
        .map(|t| t / METRES_PER_INCH)
        .collect();
    assert_close(
        &numbers(&k["torque_factor_api_in"]),
        &paper,
        1e-12,
        "torque_factor_api_in",
    );
    assert!(k["polished_rod_velocity_m_per_s"].is_null(), "{k}");
    assert!(k["polished_rod_acceleration_m_per_s2"].is_null(), "{k}");
}

#[tokio::test]
async fn the_api_torque_factor_velocity_and_table_of_a_c320_turning_clockwise() {
    let app = spawn_app().await;
    let spm = 8.5;
    let k = kinematics(
        &app,
        json!({"api_11e_in": c320_letters(), "rotation": "clockwise",
               "crank_angle_reference": "api", "strokes_per_minute": spm}),
    )
    .await;
    assert_eq!(k["rotation"], "clockwise");
    assert_eq!(k["crank_angle_reference"], "api");
    let tf = numbers(&k["torque_factor_api_in"]);
    // The rod still falls at 12 o'clock and rises from just after it.
    assert!(tf[0] < 0.0 && tf[1] > 0.0, "{tf:?}");
    let bdc = k["bdc_crank_angle_deg"].as_f64().unwrap();
    assert!(bdc > 0.0 && bdc < 15.0, "{bdc}");
    // Clockwise, the API factor is the paper's with its sign turned.
    let paper = numbers(&k["torque_factor_m"]);
    for (a, p) in tf.iter().zip(&paper) {
        assert!((a + p / METRES_PER_INCH).abs() < 1e-9, "{a} vs {p}");
    }
    // Velocity = torque factor x crank speed, at constant speed.
    let omega = spm * TAU / 60.0;
    let v = numbers(&k["polished_rod_velocity_m_per_s"]);
    for (v, tf) in v.iter().zip(&tf) {
        assert!((v - tf * METRES_PER_INCH * omega).abs() < 1e-12, "{v} vs {tf}");
    }
    let a = numbers(&k["polished_rod_acceleration_m_per_s2"]);
    assert_eq!(a.len(), 24);
    // Decelerating at the top, accelerating up at the bottom.
    let tdc = k["tdc_crank_angle_deg"].as_f64().unwrap();
    let near = |angle: f64| ((angle / 15.0).round() as usize) % 24;
    assert!(a[near(tdc)] < 0.0 && a[near(bdc)] > 0.0, "{a:?}");

    let table = k["torque_factor_table"].as_array().unwrap();
    assert_eq!(table.len(), 24);
    let stroke_in = k["stroke_length_m"].as_f64().unwrap() / METRES_PER_INCH;
    assert!((stroke_in - 120.0).abs() < 2.0, "a 120 in unit: {stroke_in}");
    for (i, row) in table.iter().enumerate() {
        assert_eq!(row["crank_angle_deg"], 15.0 * i as f64);
        assert!((row["torque_factor_in"].as_f64().unwrap() - tf[i]).abs() < 1e-12);
        let pr = row["polished_rod_position_fraction"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&pr), "{row}");
        let s = row["polished_rod_position_in"].as_f64().unwrap();
        assert!((s - pr * stroke_in).abs() < 1e-9, "{row}");
        assert!((s - k["polished_rod_position_m"][i].as_f64().unwrap() / METRES_PER_INCH).abs() < 1e-9);
        assert_eq!(row["beam_angle_deg"], k["beam_angle_deg"][i]);
    }
    // Up where the factor is positive.
    for (i, s) in k["stroke"].as_array().unwrap().iter().enumerate() {
        if tf[i].abs() > 1.0 {
            assert_eq!(*s == "up", tf[i] > 0.0, "at {} deg: {s}, {}", 15 * i, tf[i]);
        }
    }
}

#[tokio::test]
async fn api_crank_angles_are_bdc_angles_shifted_by_the_angle_of_bdc() {
    let app = spawn_app().await;
    for rotation in ["clockwise", "counterclockwise"] {
        let api = kinematics(
            &app,
            json!({"api_11e_in": c320_letters(), "rotation": rotation, "crank_angle_reference": "api",
                   "crank_angle_deg": [0.0]}),
        )
        .await;
        let shift = api["bdc_crank_angle_deg"].as_f64().unwrap();
        let from_bdc = [10.0, 95.0, 200.0, 300.0];
        let from_twelve: Vec<f64> = from_bdc.iter().map(|a| (a + shift) % 360.0).collect();
        let a = kinematics(
            &app,
            json!({"api_11e_in": c320_letters(), "rotation": rotation, "crank_angle_reference": "api",
                   "crank_angle_deg": from_twelve}),
        )
        .await;
        let b = kinematics(
            &app,
            json!({"api_11e_in": c320_letters(), "rotation": rotation, "crank_angle_deg": from_bdc}),
        )
        .await;
        assert_eq!(
            numbers(&a["crank_angle_deg"]),
            from_twelve,
            "angles come back as given"
        );
        assert_close(
            &numbers(&a["beam_angle_deg"]),
            &numbers(&b["beam_angle_deg"]),
            1e-9,
            rotation,
        );
        assert_eq!(a["stroke"], b["stroke"]);
        let tdc_api = a["tdc_crank_angle_deg"].as_f64().unwrap();
        let tdc_bdc = b["tdc_crank_angle_deg"].as_f64().unwrap();
        assert!(
            ((tdc_bdc + shift) % 360.0 - tdc_api).abs() < 1e-9,
            "{tdc_api} vs {tdc_bdc}"
        );
        // The inverse model counts in the same frame: a beam angle on the
        // rising rod comes back at the crank angle that gives it.
        let theta = a["beam_angle_deg"][1].as_f64().unwrap();
        let inv = kinematics(
            &app,
            json!({"api_11e_in": c320_letters(), "rotation": rotation, "crank_angle_reference": "api",
                   "beam_angle_deg": [theta], "stroke": [a["stroke"][1]]}),
        )
        .await;
        let back = inv["crank_angle_deg"][0].as_f64().unwrap();
        assert!(
            (back - from_twelve[1]).abs() < 1e-6,
            "{rotation}: {back} vs {}",
            from_twelve[1]
        );
    }
}

#[tokio::test]
async fn both_or_neither_of_ssp_and_api_11e_in_is_a_422_naming_the_field() {
    let app = spawn_app().await;
    for path in ["/v1/kinematics", "/v1/simulate"] {
        let r = app
            .post(path, &json!({"ssp": table1(), "api_11e_in": table1_letters()}))
            .await;
        let body = assert_error(r, 422, "invalid_field", Some("api_11e_in")).await;
        assert!(error_message(&body).contains("not both"), "{body}");
        let neither = if path == "/v1/simulate" {
            json!({"samples": 64})
        } else {
            json!({"rotation": "clockwise"})
        };
        let r = app.post(path, &neither).await;
        let body = assert_error(r, 422, "invalid_field", Some("ssp")).await;
        assert!(error_message(&body).contains("api_11e_in"), "{body}");
    }
    let letters = |edit: &dyn Fn(&mut Value)| {
        let mut l = table1_letters();
        edit(&mut l);
        json!({ "api_11e_in": l })
    };
    let cases: Vec<(Value, &str)> = vec![
        (
            letters(&|l| {
                l.as_object_mut().unwrap().remove("K");
                l.as_object_mut().unwrap().remove("I");
            }),
            "api_11e_in.K",
        ),
        (
            letters(&|l| l["I"] = json!(l["I"].as_f64().unwrap() * 1.01)),
            "api_11e_in.I",
        ),
        (letters(&|l| l["I"] = json!(-5.0)), "api_11e_in.I"),
        (letters(&|l| l["R"] = json!(-1.0)), "api_11e_in.R"),
        (letters(&|l| l["A"] = json!(0.0)), "api_11e_in.A"),
        (
            letters(&|l| l["H_minus_G"] = json!(1000.0)),
            "api_11e_in.H_minus_G",
        ),
        (letters(&|l| l["G"] = json!(96.0)), "api_11e_in.G"),
        (letters(&|l| l["R"] = json!(110.0)), "api_11e_in"),
    ];
    for (body, field) in cases {
        let r = app.post("/v1/kinematics", &body).await;
        let answer = assert_error(r, 422, "invalid_field", Some(field)).await;
        if field == "api_11e_in" {
            let m = error_message(&answer);
            assert!(m.contains("R + K < P + C") && m.contains(" in"), "{m}");
        }
    }
    // I alone stands in for K.
    let mut l = table1_letters();
    l.as_object_mut().unwrap().remove("K");
    let r = app.post("/v1/kinematics", &json!({ "api_11e_in": l })).await;
    assert_eq!(r.status(), 200);
}

#[tokio::test]
async fn bad_speeds_and_references_are_422s_naming_the_field() {
    let app = spawn_app().await;
    for (extra, field) in [
        (json!({"strokes_per_minute": 0.0}), "strokes_per_minute"),
        (json!({"strokes_per_minute": -3.0}), "strokes_per_minute"),
        (json!({"strokes_per_minute": 30.5}), "strokes_per_minute"),
        (json!({"strokes_per_minute": "fast"}), "strokes_per_minute"),
        (
            json!({"crank_angle_reference": "12oclock"}),
            "crank_angle_reference",
        ),
        (json!({"crank_angle_reference": "BDC"}), "crank_angle_reference"),
        (json!({"rotation": "sideways"}), "rotation"),
    ] {
        let mut body = extra.clone();
        body["ssp"] = table1();
        let r = app.post("/v1/kinematics", &body).await;
        assert_error(r, 422, "invalid_field", Some(field)).await;
    }
    let r = app
        .post(
            "/v1/kinematics",
            &json!({"ssp": table1(), "strokes_per_minute": 30.0}),
        )
        .await;
    assert_eq!(r.status(), 200, "30 strokes per minute is the limit, allowed");
}

/// A Table 1 record of 511 samples with realistic noise on every channel.
async fn noisy_table1_record(app: &TestApp) -> Value {
    app.simulate(json!({
        "ssp": table1(), "samples": 511, "seed": 5,
        "noise": {"beam_angle_deg": 0.05, "crank_angle_deg": 0.2, "displacement_m": 0.005}
    }))
    .await
}

#[tokio::test]
async fn a_job_result_carries_its_dimensions_as_api_11e_letters_with_their_standard_errors() {
    let app = spawn_app().await;
    let body = noisy_table1_record(&app).await;
    let id = app
        .submit_ok(&with_options(body.clone(), json!({"seed": 2})))
        .await;
    let job = app.wait_finished(&id).await;
    assert_eq!(job["status"], "succeeded", "{job}");
    let r = &job["result"];
    let (ssp, se, letters, letters_se) = (
        &r["ssp"],
        &r["ssp_std_error"],
        &r["api_11e_in"],
        &r["api_11e_std_error_in"],
    );
    for (letter, field) in [
        ("A", "front_arm_m"),
        ("C", "rear_arm_m"),
        ("K", "base_length_m"),
        ("P", "link_length_m"),
        ("R", "crank_radius_m"),
        ("H_minus_G", "height_m"),
    ] {
        let want = ssp[field].as_f64().unwrap() / METRES_PER_INCH;
        let got = letters[letter].as_f64().unwrap();
        assert!((got - want).abs() < 1e-9 * want, "{letter}: {got} vs {want}");
        let want = se[field].as_f64().unwrap() / METRES_PER_INCH;
        let got = letters_se[letter].as_f64().unwrap();
        assert!((got - want).abs() <= 1e-9 * want, "se {letter}: {got} vs {want}");
    }
    let (k, hg) = (
        letters["K"].as_f64().unwrap(),
        letters["H_minus_G"].as_f64().unwrap(),
    );
    let i = letters["I"].as_f64().unwrap();
    assert!((i - (k * k - hg * hg).sqrt()).abs() < 1e-9 * i, "{letters}");
    // I's standard error lies between those of perfectly correlated and
    // anticorrelated K and H - G, and it is far below the uncorrelated
    // value: K and H - G move together in an identification.
    let (se_k, se_hg) = (
        letters_se["K"].as_f64().unwrap(),
        letters_se["H_minus_G"].as_f64().unwrap(),
    );
    let se_i = letters_se["I"].as_f64().unwrap();
    let (dk, dh) = (k / i * se_k, hg / i * se_hg);
    assert!(
        se_i >= (dk - dh).abs() * 0.999 && se_i <= (dk + dh) * 1.001,
        "{letters_se}"
    );
    assert!(
        se_i < 0.8 * dk.hypot(dh),
        "I's error {se_i} in ignores the correlation? {letters_se}"
    );

    // Without displacement A is null, as front_arm_m is.
    let mut body = body;
    body["cycle"].as_object_mut().unwrap().remove("displacement_m");
    let id = app.submit_ok(&with_options(body, json!({"seed": 2}))).await;
    let job = app.wait_finished(&id).await;
    assert_eq!(job["status"], "succeeded", "{job}");
    assert!(job["result"]["api_11e_in"]["A"].is_null(), "{job}");
    assert!(job["result"]["api_11e_std_error_in"]["A"].is_null(), "{job}");
    assert!(job["result"]["api_11e_in"]["C"].is_f64(), "{job}");
}

/// Published API 11E geometry of conventional units with their published
/// torque factor (the factor at 90 deg of crank angle, the one that rates a
/// unit's gear reducer): Guo, Lyons and Ghalambor, *Petroleum Production
/// Engineering, A Computer-Assisted Approach* (2007), Table 12.1,
/// "Conventional pumping unit API geometry dimensions": designation, A, C,
/// I, P, H, G, R (the longest-stroke crank hole) in inches, and the torque
/// factor in inches.
const PUBLISHED: [(&str, [f64; 7], f64); 13] = [
    (
        "C-114D-133-54",
        [72.0, 64.0, 64.0, 74.5, 116.0, 41.0, 24.0],
        26.45,
    ),
    ("C-P57D-76-54", [64.0, 51.0, 51.0, 64.0, 103.0, 39.0, 21.0], 25.8),
    ("C-80D-133-48", [64.0, 64.0, 64.0, 74.5, 116.0, 41.0, 24.0], 23.51),
    (
        "C-80D-109-48",
        [64.0, 56.05, 56.0, 65.63, 105.0, 37.0, 21.0],
        23.3,
    ),
    (
        "C-P57D-109-48",
        [57.0, 51.0, 51.0, 64.0, 103.0, 39.0, 21.0],
        22.98,
    ),
    ("C-40D-76-48", [64.0, 48.17, 48.0, 57.5, 98.5, 37.0, 18.0], 23.1),
    ("C-P40D-76-48", [61.0, 47.0, 47.0, 56.0, 95.0, 39.0, 18.0], 22.92),
    ("C-P57D-89-42", [51.0, 51.0, 51.0, 64.0, 103.0, 39.0, 21.0], 20.56),
    ("C-P40D-89-42", [53.0, 47.0, 47.0, 56.0, 95.0, 39.0, 18.0], 19.92),
    ("C-57D-89-42", [56.0, 48.17, 48.0, 57.5, 98.5, 37.0, 18.0], 20.27),
    ("C-40D-89-36", [48.0, 48.17, 48.0, 57.5, 98.5, 37.0, 18.0], 17.37),
    ("C-P40D-89-36", [47.0, 47.0, 47.0, 56.0, 95.0, 39.0, 18.0], 17.66),
    ("C-25D-67-30", [45.0, 36.22, 36.0, 49.5, 84.5, 31.0, 12.0], 14.53),
];

/// Whether a unit's published factor is in proportion to A with that of
/// the unit of the same other dimensions and the longest A.
fn consistent_with_siblings(name: &str) -> bool {
    let (_, dims, published) = PUBLISHED.iter().find(|(n, _, _)| *n == name).unwrap();
    let reference = PUBLISHED
        .iter()
        .filter(|(_, d, _)| d[1..] == dims[1..])
        .max_by(|a, b| a.1[0].total_cmp(&b.1[0]))
        .unwrap();
    (reference.2 * dims[0] / reference.1[0] - published).abs() <= 0.015
}

#[tokio::test]
async fn the_torque_factor_at_90_deg_matches_the_published_factors_of_thirteen_units() {
    let app = spawn_app().await;
    // The table gives two decimals. Two entries disagree with the table
    // itself: the torque factor is proportional to A, and units that differ
    // only in A must list factors in proportion. Those are held to the
    // margin by which they disagree (0.3 %).
    let inconsistent: Vec<&str> = PUBLISHED
        .iter()
        .map(|(n, _, _)| *n)
        .filter(|n| !consistent_with_siblings(n))
        .collect();
    assert_eq!(inconsistent, ["C-57D-89-42", "C-40D-89-36"]);
    let mut checked = 0;
    for (name, [a, c, i, p, h, g, r], published) in PUBLISHED {
        let body = json!({
            "api_11e_in": {"A": a, "C": c, "I": i, "P": p, "R": r, "H_minus_G": h - g},
            "rotation": "clockwise", "crank_angle_reference": "api", "crank_angle_deg": [90.0]
        });
        let answer: Value = app.post("/v1/kinematics", &body).await.json().await.unwrap();
        let tf = answer["torque_factor_api_in"][0]
            .as_f64()
            .unwrap_or_else(|| panic!("{name}: {answer}"));
        let tolerance = if inconsistent.contains(&name) { 0.07 } else { 0.015 };
        assert!(
            (tf - published).abs() <= tolerance,
            "{name}: {tf:.3} in, published {published} in"
        );
        checked += 1;
    }
    assert_eq!(checked, PUBLISHED.len());
}

#[tokio::test]
async fn a_displacement_sent_in_feet_or_inches_is_named_and_the_result_is_not_good() {
    // The four-bar comes from the beam angle, the front arm from the
    // displacement alone: in feet the fit follows the record as well as in
    // metres, and only the front arm against the rear arm tells.
    let app = spawn_app().await;
    let body = noisy_table1_record(&app).await;
    let displacement: Vec<f64> = serde_json::from_value(body["cycle"]["displacement_m"].clone()).unwrap();
    let mut ids = Vec::new();
    for metres_per_unit in [1.0, 0.3048] {
        let mut b = with_options(body.clone(), json!({"seed": 2}));
        let sent: Vec<f64> = displacement.iter().map(|s| s / metres_per_unit).collect();
        b["cycle"]["displacement_m"] = json!(sent);
        ids.push(app.submit_ok(&b).await);
    }
    let mut results = Vec::new();
    for id in &ids {
        let job = app.wait_finished(id).await;
        assert_eq!(job["status"], "succeeded", "{job}");
        results.push(job["result"].clone());
    }
    assert_eq!(results[0]["quality"], "good", "{}", results[0]);
    let warned = |r: &Value, words: &str| {
        r["warnings"]
            .as_array()
            .unwrap()
            .iter()
            .any(|w| w.as_str().unwrap().contains(words))
    };
    assert!(!warned(&results[0], "times the rear arm"), "{}", results[0]);
    for (r, unit) in results[1..].iter().zip(["feet"]) {
        assert_eq!(r["quality"], "questionable", "{r}");
        assert!(warned(r, &format!("read in {unit} it would be 3.6")), "{r}");
        // The four-bar is the record's as in metres.
        let (a, b) = (&results[0]["ssp"]["height_m"], &r["ssp"]["height_m"]);
        assert!(
            (a.as_f64().unwrap() - b.as_f64().unwrap()).abs() < 1e-3,
            "{a} {b}"
        );
    }
    // In inches this unit's stroke (2.6 m, 102 in) is beyond any
    // displacement in metres.
    let mut b = body.clone();
    let inches: Vec<f64> = displacement.iter().map(|s| s / 0.0254).collect();
    b["cycle"]["displacement_m"] = json!(inches);
    let r = app.post("/v1/jobs", &b).await;
    let e = assert_error(r, 422, "invalid_field", Some("cycle.displacement_m[106]")).await;
    assert!(error_message(&e).contains("not inches"), "{e}");
    app.stop().await;
}
