//! Test harness: the real service on 127.0.0.1 with an OS-chosen port, and
//! a real HTTP client. Every wait is bounded.

#![allow(dead_code)]

pub mod binary;
pub mod load;
pub mod pg;
pub mod proxy;
pub mod receiver;

use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use bpu_ssp::config::{ServiceConfig, Storage};
use bpu_ssp::http::AppState;
use bpu_ssp::jobs::store::JobStore;
use bpu_ssp::server;
use serde_json::{json, Value};
use tokio::net::TcpListener;
use tokio::sync::oneshot;

/// A running service.
pub struct TestApp {
    /// e.g. `http://127.0.0.1:40123`.
    pub base_url: String,
    /// A client for it.
    pub client: reqwest::Client,
    state: AppState,
    stop: Option<oneshot::Sender<()>>,
    /// The temporary data directory, if the app has one.
    pub data_dir: Option<tempfile::TempDir>,
    /// The server task.
    pub handle: tokio::task::JoinHandle<std::io::Result<()>>,
}

/// The service with two workers, the default queue, and its jobs in the
/// embedded database in a fresh temporary data directory (removed when the
/// app is dropped), as in production.
pub async fn spawn_app() -> TestApp {
    let data = tempfile::tempdir().expect("a temporary data directory");
    let mut app = spawn_app_with(ServiceConfig {
        workers: 2,
        storage: Storage::Directory(data.path().to_path_buf()),
        ..ServiceConfig::default()
    })
    .await;
    app.data_dir = Some(data);
    app
}

/// The service with `config`. A config whose store is the default data
/// directory (as `..ServiceConfig::default()` gives) gets a fresh
/// temporary directory instead, removed when the app is dropped, so that
/// tests never share or leave a `./data`.
pub async fn spawn_app_with(mut config: ServiceConfig) -> TestApp {
    let mut temp = None;
    if config.storage == ServiceConfig::default().storage {
        let dir = tempfile::tempdir().expect("a temporary data directory");
        config.storage = Storage::Directory(dir.path().to_path_buf());
        temp = Some(dir);
    }
    let store = server::open_store_async(&config).await.expect("the store opens");
    let mut app = spawn_app_on(config, store).await;
    app.data_dir = temp;
    app
}

/// The service with `config` on `store`.
pub async fn spawn_app_on(config: ServiceConfig, store: Arc<dyn JobStore>) -> TestApp {
    let listener = TcpListener::bind("127.0.0.1:0").await.expect("bind 127.0.0.1:0");
    let base_url = format!("http://{}", listener.local_addr().unwrap());
    let state = {
        let config = config.clone();
        tokio::task::spawn_blocking(move || server::start(&config, store))
            .await
            .unwrap()
            .expect("service state")
    };
    let (stop, stopped) = oneshot::channel::<()>();
    let handle = tokio::spawn(server::serve(listener, state.clone(), (&config).into(), async {
        let _ = stopped.await;
    }));
    let client = reqwest::Client::builder()
        .timeout(Duration::from_secs(60))
        .build()
        .unwrap();
    TestApp {
        base_url,
        client,
        state,
        stop: Some(stop),
        data_dir: None,
        handle,
    }
}

impl Drop for TestApp {
    fn drop(&mut self) {
        // Stop long jobs of a test that failed half-way, so that they do not
        // slow down the other tests.
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
        self.state.runner().begin_shutdown();
    }
}

/// Longest wait for a job to reach a status.
pub const JOB_TIMEOUT: Duration = Duration::from_secs(180);

impl TestApp {
    /// Stops the server and waits until it has let go of everything (the
    /// data directory's database included), so that another app can open
    /// the same directory.
    pub async fn stop(mut self) {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
        let handle = std::mem::replace(&mut self.handle, tokio::spawn(async { Ok(()) }));
        tokio::time::timeout(Duration::from_secs(30), handle)
            .await
            .expect("the server stops within 30 s")
            .expect("the server task")
            .expect("the server");
    }

    /// From now on, every request of `client` (and so of the helpers)
    /// carries `Authorization: Bearer <key>`.
    pub fn use_api_key(&mut self, key: &str) {
        let mut headers = reqwest::header::HeaderMap::new();
        let value = reqwest::header::HeaderValue::from_str(&format!("Bearer {key}")).expect("a header value");
        headers.insert(reqwest::header::AUTHORIZATION, value);
        self.client = reqwest::Client::builder()
            .timeout(Duration::from_secs(60))
            .default_headers(headers)
            .build()
            .unwrap();
    }

