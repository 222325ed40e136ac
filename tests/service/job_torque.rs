//! The gearbox torque of a job's record: a Table 1 unit's angles and
//! displacement with the load cell's and the motor's channels of the
//! rod-string model (Gibbs' damped wave equation), identified and analysed
//! in one job. The torque is checked by physics (the net torque's
//! integral is the polished rod's work), against the truth the record was
//! made from (the counterbalance estimated from motor power by Rowlan,
//! McCoy and Podio's second method), and as an operator reads it: per
//! sample in the job, not in list pages, and as a plot.

use bpu_ssp_core::model::{CrankFrame, Rotation};
use bpu_ssp_core::synthetic::{Noise, Synthetic, SyntheticCycle};
use bpu_ssp_core::torque::{load_channels, LoadChannels, LoadModel};
use serde_json::{json, Value};

use crate::common::*;

/// The simulated counterbalance: M (N m) and tau (deg).
const MOMENT_N_M: f64 = 60_000.0;
const OFFSET_DEG: f64 = 4.0;

/// A noisy Table 1 record of two turns, readings from 40 deg clockwise,
/// and its load, times and motor power (2 % power noise).
fn record(seed: u64) -> (SyntheticCycle, LoadChannels) {
    let mut s = Synthetic::table1();
    s.samples = 720;
    s.turns = 2.0;
    s.noise = Noise::REALISTIC;
    s.frame = CrankFrame::new(40.0, Rotation::Clockwise);
    s.seed = seed;
    let cycle = s.generate().unwrap();
    let model = LoadModel::example(MOMENT_N_M, OFFSET_DEG).unwrap();
    let channels = load_channels(&cycle, &model, seed).unwrap();
    (cycle, channels)
}

/// The job body of [`record`], the counterbalance left to the motor's
/// power.
fn body(seed: u64) -> Value {
    let (c, l) = record(seed);
    json!({
        "well_id": "W-torque",
        "crank_radius_m": 1.12,
        "gearbox_rating_n_m": 120_000.0,
        "motor_efficiency": 0.9,
        "cycle": {
            "beam_angle_deg": c.beam_angle_deg,
            "crank_angle_deg": c.crank_angle_deg,
            "displacement_m": c.displacement_m,
            "polished_rod_load_n": l.polished_rod_load_n,
            "time_s": l.time_s,
            "motor_power_w": l.motor_power_w,
        },
        "options": {"seed": seed},
    })
}

