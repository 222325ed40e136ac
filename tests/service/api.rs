//! The service end to end over HTTP: simulate -> submit -> poll -> result,
//! cancellation, listing, the bounded queue, concurrency, and every class
//! of bad input.

use std::time::{Duration, Instant};

use crate::common::*;
use bpu_ssp::config::ServiceConfig;
use serde_json::{json, Value};

fn rel_err(got: f64, want: f64) -> f64 {
    (got - want).abs() / want.abs()
}

#[tokio::test]
async fn a_simulated_unit_is_identified_within_two_percent_after_submit_and_poll() {
    let app = spawn_app().await;
    let body = app
        .simulate(json!({
            "ssp": table1(), "samples": 511, "seed": 7, "well_id": "W-17",
            "noise": {"beam_angle_deg": 0.05, "crank_angle_deg": 0.2, "displacement_m": 0.005}
        }))
        .await;
    assert_eq!(body["crank_radius_m"], 1.12);
    assert_eq!(body["cycle"]["beam_angle_deg"].as_array().unwrap().len(), 511);
    assert!(
        body["cycle"].get("stroke").is_none(),
        "no stroke flags: the service detects them"
    );

    let r = app
        .post("/v1/jobs", &with_options(body, json!({"seed": 3})))
        .await;
    assert_eq!(r.status(), 202);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let accepted: Value = r.json().await.unwrap();
    let id = accepted["id"].as_str().unwrap();
    assert_eq!(location, format!("/v1/jobs/{id}"));
    assert_eq!(accepted["well_id"], "W-17");
    assert_eq!(accepted["options"]["seed"], 3);
    assert_eq!(accepted["options"]["algorithm"], "cepso");
    assert_eq!(accepted["options"]["preset"], "field");
    assert_eq!(
        accepted["options"]["population"], 24,
        "the field preset's default"
    );

    let job = app.wait_finished(id).await;
    assert_eq!(job["status"], "succeeded", "{job}");
    for t in ["created_at", "started_at", "finished_at"] {
        let s = job[t].as_str().unwrap_or_else(|| panic!("{t} missing"));
        chrono::DateTime::parse_from_rfc3339(s).unwrap_or_else(|e| panic!("{t} = {s}: {e}"));
    }
    assert!(job["progress"]["iteration"].as_u64().unwrap() >= 1);
    let result = &job["result"];
    let ssp = &result["ssp"];
    for (field, want) in [
        ("crank_radius_m", 1.12),
        ("link_length_m", 3.4),
        ("base_length_m", 4.424),
        ("height_m", 3.47),
        ("rear_arm_m", 2.745),
        ("front_arm_m", 3.64),
    ] {
        let got = ssp[field]
            .as_f64()
            .unwrap_or_else(|| panic!("{field} missing: {job}"));
        assert!(rel_err(got, want) < 0.02, "{field}: {got} vs {want}");
    }
    assert_eq!(result["tolerance_met"], true);
    assert_eq!(result["quality"], "good", "{job}");
    assert!(result["warnings"].as_array().unwrap().is_empty(), "{job}");
    assert!(result["objective_deg"].as_f64().unwrap() <= 1.0);
    for field in [
        "link_length_m",
        "base_length_m",
        "height_m",
        "rear_arm_m",
        "front_arm_m",
    ] {
        let se = result["ssp_std_error"][field].as_f64().unwrap();
        let [lo, hi] = [0, 1].map(|i| result["ssp_interval_95"][field][i].as_f64().unwrap());
        let v = ssp[field].as_f64().unwrap();
        assert!(
            se > 0.0 && lo < v && v < hi && ((hi - lo) / (2.0 * 1.959964) - se).abs() < 1e-6 * v,
            "{field}: {job}"
        );
    }
    assert_eq!(result["crank_frame"]["rotation_source"], "estimated");
    assert!(!result["convergence"].as_array().unwrap().is_empty());
    assert!(result["evaluations"].as_u64().unwrap() > 0);
    assert!(result["elapsed_ms"].is_u64());
}