    /// Absolute URL of `path`.
    pub fn url(&self, path: &str) -> String {
        format!("{}{}", self.base_url, path)
    }

    /// POSTs `body` as JSON.
    pub async fn post(&self, path: &str, body: &Value) -> reqwest::Response {
        self.client
            .post(self.url(path))
            .json(body)
            .send()
            .await
            .expect("POST")
    }

    /// POSTs raw bytes with a content type.
    pub async fn post_raw(&self, path: &str, content_type: Option<&str>, body: Vec<u8>) -> reqwest::Response {
        let mut req = self.client.post(self.url(path)).body(body);
        if let Some(ct) = content_type {
            req = req.header("content-type", ct);
        }
        req.send().await.expect("POST")
    }

    /// GETs `path`.
    pub async fn get(&self, path: &str) -> reqwest::Response {
        self.client.get(self.url(path)).send().await.expect("GET")
    }

    /// DELETEs `path`.
    pub async fn delete(&self, path: &str) -> reqwest::Response {
        self.client.delete(self.url(path)).send().await.expect("DELETE")
    }

    /// Cancels a job: `POST /v1/jobs/{id}/cancel`.
    pub async fn cancel(&self, id: &str) -> reqwest::Response {
        self.client
            .post(self.url(&format!("/v1/jobs/{id}/cancel")))
            .send()
            .await
            .expect("POST cancel")
    }

    /// The state the app serves (its runner and store).
    pub fn state(&self) -> &AppState {
        &self.state
    }

    /// GETs a job as JSON.
    pub async fn job(&self, id: &str) -> Value {
        let r = self.get(&format!("/v1/jobs/{id}")).await;
        assert_eq!(r.status(), 200, "GET job {id}");
        r.json().await.unwrap()
    }

    /// Polls a job until `done` holds for it, at most `timeout`.
    pub async fn wait_job(&self, id: &str, timeout: Duration, done: impl Fn(&Value) -> bool) -> Value {
        let start = Instant::now();
        loop {
            let job = self.job(id).await;
            if done(&job) {
                return job;
            }
            assert!(
                start.elapsed() < timeout,
                "job {id} did not reach the expected state within {timeout:?}: {job}"
            );
            tokio::time::sleep(Duration::from_millis(25)).await;
        }
    }

    /// Polls a job until it has finished.
    pub async fn wait_finished(&self, id: &str) -> Value {
        self.wait_job(id, JOB_TIMEOUT, |j| {
            matches!(j["status"].as_str(), Some("succeeded" | "failed" | "cancelled"))
        })
        .await
    }

    /// `GET /readyz` as JSON.
    pub async fn readiness(&self) -> Value {
        self.get("/readyz").await.json().await.unwrap()
    }

    /// A simulated job body from `POST /v1/simulate`.
    pub async fn simulate(&self, body: Value) -> Value {
        let r = self.post("/v1/simulate", &body).await;
        assert_eq!(r.status(), 200, "simulate");
        r.json().await.unwrap()
    }

    /// Submits a job body; returns the answer's status and JSON.
    pub async fn submit(&self, body: &Value) -> (u16, Value) {
        let r = self.post("/v1/jobs", body).await;
        let status = r.status().as_u16();
        (status, r.json().await.unwrap())
    }

    /// Submits a job that must be accepted; returns its id.
    pub async fn submit_ok(&self, body: &Value) -> String {
        let (status, job) = self.submit(body).await;
        assert_eq!(status, 202, "submit: {job}");
        job["id"].as_str().unwrap().to_string()
    }

    /// Submits a CSV body to `path_and_query` (`/v1/jobs?...`) that must be
    /// accepted; returns the job's id.
    pub async fn submit_csv_ok(&self, path_and_query: &str, csv: String) -> String {
        let r = self
            .post_raw(path_and_query, Some("text/csv"), csv.into_bytes())
            .await;
        let status = r.status();
        let job: Value = r.json().await.unwrap();
        assert_eq!(status, 202, "submit: {job}");
        job["id"].as_str().unwrap().to_string()
    }
}

