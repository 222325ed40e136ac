//! Class III units and tilt sensors of either sign over HTTP: a Mark II
//! simulated with its sensor counting toward the well, identified with
//! nothing declared; the class declared on a job, in a CSV query and on
//! the kinematics; a record without displacement left undetermined; and a
//! bad class named.

use crate::common::*;
use serde_json::{json, Value};

/// Lufkin's Mark II M-912D-365-168 by its API 11E letters (in), longest
/// crank hole (source in the core's Class III tests).
fn mark_ii_letters() -> Value {
    json!({"A": 334.0, "C": 270.0, "I": 202.56, "P": 193.5, "R": 63.56, "H_minus_G": 183.0})
}

fn mark_ii_record(tilt: &str, seed: u64) -> Value {
    json!({
        "api_11e_in": mark_ii_letters(), "unit_class": "mark_ii", "beam_angle_positive": tilt,
        "samples": 800, "turns": 1.5, "crank_angle_at_bdc_deg": 130, "rotation": "counterclockwise",
        "noise": {"beam_angle_deg": 0.05, "crank_angle_deg": 0.2, "displacement_m": 0.005},
        "seed": seed
    })
}

async fn identified(app: &TestApp, body: &Value) -> Value {
    let id = app
        .submit_ok(&with_options(body.clone(), json!({"seed": 5})))
        .await;
    let job = app.wait_finished(&id).await;
    assert_eq!(job["status"], "succeeded", "{job}");
    job["result"].clone()
}

#[tokio::test]
async fn a_simulated_mark_ii_is_identified_as_class_iii_with_its_frame_and_nothing_declared() {
    let app = spawn_app().await;
    for tilt in ["horsehead_up", "pitman_end_up"] {
        let body = app.simulate(mark_ii_record(tilt, 11)).await;
        // The simulated job body declares nothing of the unit or sensor.
        assert!(body.get("unit_class").is_none(), "{body}");
        let r = identified(&app, &body).await;
        assert_eq!(r["lever_class"], "III", "{tilt}: {r}");
        assert_eq!(r["lever_class_source"], "estimated");
        assert_eq!(r["quality"], "good", "{tilt}: {}", r["warnings"]);
        let f = &r["crank_frame"];
        assert_eq!(f["rotation"], "counterclockwise", "{f}");
        let bdc = f["crank_angle_at_bdc_deg"].as_f64().unwrap();
        assert!((bdc - 130.0).abs() < 0.5, "{tilt}: BDC at {bdc}");
        let a = r["api_11e_in"]["A"].as_f64().unwrap();
        assert!((a - 334.0).abs() / 334.0 < 0.015, "{tilt}: A = {a}");
        let c = r["api_11e_in"]["C"].as_f64().unwrap();
        assert!((c - 270.0).abs() / 270.0 < 0.015, "{tilt}: C = {c}");
    }
    app.stop().await;
}

#[tokio::test]
async fn a_conventional_unit_read_toward_the_well_comes_back_good_with_the_sign_found() {
    let app = spawn_app().await;
    let body = app
        .simulate(json!({
            "ssp": table1(), "beam_angle_positive": "horsehead_up", "samples": 600,
            "crank_angle_at_bdc_deg": 200, "rotation": "clockwise",
            "noise": {"beam_angle_deg": 0.05, "crank_angle_deg": 0.2, "displacement_m": 0.005}, "seed": 3
        }))
        .await;
    let r = identified(&app, &body).await;
    assert_eq!(r["lever_class"], "I", "{r}");
    assert_eq!(r["beam_angle_positive"], "horsehead_up");
    assert_eq!(r["beam_angle_positive_source"], "estimated");
    assert_eq!(r["quality"], "good", "{}", r["warnings"]);
    let l = r["ssp"]["link_length_m"].as_f64().unwrap();
    assert!((l - 3.4).abs() / 3.4 < 0.01, "{l}");
    app.stop().await;
}