/// `b` without the cycle's channel `field`.
fn without(b: &Value, field: &str) -> Value {
    let mut b = b.clone();
    b["cycle"].as_object_mut().unwrap().remove(field);
    b
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

#[tokio::test]
async fn a_job_with_a_load_channel_gives_the_gearbox_torque_of_the_unit_it_identified() {
    let app = spawn_app().await;
    let id = app.submit_ok(&body(11)).await;
    let job = app.wait_finished(&id).await;
    assert_eq!(job["status"], "succeeded", "{job}");
    let t = &job["result"]["torque"];
    assert!(t.is_object(), "{job}");
    assert_eq!(job["result"]["torque_unavailable"], Value::Null);
    // Per sample in the job, in the record's order.
    let samples = t["samples"].as_array().unwrap();
    assert_eq!(samples.len(), 720);
    assert_eq!(t["table"].as_array().unwrap().len(), 24);
    // Energy: over whole turns the net torque does the polished rod's work.
    let w = &t["work"];
    let (rod, net) = (
        f(&w["polished_rod_work_per_stroke_j"]),
        f(&w["net_torque_work_per_stroke_j"]),
    );
    assert!((net / rod - 1.0).abs() < 0.005, "{net} J against {rod} J");
    assert!((f(&w["strokes_per_minute"]) - 6.0).abs() < 0.05, "{w}");
    // The counterbalance from the motor's power, on the identified unit.
    let cb = &t["counterbalance"];
    assert_eq!(cb["source"], "estimated");
    let m = f(&cb["max_moment_n_m"]);
    assert!((m / MOMENT_N_M - 1.0).abs() < 0.02, "{cb}");
    assert!((f(&cb["offset_deg"]) - OFFSET_DEG).abs() < 1.0, "{cb}");
    assert!(f(&cb["effect_std_error_n"]) > 0.0, "{cb}");
    let iv = cb["max_moment_interval_95_n_m"].as_array().unwrap();
    assert!(f(&iv[0]) < MOMENT_N_M && MOMENT_N_M < f(&iv[1]), "{cb}");
    // The peak with its uncertainty, and the loading it gives.
    let peak = &t["peak"];
    assert!(f(&peak["std_error_n_m"]) > 0.0, "{peak}");
    let loading = f(&t["gearbox"]["loading_percent"]);
    assert!(
        (loading - 100.0 * f(&peak["net_torque_n_m"]) / 120_000.0).abs() < 1e-6 * loading.max(1.0) + 1e-9
            || loading >= 100.0 * f(&peak["net_torque_n_m"]) / 120_000.0,
        "{t}"
    );
    // The ideal counterbalance gives a peak no higher than the present one.
    let ideal = &t["ideal_counterbalance"];
    assert!(f(&ideal["peak_net_torque_n_m"]) <= f(&ideal["present_peak_net_torque_n_m"]) + 1e-6);

    // A list page keeps to the figures.
    let page: Value = app.get("/v1/jobs").await.json().await.unwrap();
    let listed = &page["jobs"][0]["result"]["torque"];
    assert_eq!(listed["samples"], Value::Null, "{listed}");
    assert_eq!(listed["peak"], t["peak"]);

    // The plot.
    let svg = app.get(&format!("/v1/jobs/{id}/torque.svg")).await;
    assert_eq!(svg.status(), 200);
    assert_eq!(svg.headers()["content-type"], "image/svg+xml");
    let text = svg.text().await.unwrap();
    assert!(
        text.starts_with("<svg") || text.contains("<svg"),
        "{}",
        &text[..200]
    );
    assert!(text.contains("W-torque"));
    app.stop().await;
}

#[tokio::test]
async fn a_job_without_a_load_channel_has_no_torque_and_no_torque_plot() {
    let app = spawn_app().await;
    let mut b = body(3);
    for k in ["polished_rod_load_n", "time_s", "motor_power_w"] {
        b["cycle"].as_object_mut().unwrap().remove(k);
    }
    for k in ["gearbox_rating_n_m", "motor_efficiency"] {
        b.as_object_mut().unwrap().remove(k);
    }
    b["options"] = quick_options();
    let id = app.submit_ok(&b).await;
    let job = app.wait_finished(&id).await;
    assert_eq!(job["result"]["torque"], Value::Null, "{job}");
    let r = app.get(&format!("/v1/jobs/{id}/torque.svg")).await;
    assert_eq!(r.status(), 409);
    let e: Value = r.json().await.unwrap();
    assert_eq!(e["error"]["code"], "job_has_no_torque", "{e}");
    app.stop().await;
}

#[tokio::test]
async fn bad_torque_input_of_a_job_is_refused_naming_the_field_and_nothing_is_stored() {
    let app = spawn_app().await;
    let base = body(5);
    let n = base["cycle"]["crank_angle_deg"].as_array().unwrap().len();
    let mut cases: Vec<(Value, &str, &str)> = Vec::new();
    let mut short = base.clone();
    short["cycle"]["polished_rod_load_n"] = json!(vec![50_000.0; n - 1]);
    cases.push((short, "cycle.polished_rod_load_n", "one value per sample"));
    let mut heavy = base.clone();
    heavy["cycle"]["polished_rod_load_n"][17] = json!(2.5e6);
    cases.push((heavy, "cycle.polished_rod_load_n[17]", "2 MN"));
    let mut designation = base.clone();
    designation["api_designation"] = json!("C-320X-256");
    cases.push((designation, "api_designation", ""));
    let no_displacement = without(&base, "displacement_m");
    cases.push((no_displacement, "cycle.displacement_m", "front arm"));
    let loadless = without(&base, "polished_rod_load_n");
    cases.push((loadless, "gearbox_rating_n_m", "needs the load channel"));
    let mut both = base.clone();
    both["cycle"]["polished_rod_load_lbf"] = json!(vec![10_000.0; n]);
    cases.push((both, "cycle.polished_rod_load_lbf", "not both"));
    let mut efficiency = base.clone();
    efficiency["motor_efficiency"] = json!(1.5);
    cases.push((efficiency, "motor_efficiency", "at most 1"));
    let mut inertia = base.clone();
    inertia["rotary_inertia_kg_m2"] = json!(-1.0);
    cases.push((inertia, "rotary_inertia_kg_m2", "between 0 and"));
    let mut backwards = base.clone();
    backwards["cycle"]["time_s"][9] = json!(0.0);
    cases.push((backwards, "cycle.time_s[9]", "increase strictly"));
    let mut minutes = base.clone();
    let t: Vec<f64> = serde_json::from_value::<Vec<f64>>(base["cycle"]["time_s"].clone())
        .unwrap()
        .iter()
        .map(|t| t / 60.0)
        .collect();
    minutes["cycle"]["time_s"] = json!(t);
    cases.push((minutes, "cycle.time_s", "(in minutes"));
    // A stuck load cell, in either unit, and a stuck power meter.
    let mut stuck = base.clone();
    stuck["cycle"]["polished_rod_load_n"] = json!(vec![50_000.0; n]);
    cases.push((stuck, "cycle.polished_rod_load_n", "must vary over the record"));
    let mut stuck = without(&base, "polished_rod_load_n");
    stuck["cycle"]["polished_rod_load_lbf"] = json!(vec![11_000.0; n]);
    cases.push((stuck, "cycle.polished_rod_load_lbf", "load cell"));
    let mut stuck = base.clone();
    stuck["cycle"]["motor_power_w"] = json!(vec![12_000.0; n]);
    cases.push((stuck, "cycle.motor_power_w", "stuck or disconnected"));
    for (b, field, words) in cases {
        let (status, e) = app.submit(&b).await;
        assert_eq!(status, 422, "{field}: {e}");
        assert_eq!(e["error"]["field"], field, "{e}");
        assert!(error_message(&e).contains(words), "{field}: {e}");
    }
    let page: Value = app.get("/v1/jobs").await.json().await.unwrap();
    assert_eq!(page["jobs"].as_array().unwrap().len(), 0, "{page}");
    app.stop().await;
}

#[tokio::test]
async fn a_load_above_the_structures_rating_is_a_finding_in_the_warnings_and_the_verdict() {
    let app = spawn_app().await;
    let mut b = body(7);
    b["structure_rating_n"] = json!(20_000.0);
    b["counterbalance"] = json!({"max_moment_n_m": MOMENT_N_M, "offset_deg": OFFSET_DEG});
    // Four weights of 3,500 N whose moment is the counterbalance's.
    let position = MOMENT_N_M / 14_000.0;
    b["counterweights"] = json!({"weights": [{"count": 4, "weight_n": 3500.0, "position_m": position}]});
    let id = app.submit_ok(&b).await;
    let job = app.wait_finished(&id).await;
    let r = &job["result"];
    // Where to move them: the ideal's change of moment over the weights'
    // 14,000 N, so that the moved weights give the ideal moment.
    let ideal = &r["torque"]["ideal_counterbalance"];
    let shift = f(&ideal["counterweight_shift_m"]);
    let moved = 14_000.0 * (position + shift);
    assert!(
        (moved - f(&ideal["max_moment_n_m"])).abs() < 1e-6 * moved,
        "{ideal}"
    );
    assert!(
        (f(&ideal["counterweight_shift_in"]) - shift / 0.0254).abs() < 1e-9,
        "{ideal}"
    );
    assert!(
        r["torque"]["structure_loading_percent"].as_f64().unwrap() > 100.0,
        "{r}"
    );
    assert_eq!(r["torque"]["counterbalance"]["source"], "declared");
    assert_ne!(r["quality"], "good", "{r}");
    assert!(r["warnings"].to_string().contains("structure's rating"), "{r}");
    app.stop().await;
}

#[tokio::test]
async fn a_csv_record_with_load_columns_and_the_units_data_in_the_query_gives_the_json_jobs_torque() {
    let app = spawn_app().await;
    let b = body(9);
    let c = &b["cycle"];
    let columns = [
        "beam_angle_deg",
        "crank_angle_deg",
        "displacement_m",
        "polished_rod_load_n",
        "time_s",
        "motor_power_w",
    ];
    let mut csv = columns.join(",") + "\n";
    for i in 0..c["crank_angle_deg"].as_array().unwrap().len() {
        let row: Vec<String> = columns.iter().map(|k| format!("{}", f(&c[k][i]))).collect();
        csv += &(row.join(",") + "\n");
    }
    let id_csv = app
        .submit_csv_ok(
            "/v1/jobs?crank_radius_m=1.12&gearbox_rating_n_m=120000&motor_efficiency=0.9&seed=9&well_id=W-torque",
            csv,
        )
        .await;
    let id_json = app.submit_ok(&b).await;
    let (a, j) = (
        app.wait_finished(&id_csv).await,
        app.wait_finished(&id_json).await,
    );
    assert_eq!(a["status"], "succeeded", "{a}");
    assert_eq!(a["result"]["torque"]["peak"], j["result"]["torque"]["peak"]);
    assert_eq!(
        a["result"]["torque"]["counterbalance"],
        j["result"]["torque"]["counterbalance"]
    );
    app.stop().await;
}

#[tokio::test]
async fn a_mark_ii_with_its_sensor_toward_the_well_gets_its_class_iii_torque_from_the_record_alone() {
    let app = spawn_app().await;
    // Lufkin's M-912D-365-168 on its longest hole (the letters of the
    // fleet tests), its phased counterweights 160 deg behind the pin.
    let letters = json!({"A": 334.0, "C": 270.0, "I": 202.56, "P": 193.5, "R": 63.56, "H_minus_G": 183.0});
    let body = app
        .simulate(json!({
            "api_11e_in": letters, "unit_class": "mark_ii", "beam_angle_positive": "horsehead_up",
            "samples": 800, "turns": 2, "crank_angle_at_bdc_deg": 130, "rotation": "counterclockwise",
            "noise": {"beam_angle_deg": 0.05, "crank_angle_deg": 0.2, "displacement_m": 0.005},
            "load": {"counterbalance": {"max_moment_n_m": 25000.0, "offset_deg": -160.0},
                     "motor_efficiency": 0.9, "noise_n": 200.0, "power_noise_fraction": 0.02},
            "seed": 4
        }))
        .await;
    // Nothing of the unit, the sensor or the counterbalance is declared.
    for k in ["unit_class", "counterbalance"] {
        assert!(body.get(k).is_none(), "{k}: {body}");
    }
    let id = app.submit_ok(&with_options(body, json!({"seed": 5}))).await;
    let job = app.wait_finished(&id).await;
    let r = &job["result"];
    assert_eq!(r["lever_class"], "III", "{r}");
    let t = &r["torque"];
    assert_eq!(t["lever_class"], "III", "{r}");
    let w = &t["work"];
    let (rod, net) = (
        f(&w["polished_rod_work_per_stroke_j"]),
        f(&w["net_torque_work_per_stroke_j"]),
    );
    assert!((net / rod - 1.0).abs() < 0.005, "{net} J against {rod} J");
    let cb = &t["counterbalance"];
    assert!((f(&cb["max_moment_n_m"]) / 25_000.0 - 1.0).abs() < 0.02, "{cb}");
    let offset = f(&cb["offset_deg"]);
    assert!(
        ((offset + 160.0 + 180.0).rem_euclid(360.0) - 180.0).abs() < 1.0,
        "{cb}"
    );
    app.stop().await;
}

/// A simulated well whose highest bump of net torque (by the smoothed
/// curve) is a corner the quadratic rounds off, below another bump's
/// estimate: the peak reported is the higher estimate, within its own 95 %
/// interval, and so is the minimum.
#[tokio::test]
async fn the_peak_and_the_minimum_reported_lie_within_their_own_intervals() {
    let app = spawn_app().await;
    let body = app
        .simulate(json!({
            "ssp": table1(), "samples": 720, "turns": 2,
            "noise": {"beam_angle_deg": 0.05, "crank_angle_deg": 0.2, "displacement_m": 0.005},
            "seed": 3, "load": {}
        }))
        .await;
    let id = app.submit_ok(&with_options(body, json!({"seed": 1}))).await;
    let job = app.wait_finished(&id).await;
    let torque = &job["result"]["torque"];
    for name in ["peak", "minimum"] {
        let e = &torque[name];
        let value = f(&e["net_torque_n_m"]);
        let (lo, hi) = (f(&e["interval_95_n_m"][0]), f(&e["interval_95_n_m"][1]));
        assert!(
            lo <= value && value <= hi,
            "{name}: {value} outside [{lo}, {hi}]: {e}"
        );
    }
    app.stop().await;
}

#[tokio::test]
async fn a_jobs_per_sample_torque_is_computed_once_and_every_read_of_the_job_shows_the_same() {
    let app = spawn_app().await;
    let id = app.submit_ok(&body(12)).await;
    let job = app.wait_finished(&id).await;
    assert_eq!(job["status"], "succeeded", "{job}");
    assert_eq!(job["result"]["torque"]["samples"].as_array().unwrap().len(), 720);
    // The read that saw the job succeeded computed its rows; the polls
    // before it had none to compute.
    let cache = app.state().torque_rows();
    assert_eq!(cache.computations(), 1);
    let read = || async {
        let r = app.get(&format!("/v1/jobs/{id}")).await;
        assert_eq!(r.status(), 200);
        r.bytes().await.unwrap()
    };
    let (first, second) = (read().await, read().await);
    assert_eq!(first, second);
    assert_eq!(serde_json::from_slice::<Value>(&first).unwrap(), job);
    assert_eq!(cache.computations(), 1, "a read computed the rows again");
    assert_eq!(cache.kept(), (1, 720));
    // A deleted job's rows go with it.
    assert_eq!(app.delete(&format!("/v1/jobs/{id}")).await.status(), 204);
    assert_eq!(cache.kept(), (0, 0));
}

/// A Table 1 record whose crank an induction motor turns on its slip line
/// (`bpu_ssp_core::drive`), the speed varying within the turn: the job
/// body (encoder readings from 40 deg, the motor's power, no efficiency
/// and no J), the true M, the true J and the true efficiency.
fn drive_body(seed: u64) -> (Value, f64, f64, f64) {
    use bpu_ssp_core::drive::record::{
        balanced_counterbalance, mean_net_torque_n_m, sized_drive, DriveRecord,
    };
    use bpu_ssp_core::model::{LeverClass, PumpingUnit};
    use bpu_ssp_core::torque::{LoadCurve, TorqueUnit};
    let mut s = Synthetic::table1();
    s.samples = 1200;
    s.turns = 2.4;
    s.noise = Noise::REALISTIC;
    s.frame = CrankFrame::new(40.0, Rotation::Clockwise);
    s.seed = seed;
    let mut load = LoadModel::example(0.0, 0.0).unwrap();
    load.strokes_per_minute = 7.0;
    let rotation = LeverClass::I.named_rotation(s.frame.rotation);
    let unit = TorqueUnit::new(PumpingUnit::TABLE1, LeverClass::I, rotation, 0.0).unwrap();
    let curve = LoadCurve::new(&unit, &load).unwrap();
    load.counterbalance = balanced_counterbalance(&unit, &curve, 0.0).unwrap();
    let mean = mean_net_torque_n_m(&unit, &curve, &load.counterbalance);
    let drive = sized_drive(mean, 7.0, 0.2, 0.08, 5.0e4, 0.95);
    let d = DriveRecord {
        synthetic: s,
        load: load.clone(),
        drive,
        motor_speed_noise_fraction: 0.002,
        switch_jitter_s: 0.002,
        switch_deg: 0.0,
        settle_turns: 4.0,
    }
    .generate()
    .unwrap();
    assert!(d.speed_variation > 0.03, "{}", d.speed_variation);
    let body = json!({
        "well_id": "W-drive",
        "crank_radius_m": PumpingUnit::TABLE1.linkage.crank_radius,
        "gearbox_rating_n_m": 120_000.0,
        "cycle": {
            "beam_angle_deg": d.cycle.beam_angle_deg,
            "crank_angle_deg": d.cycle.crank_angle_deg,
            "displacement_m": d.cycle.displacement_m,
            "polished_rod_load_n": d.polished_rod_load_n,
            "time_s": d.time_s,
            "motor_power_w": d.motor_power_w,
        },
        "options": {"seed": seed},
    });
    (
        body,
        load.counterbalance.max_moment_n_m(),
        drive.inertia_kg_m2,
        drive.efficiency * drive.motor.efficiency,
    )
}

#[tokio::test]
async fn a_job_whose_crank_speed_varies_fits_the_rotary_inertia_and_the_efficiency_with_the_counterbalance() {
    let app = spawn_app().await;
    let (body, moment, inertia, efficiency) = drive_body(21);
    let id = app.submit_ok(&body).await;
    let job = app.wait_finished(&id).await;
    assert_eq!(job["status"], "succeeded", "{job}");
    let t = &job["result"]["torque"];
    let cb = &t["counterbalance"];
    let m = f(&cb["max_moment_n_m"]);
    assert!((m / moment - 1.0).abs() < 0.01, "{m} against {moment}: {cb}");
    let iv = cb["max_moment_interval_95_n_m"].as_array().unwrap();
    assert!(f(&iv[0]) <= moment && moment <= f(&iv[1]), "{cb}");
    assert!((f(&cb["motor_efficiency"]) - efficiency).abs() < 0.01, "{cb}");
    assert!(f(&cb["motor_efficiency_std_error"]) > 0.0, "{cb}");
    let r = &t["rotary_inertia"];
    assert_eq!(r["source"], "estimated", "{r}");
    let (j, se) = (f(&r["inertia_kg_m2"]), f(&r["std_error_kg_m2"]));
    assert!((j - inertia).abs() < 4.0 * se && se < 0.25 * inertia, "{r}");
    assert!(f(&r["share_percent"]) > 1.0, "{r}");
    // Per sample, the net torque holds the rotary term.
    let row = &t["samples"][100];
    let sum: f64 = [
        "rod_torque_n_m",
        "counterbalance_torque_n_m",
        "rotary_inertia_torque_n_m",
    ]
    .iter()
    .map(|k| f(&row[*k]))
    .sum();
    assert!((sum - f(&row["net_torque_n_m"])).abs() < 1e-6, "{row}");
    app.stop().await;
}

#[tokio::test]
async fn a_load_or_a_power_in_the_wrong_unit_fails_the_energy_check_and_the_result_is_not_good() {
    // Over whole turns the rods take less power than the motor gives and
    // never more: a load in kN, a power in kW, or newtons in the pounds'
    // field put the two hundreds or thousands of times apart.
    let app = spawn_app().await;
    let base = body(7);
    let scaled = |field: &str, by: f64| {
        let mut b = base.clone();
        let v: Vec<f64> = serde_json::from_value(base["cycle"][field].clone()).unwrap();
        b["cycle"][field] = json!(v.iter().map(|x| x * by).collect::<Vec<f64>>());
        b
    };
    let mut newtons_as_pounds = base.clone();
    let load = newtons_as_pounds["cycle"]
        .as_object_mut()
        .unwrap()
        .remove("polished_rod_load_n")
        .unwrap();
    newtons_as_pounds["cycle"]["polished_rod_load_lbf"] = load;
    let bodies = [
        base.clone(),
        scaled("polished_rod_load_n", 1e-3),
        scaled("motor_power_w", 1e-3),
        newtons_as_pounds,
    ];
    let mut ids = Vec::new();
    for b in &bodies {
        ids.push(app.submit_ok(b).await);
    }
    for (k, id) in ids.iter().enumerate() {
        let job = app.wait_finished(id).await;
        assert_eq!(job["status"], "succeeded", "{job}");
        let r = &job["result"];
        let warned = r["warnings"].to_string().contains("not of one unit");
        if k == 0 {
            assert!(!warned, "{r}");
            assert_eq!(r["quality"], "good", "{r}");
        } else {
            assert!(warned, "body {k}: {r}");
            assert_ne!(r["quality"], "good", "body {k}: {r}");
        }
    }
    app.stop().await;
}
