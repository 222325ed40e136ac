//! Several instances on one PostgreSQL database, with the real binary: one
//! shared queue that survives the loss of an instance, idempotency and
//! cancel across instances, a database that goes away and comes back, and
//! one that is not there at start-up. The tests that need a server take it
//! from `common::pg` (`BPU_SSP_TEST_DATABASE_URL`, else the local server);
//! the harness reports them ignored without one.

use std::collections::{BTreeMap, BTreeSet};
use std::time::{Duration, Instant};

use serde_json::{json, Value};

use crate::common::binary::{args, computed, free_port, start, start_fails, Server};
use crate::common::pg::TestDatabase;
use crate::common::proxy::in_front_of;

pub(crate) async fn instance(url: &str, lease: &str) -> Server {
    start(&args([
        "--database-url",
        url,
        "--workers",
        "1",
        "--lease",
        lease,
        "--queue-capacity",
        "500",
    ]))
    .await
}

fn with_options(mut body: Value, options: Value) -> Value {
    body["options"] = options;
    body
}

/// Every job in the database, by id, from `server`'s listing.
async fn all_jobs(server: &Server) -> Vec<Value> {
    let mut out = Vec::new();
    let mut cursor: Option<String> = None;
    loop {
        let path = match &cursor {
            Some(c) => format!("/v1/jobs?limit=100&cursor={c}"),
            None => "/v1/jobs?limit=100".to_string(),
        };
        let page: Value = server.get(&path).await.json().await.unwrap();
        out.extend(page["jobs"].as_array().unwrap().iter().cloned());
        match page["next_cursor"].as_str() {
            Some(c) => cursor = Some(c.to_string()),
            None => return out,
        }
    }
}

