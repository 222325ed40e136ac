//! Changes of a well over HTTP: two jobs of one well, the second with its
//! crank pin moved to a shorter hole while the declared crank radius stays;
//! the second job's result says so (`geometry`, with the radius that
//! explains it), its verdict is at most `questionable`, and its callback
//! carries the same `changes`. A job of another well, or the first of a
//! well, has none. A gear reducer's loading is compared with the well's
//! first job: a third job as heavily loaded as the second still shows the
//! growth since the first. A well whose crank angle is found from the
//! motor's speed shows a sheave of another size as a drive ratio change.

use std::time::Duration;

use bpu_ssp::callbacks::signature::CallbackSecret;
use bpu_ssp::config::ServiceConfig;
use serde_json::{json, Value};

use crate::common::receiver::Receiver;
use crate::common::*;

const SECRET: &str = "whsec-test-0123456789abcdef";

/// A noisy simulated record of the Table 1 unit with crank radius
/// `radius_m`, declared as 1.12 m, of well `well`.
async fn record(app: &TestApp, radius_m: f64, well: &str, seed: u64) -> Value {
    let mut ssp = table1();
    ssp["crank_radius_m"] = json!(radius_m);
    let mut body = app
        .simulate(json!({
            "ssp": ssp, "samples": 767, "turns": 1.5, "crank_angle_at_bdc_deg": 40.0, "rotation": "clockwise",
            "noise": {"beam_angle_deg": 0.05, "crank_angle_deg": 0.2, "displacement_m": 0.005},
            "seed": seed
        }))
        .await;
    body["crank_radius_m"] = json!(1.12);
    body["well_id"] = json!(well);
    body["options"] = json!({"seed": seed});
    body
}

#[tokio::test]
async fn a_second_job_of_a_well_whose_crank_pin_moved_shows_a_geometry_change_and_its_callback_carries_it() {
    let receiver = Receiver::start(&[]).await;
    let app = spawn_app_with(ServiceConfig {
        workers: 1,
        callback_secret: Some(CallbackSecret::new(SECRET).unwrap()),
        allow_private_callbacks: true,
        ..ServiceConfig::default()
    })
    .await;
    let first = app.submit_ok(&record(&app, 1.12, "W-7", 3).await).await;
    let first = app.wait_finished(&first).await;
    assert_eq!(first["status"], "succeeded", "{first}");
    assert!(
        first["result"].get("changes").is_none(),
        "no earlier job: {first}"
    );

    // Another well's job is compared with nothing.
    let other = app.submit_ok(&record(&app, 1.0, "W-8", 4).await).await;
    let other = app.wait_finished(&other).await;
    assert!(other["result"].get("changes").is_none(), "{other}");

    let mut body = record(&app, 1.0, "W-7", 5).await;
    body["callback_url"] = json!(receiver.url("/hook"));
    let second = app.submit_ok(&body).await;
    let job = app
        .wait_job(&second, Duration::from_secs(60), |j| {
            j["callback"]["state"] == "delivered"
        })
        .await;
    let changes = job["result"]["changes"].as_array().expect("changes").clone();
    let geometry = changes
        .iter()
        .find(|c| c["kind"] == "geometry")
        .unwrap_or_else(|| panic!("{changes:?}"));
    assert_eq!(geometry["compared_with"], first["id"]);
    assert_eq!(geometry["significance"], 0.0027);
    assert!(geometry["p_value"].as_f64().unwrap() < 0.0027);
    assert_eq!(geometry["moved"].as_array().unwrap().len(), 4);
    let r = &geometry["crank_radius"];
    let (lo, hi) = (
        r["interval_95_m"][0].as_f64().unwrap(),
        r["interval_95_m"][1].as_f64().unwrap(),
    );
    assert!(lo <= 1.0 && 1.0 <= hi, "{r}");
    assert_ne!(job["result"]["quality"], "good", "{job}");
    assert!(
        job["result"]["warnings"]
            .as_array()
            .unwrap()
            .iter()
            .any(|w| w.as_str().unwrap().contains("another hole")),
        "{job}"
    );

    let delivered = receiver.for_job(&second);
    assert_eq!(delivered.len(), 1);
    assert_eq!(delivered[0].json()["result"]["changes"], json!(changes));
}

