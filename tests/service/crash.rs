//! Crash recovery with the real binary: jobs accepted before a SIGKILL run
//! again after a restart on the same data directory and give exactly what an
//! uninterrupted run with the same seed gives; results stored before the
//! crash are served unchanged; a corrupt data directory stops the start-up.
//! Only 127.0.0.1; every wait is bounded; child processes are killed on drop.

use std::ffi::OsString;
use std::path::Path;

use serde_json::{json, Value};

use crate::common::binary::{computed, start_fails, Server};

async fn start(data_dir: &Path) -> Server {
    let mut args: Vec<OsString> = ["--workers", "1", "--data-dir"].iter().map(Into::into).collect();
    args.push(data_dir.into());
    crate::common::binary::start(&args).await
}

fn with_options(mut body: Value, options: Value) -> Value {
    body["options"] = options;
    body
}

#[tokio::test]
async fn jobs_interrupted_by_sigkill_finish_after_a_restart_with_the_uninterrupted_result() {
    let dir = tempfile::tempdir().unwrap();
    let server = start(dir.path()).await;
    let cycle = server
        .post(
            "/v1/simulate",
            &json!({
                "ssp": {"crank_radius_m": 1.12, "link_length_m": 3.4, "base_length_m": 4.424,
                        "height_m": 3.47, "rear_arm_m": 2.745, "front_arm_m": 3.64},
                "samples": 256,
                "noise": {"beam_angle_deg": 0.05, "crank_angle_deg": 0.2, "displacement_m": 0.005},
                "seed": 9
            }),
        )
        .await;
    let quick = with_options(
        cycle.clone(),
        json!({"population": 30, "max_iterations": 30, "seed": 5}),
    );
    let long = |seed: u64| {
        with_options(
            cycle.clone(),
            json!({"preset": "paper", "population": 100, "max_iterations": 300, "max_restarts": 0, "seed": seed}),
        )
    };
    let done_id = server.post("/v1/jobs", &quick).await["id"]
        .as_str()
        .unwrap()
        .to_string();
    let done_before = server.wait_succeeded(&done_id).await;

    let bodies = [long(11), long(12), quick.clone()];
    let mut ids = Vec::new();
    for b in &bodies {
        ids.push(
            server.post("/v1/jobs", b).await["id"]
                .as_str()
                .unwrap()
                .to_string(),
        );
    }
    // Kill while the first long job is mid-run (one worker: the others wait).
    let mid_run = server
        .wait(&ids[0], |j| {
            j["progress"]["iteration"].as_u64().is_some_and(|i| i >= 5)
        })
        .await;
    assert_eq!(mid_run["status"], "running");
    drop(server); // SIGKILL

    let server = start(dir.path()).await;
    assert_eq!(
        server.job(&done_id).await,
        done_before,
        "a stored result is served unchanged"
    );
    let mut recovered = Vec::new();
    for id in &ids {
        recovered.push(server.wait_succeeded(id).await);
    }
    drop(server);

    let fresh = tempfile::tempdir().unwrap();
    let reference = start(fresh.path()).await;
    for (body, after_crash) in bodies.iter().zip(&recovered) {
        let id = reference.post("/v1/jobs", body).await["id"]
            .as_str()
            .unwrap()
            .to_string();
        let uninterrupted = reference.wait_succeeded(&id).await;
        assert_eq!(computed(after_crash), computed(&uninterrupted));
    }
}

fn start_fails_on(data_dir: &Path) -> String {
    start_fails(&[OsString::from("--data-dir"), data_dir.into()])
}

#[test]
fn a_corrupt_database_file_stops_the_start_up_with_a_message_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("jobs.redb"), vec![0xA5u8; 8192]).unwrap();
    let stderr = start_fails_on(dir.path());
    assert!(
        stderr.contains("cannot start") && stderr.contains("jobs.redb"),
        "{stderr}"
    );
}

#[test]
fn a_data_directory_that_is_a_file_stops_the_start_up() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("data");
    std::fs::write(&file, b"not a directory").unwrap();
    let stderr = start_fails_on(&file);
    assert!(stderr.contains("not a directory"), "{stderr}");
}

#[tokio::test]
async fn a_callback_interrupted_by_sigkill_between_attempts_is_delivered_after_a_restart() {
    use crate::common::receiver::{signed_attempt_numbers, Receiver};
    const SECRET: &str = "whsec-crash-0123456789abcdef";
    let receiver = Receiver::start(&[500, 500]).await;
    let dir = tempfile::tempdir().unwrap();
    let args = || {
        let mut args: Vec<OsString> = [
            "--workers",
            "1",
            "--callback-secret",
            SECRET,
            "--allow-private-callbacks",
        ]
        .iter()
        .map(Into::into)
        .collect();
        args.extend([OsString::from("--data-dir"), dir.path().into()]);
        args
    };
    let server = crate::common::binary::start(&args()).await;
    let mut body = with_options(
        server.record(128, 3).await,
        json!({"population": 10, "max_iterations": 10, "max_restarts": 0, "seed": 1}),
    );
    body["callback_url"] = json!(receiver.url("/hook"));
    let id = server.submit(&body).await;
    // The first attempt failed and its outcome is on disk; the next one
    // waits a second.
    server
        .wait(&id, |j| {
            j["callback"]["attempts"] == 1 && j["callback"]["last_error"].is_string()
        })
        .await;
    drop(server); // SIGKILL
    let before_restart = receiver.for_job(&id).len();
    assert!(before_restart >= 1);

    let server = crate::common::binary::start(&args()).await;
    let job = server.wait(&id, |j| j["callback"]["state"] == "delivered").await;
    let got = receiver.for_job(&id);
    assert!(got.len() > before_restart, "attempts were made after the restart");
    assert_eq!(got.last().unwrap().answered, 200, "the last one was accepted");
    let numbers = signed_attempt_numbers(SECRET, &got);
    assert!(numbers.windows(2).all(|w| w[0] < w[1]), "{numbers:?}");
    assert_eq!(job["callback"]["attempts"], *numbers.last().unwrap(), "{job}");
    assert!(*numbers.last().unwrap() >= 3, "{numbers:?}");
    assert_eq!(job["status"], "succeeded");
}
