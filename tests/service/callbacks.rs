//! Callbacks instead of polling, over HTTP with a receiver on 127.0.0.1:
//! the job's view POSTed on every end (succeeded, cancelled), signed with
//! the secret, retried after failed attempts with the backoff, refused
//! where it must be (no secret, a private address without the flag, a name
//! that resolves to one), part of the idempotency fingerprint. (The crash
//! test with the real binary is in `crash`, the two instances on
//! PostgreSQL in the `postgres` binary's `instances`.)

use std::time::Duration;

use bpu_ssp::callbacks::signature::CallbackSecret;
use bpu_ssp::config::ServiceConfig;
use serde_json::{json, Value};

use crate::common::receiver::{verify_signature, Receiver};
use crate::common::*;

const SECRET: &str = "whsec-test-0123456789abcdef";
/// Longest wait for a delivery: three attempts are 3 s apart by the
/// backoff, plus the job.
const DELIVERY_TIMEOUT: Duration = Duration::from_secs(60);

fn with_callbacks(allow_private: bool) -> ServiceConfig {
    ServiceConfig {
        workers: 1,
        callback_secret: Some(CallbackSecret::new(SECRET).unwrap()),
        allow_private_callbacks: allow_private,
        ..ServiceConfig::default()
    }
}

async fn quick_job(app: &TestApp, callback_url: &str) -> Value {
    let mut body = with_options(app.simulate(table1_simulation(64)).await, quick_options());
    body["callback_url"] = json!(callback_url);
    body
}

async fn wait_callback(app: &TestApp, id: &str, state: &str) -> Value {
    app.wait_job(id, DELIVERY_TIMEOUT, |j| j["callback"]["state"] == state)
        .await
}

/// The job without its callback, which differs between a delivery's body
/// (pending, at that attempt) and a later GET.
fn without_callback(mut job: Value) -> Value {
    job.as_object_mut().unwrap().remove("callback");
    job
}

#[tokio::test]
async fn a_receiver_that_fails_twice_gets_the_signed_job_view_on_the_third_attempt() {
    let receiver = Receiver::start(&[500, 500]).await;
    let app = spawn_app_with(with_callbacks(true)).await;
    let body = quick_job(&app, &receiver.url("/bpu-ssp/jobs")).await;
    let (status, accepted) = app.submit(&body).await;
    assert_eq!(status, 202, "{accepted}");
    assert_eq!(
        accepted["callback"],
        json!({"state": "pending", "attempts": 0, "last_error": null, "next_attempt_at": null})
    );
    let id = accepted["id"].as_str().unwrap();

    let job = wait_callback(&app, id, "delivered").await;
    assert_eq!(job["status"], "succeeded");
    assert_eq!(job["callback"]["attempts"], 3, "{job}");
    assert_eq!(job["callback"]["last_error"], Value::Null);
    assert_eq!(job["callback"]["next_attempt_at"], Value::Null);

    let got = receiver.for_job(id);
    assert_eq!(got.len(), 3, "one request per attempt");
    assert_eq!(
        got.iter().map(|r| r.answered).collect::<Vec<_>>(),
        [500, 500, 200]
    );
    for (n, request) in got.iter().enumerate() {
        assert_eq!(request.path, "/bpu-ssp/jobs");
        assert_eq!(request.headers["content-type"], "application/json");
        verify_signature(SECRET, request);
        let sent = request.json();
        assert_eq!(sent["callback"]["state"], "pending", "{sent}");
        assert_eq!(sent["callback"]["attempts"], n + 1, "the attempt counts itself");
    }
    assert_eq!(
        got[1].json()["callback"]["last_error"],
        "the receiver answered 500 Internal Server Error"
    );
    // The body is the job view, as GET /v1/jobs/{id} answers it.
    assert_eq!(without_callback(got[2].json()), without_callback(job.clone()));
    assert!(got[2].json()["result"]["ssp"].is_object());
    // The waits are the backoff's: 1 s, then 2 s.
    let gaps: Vec<f64> = got
        .windows(2)
        .map(|w| (w[1].at - w[0].at).as_secs_f64())
        .collect();
    assert!(gaps[0] >= 0.9 && gaps[1] >= 1.9, "{gaps:?}");
    assert!(gaps[0] < 10.0 && gaps[1] < 10.0, "{gaps:?}");
}

