//! Upgrades: this build opens the stores that earlier builds wrote
//! (`tests/fixtures`, made as its README says) and serves every job as the
//! build that wrote it did: the same status, settings and result numbers
//! (fields added since may be extra), in the listing and the plot too, and
//! the job that was waiting in the queue runs.

use std::collections::BTreeMap;
use std::time::Duration;

use crate::common::*;
use bpu_ssp::config::{ServiceConfig, Storage};
use serde_json::Value;

/// What the old build answered to `GET /v1/jobs/{id}`, by role.
fn answers(name: &str) -> BTreeMap<String, Value> {
    let text = std::fs::read_to_string(fixture(name).join("jobs.json")).expect("the fixture's jobs.json");
    let jobs: BTreeMap<String, Value> = serde_json::from_str(&text).unwrap();
    jobs.into_iter()
        .map(|(role, j)| (role, j["answer"].clone()))
        .collect()
}

/// Where `new` differs from `old`: every value of `old` must be in `new`
/// unchanged (a null of `old` may be absent); `new` may have more fields.
/// Numbers must agree to `rel` of their size, or of 1 near zero (0:
/// exactly).
fn differences(path: &str, old: &Value, new: &Value, rel: f64, out: &mut Vec<String>) {
    match (old, new) {
        (Value::Object(o), Value::Object(n)) => {
            for (k, v) in o {
                let p = format!("{path}.{k}");
                match n.get(k) {
                    Some(nv) => differences(&p, v, nv, rel, out),
                    None if v.is_null() => {}
                    None => out.push(format!("{p}: missing, was {v}")),
                }
            }
        }
        (Value::Array(o), Value::Array(n)) if o.len() == n.len() => {
            for (i, (a, b)) in o.iter().zip(n).enumerate() {
                differences(&format!("{path}[{i}]"), a, b, rel, out);
            }
        }
        (Value::Number(a), Value::Number(b)) if a.as_f64() == b.as_f64() => {}
        (Value::Number(a), Value::Number(b)) if matches!((a.as_f64(), b.as_f64()), (Some(a), Some(b)) if (a - b).abs() <= rel * a.abs().max(b.abs()).max(1.0)) =>
            {}
        _ if old == new => {}
        _ => out.push(format!("{path}: {old} became {new}")),
    }
}

fn assert_served_unchanged(role: &str, old: &Value, new: &Value, ignore: &[&str]) {
    assert_served_within(role, old, new, ignore, 0.0);
}

/// As [`assert_served_unchanged`], numbers agreeing to `rel` of their
/// size (of 1 near zero).
fn assert_served_within(role: &str, old: &Value, new: &Value, ignore: &[&str], rel: f64) {
    let (mut old, mut new) = (old.clone(), new.clone());
    for k in ignore {
        old.as_object_mut().unwrap().remove(*k);
        new.as_object_mut().unwrap().remove(*k);
    }
    let mut out = Vec::new();
    differences(role, &old, &new, rel, &mut out);
    assert!(
        out.is_empty(),
        "the {role} job is not served as before:\n{}",
        out.join("\n")
    );
}

