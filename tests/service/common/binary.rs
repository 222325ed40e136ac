//! The real `bpu-ssp` binary as a child process on 127.0.0.1, killed (with
//! SIGKILL) when dropped. Every wait is bounded.

use std::ffi::OsString;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::{json, Value};

/// The binary under test.
pub const BIN: &str = env!("CARGO_BIN_EXE_bpu-ssp");
/// Longest wait for a job.
pub const WAIT: Duration = Duration::from_secs(180);

/// A running instance.
pub struct Server {
    child: Child,
    /// e.g. `http://127.0.0.1:40123`.
    pub base: String,
    /// A client for it.
    pub client: reqwest::Client,
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A port no one listens on now.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .expect("bind 127.0.0.1:0")
        .local_addr()
        .unwrap()
        .port()
}

/// Starts an instance with `args` (besides `--bind`) and waits until it
/// answers.
pub async fn start(args: &[OsString]) -> Server {
    let port = free_port();
    let child = Command::new(BIN)
        .args(["--bind", &format!("127.0.0.1:{port}"), "--log-level", "warn"])
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start bpu-ssp");
    let server = Server {
        child,
        base: format!("http://127.0.0.1:{port}"),
        client: reqwest::Client::builder()
            .timeout(Duration::from_secs(30))
            .build()
            .unwrap(),
    };
    let start = Instant::now();
    loop {
        if let Ok(r) = server.client.get(format!("{}/healthz", server.base)).send().await {
            if r.status() == 200 {
                return server;
            }
        }
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "bpu-ssp did not come up"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

/// The arguments as OS strings.
pub fn args<I: IntoIterator<Item = S>, S: Into<OsString>>(items: I) -> Vec<OsString> {
    items.into_iter().map(Into::into).collect()
}

/// Starts the binary with `args` and expects it to refuse to start: returns
/// what it printed on stderr.
pub fn start_fails(extra: &[OsString]) -> String {
    let mut child = Command::new(BIN)
        .args(["--bind", &format!("127.0.0.1:{}", free_port())])
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start bpu-ssp");
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if start.elapsed() > Duration::from_secs(30) {
            let _ = child.kill();
            panic!("bpu-ssp started where it should not");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(!status.success());
    let mut stderr = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut stderr).unwrap();
    stderr
}

impl Server {
    /// The child's process id (the soak bench reads its memory in /proc).
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// POSTs `body` and expects a success; returns the JSON.
    pub async fn post(&self, path: &str, body: &Value) -> Value {
        let r = self
            .client
            .post(format!("{}{path}", self.base))
            .json(body)
            .send()
            .await
            .unwrap();
        assert!(r.status().is_success(), "POST {path}: {}", r.status());
        r.json().await.unwrap()
    }

    /// POSTs `body` and returns the raw answer.
    pub async fn post_raw(&self, path: &str, body: &Value) -> reqwest::Response {
        self.client
            .post(format!("{}{path}", self.base))
            .json(body)
            .send()
            .await
            .unwrap()
    }

    /// GETs `path`.
    pub async fn get(&self, path: &str) -> reqwest::Response {
        self.client
            .get(format!("{}{path}", self.base))
            .send()
            .await
            .unwrap()
    }

    /// Submits a job; returns its id.
    pub async fn submit(&self, body: &Value) -> String {
        self.post("/v1/jobs", body).await["id"]
            .as_str()
            .unwrap()
            .to_string()
    }

    /// A job.
    pub async fn job(&self, id: &str) -> Value {
        let r = self.get(&format!("/v1/jobs/{id}")).await;
        assert_eq!(r.status(), 200, "GET job {id}");
        r.json().await.unwrap()
    }

    /// Polls a job until `done` holds for it.
    pub async fn wait(&self, id: &str, done: impl Fn(&Value) -> bool) -> Value {
        let start = Instant::now();
        loop {
            let job = self.job(id).await;
            if done(&job) {
                return job;
            }
            assert!(start.elapsed() < WAIT, "job {id} stuck: {job}");
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    /// Polls a job until it has finished, and expects it to have succeeded.
    pub async fn wait_succeeded(&self, id: &str) -> Value {
        let job = self
            .wait(id, |j| {
                !matches!(j["status"].as_str(), Some("queued" | "running"))
            })
            .await;
        assert_eq!(job["status"], "succeeded", "{job}");
        job
    }

    /// A simulated record of the Table 1 unit with realistic noise.
    pub async fn record(&self, samples: usize, seed: u64) -> Value {
        self.post(
            "/v1/simulate",
            &json!({
                "ssp": {"crank_radius_m": 1.12, "link_length_m": 3.4, "base_length_m": 4.424,
                        "height_m": 3.47, "rear_arm_m": 2.745, "front_arm_m": 3.64},
                "samples": samples,
                "noise": {"beam_angle_deg": 0.05, "crank_angle_deg": 0.2, "displacement_m": 0.005},
                "seed": seed
            }),
        )
        .await
    }
}

/// The deterministic part of a job: its options and its result but the
/// wall-clock time.
pub fn computed(job: &Value) -> Value {
    let mut r = job["result"].clone();
    r.as_object_mut().expect("a result").remove("elapsed_ms");
    json!({ "options": job["options"], "result": r })
}

/// VmRSS and VmHWM of a process (MiB).
pub fn memory(pid: u32) -> (f64, f64) {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).expect("a Linux /proc");
    let kib = |key: &str| {
        status
            .lines()
            .find(|l| l.starts_with(key))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|v| v.parse::<f64>().ok())
            .unwrap_or(f64::NAN)
    };
    (kib("VmRSS:") / 1024.0, kib("VmHWM:") / 1024.0)
}
