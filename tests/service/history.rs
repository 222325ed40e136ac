//! A well's history over HTTP, on each store: its succeeded jobs in the
//! order they finished, page by page; a tenant's own jobs only (another
//! tenant's well reads as a well never used: an empty history); the
//! figures of each entry as the job's result has them; the plot; the
//! stores that earlier builds wrote serve the history of their wells; and
//! a job's unit match read back from PostgreSQL.

use std::path::PathBuf;

use bpu_ssp::config::{ServiceConfig, Storage};
use bpu_ssp::http::auth::ApiKey;
use serde_json::{json, Value};

use crate::common::*;

const NORTH: &str = "north-key-0123456789abcdef";
const SOUTH: &str = "south-key-0123456789abcdef";
const PLAIN: &str = "plain-key-0123456789abcdef";
const ADMIN: &str = "admin-key-0123456789abcdef";

/// A service on `storage` with the tenants ops-north and ops-south, a
/// plain key (the default tenant) and an admin key.
fn config(storage: Storage) -> ServiceConfig {
    ServiceConfig {
        workers: 2,
        storage,
        api_keys: vec![
            ApiKey::parse(&format!("ops-north={NORTH}")).unwrap(),
            ApiKey::parse(&format!("ops-south={SOUTH}")).unwrap(),
            ApiKey::parse(PLAIN).unwrap(),
        ],
        admin_api_keys: vec![ApiKey::new(ADMIN).unwrap()],
        ..ServiceConfig::default()
    }
}

/// What the history tests ask of a tenant's client.
impl As {
    async fn json(&self, path: &str) -> Value {
        let r = self.get(path).await;
        assert_eq!(r.status(), 200, "{path}");
        r.json().await.unwrap()
    }

    /// Submits `body` and waits for it to end, which must be a success; the
    /// job.
    async fn succeed(&self, body: &Value) -> Value {
        let id = self.submit_ok(body).await;
        let deadline = std::time::Instant::now() + JOB_TIMEOUT;
        loop {
            let job = self.json(&format!("/v1/jobs/{id}")).await;
            if !["queued", "running"].contains(&job["status"].as_str().unwrap()) {
                assert_eq!(job["status"], "succeeded", "{job}");
                return job;
            }
            assert!(std::time::Instant::now() < deadline, "job {id} did not end");
            tokio::time::sleep(std::time::Duration::from_millis(50)).await;
        }
    }

    /// The whole history of `well`, page by page of `limit`: the entries
    /// and the number of pages.
    async fn history(&self, well: &str, limit: usize) -> (Vec<Value>, usize) {
        let mut entries = Vec::new();
        let mut cursor: Option<String> = None;
        let mut pages = 0;
        loop {
            let mut path = format!("/v1/wells/{well}/history?limit={limit}");
            if let Some(c) = &cursor {
                path.push_str(&format!("&cursor={c}"));
            }
            let page = self.json(&path).await;
            pages += 1;
            assert_eq!(page["well_id"], well);
            let got = page["entries"].as_array().unwrap();
            assert!(got.len() <= limit, "{page}");
            entries.extend(got.iter().cloned());
            match page["next_cursor"].as_str() {
                Some(c) => {
                    assert_eq!(got.len(), limit, "a page before the last is full: {page}");
                    cursor = Some(c.to_string());
                }
                None => break,
            }
            assert!(pages < 100, "the pages never end");
        }
        (entries, pages)
    }
}

/// A quick job of the Table 1 unit for `well`, its record seeded by `seed`
/// (different records: different jobs), with a load channel if `load`.
async fn body(client: &As, well: &str, seed: u64, load: bool) -> Value {
    let mut spec = json!({
        "ssp": table1(), "samples": 240,
        "noise": {"beam_angle_deg": 0.03, "crank_angle_deg": 0.1, "displacement_m": 0.003},
        "seed": seed, "well_id": well
    });
    if load {
        spec["load"] = json!({});
    }
    let r = client
        .http
        .post(format!("{}/v1/simulate", client.base))
        .json(&spec)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200, "simulate");
    let mut record: Value = r.json().await.unwrap();
    record["options"] = json!({"population": 10, "max_iterations": 10, "max_restarts": 0, "seed": 1});
    record
}

fn ids(entries: &[Value]) -> Vec<String> {
    entries
        .iter()
        .map(|e| e["job_id"].as_str().unwrap().to_string())
        .collect()
}