pub(crate) async fn two_instances_share_one_queue_and_finish_every_job_once_after_one_is_killed() {
    let db = TestDatabase::create("two_instances_share_one_queue");
    let a = instance(&db.url, "2s").await;
    let record = a.record(128, 3).await;
    // A job long enough to be caught mid-run on the first instance.
    let long = with_options(
        record.clone(),
        json!({"preset": "paper", "population": 100, "max_iterations": 2000, "max_restarts": 0, "seed": 100}),
    );
    let long_id = a.submit(&long).await;
    a.wait(&long_id, |j| {
        j["progress"]["iteration"].as_u64().is_some_and(|i| i >= 5)
    })
    .await;
    let b = instance(&db.url, "2s").await;
    let mut bodies = BTreeMap::new();
    bodies.insert(long_id.clone(), long);
    for seed in 0..59u64 {
        let body = with_options(record.clone(), json!({"seed": seed}));
        let at = if seed % 2 == 0 { &a } else { &b };
        bodies.insert(at.submit(&body).await, body);
    }
    // Kill the instance while its worker is mid-run: its job comes back to
    // the queue when its lease lapses, and the other instance runs it.
    assert_eq!(a.job(&long_id).await["status"], "running");
    drop(a);
    for id in bodies.keys() {
        b.wait_succeeded(id).await;
    }
    let listed = all_jobs(&b).await;
    let ids: BTreeSet<String> = listed
        .iter()
        .map(|j| j["id"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(listed.len(), 60, "every job listed once");
    assert_eq!(ids, bodies.keys().cloned().collect::<BTreeSet<_>>());
    assert!(listed.iter().all(|j| j["status"] == "succeeded"));
    // Each result is the one an uninterrupted run gives (the reruns are
    // all queued first, so that both of b's workers run them).
    let mut reruns = Vec::new();
    for (id, body) in &bodies {
        reruns.push((id, b.submit(body).await));
    }
    for (id, again) in reruns {
        let reference = b.wait_succeeded(&again).await;
        assert_eq!(computed(&b.job(id).await), computed(&reference), "job {id}");
    }
}

pub(crate) async fn the_same_idempotency_key_sent_to_two_instances_at_once_makes_one_job() {
    let db = TestDatabase::create("the_same_idempotency_key_sent_to_two_instances");
    let (a, b) = (instance(&db.url, "15s").await, instance(&db.url, "15s").await);
    let body = with_options(a.record(64, 1).await, json!({"seed": 1}));
    for i in 0..10 {
        let key = format!("retry-{i}");
        let send = |server: &Server| {
            server
                .client
                .post(format!("{}/v1/jobs", server.base))
                .header("Idempotency-Key", key.clone())
                .json(&body)
                .send()
        };
        let (ra, rb) = tokio::join!(send(&a), send(&b));
        let (ra, rb) = (ra.unwrap(), rb.unwrap());
        assert_eq!((ra.status().as_u16(), rb.status().as_u16()), (202, 202));
        let (ja, jb): (Value, Value) = (ra.json().await.unwrap(), rb.json().await.unwrap());
        assert_eq!(ja["id"], jb["id"], "one job for key {key}");
    }
    assert_eq!(all_jobs(&a).await.len(), 10);
    let mut other = body.clone();
    other["crank_radius_m"] = json!(1.2);
    let r = b
        .client
        .post(format!("{}/v1/jobs", b.base))
        .header("Idempotency-Key", "retry-0")
        .json(&other)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 422, "the key is the database's, not one instance's");
}

pub(crate) async fn a_job_running_on_one_instance_is_cancelled_from_the_other_and_stops() {
    let db = TestDatabase::create("a_job_running_on_one_instance_is_cancelled");
    let a = instance(&db.url, "15s").await;
    let long = with_options(
        a.record(128, 2).await,
        json!({"preset": "paper", "population": 400, "max_iterations": 5000, "max_restarts": 0, "seed": 1}),
    );
    let id = a.submit(&long).await;
    a.wait(&id, |j| j["status"] == "running").await;
    let b = instance(&db.url, "15s").await;
    let r = b
        .client
        .post(format!("{}/v1/jobs/{id}/cancel", b.base))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    let cancelled_at = Instant::now();
    loop {
        let ready: Value = a.get("/readyz").await.json().await.unwrap();
        if ready["running"] == 0 {
            break;
        }
        assert!(
            cancelled_at.elapsed() < Duration::from_secs(10),
            "the job kept running on the other instance"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    println!(
        "stopped {:.0} ms after the cancel at the other instance",
        cancelled_at.elapsed().as_secs_f64() * 1e3
    );
    assert_eq!(a.job(&id).await["status"], "cancelled");
}

pub(crate) async fn a_database_lost_and_back_gets_503s_meanwhile_and_loses_no_accepted_job() {
    let db = TestDatabase::create("a_database_lost_and_back");
    let (proxy, url) = in_front_of(&db).await;
    let a = instance(&url, "3s").await;
    let record = a.record(128, 5).await;
    let first = a.submit(&with_options(record.clone(), json!({"seed": 1}))).await;
    a.wait_succeeded(&first).await;
    let medium = a
        .submit(&with_options(
            record.clone(),
            json!({"preset": "paper", "population": 200, "max_iterations": 2000, "max_restarts": 0, "seed": 2}),
        ))
        .await;
    a.wait(&medium, |j| j["status"] == "running").await;

    proxy.cut();
    let r = a
        .post_raw("/v1/jobs", &with_options(record.clone(), json!({"seed": 3})))
        .await;
    assert_eq!(r.status(), 503);
    assert!(r.headers().contains_key("retry-after"));
    let e: Value = r.json().await.unwrap();
    assert_eq!(e["error"]["code"], "store_unavailable", "{e}");
    assert_eq!(a.get(&format!("/v1/jobs/{first}")).await.status(), 503);
    assert_eq!(a.get("/readyz").await.status(), 503);

    proxy.restore();
    let back = Instant::now();
    while a.get(&format!("/v1/jobs/{first}")).await.status() != 200 {
        assert!(
            back.elapsed() < Duration::from_secs(30),
            "the service did not recover"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    assert_eq!(a.job(&first).await["status"], "succeeded");
    a.wait_succeeded(&medium).await;
    let after = a.submit(&with_options(record, json!({"seed": 4}))).await;
    a.wait_succeeded(&after).await;
    assert_eq!(
        all_jobs(&a).await.len(),
        3,
        "the refused submission stored nothing"
    );
}

pub(crate) fn a_database_that_cannot_be_reached_at_start_up_stops_it_with_a_message_naming_it() {
    let port = free_port();
    let stderr = start_fails(&args([
        "--database-url",
        &format!("postgres://postgres@127.0.0.1:{port}/jobs"),
    ]));
    assert!(
        stderr.contains("cannot start") && stderr.contains(&format!("127.0.0.1:{port}/jobs")),
        "{stderr}"
    );
}

pub(crate) async fn two_instances_on_one_database_make_each_callback_attempt_once() {
    use crate::common::receiver::{signed_attempt_numbers, Receiver};
    const SECRET: &str = "whsec-instances-0123456789";
    let db = TestDatabase::create("two_instances_on_one_database_make_each_callback_attempt_once");
    let receiver = Receiver::start(&[500, 500]).await;
    let with_callbacks = || async {
        start(&args([
            "--database-url",
            &db.url,
            "--workers",
            "1",
            "--callback-secret",
            SECRET,
            "--allow-private-callbacks",
        ]))
        .await
    };
    let (a, b) = (with_callbacks().await, with_callbacks().await);
    let record = a.record(64, 7).await;
    // Jobs submitted to both; both instances look for due deliveries four
    // times a second, so each attempt is there for either to take.
    let mut ids = Vec::new();
    for seed in 0..6u64 {
        let mut body = with_options(
            record.clone(),
            json!({"population": 10, "max_iterations": 10, "max_restarts": 0, "seed": seed}),
        );
        body["callback_url"] = json!(receiver.url("/hook"));
        ids.push(if seed % 2 == 0 { &a } else { &b }.submit(&body).await);
    }
    for id in &ids {
        let job = b.wait(id, |j| j["callback"]["state"] == "delivered").await;
        assert_eq!(job["callback"]["attempts"], 3, "{job}");
    }
    // Nothing more comes once every job is delivered.
    tokio::time::sleep(Duration::from_millis(600)).await;
    for id in &ids {
        let got = receiver.for_job(id);
        let numbers = signed_attempt_numbers(SECRET, &got);
        assert_eq!(numbers, [1, 2, 3], "job {id}: each attempt exactly once");
        assert_eq!(
            got.iter().map(|r| r.answered).collect::<Vec<_>>(),
            [500, 500, 200]
        );
        assert_eq!(a.job(id).await["callback"]["state"], "delivered");
    }
}