#[tokio::test]
async fn a_job_without_a_seed_reports_the_seed_it_drew_and_without_displacement_has_no_front_arm() {
    let app = spawn_app().await;
    let mut body = app.simulate(table1_simulation(256)).await;
    body["cycle"].as_object_mut().unwrap().remove("displacement_m");
    let (status, accepted) = app.submit(&body).await;
    assert_eq!(status, 202, "{accepted}");
    let seed = accepted["options"]["seed"].as_u64().expect("a drawn seed");
    assert!(seed < 1 << 53, "exact in a JavaScript number");
    let job = app.wait_finished(accepted["id"].as_str().unwrap()).await;
    assert_eq!(job["status"], "succeeded", "{job}");
    assert!(job["result"]["ssp"]["front_arm_m"].is_null(), "{job}");
    assert!(job["result"]["ssp"]["link_length_m"].as_f64().is_some());
}

#[tokio::test]
async fn a_running_job_is_cancelled_quickly_and_cannot_be_cancelled_twice() {
    let app = spawn_app().await;
    let body = with_options(app.simulate(table1_simulation(511)).await, long_options());
    let id = app.submit_ok(&body).await;
    app.wait_job(&id, JOB_TIMEOUT, |j| {
        j["status"] == "running" && !j["progress"].is_null()
    })
    .await;

    let r = app.cancel(&id).await;
    assert_eq!(r.status(), 200);
    let cancelled: Value = r.json().await.unwrap();
    assert_eq!(cancelled["status"], "cancelled");
    assert!(cancelled["finished_at"].is_string());

    // The worker stops within one iteration: the pool is free again.
    let start = Instant::now();
    while app.readiness().await["running"] != 0 {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the cancelled job kept running"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let job = app.job(&id).await;
    assert_eq!(job["status"], "cancelled");
    assert!(job["result"].is_null());

    let r = app.cancel(&id).await;
    assert_error(r, 409, "job_finished", None).await;
}

#[tokio::test]
async fn a_full_queue_answers_503_with_retry_after_and_stores_nothing() {
    let app = spawn_app_with(ServiceConfig {
        workers: 1,
        queue_capacity: 1,
        ..ServiceConfig::default()
    })
    .await;
    let body = with_options(app.simulate(table1_simulation(511)).await, long_options());
    let running = app.submit_ok(&body).await;
    app.wait_job(&running, JOB_TIMEOUT, |j| j["status"] == "running")
        .await;
    let queued = app.submit_ok(&body).await;
    assert_eq!(app.job(&queued).await["status"], "queued");
    let ready = app.readiness().await;
    assert_eq!(
        (ready["queue_depth"].clone(), ready["running"].clone()),
        (json!(1), json!(1))
    );

    let r = app.post("/v1/jobs", &body).await;
    let retry_after: u64 = r.headers()["retry-after"].to_str().unwrap().parse().unwrap();
    assert!(retry_after >= 1);
    assert_error(r, 503, "queue_full", None).await;
    let list: Value = app.get("/v1/jobs").await.json().await.unwrap();
    assert_eq!(
        list["jobs"].as_array().unwrap().len(),
        2,
        "the rejected job was not stored"
    );

    // A queued job that is cancelled never runs, and frees its slot.
    let r = app.cancel(&queued).await;
    assert_eq!(r.status(), 200);
    let job = app.job(&queued).await;
    assert_eq!(job["status"], "cancelled");
    assert!(job["started_at"].is_null(), "{job}");
    assert_eq!(app.readiness().await["queue_depth"], 0);
    let again = app.submit_ok(&body).await;
    for id in [&again, &running] {
        assert_eq!(app.cancel(id).await.status(), 200);
    }
    assert!(app.job(&again).await["started_at"].is_null());
}

#[tokio::test]
async fn jobs_are_listed_newest_first_with_filters_and_cursor_pagination() {
    let app = spawn_app().await;
    let cycle = app.simulate(table1_simulation(128)).await;
    let mut ids = Vec::new();
    for well in ["A", "B", "A", "A", "B"] {
        let mut body = with_options(cycle.clone(), quick_options());
        body["well_id"] = json!(well);
        ids.push((well, app.submit_ok(&body).await));
    }
    for (_, id) in &ids {
        assert_eq!(app.wait_finished(id).await["status"], "succeeded");
    }
    let a_newest_first: Vec<&String> = ids
        .iter()
        .rev()
        .filter(|(w, _)| *w == "A")
        .map(|(_, id)| id)
        .collect();

    let page: Value = app.get("/v1/jobs?well_id=A&limit=2").await.json().await.unwrap();
    let got: Vec<&str> = page["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| j["id"].as_str().unwrap())
        .collect();
    assert_eq!(got, vec![a_newest_first[0].as_str(), a_newest_first[1].as_str()]);
    let cursor = page["next_cursor"].as_str().expect("a second page");
    let page2: Value = app
        .get(&format!("/v1/jobs?well_id=A&limit=2&cursor={cursor}"))
        .await
        .json()
        .await
        .unwrap();
    let got2: Vec<&str> = page2["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| j["id"].as_str().unwrap())
        .collect();
    assert_eq!(got2, vec![a_newest_first[2].as_str()]);
    assert!(page2["next_cursor"].is_null());

    let all: Value = app.get("/v1/jobs?status=succeeded").await.json().await.unwrap();
    assert_eq!(all["jobs"].as_array().unwrap().len(), 5);
    assert_eq!(all["jobs"][0]["id"], ids[4].1.as_str());
    let none: Value = app
        .get("/v1/jobs?status=queued&well_id=B")
        .await
        .json()
        .await
        .unwrap();
    assert!(none["jobs"].as_array().unwrap().is_empty());
    let b: Value = app.get("/v1/jobs?well_id=B").await.json().await.unwrap();
    assert_eq!(b["jobs"].as_array().unwrap().len(), 2);

    assert_error(
        app.get("/v1/jobs?limit=0").await,
        400,
        "invalid_query",
        Some("limit"),
    )
    .await;
    assert_error(
        app.get("/v1/jobs?limit=101").await,
        400,
        "invalid_query",
        Some("limit"),
    )
    .await;
    assert_error(
        app.get("/v1/jobs?limit=ten").await,
        400,
        "invalid_query",
        Some("limit"),
    )
    .await;
    assert_error(
        app.get("/v1/jobs?status=done").await,
        400,
        "invalid_query",
        Some("status"),
    )
    .await;
    assert_error(
        app.get("/v1/jobs?cursor=xyz").await,
        400,
        "invalid_query",
        Some("cursor"),
    )
    .await;
}

#[tokio::test]
async fn fifty_concurrent_submissions_all_complete() {
    let app = spawn_app().await;
    let body = with_options(app.simulate(table1_simulation(64)).await, quick_options());
    let mut set = tokio::task::JoinSet::new();
    for _ in 0..50 {
        let (client, url, body) = (app.client.clone(), app.url("/v1/jobs"), body.clone());
        set.spawn(async move {
            let r = client.post(url).json(&body).send().await.unwrap();
            assert_eq!(r.status(), 202);
            let job: Value = r.json().await.unwrap();
            job["id"].as_str().unwrap().to_string()
        });
    }
    let ids: Vec<String> = set.join_all().await;
    assert_eq!(ids.len(), 50);
    for id in &ids {
        let job = app.wait_finished(id).await;
        assert_eq!(job["status"], "succeeded", "{job}");
    }
    let ready = app.readiness().await;
    assert_eq!(
        (ready["queue_depth"].clone(), ready["running"].clone()),
        (json!(0), json!(0))
    );
}

#[tokio::test]
async fn every_answer_carries_a_request_id_and_a_given_one_is_echoed() {
    let app = spawn_app().await;
    let r = app.get("/healthz").await;
    assert_eq!(r.status(), 200);
    let id = r.headers()["x-request-id"].to_str().unwrap().to_string();
    assert!(uuid::Uuid::parse_str(&id).is_ok(), "{id}");
    let r = app
        .client
        .get(app.url("/v1/jobs/not-a-uuid"))
        .header("x-request-id", "trace-123")
        .send()
        .await
        .unwrap();
    assert_eq!(r.headers()["x-request-id"], "trace-123");
    let ready = app.readiness().await;
    assert_eq!(ready["status"], "ready");
    assert_eq!(ready["workers"], 2);
}

#[tokio::test]
async fn the_kinematics_endpoint_matches_the_reference_values_and_inverts_eq_10() {
    let app = spawn_app().await;
    let r = app.post("/v1/kinematics", &json!({"ssp": table1()})).await;
    assert_eq!(r.status(), 200);
    let k: Value = r.json().await.unwrap();
    let phi = k["crank_angle_deg"].as_array().unwrap();
    assert_eq!(phi.len(), 24, "every 15 deg");
    // Reference values of docs/model.md, at phi = 90 deg.
    let i = 6;
    assert_eq!(phi[i], 90.0);
    assert!(
        (k["beam_angle_deg"][i].as_f64().unwrap() - -4.4059).abs() < 1e-3,
        "{k}"
    );
    assert!((k["polished_rod_position_m"][i].as_f64().unwrap() - 1.7019).abs() < 1e-3);
    assert!((k["torque_factor_m"][i].as_f64().unwrap() - 1.5539).abs() < 1e-3);
    assert_eq!(k["stroke"][i], "up");
    assert!((k["stroke_length_m"].as_f64().unwrap() - 3.0794).abs() < 1e-3);
    assert!((k["tdc_crank_angle_deg"].as_f64().unwrap() - 175.5864).abs() < 1e-3);

    let r = app
        .post(
            "/v1/kinematics",
            &json!({"ssp": table1(), "beam_angle_deg": [-4.4059, 6.3019], "stroke": ["up", "down"]}),
        )
        .await;
    assert_eq!(r.status(), 200);
    let inv: Value = r.json().await.unwrap();
    assert!(
        (inv["crank_angle_deg"][0].as_f64().unwrap() - 90.0).abs() < 0.01,
        "{inv}"
    );
    assert!(
        (inv["crank_angle_deg"][1].as_f64().unwrap() - 300.0).abs() < 0.01,
        "{inv}"
    );

    let r = app
        .post(
            "/v1/kinematics",
            &json!({"ssp": table1(), "beam_angle_deg": [1.0]}),
        )
        .await;
    assert_error(r, 422, "invalid_field", Some("stroke")).await;
    let r = app
        .post(
            "/v1/kinematics",
            &json!({"ssp": table1(), "beam_angle_deg": [1.0, 2.0], "stroke": ["up"]}),
        )
        .await;
    assert_error(r, 422, "invalid_field", Some("stroke")).await;
    let r = app
        .post(
            "/v1/kinematics",
            &json!({"ssp": table1(), "crank_angle_deg": [10.0, 361.0]}),
        )
        .await;
    assert_error(r, 422, "invalid_field", Some("crank_angle_deg[1]")).await;
    let mut bad = table1();
    bad["crank_radius_m"] = json!(2.5);
    let r = app.post("/v1/kinematics", &json!({"ssp": bad})).await;
    assert_error(r, 422, "invalid_field", Some("ssp")).await;
}

#[tokio::test]
async fn bad_simulate_requests_are_422s_naming_the_field() {
    let app = spawn_app().await;
    let cases = [
        (json!({"ssp": table1(), "samples": 10}), "samples"),
        (json!({"ssp": table1(), "samples": 20000}), "samples"),
        (json!({"ssp": table1(), "turns": 40.0}), "turns"),
        (json!({"ssp": table1(), "rotation": "sideways"}), "rotation"),
        (
            json!({"ssp": table1(), "crank_angle_at_bdc_deg": 400.0}),
            "crank_angle_at_bdc_deg",
        ),
        (
            json!({"ssp": table1(), "spikes": {"count": 100, "size_deg": {"min": 2.0, "max": 5.0}}}),
            "spikes.count",
        ),
        (
            json!({"ssp": table1(), "noise": {"beam_angle_deg": -1.0}}),
            "noise.beam_angle_deg",
        ),
        (
            json!({"ssp": table1(), "speed_variation": 2.0}),
            "speed_variation",
        ),
        (
            json!({"ssp": table1(), "start_phase_deg": 1e308}),
            "start_phase_deg",
        ),
        (json!({"ssp": {"crank_radius_m": 1.0}}), "ssp.link_length_m"),
        (json!({"samples": 64}), "ssp"),
    ];
    for (body, field) in cases {
        let r = app.post("/v1/simulate", &body).await;
        assert_error(r, 422, "invalid_field", Some(field)).await;
    }
    let mut ssp = table1();
    ssp["height_m"] = json!(5.0);
    let r = app.post("/v1/simulate", &json!({"ssp": ssp})).await;
    assert_error(r, 422, "invalid_field", Some("ssp.height_m")).await;
    ssp["height_m"] = json!(3.47);
    ssp["rear_arm_m"] = json!(0.0);
    let r = app.post("/v1/simulate", &json!({"ssp": ssp})).await;
    assert_error(r, 422, "invalid_field", Some("ssp.rear_arm_m")).await;
    // A working unit scaled down to where the model's arithmetic underflows
    // is refused (naming the first length), never answered with nulls.
    let tiny: serde_json::Map<String, Value> = table1()
        .as_object()
        .unwrap()
        .iter()
        .map(|(k, v)| (k.clone(), json!(v.as_f64().unwrap() * 1e-300)))
        .collect();
    for (path, body) in [
        ("/v1/simulate", json!({"ssp": tiny})),
        (
            "/v1/kinematics",
            json!({"ssp": tiny, "crank_angle_deg": [0.0, 90.0]}),
        ),
    ] {
        let r = app.post(path, &body).await;
        let e = assert_error(r, 422, "invalid_field", Some("ssp.crank_radius_m")).await;
        assert!(error_message(&e).contains("at least 0.01 m"), "{e}");
    }
}

#[tokio::test]
async fn malformed_json_is_a_400_and_a_wrong_content_type_a_415() {
    let app = spawn_app().await;
    for raw in [&b"{\"crank_radius_m\": 1.12,"[..], b"not json", b"", b"{} {}"] {
        let r = app
            .post_raw("/v1/jobs", Some("application/json"), raw.to_vec())
            .await;
        assert_error(r, 400, "malformed_json", None).await;
    }
    let r = app.post_raw("/v1/jobs", Some("text/plain"), b"{}".to_vec()).await;
    assert_error(r, 415, "unsupported_media_type", None).await;
    let r = app.post_raw("/v1/simulate", None, b"{}".to_vec()).await;
    assert_error(r, 415, "unsupported_media_type", None).await;
    let r = app
        .post_raw(
            "/v1/kinematics",
            Some("application/json; charset=utf-8"),
            b"[".to_vec(),
        )
        .await;
    assert_error(r, 400, "malformed_json", None).await;
}

#[tokio::test]
async fn a_body_over_the_limit_is_a_413() {
    let app = spawn_app_with(ServiceConfig {
        workers: 1,
        max_body_bytes: 64 * 1024,
        ..ServiceConfig::default()
    })
    .await;
    let body = app.simulate(table1_simulation(4096)).await;
    let bytes = serde_json::to_vec(&body).unwrap();
    assert!(bytes.len() > 64 * 1024);
    let r = app.post_raw("/v1/jobs", Some("application/json"), bytes).await;
    assert_error(r, 413, "payload_too_large", None).await;
}

#[tokio::test]
async fn wrong_types_missing_and_unknown_fields_are_422s_naming_the_field() {
    let app = spawn_app().await;
    let good = app.simulate(table1_simulation(64)).await;
    let mut cases: Vec<(Value, &str)> = Vec::new();
    let mut b = good.clone();
    b["crank_radius_m"] = json!("1.12");
    cases.push((b, "crank_radius_m"));
    let mut b = good.clone();
    b["cycle"]["beam_angle_deg"][3] = json!("x");
    cases.push((b, "cycle.beam_angle_deg[3]"));
    let mut b = good.clone();
    b["cycle"]["stroke"] = json!(vec!["sideways"; 64]);
    cases.push((b, "cycle.stroke[0]"));
    let mut b = good.clone();
    b.as_object_mut().unwrap().remove("crank_radius_m");
    cases.push((b, "crank_radius_m"));
    let mut b = good.clone();
    b["cycle"].as_object_mut().unwrap().remove("crank_angle_deg");
    cases.push((b, "cycle.crank_angle_deg"));
    let mut b = good.clone();
    b["options"] = json!({"populaton": 50});
    cases.push((b, "options.populaton"));
    let mut b = good.clone();
    b["options"] = json!({"population": -3});
    cases.push((b, "options.population"));
    let mut b = good.clone();
    b["options"] = json!({"algorithm": "genetic"});
    cases.push((b, "options.algorithm"));
    cases.push((json!([1, 2, 3]), ""));
    for (body, field) in cases {
        let r = app.post("/v1/jobs", &body).await;
        let field = (!field.is_empty()).then_some(field);
        assert_error(r, 422, "invalid_field", field).await;
    }
}

#[tokio::test]
async fn unequal_lengths_sample_counts_angles_and_radius_are_checked_per_field() {
    let app = spawn_app().await;
    let good = app.simulate(table1_simulation(64)).await;
    let edit = |f: &dyn Fn(&mut Value)| {
        let mut b = good.clone();
        f(&mut b);
        b
    };
    let cases: Vec<(Value, &str)> = vec![
        (
            edit(&|b| {
                b["cycle"]["crank_angle_deg"].as_array_mut().unwrap().pop();
            }),
            "cycle.crank_angle_deg",
        ),
        (
            edit(&|b| {
                b["cycle"]["displacement_m"].as_array_mut().unwrap().pop();
            }),
            "cycle.displacement_m",
        ),
        (
            edit(&|b| b["cycle"]["stroke"] = json!(["up", "down"])),
            "cycle.stroke",
        ),
        (
            edit(&|b| {
                for k in ["beam_angle_deg", "crank_angle_deg", "displacement_m"] {
                    b["cycle"][k].as_array_mut().unwrap().truncate(31);
                }
            }),
            "cycle.beam_angle_deg",
        ),
        (
            edit(&|b| {
                for k in ["beam_angle_deg", "crank_angle_deg", "displacement_m"] {
                    let v = b["cycle"][k].as_array().unwrap().clone();
                    b["cycle"][k] = json!(v.iter().cycle().take(16385).collect::<Vec<_>>());
                }
            }),
            "cycle.beam_angle_deg",
        ),
        (
            edit(&|b| b["cycle"]["crank_angle_deg"][12] = json!(2e6)),
            "cycle.crank_angle_deg[12]",
        ),
        (
            edit(&|b| b["cycle"]["crank_angle_deg"][5] = json!(-2e6)),
            "cycle.crank_angle_deg[5]",
        ),
        (
            edit(&|b| b["cycle"]["crank_angle_at_bdc_deg"] = json!(1e300)),
            "cycle.crank_angle_at_bdc_deg",
        ),
        (
            edit(&|b| b["crank_radius_std_m"] = json!(-0.1)),
            "crank_radius_std_m",
        ),
        (
            edit(&|b| b["cycle"]["beam_angle_deg"][7] = json!(95.0)),
            "cycle.beam_angle_deg[7]",
        ),
        (
            edit(&|b| b["cycle"]["displacement_m"][2] = json!(1e3)),
            "cycle.displacement_m[2]",
        ),
        (edit(&|b| b["crank_radius_m"] = json!(0.0)), "crank_radius_m"),
        (edit(&|b| b["crank_radius_m"] = json!(-1.12)), "crank_radius_m"),
        // Positive but below any unit's: its search box would underflow.
        (edit(&|b| b["crank_radius_m"] = json!(4e-299)), "crank_radius_m"),
        (edit(&|b| b["well_id"] = json!("")), "well_id"),
        (edit(&|b| b["well_id"] = json!("x".repeat(129))), "well_id"),
    ];
    for (body, field) in cases {
        let r = app.post("/v1/jobs", &body).await;
        assert_error(r, 422, "invalid_field", Some(field)).await;
    }
    let half_turn = edit(&|b| {
        let n = 64;
        b["cycle"]["crank_angle_deg"] =
            json!((0..n).map(|i| 180.0 * i as f64 / n as f64).collect::<Vec<_>>());
    });
    let r = app.post("/v1/jobs", &half_turn).await;
    let e = assert_error(r, 422, "invalid_field", Some("cycle.crank_angle_deg")).await;
    assert!(error_message(&e).contains("gap"), "{e}");
}

#[tokio::test]
async fn each_class_of_invalid_option_is_a_422_naming_the_option() {
    let app = spawn_app().await;
    let good = app.simulate(table1_simulation(511)).await;
    let cases = [
        (json!({"population": 1}), "invalid_field", "options.population"),
        (json!({"population": 1001}), "invalid_field", "options.population"),
        (
            json!({"max_iterations": 0}),
            "invalid_field",
            "options.max_iterations",
        ),
        (
            json!({"max_iterations": 5001}),
            "invalid_field",
            "options.max_iterations",
        ),
        (
            json!({"max_restarts": 51}),
            "invalid_field",
            "options.max_restarts",
        ),
        (
            json!({"preset": "paper", "tolerance_deg": 0.0}),
            "invalid_field",
            "options.tolerance_deg",
        ),
        (
            json!({"tolerance_deg": 1.0}),
            "invalid_field",
            "options.tolerance_deg",
        ),
        (
            json!({"velocity_limit": -1.0}),
            "invalid_field",
            "options.velocity_limit",
        ),
        (
            json!({"velocity_limit": 1e308}),
            "invalid_field",
            "options.velocity_limit",
        ),
        (
            json!({"cognitive": {"min": 0.0, "max": 1e308}}),
            "invalid_field",
            "options.cognitive",
        ),
        (
            json!({"preset": "paper", "bounds_m": {"min": 5.0, "max": 5.0}}),
            "invalid_field",
            "options.bounds_m",
        ),
        (
            json!({"preset": "paper", "bounds_m": {"min": 0.0, "max": 1000.0}}),
            "invalid_field",
            "options.bounds_m",
        ),
        (
            json!({"bounds_m": {"min": 0.0, "max": 5.0}}),
            "invalid_field",
            "options.bounds_m",
        ),
        (
            json!({"inertia": {"min": 0.9, "max": 0.4}}),
            "invalid_field",
            "options.inertia",
        ),
        (
            json!({"cognitive": {"min": -1.0, "max": 2.0}}),
            "invalid_field",
            "options.cognitive",
        ),
        (
            json!({"social": {"min": 2.0, "max": 2.0}}),
            "invalid_field",
            "options.social",
        ),
        (
            json!({"algorithm": "pso", "opposition": false}),
            "invalid_field",
            "options.opposition",
        ),
        (
            json!({"algorithm": "pso", "inertia": {"min": 0.5, "max": 0.8}}),
            "invalid_field",
            "options.inertia",
        ),
        (
            json!({"preset": "paper", "refine": true}),
            "invalid_field",
            "options.refine",
        ),
        (
            json!({"bounds_ratio": {"min": 0.5, "max": 10.0}}),
            "invalid_field",
            "options.bounds_ratio",
        ),
        (
            json!({"velocity_limit": 2.0}),
            "invalid_field",
            "options.velocity_limit",
        ),
        (
            json!({"seed": 9007199254740992u64}),
            "invalid_field",
            "options.seed",
        ),
        (
            json!({"preset": "paper", "population": 1000, "max_iterations": 5000}),
            "job_too_large",
            "options",
        ),
        (
            json!({"preset": "paper", "population": 500, "max_restarts": 50}),
            "job_too_large",
            "options",
        ),
    ];
    for (options, code, field) in cases {
        let r = app.post("/v1/jobs", &with_options(good.clone(), options)).await;
        assert_error(r, 422, code, Some(field)).await;
    }
    let list: Value = app.get("/v1/jobs").await.json().await.unwrap();
    assert!(
        list["jobs"].as_array().unwrap().is_empty(),
        "no rejected job was stored"
    );

    let (status, job) = app
        .submit(&with_options(
            good,
            json!({"algorithm": "pso", "population": 30, "max_iterations": 10}),
        ))
        .await;
    assert_eq!(status, 202, "{job}");
    assert_eq!(job["options"]["algorithm"], "pso");
    assert!(
        job["options"].get("inertia").is_none(),
        "PSO has no CEPSO schedules: {job}"
    );
}

#[tokio::test]
async fn unknown_jobs_are_404_bad_ids_400_and_unknown_routes_get_the_error_body() {
    let app = spawn_app().await;
    let missing = uuid::Uuid::new_v4();
    assert_error(
        app.get(&format!("/v1/jobs/{missing}")).await,
        404,
        "job_not_found",
        None,
    )
    .await;
    assert_error(
        app.delete(&format!("/v1/jobs/{missing}")).await,
        404,
        "job_not_found",
        None,
    )
    .await;
    assert_error(app.get("/v1/jobs/42").await, 400, "invalid_job_id", Some("id")).await;
    assert_error(
        app.delete("/v1/jobs/not-a-uuid").await,
        400,
        "invalid_job_id",
        Some("id"),
    )
    .await;
    assert_error(app.get("/v1/nothing-here").await, 404, "not_found", None).await;
    assert_error(app.get("/docs/no-such-asset.js").await, 404, "not_found", None).await;
    let r = app.client.put(app.url("/v1/jobs")).send().await.unwrap();
    assert!(r.headers().contains_key("allow"));
    assert_error(r, 405, "method_not_allowed", None).await;
}

#[tokio::test]
async fn the_healthcheck_command_sees_a_live_service_and_not_a_dead_one() {
    let app = spawn_app().await;
    let addr: std::net::SocketAddr = app.base_url.trim_start_matches("http://").parse().unwrap();
    let check = |a| bpu_ssp::observability::healthcheck(a, Duration::from_secs(5));
    assert!(matches!(check(addr).await, Ok(())));
    let unspecified = std::net::SocketAddr::new([0, 0, 0, 0].into(), addr.port());
    assert!(
        matches!(check(unspecified).await, Ok(())),
        "0.0.0.0 means this host"
    );
    let closed = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap();
    assert!(check(closed).await.is_err());
}

#[tokio::test]
async fn pso_takes_shi_and_eberharts_decreasing_inertia_from_the_body_or_the_query_and_shows_it() {
    let app = spawn_app().await;
    let record = app.simulate(table1_simulation(128)).await;
    let quick = json!({"algorithm": "pso", "population": 12, "max_iterations": 20, "seed": 4});
    let (status, plain) = app.submit(&with_options(record.clone(), quick.clone())).await;
    assert_eq!(status, 202, "{plain}");
    assert_eq!(
        plain["options"]["inertia_schedule"], "constriction",
        "the default"
    );

    let mut linear = quick.clone();
    linear["inertia_schedule"] = json!("linear_decreasing");
    let (status, body) = app.submit(&with_options(record.clone(), linear)).await;
    assert_eq!(status, 202, "{body}");
    assert_eq!(body["options"]["inertia_schedule"], "linear_decreasing");
    let r = app
        .post(
            "/v1/jobs?inertia_schedule=linear_decreasing",
            &with_options(record.clone(), quick),
        )
        .await;
    assert_eq!(r.status().as_u16(), 202);
    let query: Value = r.json().await.unwrap();
    assert_eq!(query["options"]["inertia_schedule"], "linear_decreasing");
    for id in [&plain["id"], &body["id"], &query["id"]] {
        let done = app.wait_finished(id.as_str().unwrap()).await;
        assert_eq!(done["status"], "succeeded", "{done}");
    }

    let cepso = with_options(record.clone(), json!({"inertia_schedule": "linear_decreasing"}));
    let e = assert_error(
        app.post("/v1/jobs", &cepso).await,
        422,
        "invalid_field",
        Some("options.inertia_schedule"),
    )
    .await;
    assert!(
        error_message(&e).contains("applies to algorithm \"pso\" only"),
        "{e}"
    );
    let unknown = with_options(record, json!({"algorithm": "pso", "inertia_schedule": "chaotic"}));
    assert_error(
        app.post("/v1/jobs", &unknown).await,
        422,
        "invalid_field",
        Some("options.inertia_schedule"),
    )
    .await;
}