#[tokio::test]
async fn a_second_job_of_an_unchanged_well_has_an_empty_list() {
    let app = spawn_app_with(ServiceConfig {
        workers: 1,
        ..ServiceConfig::default()
    })
    .await;
    let first = app.submit_ok(&record(&app, 1.12, "W-9", 6).await).await;
    app.wait_finished(&first).await;
    let second = app.submit_ok(&record(&app, 1.12, "W-9", 7).await).await;
    let job = app.wait_finished(&second).await;
    assert_eq!(job["result"]["changes"], json!([]), "{job}");
    assert_eq!(job["result"]["quality"], "good", "{job}");
}

/// A noisy simulated record of the Table 1 unit of well `well` with a load
/// channel and the motor's power: a 1 1/4 in plunger (or `plunger_in`)
/// with the fluid level at 1,000 m, the textbook counterbalance of that
/// load, the gear reducer rated 100,000 N m.
async fn loaded(app: &TestApp, well: &str, plunger_in: f64, seed: u64) -> Value {
    let mut body = app
        .simulate(json!({
            "ssp": table1(), "samples": 720, "turns": 2.0, "crank_angle_at_bdc_deg": 40.0, "rotation": "clockwise",
            "noise": {"beam_angle_deg": 0.05, "crank_angle_deg": 0.2, "displacement_m": 0.005},
            "load": {
                "well": {"plunger_diameter_in": plunger_in, "fluid_level_m": 1000.0},
                "noise_n": 300.0, "power_noise_fraction": 0.01, "gearbox_rating_n_m": 100000.0
            },
            "seed": seed
        }))
        .await;
    body["well_id"] = json!(well);
    body["options"] = json!({"seed": seed});
    body
}

fn loading_percent(job: &Value) -> f64 {
    job["result"]["torque"]["gearbox"]["loading_percent"]
        .as_f64()
        .unwrap_or_else(|| panic!("a torque result: {job}"))
}

#[tokio::test]
async fn a_gearbox_loading_grown_since_the_wells_first_job_is_flagged_against_the_first_though_not_since_the_last(
) {
    // The first job lifts a 1 1/4 in plunger; the second a 2 in one, the
    // loading grown; the third the same 2 in one, its loading grown since
    // the first job though not since the second.
    let app = spawn_app_with(ServiceConfig {
        workers: 1,
        ..ServiceConfig::default()
    })
    .await;
    let mut jobs = Vec::new();
    for (plunger, seed) in [(1.25, 21), (2.0, 22), (2.0, 23)] {
        let id = app.submit_ok(&loaded(&app, "W-11", plunger, seed).await).await;
        let job = app.wait_finished(&id).await;
        assert_eq!(job["status"], "succeeded", "{job}");
        jobs.push(job);
    }
    let loadings: Vec<f64> = jobs.iter().map(loading_percent).collect();
    println!("gearbox loading of the three jobs: {loadings:.1?} %");
    let loading_of = |job: &Value| {
        job["result"]["changes"]
            .as_array()
            .unwrap_or_else(|| panic!("compared: {job}"))
            .iter()
            .find(|c| c["kind"] == "loading")
            .cloned()
    };
    let second = loading_of(&jobs[1]).unwrap_or_else(|| panic!("{}", jobs[1]));
    assert_eq!(second["compared_with"], jobs[0]["id"]);
    let third = loading_of(&jobs[2]).unwrap_or_else(|| panic!("{}", jobs[2]));
    assert_eq!(third["compared_with"], jobs[0]["id"], "{third}");
    let moved = &third["moved"][0];
    assert_eq!(moved["name"], "loading_percent");
    assert!(
        (moved["before"].as_f64().unwrap() - loadings[0]).abs() < 1e-6,
        "{moved}"
    );
    assert!(
        (moved["after"].as_f64().unwrap() - loadings[2]).abs() < 1e-6,
        "{moved}"
    );
    // Since the second job, the loading did not grow beyond its errors: a
    // comparison with the last would have found nothing.
    let z = (loadings[2] - loadings[1]) / moved["std_error"].as_f64().unwrap();
    assert!(z < 3.0, "{z} standard errors since the second job");
}