#[tokio::test]
async fn without_displacement_and_with_nothing_declared_the_class_is_undetermined_and_declaring_it_settles_it(
) {
    let app = spawn_app().await;
    let mut body = app.simulate(mark_ii_record("pitman_end_up", 12)).await;
    body["cycle"].as_object_mut().unwrap().remove("displacement_m");
    let r = identified(&app, &body).await;
    assert!(r["lever_class"].is_null(), "{r}");
    assert_eq!(r["lever_class_source"], "undetermined");
    assert_eq!(r["crank_frame"]["crank_angle_at_bdc_source"], "undetermined");
    let warned = r["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .any(|w| w.as_str().unwrap().contains("declare unit_class"));
    assert!(warned, "{}", r["warnings"]);
    body["unit_class"] = json!("air_balanced");
    let r = identified(&app, &body).await;
    assert_eq!(r["lever_class"], "III", "{r}");
    assert_eq!(r["lever_class_source"], "declared");
    let bdc = r["crank_frame"]["crank_angle_at_bdc_deg"].as_f64().unwrap();
    assert!((bdc - 130.0).abs() < 0.5, "BDC at {bdc}");
    app.stop().await;
}

#[tokio::test]
async fn a_csv_record_takes_the_class_and_the_sign_in_its_query() {
    let app = spawn_app().await;
    let body = app.simulate(mark_ii_record("horsehead_up", 13)).await;
    let cycle = &body["cycle"];
    let col = |k: &str| cycle[k].as_array().unwrap().clone();
    let mut csv = String::from("beam_angle_deg,crank_angle_deg,displacement_m\n");
    for ((b, c), d) in col("beam_angle_deg")
        .iter()
        .zip(col("crank_angle_deg"))
        .zip(col("displacement_m"))
    {
        csv.push_str(&format!("{b},{c},{d}\n"));
    }
    let id = app
        .submit_csv_ok(
            &format!(
                "/v1/jobs?crank_radius_m={}&unit_class=mark_ii&beam_angle_positive=horsehead_up&seed=5",
                body["crank_radius_m"]
            ),
            csv,
        )
        .await;
    let job = app.wait_finished(&id).await;
    let r = &job["result"];
    assert_eq!(r["lever_class_source"], "declared", "{job}");
    assert_eq!(r["beam_angle_positive_source"], "declared");
    assert_eq!(r["quality"], "good", "{}", r["warnings"]);
    let bad = app
        .post_raw(
            "/v1/jobs?crank_radius_m=1.6&unit_class=mark_2",
            Some("text/csv"),
            b"beam_angle_deg,crank_angle_deg\n".to_vec(),
        )
        .await;
    assert!(bad.status().is_client_error());
    let text = bad.text().await.unwrap();
    assert!(text.contains("unit_class"), "{text}");
    app.stop().await;
}

#[tokio::test]
async fn the_kinematics_of_a_mark_ii_rise_on_its_long_upstroke_with_a_positive_torque_factor() {
    let app = spawn_app().await;
    let r = app
        .post(
            "/v1/kinematics",
            &json!({"api_11e_in": mark_ii_letters(), "unit_class": "mark_ii", "rotation": "counterclockwise"}),
        )
        .await;
    assert_eq!(r.status(), 200);
    let k: Value = r.json().await.unwrap();
    assert_eq!(k["lever_class"], "III");
    let tdc = k["tdc_crank_angle_deg"].as_f64().unwrap();
    assert!((190.0..200.0).contains(&tdc), "upstroke {tdc} deg");
    let stroke_in = k["stroke_length_m"].as_f64().unwrap() / 0.0254;
    assert!((stroke_in - 168.0).abs() < 1.0, "{stroke_in}");
    for row in k["torque_factor_table"].as_array().unwrap() {
        let (a, tf) = (
            row["crank_angle_deg"].as_f64().unwrap(),
            row["torque_factor_in"].as_f64().unwrap(),
        );
        if a > 5.0 && a < tdc - 5.0 {
            assert!(tf > 0.0, "at {a} deg: {tf}");
        } else if a > tdc + 5.0 && a < 355.0 {
            assert!(tf < 0.0, "at {a} deg: {tf}");
        }
    }
    let r = app
        .post(
            "/v1/kinematics",
            &json!({"api_11e_in": mark_ii_letters(), "unit_class": "mark 2"}),
        )
        .await;
    assert_error(r, 422, "invalid_field", Some("unit_class")).await;
    app.stop().await;
}

/// The record a user met: a Class I unit declared `conventional`, its tilt
/// sent horsehead-up and undeclared, with displacement, one turn, the
/// readings decreasing (the sensor counts clockwise). The declarations and
/// the displacement leave one sign of the tilt: the job succeeds with it.
#[tokio::test]
async fn a_conventional_unit_declared_so_and_read_horsehead_up_with_displacement_succeeds() {
    let app = spawn_app().await;
    let mut body = app
        .simulate(json!({
            "ssp": table1(), "beam_angle_positive": "horsehead_up", "samples": 511,
            "crank_angle_at_bdc_deg": 40, "rotation": "clockwise",
            "noise": {"beam_angle_deg": 0.05, "crank_angle_deg": 0.2, "displacement_m": 0.005}, "seed": 4
        }))
        .await;
    // The sensor counts against the rotation: its readings decrease.
    let readings: Vec<f64> = body["cycle"]["crank_angle_deg"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| (360.0 - c.as_f64().unwrap()).rem_euclid(360.0))
        .collect();
    assert!(
        (readings[1] - readings[0]).rem_euclid(360.0) > 180.0,
        "readings decrease"
    );
    body["cycle"]["crank_angle_deg"] = json!(readings);
    body["unit_class"] = json!("conventional");
    let r = identified(&app, &body).await;
    assert_eq!(r["lever_class"], "I", "{r}");
    assert_eq!(r["lever_class_source"], "declared");
    assert_eq!(r["beam_angle_positive"], "horsehead_up");
    assert_eq!(r["quality"], "good", "{}", r["warnings"]);
    let l = r["ssp"]["link_length_m"].as_f64().unwrap();
    assert!((l - 3.4).abs() / 3.4 < 0.01, "{l}");
    app.stop().await;
}
