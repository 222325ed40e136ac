//! Durable jobs over HTTP: idempotent submission, jobs and results that
//! survive a restart on the same data directory, and the retention purge.
//! (The crash test with the real binary and SIGKILL is in `crash`.)

use std::time::Duration;

use crate::common::*;
use bpu_ssp::config::{ServiceConfig, Storage};
use serde_json::Value;

fn durable(dir: &std::path::Path) -> ServiceConfig {
    ServiceConfig {
        workers: 1,
        storage: Storage::Directory(dir.to_path_buf()),
        ..ServiceConfig::default()
    }
}

async fn post_with_key(app: &TestApp, key: &str, body: &Value) -> reqwest::Response {
    app.client
        .post(app.url("/v1/jobs"))
        .header("Idempotency-Key", key)
        .json(body)
        .send()
        .await
        .expect("POST")
}

#[tokio::test]
async fn a_retried_submission_with_the_same_idempotency_key_returns_the_same_job() {
    let app = spawn_app().await;
    let body = with_options(app.simulate(table1_simulation(64)).await, quick_options());
    let first = post_with_key(&app, "retry-1", &body).await;
    assert_eq!(first.status(), 202);
    assert!(first.headers().get("idempotent-replayed").is_none());
    let first: Value = first.json().await.unwrap();
    let again = post_with_key(&app, "retry-1", &body).await;
    assert_eq!(again.status(), 202);
    assert_eq!(again.headers()["idempotent-replayed"], "true");
    let location = again.headers()["location"].to_str().unwrap().to_string();
    let again: Value = again.json().await.unwrap();
    assert_eq!(again["id"], first["id"]);
    assert_eq!(location, format!("/v1/jobs/{}", first["id"].as_str().unwrap()));
    // A body without a seed draws one; the replay still returns the job
    // (and so the seed) of the first request.
    let mut unseeded = body.clone();
    unseeded["options"].as_object_mut().unwrap().remove("seed");
    let a: Value = post_with_key(&app, "retry-2", &unseeded)
        .await
        .json()
        .await
        .unwrap();
    let b: Value = post_with_key(&app, "retry-2", &unseeded)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(a["id"], b["id"]);
    assert_eq!(a["options"]["seed"], b["options"]["seed"]);
    // Only two jobs exist.
    let list: Value = app.get("/v1/jobs").await.json().await.unwrap();
    assert_eq!(list["jobs"].as_array().unwrap().len(), 2);
    app.wait_finished(first["id"].as_str().unwrap()).await;
}

#[tokio::test]
async fn the_same_idempotency_key_with_a_different_body_is_a_422() {
    let app = spawn_app().await;
    let body = with_options(app.simulate(table1_simulation(64)).await, quick_options());
    assert_eq!(post_with_key(&app, "k-42", &body).await.status(), 202);
    let mut other = body.clone();
    other["crank_radius_m"] = serde_json::json!(1.2);
    let r = post_with_key(&app, "k-42", &other).await;
    let e = assert_error(r, 422, "idempotency_key_reused", Some("Idempotency-Key")).await;
    assert!(error_message(&e).contains("different request"), "{e}");
}

#[tokio::test]
async fn an_empty_or_overlong_or_non_ascii_idempotency_key_is_a_400() {
    let app = spawn_app().await;
    let body = with_options(app.simulate(table1_simulation(64)).await, quick_options());
    for key in ["", &"k".repeat(256), "key with spaces"] {
        let r = post_with_key(&app, key, &body).await;
        assert_error(r, 400, "invalid_header", Some("Idempotency-Key")).await;
    }
    let list: Value = app.get("/v1/jobs").await.json().await.unwrap();
    assert!(list["jobs"].as_array().unwrap().is_empty(), "nothing was stored");
}