/// The paper's Table 1 unit (m).
pub fn table1() -> Value {
    json!({
        "crank_radius_m": 1.12, "link_length_m": 3.4, "base_length_m": 4.424,
        "height_m": 3.47, "rear_arm_m": 2.745, "front_arm_m": 3.64
    })
}

/// A simulate body for the Table 1 unit with `samples` samples, no noise.
pub fn table1_simulation(samples: usize) -> Value {
    json!({ "ssp": table1(), "samples": samples })
}

/// A job body with `options` set.
pub fn with_options(mut body: Value, options: Value) -> Value {
    body["options"] = options;
    body
}

/// Options for a long job: about a minute of work, stopped by the test.
pub fn long_options() -> Value {
    json!({ "preset": "paper", "population": 1000, "max_iterations": 3000, "max_restarts": 0, "seed": 1 })
}

/// Options for a job of a second or two (the paper preset, which has no
/// stagnation stop).
pub fn medium_options() -> Value {
    json!({ "preset": "paper", "population": 200, "max_iterations": 2000, "max_restarts": 0, "seed": 4 })
}

/// Options for a quick job.
pub fn quick_options() -> Value {
    json!({ "population": 10, "max_iterations": 10, "max_restarts": 0, "seed": 1 })
}

/// Asserts an error answer: status, code and (if given) field.
/// The message of an error body (every error body has one).
pub fn error_message(body: &Value) -> &str {
    body["error"]["message"]
        .as_str()
        .expect("an error body has a message")
}

pub async fn assert_error(r: reqwest::Response, status: u16, code: &str, field: Option<&str>) -> Value {
    let got = r.status().as_u16();
    let ct = r
        .headers()
        .get("content-type")
        .map(|v| v.to_str().unwrap().to_string())
        .unwrap_or_default();
    let text = r.text().await.unwrap();
    assert_eq!(got, status, "status; body {text}");
    assert!(
        ct.starts_with("application/json"),
        "content type {ct:?}; body {text}"
    );
    let body: Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{e}: {text}"));
    assert_eq!(body["error"]["code"], code, "code; body {text}");
    assert!(
        body["error"]["message"].as_str().is_some_and(|m| !m.is_empty()),
        "{text}"
    );
    match field {
        Some(f) => assert_eq!(body["error"]["field"], f, "field; body {text}"),
        None => assert!(
            body["error"].get("field").is_none(),
            "no field expected; body {text}"
        ),
    }
    body
}

/// A client of `app` that sends `key` (a tenant's, or an admin's).
pub struct As {
    pub base: String,
    pub http: reqwest::Client,
}

impl As {
    pub fn new(app: &TestApp, key: &str) -> Self {
        let mut headers = reqwest::header::HeaderMap::new();
        headers.insert(
            reqwest::header::AUTHORIZATION,
            format!("Bearer {key}").parse().unwrap(),
        );
        As {
            base: app.base_url.clone(),
            http: reqwest::Client::builder()
                .default_headers(headers)
                .build()
                .unwrap(),
        }
    }

    pub async fn send(&self, method: reqwest::Method, path: &str) -> reqwest::Response {
        self.http
            .request(method, format!("{}{path}", self.base))
            .send()
            .await
            .unwrap()
    }

    pub async fn get(&self, path: &str) -> reqwest::Response {
        self.send(reqwest::Method::GET, path).await
    }

    /// Submits `body`, with an Idempotency-Key if given, which must be
    /// accepted: the status, the job's id and whether it was replayed.
    pub async fn submit(&self, body: &Value, key: Option<&str>) -> (u16, String, bool) {
        let mut request = self.http.post(format!("{}/v1/jobs", self.base)).json(body);
        if let Some(key) = key {
            request = request.header("Idempotency-Key", key);
        }
        let r = request.send().await.unwrap();
        let status = r.status().as_u16();
        let replayed = r.headers().contains_key("idempotent-replayed");
        let job: Value = r.json().await.unwrap();
        assert_eq!(status, 202, "{job}");
        (status, job["id"].as_str().unwrap().to_string(), replayed)
    }

    /// Submits `body`, which must be accepted; the job's id.
    pub async fn submit_ok(&self, body: &Value) -> String {
        self.submit(body, None).await.1
    }
}

/// The store an earlier build left, under `tests/fixtures` (made as its
/// README says).
pub fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}