#[tokio::test]
async fn a_cancelled_job_is_called_back_too() {
    let receiver = Receiver::start(&[]).await;
    let app = spawn_app_with(with_callbacks(true)).await;
    let mut body = quick_job(&app, &receiver.url("/hook")).await;
    body["options"] = long_options();
    let id = app.submit_ok(&body).await;
    app.wait_job(&id, JOB_TIMEOUT, |j| j["status"] == "running").await;
    assert_eq!(app.cancel(&id).await.status(), 200);
    let job = wait_callback(&app, &id, "delivered").await;
    let got = receiver.for_job(&id);
    assert_eq!(got.len(), 1);
    verify_signature(SECRET, &got[0]);
    assert_eq!(got[0].json()["status"], "cancelled");
    assert_eq!(job["callback"]["attempts"], 1);
}

#[tokio::test]
async fn without_a_secret_a_callback_url_is_refused_with_a_422_naming_it() {
    let app = spawn_app().await;
    let body = quick_job(&app, "https://example.com/hook").await;
    let r = app.post("/v1/jobs", &body).await;
    let e = assert_error(r, 422, "invalid_field", Some("callback_url")).await;
    assert!(error_message(&e).contains("no --callback-secret"), "{e}");
}

#[tokio::test]
async fn loopback_private_and_link_local_addresses_are_refused_without_the_flag() {
    let app = spawn_app_with(with_callbacks(false)).await;
    let record = quick_job(&app, "https://example.com/hook").await;
    for url in [
        "http://127.0.0.1:9/hook",
        "http://10.0.0.1/hook",
        "http://169.254.169.254/latest/meta-data/",
        "http://[::1]:9/hook",
        "http://[fc00::1]/hook",
    ] {
        let mut body = record.clone();
        body["callback_url"] = json!(url);
        let r = app.post("/v1/jobs", &body).await;
        let e = assert_error(r, 422, "invalid_field", Some("callback_url")).await;
        assert!(
            error_message(&e).contains("--allow-private-callbacks"),
            "{url}: {e}"
        );
    }
    for (url, rule) in [
        ("ftp://example.com/hook", "http or https"),
        ("hook", "absolute http or https URL"),
    ] {
        let mut body = record.clone();
        body["callback_url"] = json!(url);
        let r = app.post("/v1/jobs", &body).await;
        let e = assert_error(r, 422, "invalid_field", Some("callback_url")).await;
        assert!(error_message(&e).contains(rule), "{url}: {e}");
    }
    let mut long = record.clone();
    long["callback_url"] = json!(format!("https://example.com/{}", "a".repeat(2048)));
    let r = app.post("/v1/jobs", &long).await;
    assert_error(r, 422, "invalid_field", Some("callback_url")).await;
    assert_eq!(app.readiness().await["queue_depth"], 0, "nothing was stored");
}

#[tokio::test]
async fn a_host_that_resolves_to_a_private_address_is_a_failed_attempt_that_says_so() {
    let receiver = Receiver::start(&[]).await;
    let app = spawn_app_with(with_callbacks(false)).await;
    // Not an address, so accepted; localhost resolves to loopback (from
    // the hosts file), which the attempt refuses before connecting.
    let body = quick_job(&app, &format!("http://localhost:{}/hook", receiver.port)).await;
    let id = app.submit_ok(&body).await;
    let job = app
        .wait_job(&id, DELIVERY_TIMEOUT, |j| j["callback"]["last_error"].is_string())
        .await;
    let error = job["callback"]["last_error"].as_str().unwrap();
    assert!(
        error.starts_with("localhost resolves to ") && error.contains("loopback"),
        "{error}"
    );
    assert!(error.contains("--allow-private-callbacks"), "{error}");
    assert_eq!(job["callback"]["state"], "pending", "it is retried");
    assert!(job["callback"]["next_attempt_at"].is_string(), "{job}");
    assert!(receiver.received().is_empty(), "nothing was sent");
}

