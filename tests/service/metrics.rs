//! `GET /metrics` over HTTP: the Prometheus text format with the job
//! gauges of the app scraped, and the process-wide request and duration
//! metrics. The apps of this test binary share one recorder, so counters and
//! histograms are checked by their increase, never by their value.

use crate::common::*;
use bpu_ssp::config::ServiceConfig;
use bpu_ssp::http::auth::ApiKey;
use bpu_ssp::http::openapi::openapi_json;
use serde_json::{json, Value};

/// The value of the sample `name{labels}` exactly as written (labels in
/// the order the exporter writes them: alphabetical), if present.
fn sample(text: &str, series: &str) -> Option<f64> {
    text.lines().find_map(|line| {
        let (name, value) = line.rsplit_once(' ')?;
        (name == series).then(|| value.parse().expect("a number"))
    })
}

async fn scrape(app: &TestApp) -> String {
    let r = app.get("/metrics").await;
    assert_eq!(r.status(), 200);
    let ct = r.headers()["content-type"].to_str().unwrap().to_string();
    assert!(ct.starts_with("text/plain"), "{ct}");
    r.text().await.unwrap()
}

#[tokio::test]
async fn after_a_job_the_metrics_show_its_status_duration_requests_and_latency() {
    let app = spawn_app().await;
    let body = with_options(app.simulate(table1_simulation(128)).await, quick_options());
    let before = scrape(&app).await;
    let submits = r#"bpu_ssp_http_requests_total{method="POST",route="/v1/jobs",status="202"}"#;
    let polls = r#"bpu_ssp_http_requests_total{method="GET",route="/v1/jobs/{id}",status="200"}"#;
    let durations = r#"bpu_ssp_job_duration_seconds_count{outcome="succeeded"}"#;
    let latencies = r#"bpu_ssp_http_request_duration_seconds_count{method="GET",route="/v1/jobs/{id}"}"#;
    let count = |text: &str, series: &str| sample(text, series).unwrap_or(0.0);

    let id = app.submit_ok(&body).await;
    let job = app.wait_finished(&id).await;
    assert_eq!(job["status"], "succeeded", "{job}");
    let after = scrape(&app).await;

    // The gauges are this app's, read from its store at scrape time.
    assert!(after.contains("# TYPE bpu_ssp_jobs gauge"), "{after}");
    for (status, n) in [
        ("queued", 0.0),
        ("running", 0.0),
        ("succeeded", 1.0),
        ("failed", 0.0),
        ("cancelled", 0.0),
    ] {
        assert_eq!(
            sample(&after, &format!("bpu_ssp_jobs{{status=\"{status}\"}}")),
            Some(n),
            "{status}: {after}"
        );
    }
    assert_eq!(sample(&after, "bpu_ssp_queue_depth"), Some(0.0), "{after}");
    assert_eq!(sample(&after, "bpu_ssp_workers"), Some(2.0), "{after}");
    assert!(sample(&after, "bpu_ssp_queue_capacity").is_some(), "{after}");
    assert!(sample(&after, "bpu_ssp_jobs_running").is_some(), "{after}");

    // The job's duration is a histogram sample with buckets.
    assert!(
        after.contains("# TYPE bpu_ssp_job_duration_seconds histogram"),
        "{after}"
    );
    assert!(
        count(&after, durations) >= count(&before, durations) + 1.0,
        "{after}"
    );
    assert!(
        after.contains(r#"bpu_ssp_job_duration_seconds_bucket{outcome="succeeded",le="+Inf"}"#),
        "{after}"
    );
    // Requests are counted by the route's template, never the raw path.
    assert!(count(&after, submits) >= count(&before, submits) + 1.0, "{after}");
    assert!(count(&after, polls) >= count(&before, polls) + 1.0, "{after}");
    assert!(!after.contains(&id), "no raw path in a label: {after}");
    // And timed.
    assert!(
        after.contains("# TYPE bpu_ssp_http_request_duration_seconds histogram"),
        "{after}"
    );
    assert!(
        count(&after, latencies) >= count(&before, latencies) + 1.0,
        "{after}"
    );
    assert!(
        after.contains(
            r#"bpu_ssp_http_request_duration_seconds_bucket{method="GET",route="/v1/jobs/{id}",le="0.001"}"#
        ),
        "{after}"
    );
}

#[tokio::test]
async fn requests_to_no_route_are_counted_as_unmatched_with_their_status() {
    let app = spawn_app().await;
    let series = r#"bpu_ssp_http_requests_total{method="GET",route="unmatched",status="404"}"#;
    let before = sample(&scrape(&app).await, series).unwrap_or(0.0);
    assert_eq!(app.get("/no/such/route/probe").await.status(), 404);
    let after = scrape(&app).await;
    assert!(sample(&after, series).unwrap_or(0.0) >= before + 1.0, "{after}");
    // A path of letters: digits could turn up in any sample's value.
    assert!(!after.contains("no/such/route"), "{after}");

    // A known route with the wrong method keeps its template.
    let series = r#"bpu_ssp_http_requests_total{method="PUT",route="/v1/jobs",status="405"}"#;
    let before = sample(&after, series).unwrap_or(0.0);
    let r = app.client.put(app.url("/v1/jobs")).send().await.unwrap();
    assert_eq!(r.status(), 405);
    let after = scrape(&app).await;
    assert!(sample(&after, series).unwrap_or(0.0) >= before + 1.0, "{after}");
}

#[tokio::test]
async fn metrics_are_open_with_api_keys_configured_and_count_the_refused_requests() {
    let app = spawn_app_with(ServiceConfig {
        workers: 2,
        api_keys: vec![ApiKey::new("metrics-test-key-0123456789").unwrap()],
        ..ServiceConfig::default()
    })
    .await;
    let series = r#"bpu_ssp_http_requests_total{method="GET",route="/v1/jobs",status="401"}"#;
    let before = sample(&scrape(&app).await, series).unwrap_or(0.0);
    assert_eq!(app.get("/v1/jobs").await.status(), 401);
    let after = scrape(&app).await;
    assert!(sample(&after, series).unwrap_or(0.0) >= before + 1.0, "{after}");
    assert_eq!(
        sample(&after, r#"bpu_ssp_jobs{status="queued"}"#),
        Some(0.0),
        "{after}"
    );
}

#[test]
fn the_openapi_document_describes_the_metrics_endpoint_as_text() {
    let doc: Value = serde_json::from_str(&openapi_json()).unwrap();
    let op = &doc["paths"]["/metrics"]["get"];
    let description = op["description"].as_str().unwrap_or_default();
    for name in [
        "bpu_ssp_jobs",
        "bpu_ssp_queue_depth",
        "bpu_ssp_jobs_running",
        "bpu_ssp_job_duration_seconds",
        "bpu_ssp_http_requests_total",
        "bpu_ssp_http_request_duration_seconds",
        "bpu_ssp_store_up",
        "bpu_ssp_store_errors_total",
    ] {
        assert!(description.contains(name), "{name}: {description}");
    }
    let content = &op["responses"]["200"]["content"];
    assert!(content["text/plain; version=0.0.4"].is_object(), "{content}");
    assert_eq!(op["security"], json!([]), "open");
    assert_eq!(op["tags"], json!(["operations"]));
}