/// The history's checks on one store.
async fn history_on(storage: Storage) {
    let app = spawn_app_with(config(storage)).await;
    let (north, south, plain, admin) = (
        As::new(&app, NORTH),
        As::new(&app, SOUTH),
        As::new(&app, PLAIN),
        As::new(&app, ADMIN),
    );
    // North's three jobs of W-7, one after the other, the second with a
    // load channel; south's one of a well of the same name; one of north's
    // of another well; and one of W-7 that does not succeed.
    let mut jobs = Vec::new();
    for (seed, load) in [(1, false), (2, true), (3, false)] {
        jobs.push(north.succeed(&body(&north, "W-7", seed, load).await).await);
    }
    let south_job = south.succeed(&body(&north, "W-7", 4, false).await).await;
    north.succeed(&body(&north, "W-8", 5, false).await).await;
    let mut long = body(&north, "W-7", 6, false).await;
    long["options"] = long_options();
    let cancelled = north.submit_ok(&long).await;
    assert!(north
        .http
        .post(format!("{}/v1/jobs/{cancelled}/cancel", north.base))
        .send()
        .await
        .unwrap()
        .status()
        .is_success());

    let expected: Vec<String> = jobs
        .iter()
        .map(|j| j["id"].as_str().unwrap().to_string())
        .collect();
    for limit in [1, 2, 3, 100] {
        let (entries, pages) = north.history("W-7", limit).await;
        assert_eq!(ids(&entries), expected, "oldest first, page by {limit}");
        assert_eq!(pages, 3usize.div_ceil(limit), "pages by {limit}");
    }
    let (entries, _) = north.history("W-7", 100).await;
    for (entry, job) in entries.iter().zip(&jobs) {
        let r = &job["result"];
        assert_eq!(entry["finished_at"], job["finished_at"]);
        for field in [
            "ssp",
            "ssp_interval_95",
            "lever_class",
            "crank_frame",
            "crank_angle_source",
            "quality",
        ] {
            assert_eq!(entry[field], r[field], "{field}: {entry}");
        }
        assert!(
            entry.get("changes").is_none() || !entry["changes"].is_null(),
            "{entry}"
        );
        // A measured crank angle has no drive ratio to follow.
        assert!(entry["drive_ratio"].is_null(), "{entry}");
        assert!(entry["drive_ratio_interval_95"].is_null(), "{entry}");
    }
    let finished: Vec<&str> = entries
        .iter()
        .map(|e| e["finished_at"].as_str().unwrap())
        .collect();
    let mut sorted = finished.clone();
    sorted.sort_by_key(|t| chrono::DateTime::parse_from_rfc3339(t).unwrap());
    assert_eq!(finished, sorted, "in the order they finished");

    // The torque's figures of the job with a load channel, none for the others.
    assert!(entries[0]["torque"].is_null() && entries[2]["torque"].is_null());
    let t = &entries[1]["torque"];
    let rt = &jobs[1]["result"]["torque"];
    assert_eq!(t["peak_net_torque_n_m"], rt["peak"]["net_torque_n_m"], "{t}");
    assert_eq!(
        t["peak_net_torque_interval_95_n_m"],
        rt["peak"]["interval_95_n_m"]
    );
    assert_eq!(t["gearbox_loading_percent"], rt["gearbox"]["loading_percent"]);
    let cb = &t["counterbalance"];
    assert_eq!(cb["max_moment_n_m"], rt["counterbalance"]["max_moment_n_m"]);
    assert_eq!(
        cb["max_moment_interval_95_n_m"],
        rt["counterbalance"]["max_moment_interval_95_n_m"]
    );
    assert_eq!(cb["source"], "estimated", "{cb}");
    let (m, tau) = (
        cb["offset_deg"].as_f64().unwrap(),
        cb["offset_interval_95_deg"].clone(),
    );
    let (lo, hi) = (tau[0].as_f64().unwrap(), tau[1].as_f64().unwrap());
    let se = rt["counterbalance"]["offset_std_error_deg"].as_f64().unwrap();
    assert!(
        lo < m && m < hi && ((hi - lo) / 2.0 - 1.959964 * se).abs() < 1e-6 * se.max(1.0),
        "{cb}"
    );

    // Another tenant's well of the same name is its own; the default
    // tenant has none, and its answer is a never-used well's.
    let (theirs, _) = south.history("W-7", 100).await;
    assert_eq!(ids(&theirs), [south_job["id"].as_str().unwrap()]);
    let none = plain.json("/v1/wells/W-7/history").await;
    assert_eq!(
        none,
        json!({"well_id": "W-7", "entries": [], "next_cursor": null})
    );
    let never = north.json("/v1/wells/W-never-used/history").await;
    assert_eq!(
        never,
        json!({"well_id": "W-never-used", "entries": [], "next_cursor": null})
    );
    let (all, _) = admin.history("W-7", 2).await;
    assert_eq!(all.len(), 4, "an admin key reads every tenant's jobs of the well");

    // A list cursor is not a history's, nor is a made-up one.
    let (_, first) = (0, north.json("/v1/wells/W-7/history?limit=1").await);
    let cursor = first["next_cursor"].as_str().unwrap();
    assert!(cursor.starts_with("h1-"), "{cursor}");
    // A place past every time there is: after every job.
    let last = north
        .json("/v1/wells/W-7/history?cursor=h1-ffffffffffffffff-ffffffffffffffff")
        .await;
    assert_eq!(last["entries"], json!([]), "{last}");
    assert!(last["next_cursor"].is_null(), "{last}");
    for bad in ["c1-1", "h1-zz-1", "h1-1", "x"] {
        assert_error(
            north.get(&format!("/v1/wells/W-7/history?cursor={bad}")).await,
            400,
            "invalid_query",
            Some("cursor"),
        )
        .await;
    }
    for bad in ["0", "101", "x"] {
        assert_error(
            north.get(&format!("/v1/wells/W-7/history?limit={bad}")).await,
            400,
            "invalid_query",
            Some("limit"),
        )
        .await;
    }
    assert_error(
        north.get("/v1/wells/W%01/history").await,
        400,
        "invalid_well_id",
        Some("well_id"),
    )
    .await;
    let long_name = "w".repeat(129);
    assert_error(
        north.get(&format!("/v1/wells/{long_name}/history")).await,
        400,
        "invalid_well_id",
        Some("well_id"),
    )
    .await;

    // A deleted job leaves the history.
    let r = north
        .http
        .delete(format!("{}/v1/jobs/{}", north.base, expected[1]))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 204);
    let (entries, _) = north.history("W-7", 100).await;
    assert_eq!(ids(&entries), [expected[0].clone(), expected[2].clone()]);

    // The plot: an SVG of the well, or of nothing yet.
    let r = north.get("/v1/wells/W-7/history.svg").await;
    assert_eq!(r.status(), 200);
    assert_eq!(r.headers()["content-type"], "image/svg+xml");
    let svg = r.text().await.unwrap();
    assert!(
        svg.starts_with("<svg") && svg.contains("W-7") && svg.contains("2 succeeded jobs"),
        "{svg}"
    );
    // Its crank angles were measured: no drive ratio's panel.
    assert!(!svg.contains("Drive ratio N"), "{svg}");
    let svg = plain.get("/v1/wells/W-7/history.svg").await.text().await.unwrap();
    assert!(svg.contains("No succeeded job of this well yet"), "{svg}");
    app.stop().await;
}