#[tokio::test]
async fn a_replay_is_answered_even_when_the_queue_is_full() {
    let dir = tempfile::tempdir().unwrap();
    let app = spawn_app_with(ServiceConfig {
        queue_capacity: 1,
        ..durable(dir.path())
    })
    .await;
    let long = with_options(app.simulate(table1_simulation(64)).await, long_options());
    let running = app.submit_ok(&long).await;
    app.wait_job(&running, JOB_TIMEOUT, |j| j["status"] == "running")
        .await;
    let r = post_with_key(&app, "long-1", &long).await;
    assert_eq!(r.status(), 202);
    let id: Value = r.json().await.unwrap();
    let id = id["id"].as_str().unwrap().to_string();
    // The one worker is busy and the queue is full: a new job is refused...
    let (status, _) = app.submit(&with_options(long.clone(), quick_options())).await;
    assert_eq!(status, 503);
    // ...but the retry of the accepted one gets its job.
    let r = post_with_key(&app, "long-1", &long).await;
    assert_eq!(r.status(), 202);
    let again: Value = r.json().await.unwrap();
    assert_eq!(again["id"], id.as_str());
    for id in [&id, &running] {
        assert_eq!(app.cancel(id).await.status(), 200);
    }
}

#[tokio::test]
async fn finished_jobs_and_their_keys_are_served_unchanged_after_a_restart() {
    let dir = tempfile::tempdir().unwrap();
    let (id, before, body) = {
        let app = spawn_app_with(durable(dir.path())).await;
        let body = with_options(app.simulate(table1_simulation(128)).await, quick_options());
        let r = post_with_key(&app, "restart-key", &body).await;
        let job: Value = r.json().await.unwrap();
        let id = job["id"].as_str().unwrap().to_string();
        let done = app.wait_finished(&id).await;
        assert_eq!(done["status"], "succeeded");
        app.stop().await;
        (id, done, body)
    };
    let app = spawn_app_with(durable(dir.path())).await;
    assert_eq!(app.job(&id).await, before, "the stored job is served as it was");
    let r = post_with_key(&app, "restart-key", &body).await;
    assert_eq!(r.headers()["idempotent-replayed"], "true");
    let replay: Value = r.json().await.unwrap();
    assert_eq!(replay, before);
}

#[tokio::test]
async fn finished_jobs_are_purged_after_the_retention_and_unfinished_ones_never() {
    let dir = tempfile::tempdir().unwrap();
    let app = spawn_app_with(ServiceConfig {
        retention: Duration::from_secs(1),
        ..durable(dir.path())
    })
    .await;
    let cycle = app.simulate(table1_simulation(64)).await;
    let quick = app.submit_ok(&with_options(cycle.clone(), quick_options())).await;
    assert_eq!(app.wait_finished(&quick).await["status"], "succeeded");
    // One worker: the long job runs, the second waits in the queue.
    let running = app.submit_ok(&with_options(cycle.clone(), long_options())).await;
    let queued = app.submit_ok(&with_options(cycle, long_options())).await;
    // The purge runs every second and deletes jobs finished over 1 s ago.
    let deadline = std::time::Instant::now() + Duration::from_secs(30);
    loop {
        let r = app.get(&format!("/v1/jobs/{quick}")).await;
        if r.status() == 404 {
            break;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "the finished job was never purged"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    tokio::time::sleep(Duration::from_millis(2500)).await;
    assert_eq!(app.job(&running).await["status"], "running");
    assert_eq!(app.job(&queued).await["status"], "queued");
    for id in [&queued, &running] {
        assert_eq!(app.cancel(id).await.status(), 200);
    }
}

#[tokio::test]
async fn a_graceful_stop_leaves_interrupted_and_queued_jobs_for_the_next_start() {
    let dir = tempfile::tempdir().unwrap();
    let app = spawn_app_with(durable(dir.path())).await;
    let cycle = app.simulate(table1_simulation(64)).await;
    let running = app
        .submit_ok(&with_options(cycle.clone(), medium_options()))
        .await;
    let queued = app.submit_ok(&with_options(cycle, quick_options())).await;
    app.wait_job(&running, JOB_TIMEOUT, |j| j["status"] == "running")
        .await;
    app.stop().await;
    {
        use bpu_ssp::jobs::store::JobStore;
        let store = bpu_ssp::storage::redb_store::RedbStore::open(dir.path()).unwrap();
        for id in [&running, &queued] {
            let job = store.get(id.parse().unwrap()).unwrap().unwrap();
            assert_eq!(job.status.as_str(), "queued", "on disk after the stop: {job:?}");
        }
    }

    let app = spawn_app_with(durable(dir.path())).await;
    for id in [&running, &queued] {
        let job = app.wait_finished(id).await;
        assert_eq!(job["status"], "succeeded", "{job}");
        assert!(job["error"].is_null());
    }
}
