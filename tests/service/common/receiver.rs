//! A callback receiver on 127.0.0.1: it keeps every request it gets and
//! answers each job's first requests with the statuses it was given (then
//! 200), as an integrator's endpoint that fails for a while would. It stops
//! when dropped.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use axum::body::Bytes;
use axum::extract::State;
use axum::http::{HeaderMap, StatusCode, Uri};
use axum::response::{IntoResponse, Response};
use hmac::{Hmac, KeyInit, Mac};
use serde_json::Value;
use sha2::Sha256;

/// One request the receiver got.
#[derive(Debug, Clone)]
pub struct Received {
    /// Its path.
    pub path: String,
    /// Its headers.
    pub headers: HeaderMap,
    /// Its body, as sent.
    pub body: Bytes,
    /// The status the receiver answered.
    pub answered: u16,
    /// When it arrived.
    pub at: Instant,
}

impl Received {
    /// The body as JSON.
    pub fn json(&self) -> Value {
        serde_json::from_slice(&self.body).expect("a JSON body")
    }
}

#[derive(Default)]
struct Log {
    requests: Vec<Received>,
    per_job: HashMap<String, usize>,
}

#[derive(Clone)]
struct Shared {
    script: Arc<Vec<u16>>,
    log: Arc<Mutex<Log>>,
    redirect_to: Option<String>,
}

/// The receiver.
pub struct Receiver {
    /// Its address, `http://127.0.0.1:<port>`.
    pub base: String,
    /// Its port.
    pub port: u16,
    shared: Shared,
    task: tokio::task::JoinHandle<()>,
}

impl Drop for Receiver {
    fn drop(&mut self) {
        self.task.abort();
    }
}

async fn receive(State(shared): State<Shared>, uri: Uri, headers: HeaderMap, body: Bytes) -> Response {
    let job = serde_json::from_slice::<Value>(&body)
        .ok()
        .and_then(|v| v["id"].as_str().map(str::to_string))
        .unwrap_or_default();
    let mut log = shared.log.lock().unwrap();
    let n = log.per_job.entry(job).or_default();
    let status = shared.script.get(*n).copied().unwrap_or(200);
    *n += 1;
    log.requests.push(Received {
        path: uri.path().to_string(),
        headers,
        body,
        answered: status,
        at: Instant::now(),
    });
    let status = StatusCode::from_u16(status).unwrap();
    match (&shared.redirect_to, status.is_redirection()) {
        (Some(to), true) => (status, [("location", to.clone())]).into_response(),
        _ => status.into_response(),
    }
}

impl Receiver {
    /// A receiver that answers each job's first requests with `script`
    /// (e.g. `[500, 500]`), then 200.
    pub async fn start(script: &[u16]) -> Receiver {
        Self::start_with(script, None).await
    }

    /// The same, with a `Location` for its 3xx answers.
    pub async fn start_with(script: &[u16], redirect_to: Option<String>) -> Receiver {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
            .await
            .expect("bind 127.0.0.1:0");
        let port = listener.local_addr().unwrap().port();
        let shared = Shared {
            script: Arc::new(script.to_vec()),
            log: Arc::default(),
            redirect_to,
        };
        let app = axum::Router::new().fallback(receive).with_state(shared.clone());
        let task = tokio::spawn(async move {
            let _ = axum::serve(listener, app).await;
        });
        Receiver {
            base: format!("http://127.0.0.1:{port}"),
            port,
            shared,
            task,
        }
    }

    /// The URL of `path` on the receiver.
    pub fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    /// Every request so far, in the order they came.
    pub fn received(&self) -> Vec<Received> {
        self.shared.log.lock().unwrap().requests.clone()
    }

    /// The requests about job `id`.
    pub fn for_job(&self, id: &str) -> Vec<Received> {
        self.received()
            .into_iter()
            .filter(|r| r.json()["id"] == id)
            .collect()
    }

    /// Waits until `done` holds for the requests about job `id`, at most
    /// `timeout`.
    pub async fn wait_for(
        &self,
        id: &str,
        timeout: Duration,
        done: impl Fn(&[Received]) -> bool,
    ) -> Vec<Received> {
        let start = Instant::now();
        loop {
            let got = self.for_job(id);
            if done(&got) {
                return got;
            }
            assert!(
                start.elapsed() < timeout,
                "the receiver got {} requests about job {id} within {timeout:?}",
                got.len()
            );
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }
}

/// The attempt numbers (`callback.attempts`) of the deliveries `got`, in
/// the order received, each delivery's signature checked under `secret`
/// ([`verify_signature`]).
pub fn signed_attempt_numbers(secret: &str, got: &[Received]) -> Vec<u64> {
    got.iter()
        .map(|r| {
            verify_signature(secret, r);
            r.json()["callback"]["attempts"].as_u64().unwrap()
        })
        .collect()
}

/// Checks `Bpu-Ssp-Signature` as a receiver would (written here from the
/// README's recipe, not with the service's code): `t=<unix seconds>,v1=<hex
/// HMAC-SHA256 of "<t>." + body>` under `secret`, and `t` within 5 minutes
/// of now. Returns `t`.
pub fn verify_signature(secret: &str, request: &Received) -> i64 {
    let header = request
        .headers
        .get("bpu-ssp-signature")
        .expect("a Bpu-Ssp-Signature header")
        .to_str()
        .unwrap();
    let mut t = None;
    let mut v1 = None;
    for part in header.split(',') {
        match part.split_once('=') {
            Some(("t", value)) => t = Some(value.parse::<i64>().expect("t is a number")),
            Some(("v1", value)) => v1 = Some(value.to_string()),
            _ => panic!("unexpected part {part:?} in {header:?}"),
        }
    }
    let (t, v1) = (t.expect("t="), v1.expect("v1="));
    let mut mac = Hmac::<Sha256>::new_from_slice(secret.as_bytes()).unwrap();
    mac.update(format!("{t}.").as_bytes());
    mac.update(&request.body);
    let expected: String = mac
        .finalize()
        .into_bytes()
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    assert_eq!(v1, expected, "the signature verifies with the secret");
    let now = chrono::Utc::now().timestamp();
    assert!(
        (now - t).abs() < 300,
        "t = {t} is within 5 minutes of now ({now})"
    );
    t
}