/// Opens the store of the fixture `name` with this build and checks every
/// job; `same_algorithm` when the fixture's build identifies as this one
/// does, so that the queued job (the body and seed of the succeeded one)
/// must give its result. `dropped`: options that build served which this
/// one no longer has for the preset.
async fn serves_every_job_as_before(app: &TestApp, name: &str, same_algorithm: bool, dropped: &[&str]) {
    let mut old = answers(name);
    for job in old.values_mut() {
        for option in dropped {
            job["options"].as_object_mut().unwrap().remove(*option);
        }
    }
    assert!(
        old["succeeded"]["result"]["ssp"].is_object(),
        "the fixture has a result"
    );
    let id = |role: &str| old[role]["id"].as_str().unwrap().to_string();

    // Seen before anything runs: the worker is on the long job, first in
    // the queue, which SIGTERM put back (it is of no interest here beyond
    // being served and cancellable).
    let interrupted = app.job(&id("interrupted")).await;
    assert!(
        ["queued", "running"].contains(&interrupted["status"].as_str().unwrap()),
        "{interrupted}"
    );
    let waiting = ["status", "started_at", "progress"];
    assert_served_unchanged("interrupted", &old["interrupted"], &interrupted, &waiting);
    let queued = app.job(&id("queued")).await;
    assert_eq!(queued["status"], "queued", "{queued}");
    assert_served_unchanged("queued", &old["queued"], &queued, &waiting);
    for role in ["succeeded", "cancelled"] {
        assert_served_unchanged(role, &old[role], &app.job(&id(role)).await, &[]);
    }
    assert!(app.cancel(&id("interrupted")).await.status().is_success());

    let list: Value = app.get("/v1/jobs?limit=100").await.json().await.unwrap();
    let listed: Vec<&str> = list["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| j["id"].as_str().unwrap())
        .collect();
    for role in old.keys() {
        assert!(
            listed.contains(&id(role).as_str()),
            "{role} is not listed: {list}"
        );
    }
    let succeeded = list["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|j| j["id"] == old["succeeded"]["id"])
        .unwrap();
    assert_served_unchanged("listed succeeded", &old["succeeded"], succeeded, &[]);

    let plot = app.get(&format!("/v1/jobs/{}/plot.svg", id("succeeded"))).await;
    assert_eq!(plot.status(), 200);
    assert!(plot.text().await.unwrap().starts_with("<svg"));

    let ran = app
        .wait_job(&id("queued"), JOB_TIMEOUT, |j| {
            j["status"] != "queued" && j["status"] != "running"
        })
        .await;
    assert_eq!(ran["status"], "succeeded", "{ran}");
    if same_algorithm {
        let mut expected = old["succeeded"]["result"].clone();
        let mut got = ran["result"].clone();
        for r in [&mut expected, &mut got] {
            r.as_object_mut().unwrap().remove("elapsed_ms");
        }
        // Run again, by a build whose fit may stop its reweighting passes
        // earlier for the same answer (docs/performance.md): the same
        // numbers to far within their standard errors, not to the bit,
        // which the stored results are held to above.
        assert_served_within("queued result", &expected, &got, &[], 1e-6);
    }
    let cancelled = app
        .wait_job(&id("interrupted"), Duration::from_secs(60), |j| {
            j["status"] == "cancelled"
        })
        .await;
    assert_eq!(cancelled["result"], Value::Null);
}

async fn open_redb(name: &str) -> (TestApp, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(fixture(name).join("jobs.redb"), dir.path().join("jobs.redb")).unwrap();
    let app = spawn_app_with(ServiceConfig {
        workers: 1,
        storage: Storage::Directory(dir.path().to_path_buf()),
        ..ServiceConfig::default()
    })
    .await;
    (app, dir)
}

#[tokio::test]
async fn a_redb_file_of_the_build_deployed_today_serves_every_job_as_it_did() {
    let (app, _dir) = open_redb("redb-9aa8b9e").await;
    serves_every_job_as_before(&app, "redb-9aa8b9e", true, &[]).await;
}

#[tokio::test]
async fn a_redb_file_of_schema_2_with_callbacks_serves_every_job_as_it_did() {
    let (app, _dir) = open_redb("redb-57e0fa6").await;
    serves_every_job_as_before(&app, "redb-57e0fa6", true, &[]).await;
}

#[tokio::test]
async fn a_redb_file_of_schema_2_before_callbacks_serves_every_job_as_it_did() {
    let (app, _dir) = open_redb("redb-c2e525f").await;
    serves_every_job_as_before(&app, "redb-c2e525f", true, &[]).await;
}

#[tokio::test]
async fn a_redb_file_of_schema_1_is_converted_and_serves_every_job_as_it_did() {
    let (app, _dir) = open_redb("redb-9d1cc20").await;
    // That build's `refine` is an option of the field preset only today;
    // its jobs were the paper's procedure, and say so.
    serves_every_job_as_before(&app, "redb-9d1cc20", false, &["refine"]).await;
    let old = answers("redb-9d1cc20");
    let job = app.job(old["succeeded"]["id"].as_str().unwrap()).await;
    assert_eq!(job["options"]["preset"], "paper");
    assert_eq!(
        job["result"]["quality"], "questionable",
        "no quality check was made then"
    );
}

/// The databases earlier builds left on PostgreSQL. Run by the `postgres` test binary
/// (`tests/postgres/main.rs`), whose harness reports them ignored when no
/// server answers, which cargo's harness (this binary's) cannot; compiled
/// here, never run.
#[allow(dead_code)]
pub(crate) mod postgres {
    use super::*;
    use crate::common::pg::open_fixture;

    pub(crate) async fn a_postgres_database_of_the_build_deployed_today_serves_every_job_as_it_did() {
        let (app, _db) = open_fixture("upgrades::postgres-9aa8b9e", "postgres-9aa8b9e").await;
        serves_every_job_as_before(&app, "postgres-9aa8b9e", true, &[]).await;
    }

    pub(crate) async fn a_postgres_database_of_migrations_1_and_2_serves_every_job_as_it_did() {
        let (app, _db) = open_fixture("upgrades::postgres-57e0fa6", "postgres-57e0fa6").await;
        serves_every_job_as_before(&app, "postgres-57e0fa6", true, &[]).await;
    }

    pub(crate) async fn a_postgres_database_of_the_first_build_that_had_it_serves_every_job_as_it_did() {
        let (app, _db) = open_fixture("upgrades::postgres-c2e525f", "postgres-c2e525f").await;
        serves_every_job_as_before(&app, "postgres-c2e525f", true, &[]).await;
    }
}