#[tokio::test]
async fn a_wells_history_is_its_own_succeeded_jobs_in_the_order_they_finished_page_by_page_in_memory() {
    history_on(Storage::Memory { retention: 100 }).await;
}

#[tokio::test]
async fn a_wells_history_is_its_own_succeeded_jobs_in_the_order_they_finished_page_by_page_on_redb() {
    let dir = tempfile::tempdir().unwrap();
    history_on(Storage::Directory(dir.path().to_path_buf())).await;
}

#[tokio::test]
async fn a_redb_history_survives_a_restart_and_a_job_that_succeeds_later_comes_last() {
    let dir = tempfile::tempdir().unwrap();
    let storage = Storage::Directory(dir.path().to_path_buf());
    let app = spawn_app_with(config(storage.clone())).await;
    let north = As::new(&app, NORTH);
    let first = north.succeed(&body(&north, "W-9", 1, false).await).await;
    app.stop().await;
    let app = spawn_app_with(config(storage)).await;
    let north = As::new(&app, NORTH);
    let second = north.succeed(&body(&north, "W-9", 2, false).await).await;
    let (entries, _) = north.history("W-9", 1).await;
    assert_eq!(
        ids(&entries),
        [first["id"].as_str().unwrap(), second["id"].as_str().unwrap()]
    );
    app.stop().await;
}

/// The fixture's succeeded job as its build answered it.
fn fixture_succeeded(name: &str) -> Value {
    let text = std::fs::read_to_string(fixture(name).join("jobs.json")).unwrap();
    let jobs: Value = serde_json::from_str(&text).unwrap();
    jobs["succeeded"]["answer"].clone()
}

/// The history of the fixture's well `W-quick` on `app`: its succeeded job
/// with the lengths that build found, before anything runs.
async fn serves_the_fixtures_history(app: &TestApp, name: &str) {
    let old = fixture_succeeded(name);
    let page: Value = app.get("/v1/wells/W-quick/history").await.json().await.unwrap();
    let entries = page["entries"].as_array().unwrap();
    assert_eq!(entries.len(), 1, "{name}: {page}");
    assert_eq!(entries[0]["job_id"], old["id"], "{name}");
    assert_eq!(entries[0]["ssp"], old["result"]["ssp"], "{name}");
    assert_eq!(entries[0]["finished_at"], old["finished_at"], "{name}");
    // Schema 1's jobs had no frame: the one this build gives them.
    let now = app.job(old["id"].as_str().unwrap()).await;
    assert_eq!(entries[0]["crank_frame"], now["result"]["crank_frame"], "{name}");
    let svg = app
        .get("/v1/wells/W-quick/history.svg")
        .await
        .text()
        .await
        .unwrap();
    assert!(svg.contains("1 succeeded job"), "{name}");
}