/// A noisy simulated record of the Table 1 unit of well `well`, its crank
/// turned by a motor through a drive of ratio `drive_ratio`, with the
/// motor's speed and no crank angle.
async fn driven(app: &TestApp, drive_ratio: f64, well: &str, seed: u64) -> Value {
    let mut body = app
        .simulate(json!({
            "ssp": table1(), "samples": 1022, "turns": 2, "seed": seed,
            "noise": {"beam_angle_deg": 0.05, "displacement_m": 0.005},
            "drive": {"inertia_kg_m2": 20000, "motor_speed_noise_fraction": 0.002, "drive_ratio": drive_ratio},
            "sensors": "motor_speed"
        }))
        .await;
    body["well_id"] = json!(well);
    body["options"] = json!({"seed": seed});
    body
}

#[tokio::test]
async fn a_motor_sheave_of_another_size_is_a_drive_ratio_change_and_a_repeat_record_is_none() {
    // The ratio of docs/api.md's simulated drive, then 5 % fewer motor
    // turns a crank turn (a motor sheave of 10.5 in for one of 10 in).
    let app = spawn_app_with(ServiceConfig {
        workers: 1,
        ..ServiceConfig::default()
    })
    .await;
    let n = 166.3;
    let mut jobs = Vec::new();
    for (ratio, well, seed) in [
        (n, "W-sheave", 11),
        (n / 1.05, "W-sheave", 12),
        (n, "W-same", 13),
        (n, "W-same", 14),
    ] {
        let id = app.submit_ok(&driven(&app, ratio, well, seed).await).await;
        jobs.push(app.wait_finished(&id).await);
    }
    let changed = &jobs[1]["result"];
    assert_eq!(changed["crank_angle"]["method"], "motor_speed", "{changed}");
    let kinds: Vec<&Value> = changed["changes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| &c["kind"])
        .collect();
    assert_eq!(kinds, vec!["drive_ratio"], "{changed}");
    let change = &changed["changes"][0];
    let moved = &change["moved"][0];
    assert_eq!(moved["name"], "drive_ratio", "{change}");
    assert!((moved["before"].as_f64().unwrap() - n).abs() < 0.1, "{change}");
    assert!(
        (moved["after"].as_f64().unwrap() - n / 1.05).abs() < 0.1,
        "{change}"
    );
    assert_eq!(change["compared_with"], jobs[0]["id"], "{change}");
    assert!(change["check"].as_str().unwrap().contains("-4.8 %"), "{change}");
    // The lengths are the unit's: the verdict is not questioned.
    assert_eq!(changed["quality"], "good", "{changed}");
    assert_eq!(jobs[3]["result"]["changes"], json!([]), "{}", jobs[3]);
    assert_eq!(jobs[3]["result"]["quality"], "good", "{}", jobs[3]);
    // The well's history follows the ratio, each within its interval of
    // the drive simulated.
    let history: Value = app.get("/v1/wells/W-sheave/history").await.json().await.unwrap();
    let entries = history["entries"].as_array().unwrap();
    assert_eq!(entries.len(), 2, "{history}");
    for (entry, (job, truth)) in entries.iter().zip([(&jobs[0], n), (&jobs[1], n / 1.05)]) {
        assert_eq!(
            entry["drive_ratio"], job["result"]["crank_angle"]["drive_ratio"],
            "{entry}"
        );
        let iv = &entry["drive_ratio_interval_95"];
        let (lo, hi) = (iv[0].as_f64().unwrap(), iv[1].as_f64().unwrap());
        assert!(lo <= truth && truth <= hi, "{truth} outside {iv}");
    }
    // The plot draws the ratio in a panel of its own, down from 166.3 to
    // 158.4 (its y axis ticks span them).
    let svg = app
        .get("/v1/wells/W-sheave/history.svg")
        .await
        .text()
        .await
        .unwrap();
    assert!(
        svg.contains("Drive ratio N (motor turns per crank turn)"),
        "{svg}"
    );
    assert!(svg.contains("\n166.0\n") && svg.contains("\n158.0\n"), "{svg}");
}
