//! Memory of a fleet-sized backlog: the real binary with one worker and
//! `--queue-capacity 10000`, one long job on the worker and 10,000 jobs of
//! 511 samples queued behind it, on the durable store. Prints the resident
//! memory of the service (now and at its peak), the submission rate, the
//! size of the database and of one job's stored input. Only 127.0.0.1;
//! bounded; the child is killed at the end.
//!
//! The record is a simulated cycle at the resolution of a SCADA export
//! (beam angle 0.001 deg, crank angle 0.01 deg, displacement 0.1 mm), as
//! field data come; `BACKLOG_PRECISION=full` sends the simulator's
//! full-precision floats instead.
//!
//! Run with `cargo bench --bench backlog`.

use std::process::{Child, Command, Stdio};

use bpu_ssp::jobs::model::JobInput;
use bpu_ssp::storage::record::encode_input;
use bpu_ssp_core::identify::Measurements;
use std::time::{Duration, Instant};

use serde_json::{json, Value};

const BIN: &str = env!("CARGO_BIN_EXE_bpu-ssp");
const JOBS: usize = 10_000;
const CLIENTS: usize = 8;

struct Killed(Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// VmRSS and VmHWM of a process (MiB).
fn memory(pid: u32) -> (f64, f64) {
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

/// `values` rounded to `decimals`, as an export with that many would give.
fn rounded(values: &Value, decimals: i32, wrap: Option<f64>) -> Value {
    let scale = 10f64.powi(decimals);
    let v: Vec<f64> = values
        .as_array()
        .expect("an array of samples")
        .iter()
        .map(|x| {
            let r = (x.as_f64().unwrap() * scale).round() / scale;
            // A crank reading of 359.996 reads 0.00 at 0.01 deg.
            wrap.map_or(r, |w| if r >= w { r - w } else { r })
        })
        .collect();
    json!(v)
}

fn samples(values: &Value) -> Vec<f64> {
    values
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// Bytes of the stored input of `record`, as the durable stores keep it.
fn stored_input_bytes(record: &Value) -> usize {
    let c = &record["cycle"];
    let measurements = Measurements::new(
        samples(&c["beam_angle_deg"]),
        samples(&c["crank_angle_deg"]),
        Some(samples(&c["displacement_m"])),
        None,
        record["crank_radius_m"].as_f64().unwrap(),
    )
    .expect("a valid record");
    encode_input(&JobInput::new(measurements)).len()
}

fn main() {
    let full = std::env::var("BACKLOG_PRECISION").is_ok_and(|p| p == "full");
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("a tokio runtime");
    runtime.block_on(async {
        let dir = tempfile::tempdir().expect("a temporary directory");
        let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        let child = Command::new(BIN)
            .args(["--bind", &format!("127.0.0.1:{port}"), "--workers", "1", "--queue-capacity", "10000"])
            .args(["--log-level", "warn", "--data-dir"])
            .arg(dir.path())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start bpu-ssp");
        let child = Killed(child);
        let pid = child.0.id();
        let base = format!("http://127.0.0.1:{port}");
        let client = reqwest::Client::builder().timeout(Duration::from_secs(60)).build().unwrap();
        let up = Instant::now();
        while client.get(format!("{base}/healthz")).send().await.is_err() {
            assert!(up.elapsed() < Duration::from_secs(30), "the service did not come up");
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        let (idle, _) = memory(pid);
        let mut record: Value = client
            .post(format!("{base}/v1/simulate"))
            .json(&json!({
                "ssp": {"crank_radius_m": 1.12, "link_length_m": 3.4, "base_length_m": 4.424,
                        "height_m": 3.47, "rear_arm_m": 2.745, "front_arm_m": 3.64},
                "samples": 511, "noise": {"beam_angle_deg": 0.05, "crank_angle_deg": 0.2, "displacement_m": 0.005}
            }))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        if !full {
            let c = &mut record["cycle"];
            c["beam_angle_deg"] = rounded(&c["beam_angle_deg"], 3, None);
            c["crank_angle_deg"] = rounded(&c["crank_angle_deg"], 2, Some(360.0));
            c["displacement_m"] = rounded(&c["displacement_m"], 4, None);
        }
        let input_bytes = stored_input_bytes(&record);
        let mut long = record.clone();
        long["options"] = json!({"preset": "paper", "population": 1000, "max_iterations": 3000, "max_restarts": 0});
        let r = client.post(format!("{base}/v1/jobs")).json(&long).send().await.unwrap();
        assert_eq!(r.status(), 202, "the long job");
        let started = Instant::now();
        let mut tasks = Vec::new();
        for c in 0..CLIENTS {
            let (client, url, mut body) = (client.clone(), format!("{base}/v1/jobs"), record.clone());
            tasks.push(tokio::spawn(async move {
                for i in (c..JOBS).step_by(CLIENTS) {
                    body["well_id"] = json!(format!("W-{i}"));
                    let r = client.post(&url).json(&body).send().await.expect("POST");
                    assert_eq!(r.status(), 202, "submission {i} refused");
                }
            }));
        }
        for t in tasks {
            t.await.expect("a client");
        }
        let submit = started.elapsed();
        let ready: Value = client.get(format!("{base}/readyz")).send().await.unwrap().json().await.unwrap();
        let (rss, peak) = memory(pid);
        let file = std::fs::metadata(dir.path().join("jobs.redb")).map_or(0, |m| m.len());
        let precision = if full {
            "full-precision floats"
        } else {
            "beam 0.001 deg, crank 0.01 deg, displacement 0.1 mm"
        };
        println!("backlog: {JOBS} jobs of 511 samples ({precision}) queued behind one running job, one worker, durable store");
        println!(
            "  submitted in {:.1} s ({:.0} submissions/s from {CLIENTS} clients); queue depth {}",
            submit.as_secs_f64(),
            JOBS as f64 / submit.as_secs_f64(),
            ready["queue_depth"]
        );
        println!("  resident memory: {idle:.1} MiB idle, {rss:.1} MiB with the backlog, {peak:.1} MiB at the peak");
        println!("  database file: {:.1} MiB", file as f64 / (1024.0 * 1024.0));
        println!(
            "  one job's stored input: {input_bytes} bytes for 511 samples of 3 channels ({:.2} bytes a value)",
            input_bytes as f64 / (511.0 * 3.0)
        );
        assert_eq!(ready["queue_depth"], JOBS, "every job waits in the queue");
        drop(child);
    });
}