#[tokio::test]
async fn a_redb_file_of_every_earlier_build_serves_the_history_of_its_wells() {
    for name in ["redb-9d1cc20", "redb-c2e525f", "redb-57e0fa6", "redb-9aa8b9e"] {
        let dir = tempfile::tempdir().unwrap();
        std::fs::copy(fixture(name).join("jobs.redb"), dir.path().join("jobs.redb")).unwrap();
        let storage = Storage::Directory(dir.path().to_path_buf());
        let app = spawn_app_with(ServiceConfig {
            workers: 1,
            storage: storage.clone(),
            ..ServiceConfig::default()
        })
        .await;
        serves_the_fixtures_history(&app, name).await;
        app.stop().await;
        // Opened again, its index agrees with its jobs as they are.
        let app = spawn_app_with(ServiceConfig {
            workers: 1,
            storage,
            ..ServiceConfig::default()
        })
        .await;
        serves_the_fixtures_history(&app, name).await;
        app.stop().await;
    }
}

#[tokio::test]
async fn the_documents_example_of_a_history_is_a_history_with_the_fields_of_an_answer() {
    use bpu_ssp::http::wire::wells::WellHistory;
    let doc: Value = serde_json::from_str(
        &std::fs::read_to_string(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("openapi/openapi.json"))
            .unwrap(),
    )
    .unwrap();
    let example = doc["components"]["schemas"]["WellHistory"]["examples"][0].clone();
    let read: WellHistory = serde_json::from_value(example.clone()).expect("the example reads as a history");
    assert_eq!(read.entries.len(), 1);
    // The same fields as an answer's entry.
    let app = spawn_app().await;
    let client = As::new(&app, "no-key-needed");
    client.succeed(&body(&client, "W-1", 1, false).await).await;
    let answer = client.json("/v1/wells/W-1/history").await;
    let keys = |v: &Value| v.as_object().unwrap().keys().cloned().collect::<Vec<_>>();
    assert_eq!(keys(&example), keys(&answer));
    assert_eq!(keys(&example["entries"][0]), keys(&answer["entries"][0]));
    app.stop().await;
}

/// The history on PostgreSQL. Run by the `postgres` test binary
/// (`tests/postgres/main.rs`), whose harness reports them ignored when no
/// server answers, which cargo's harness (this binary's) cannot; compiled
/// here, never run.
#[allow(dead_code)]
pub(crate) mod postgres {
    use super::*;
    use crate::common::pg::{open_fixture, TestDatabase};

    pub(crate) async fn a_wells_history_is_its_own_succeeded_jobs_in_the_order_they_finished_page_by_page_on_postgres(
    ) {
        let db = TestDatabase::create("history::a_wells_history_..._on_postgres");
        history_on(Storage::Postgres(db.url.clone())).await;
    }

    pub(crate) async fn a_postgres_database_of_every_earlier_build_gets_the_history_index_and_serves_its_wells(
    ) {
        for name in ["postgres-c2e525f", "postgres-57e0fa6", "postgres-9aa8b9e"] {
            let (app, _db) = open_fixture(&format!("history::{name}"), name).await;
            serves_the_fixtures_history(&app, name).await;
            app.stop().await;
        }
    }

    pub(crate) async fn a_jobs_unit_match_reads_back_from_postgres_as_it_was_found() {
        let db = TestDatabase::create("history::a_jobs_unit_match_reads_back_from_postgres");
        let pg = Storage::Postgres(db.url.clone());
        let app = spawn_app_with(ServiceConfig {
            workers: 1,
            storage: pg.clone(),
            ..ServiceConfig::default()
        })
        .await;
        let body = body(&As::new(&app, "no-key-needed"), "W-1", 11, false).await;
        let id = app.submit_ok(&body).await;
        let job = app.wait_finished(&id).await;
        assert_eq!(job["status"], "succeeded", "{job}");
        let found = job["result"]["unit_match"].clone();
        assert!(
            found["candidates"].as_array().is_some_and(|c| !c.is_empty()),
            "{found}"
        );
        app.stop().await;
        // Another instance, which has only the database to read it from.
        let app = spawn_app_with(ServiceConfig {
            workers: 1,
            storage: pg,
            ..ServiceConfig::default()
        })
        .await;
        assert_eq!(app.job(&id).await["result"]["unit_match"], found);
        app.stop().await;
    }
}