#[tokio::test]
async fn a_redirect_is_not_followed_but_a_failed_attempt() {
    let receiver = Receiver::start(&[]).await;
    // The redirect points back at the receiver, so that following it
    // would show there (and go nowhere else).
    let redirecting = Receiver::start_with(&[307], Some(receiver.url("/elsewhere"))).await;
    let app = spawn_app_with(with_callbacks(true)).await;
    let id = app
        .submit_ok(&quick_job(&app, &redirecting.url("/hook")).await)
        .await;
    let job = wait_callback(&app, &id, "delivered").await;
    assert_eq!(job["callback"]["attempts"], 2, "{job}");
    assert_eq!(
        redirecting
            .for_job(&id)
            .iter()
            .map(|r| r.answered)
            .collect::<Vec<_>>(),
        [307, 200]
    );
    assert!(receiver.received().is_empty(), "the redirect was not followed");
}

#[tokio::test]
async fn the_callback_url_is_part_of_the_request_an_idempotency_key_names() {
    let receiver = Receiver::start(&[]).await;
    let app = spawn_app_with(with_callbacks(true)).await;
    let body = quick_job(&app, &receiver.url("/a")).await;
    let send = |body: Value| {
        app.client
            .post(app.url("/v1/jobs"))
            .header("Idempotency-Key", "callback-key-1")
            .json(&body)
            .send()
    };
    let first: Value = send(body.clone()).await.unwrap().json().await.unwrap();
    let again = send(body.clone()).await.unwrap();
    assert_eq!(again.headers()["idempotent-replayed"], "true");
    assert_eq!(again.json::<Value>().await.unwrap()["id"], first["id"]);
    let mut elsewhere = body.clone();
    elsewhere["callback_url"] = json!(receiver.url("/b"));
    let r = send(elsewhere).await.unwrap();
    assert_error(r, 422, "idempotency_key_reused", Some("Idempotency-Key")).await;
    let id = first["id"].as_str().unwrap();
    wait_callback(&app, id, "delivered").await;
    assert_eq!(receiver.for_job(id).len(), 1, "one job, one delivery");
}

#[tokio::test]
async fn a_csv_record_takes_its_callback_url_from_the_query() {
    let receiver = Receiver::start(&[]).await;
    let app = spawn_app_with(with_callbacks(true)).await;
    let record = app.simulate(table1_simulation(64)).await;
    let cycle = &record["cycle"];
    let mut csv = String::from("beam_angle_deg,crank_angle_deg\n");
    for (b, c) in cycle["beam_angle_deg"]
        .as_array()
        .unwrap()
        .iter()
        .zip(cycle["crank_angle_deg"].as_array().unwrap())
    {
        csv.push_str(&format!("{b},{c}\n"));
    }
    let hook = receiver.url("/csv-hook");
    let query = serde_urlencoded::to_string([
        ("crank_radius_m", "1.12"),
        ("population", "10"),
        ("max_iterations", "10"),
        ("max_restarts", "0"),
        ("callback_url", hook.as_str()),
    ])
    .unwrap();
    let id = app.submit_csv_ok(&format!("/v1/jobs?{query}"), csv).await;
    wait_callback(&app, &id, "delivered").await;
    let got = receiver.for_job(&id);
    assert_eq!((got.len(), got[0].path.as_str()), (1, "/csv-hook"));
}

#[tokio::test]
async fn an_https_callback_url_is_spoken_to_in_tls() {
    // A plain HTTP receiver on 127.0.0.1 cannot answer a TLS handshake, so
    // the attempt fails at connecting and no request reaches it. (No local
    // certificate is trusted by the built-in public roots, so a delivery
    // over https is not made end to end here.)
    let receiver = Receiver::start(&[]).await;
    let app = spawn_app_with(with_callbacks(true)).await;
    let url = format!("https://127.0.0.1:{}/hook", receiver.port);
    let id = app.submit_ok(&quick_job(&app, &url).await).await;
    let job = app
        .wait_job(&id, DELIVERY_TIMEOUT, |j| j["callback"]["last_error"].is_string())
        .await;
    let error = job["callback"]["last_error"].as_str().unwrap();
    assert!(error.contains("Connect"), "{error}");
    assert!(!error.contains("scheme"), "https is supported: {error}");
    assert!(receiver.received().is_empty());
}
