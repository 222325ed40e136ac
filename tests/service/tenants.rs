//! Tenants over HTTP, on each store (PostgreSQL's in [`postgres`]): a job belongs to the tenant of the key
//! that submitted it; another tenant's key gets 404 for it on every route
//! and does not list it; admin keys see and manage every job; an
//! Idempotency-Key is the tenant's own; and a tenant keeps its jobs when
//! its key is replaced.

use std::sync::Arc;

use bpu_ssp::config::{ServiceConfig, Storage};
use bpu_ssp::http::auth::ApiKey;
use bpu_ssp::jobs::store::JobStore;
use bpu_ssp::server;
use serde_json::{json, Value};

use crate::common::*;

const NORTH: &str = "north-key-0123456789abcdef";
const NORTH_NEW: &str = "north-key-rotated-fedcba9876543210";
const SOUTH: &str = "south-key-0123456789abcdef";
const PLAIN: &str = "plain-key-0123456789abcdef";
const ADMIN: &str = "admin-key-0123456789abcdef";

/// A service with the tenants ops-north (`north_keys`) and ops-south, a
/// plain key (the default tenant) and an admin key.
fn config(storage: Storage, north_keys: &[&str]) -> ServiceConfig {
    let mut api_keys: Vec<ApiKey> = north_keys
        .iter()
        .map(|k| ApiKey::parse(&format!("ops-north={k}")).unwrap())
        .collect();
    api_keys.push(ApiKey::parse(&format!("ops-south={SOUTH}")).unwrap());
    api_keys.push(ApiKey::parse(PLAIN).unwrap());
    ServiceConfig {
        workers: 2,
        storage,
        api_keys,
        admin_api_keys: vec![ApiKey::new(ADMIN).unwrap()],
        ..ServiceConfig::default()
    }
}

/// The stores the tests here run on: memory and redb in a fresh directory
/// (kept while the returned guard lives). The same tests on PostgreSQL are
/// in [`postgres`].
fn stores() -> Vec<(Storage, Option<tempfile::TempDir>)> {
    let dir = tempfile::tempdir().unwrap();
    vec![
        (Storage::Memory { retention: 100 }, None),
        (Storage::Directory(dir.path().to_path_buf()), Some(dir)),
    ]
}

/// What the tenant tests ask of a tenant's client.
impl As {
    /// Every job of the list at `query`, page by page of `limit`, with the
    /// number of pages.
    async fn list_all(&self, query: &str, limit: usize) -> (Vec<String>, usize) {
        let (mut ids, mut pages, mut cursor) = (Vec::new(), 0, None::<String>);
        loop {
            let mut path = format!("/v1/jobs?limit={limit}{query}");
            if let Some(c) = &cursor {
                path.push_str(&format!("&cursor={c}"));
            }
            let r = self.get(&path).await;
            assert_eq!(r.status(), 200, "{path}");
            let page: Value = r.json().await.unwrap();
            let jobs = page["jobs"].as_array().unwrap();
            assert!(jobs.len() <= limit && !jobs.is_empty() || pages == 0, "{page}");
            ids.extend(jobs.iter().map(|j| j["id"].as_str().unwrap().to_string()));
            pages += 1;
            match page["next_cursor"].as_str() {
                Some(c) => cursor = Some(c.to_string()),
                None => return (ids, pages),
            }
        }
    }

    async fn wait_finished(&self, id: &str) -> Value {
        let start = std::time::Instant::now();
        loop {
            let job: Value = self.get(&format!("/v1/jobs/{id}")).await.json().await.unwrap();
            if ["succeeded", "failed", "cancelled"].contains(&job["status"].as_str().unwrap()) {
                return job;
            }
            assert!(start.elapsed() < JOB_TIMEOUT, "job {id} did not finish: {job}");
            tokio::time::sleep(std::time::Duration::from_millis(50)).await;
        }
    }
}

async fn job_body(app: &TestApp) -> Value {
    let r = As::new(app, ADMIN)
        .http
        .post(app.url("/v1/simulate"))
        .json(&table1_simulation(128))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    with_options(r.json().await.unwrap(), quick_options())
}

/// The error body of a 404 for `id`, with the id blanked, so that the
/// answer for another tenant's job can be compared with the one for no job.
async fn not_found(r: reqwest::Response, id: &str) -> Value {
    let text = assert_error(r, 404, "job_not_found", None).await.to_string();
    serde_json::from_str(&text.replace(id, "ID")).unwrap()
}

async fn another_tenants_job_is_answered_as_no_job(storage: Storage) {
    let app = spawn_app_with(config(storage, &[NORTH])).await;
    let (north, south, plain, admin) = (
        As::new(&app, NORTH),
        As::new(&app, SOUTH),
        As::new(&app, PLAIN),
        As::new(&app, ADMIN),
    );
    let id = north.submit_ok(&job_body(&app).await).await;
    assert_eq!(north.wait_finished(&id).await["status"], "succeeded");
    let missing = uuid::Uuid::new_v4().to_string();
    let none = not_found(south.get(&format!("/v1/jobs/{missing}")).await, &missing).await;
    use reqwest::Method;
    let routes = [
        (Method::GET, format!("/v1/jobs/{id}")),
        (Method::GET, format!("/v1/jobs/{id}/plot.svg")),
        (Method::POST, format!("/v1/jobs/{id}/cancel")),
        (Method::DELETE, format!("/v1/jobs/{id}")),
    ];
    for other in [&south, &plain] {
        for (method, path) in &routes {
            let body = not_found(other.send(method.clone(), path).await, &id).await;
            assert_eq!(body, none, "{method} {path}: as for no job");
        }
    }
    // The owner and an admin still have it: the deletes above did nothing,
    // and a cancel of the finished job is the owner's 409, not a 404.
    for who in [&north, &admin] {
        assert_eq!(who.get(&format!("/v1/jobs/{id}")).await.status(), 200);
        assert_eq!(who.get(&format!("/v1/jobs/{id}/plot.svg")).await.status(), 200);
        let r = who.send(Method::POST, &format!("/v1/jobs/{id}/cancel")).await;
        assert_error(r, 409, "job_finished", None).await;
    }
    app.stop().await;
}

#[tokio::test]
async fn another_tenants_job_is_not_found_on_get_plot_cancel_and_delete_in_memory_and_on_redb() {
    for (storage, _dir) in stores() {
        another_tenants_job_is_answered_as_no_job(storage).await;
    }
}

async fn lists_are_kept_apart(storage: Storage) {
    let app = spawn_app_with(config(storage, &[NORTH])).await;
    let (north, south, plain, admin) = (
        As::new(&app, NORTH),
        As::new(&app, SOUTH),
        As::new(&app, PLAIN),
        As::new(&app, ADMIN),
    );
    let body = job_body(&app).await;
    // Interleaved, so that each tenant's pages skip the other's jobs.
    let (mut n, mut s) = (Vec::new(), Vec::new());
    for i in 0..5 {
        n.push(north.submit_ok(&body).await);
        if i < 3 {
            s.push(south.submit_ok(&body).await);
        }
    }
    let p = plain.submit_ok(&body).await;
    let newest_first = |ids: &[String]| ids.iter().rev().cloned().collect::<Vec<_>>();
    assert_eq!(north.list_all("", 2).await, (newest_first(&n), 3));
    assert_eq!(
        south.list_all("", 3).await,
        (newest_first(&s), 1),
        "a full page is the last"
    );
    assert_eq!(plain.list_all("", 10).await, (vec![p.clone()], 1));
    let (all, _) = admin.list_all("", 4).await;
    assert_eq!(all.len(), 9);
    for id in n.iter().chain(&s).chain([&p]) {
        assert!(all.contains(id), "{id}");
    }
    assert_eq!(admin.list_all("&owner=ops-south", 2).await.0, newest_first(&s));
    assert_eq!(admin.list_all("&owner=ops-north", 10).await.0, newest_first(&n));
    assert_eq!(north.list_all("&owner=ops-north", 10).await.0, newest_first(&n));
    let r = south.get("/v1/jobs?owner=ops-north").await;
    assert_error(r, 400, "invalid_query", Some("owner")).await;
    let r = admin.get("/v1/jobs?owner=Ops%20North").await;
    assert_error(r, 400, "invalid_query", Some("owner")).await;
    app.stop().await;
}

#[tokio::test]
async fn each_tenant_lists_only_its_jobs_page_by_page_and_an_admin_lists_all_in_memory_and_on_redb() {
    for (storage, _dir) in stores() {
        lists_are_kept_apart(storage).await;
    }
}

async fn idempotency_is_per_tenant(storage: Storage) {
    let app = spawn_app_with(config(storage, &[NORTH])).await;
    let (north, south, admin) = (As::new(&app, NORTH), As::new(&app, SOUTH), As::new(&app, ADMIN));
    let body = job_body(&app).await;
    let key = Some("retry-7f3a");
    let (_, a, replayed_a) = north.submit(&body, key).await;
    let (_, b, replayed_b) = south.submit(&body, key).await;
    assert_ne!(a, b, "two tenants, one key: two jobs");
    assert!(!replayed_a && !replayed_b);
    let (_, again, replayed) = north.submit(&body, key).await;
    assert_eq!(
        (again, replayed),
        (a.clone(), true),
        "the same tenant gets its job"
    );
    // The default tenant (of plain and admin keys) has its own too.
    let (_, c, replayed_c) = admin.submit(&body, key).await;
    assert!(c != a && c != b && !replayed_c);
    // Another body with the key: each tenant's 422 names its own job.
    let other = with_options(body.clone(), json!({"seed": 2}));
    for (who, own) in [(&north, &a), (&south, &b)] {
        let r = who
            .http
            .post(app.url("/v1/jobs"))
            .header("Idempotency-Key", "retry-7f3a")
            .json(&other)
            .send()
            .await
            .unwrap();
        let e = assert_error(r, 422, "idempotency_key_reused", Some("Idempotency-Key")).await;
        assert!(error_message(&e).contains(own.as_str()), "{e}");
    }
    app.stop().await;
}

#[tokio::test]
async fn an_idempotency_key_makes_one_job_per_tenant_in_memory_and_on_redb() {
    for (storage, _dir) in stores() {
        idempotency_is_per_tenant(storage).await;
    }
}

/// Old key only, then old and new, then new only, on one store.
async fn rotation_keeps_jobs(storage: Storage, store: Arc<dyn JobStore>) {
    let app = spawn_app_on(config(storage.clone(), &[NORTH]), store.clone()).await;
    let first = As::new(&app, NORTH).submit_ok(&job_body(&app).await).await;
    As::new(&app, NORTH).wait_finished(&first).await;
    app.stop().await;

    let app = spawn_app_on(config(storage.clone(), &[NORTH, NORTH_NEW]), store.clone()).await;
    let (old, new) = (As::new(&app, NORTH), As::new(&app, NORTH_NEW));
    let second = new.submit_ok(&job_body(&app).await).await;
    new.wait_finished(&second).await;
    for who in [&old, &new] {
        assert_eq!(who.list_all("", 10).await.0, [second.clone(), first.clone()]);
    }
    app.stop().await;

    let app = spawn_app_on(config(storage, &[NORTH_NEW]), store).await;
    let new = As::new(&app, NORTH_NEW);
    assert_eq!(new.list_all("", 10).await.0, [second.clone(), first.clone()]);
    assert_eq!(new.get(&format!("/v1/jobs/{first}")).await.status(), 200);
    let r = As::new(&app, NORTH).get(&format!("/v1/jobs/{first}")).await;
    assert_error(r, 401, "unauthorized", None).await;
    let r = As::new(&app, SOUTH).get(&format!("/v1/jobs/{first}")).await;
    assert_error(r, 404, "job_not_found", None).await;
    let r = new
        .send(reqwest::Method::DELETE, &format!("/v1/jobs/{first}"))
        .await;
    assert_eq!(r.status(), 204);
    app.stop().await;
}

#[tokio::test]
async fn a_tenant_whose_key_is_replaced_keeps_its_jobs_in_memory_and_on_redb() {
    for (storage, _dir) in stores() {
        // One store over the three services, as over restarts.
        let store = server::open_store_async(&config(storage.clone(), &[]))
            .await
            .unwrap();
        rotation_keeps_jobs(storage, store).await;
    }
}

#[tokio::test]
async fn an_admin_deletes_a_tenants_job_and_a_job_an_admin_submits_is_the_default_tenants() {
    let app = spawn_app_with(config(Storage::Memory { retention: 100 }, &[NORTH])).await;
    let (north, plain, admin) = (As::new(&app, NORTH), As::new(&app, PLAIN), As::new(&app, ADMIN));
    let body = job_body(&app).await;
    let id = north.submit_ok(&body).await;
    let r = admin
        .send(reqwest::Method::DELETE, &format!("/v1/jobs/{id}"))
        .await;
    assert_eq!(r.status(), 204);
    let r = north.get(&format!("/v1/jobs/{id}")).await;
    assert_error(r, 404, "job_not_found", None).await;
    let mine = admin.submit_ok(&body).await;
    assert_eq!(plain.get(&format!("/v1/jobs/{mine}")).await.status(), 200);
    let r = north.get(&format!("/v1/jobs/{mine}")).await;
    assert_error(r, 404, "job_not_found", None).await;
    app.stop().await;
}

#[tokio::test]
async fn without_keys_the_service_is_one_tenant_that_sees_every_job() {
    let store = server::open_store_async(&config(Storage::Memory { retention: 100 }, &[]))
        .await
        .unwrap();
    let keyed = config(Storage::Memory { retention: 100 }, &[NORTH]);
    let app = spawn_app_on(keyed.clone(), store.clone()).await;
    let id = As::new(&app, NORTH).submit_ok(&job_body(&app).await).await;
    app.stop().await;
    let open = ServiceConfig {
        api_keys: Vec::new(),
        admin_api_keys: Vec::new(),
        ..keyed
    };
    let app = spawn_app_on(open, store).await;
    assert_eq!(app.get(&format!("/v1/jobs/{id}")).await.status(), 200);
    let list: Value = app.get("/v1/jobs").await.json().await.unwrap();
    assert_eq!(list["jobs"][0]["id"], id.as_str());
    app.stop().await;
}

#[tokio::test]
async fn one_key_given_to_two_tenants_stops_the_start_up_without_showing_it() {
    let mut c = config(Storage::Memory { retention: 100 }, &[NORTH]);
    c.api_keys
        .push(ApiKey::parse(&format!("ops-west={SOUTH}")).unwrap());
    let store = server::open_store_async(&c).await.unwrap();
    let e = tokio::task::spawn_blocking(move || server::start(&c, store).map(|_| ()))
        .await
        .unwrap()
        .unwrap_err();
    assert!(matches!(e, server::StartError::Keys(_)), "{e}");
    let e = e.to_string();
    assert!(e.contains("\"ops-south\"") && e.contains("\"ops-west\""), "{e}");
    assert!(!e.contains(SOUTH), "{e}");
}

/// The tenants on PostgreSQL. Run by the `postgres` test binary
/// (`tests/postgres/main.rs`), whose harness reports them ignored when no
/// server answers, which cargo's harness (this binary's) cannot; compiled
/// here, never run.
#[allow(dead_code)]
pub(crate) mod postgres {
    use super::*;
    use crate::common::pg::TestDatabase;

    fn database(test: &str) -> (Storage, TestDatabase) {
        let db = TestDatabase::create(&format!("tenants::{test}"));
        (Storage::Postgres(db.url.clone()), db)
    }

    pub(crate) async fn another_tenants_job_is_not_found_on_get_plot_cancel_and_delete_on_postgres() {
        let (storage, _db) = database("another_tenants_job_is_not_found");
        another_tenants_job_is_answered_as_no_job(storage).await;
    }

    pub(crate) async fn each_tenant_lists_only_its_jobs_page_by_page_and_an_admin_lists_all_on_postgres() {
        let (storage, _db) = database("each_tenant_lists_only_its_jobs");
        lists_are_kept_apart(storage).await;
    }

    pub(crate) async fn an_idempotency_key_makes_one_job_per_tenant_on_postgres() {
        let (storage, _db) = database("an_idempotency_key_makes_one_job_per_tenant");
        idempotency_is_per_tenant(storage).await;
    }

    pub(crate) async fn a_tenant_whose_key_is_replaced_keeps_its_jobs_on_postgres() {
        let (storage, _db) = database("a_tenant_whose_key_is_replaced_keeps_its_jobs");
        let store = server::open_store_async(&config(storage.clone(), &[]))
            .await
            .unwrap();
        rotation_keeps_jobs(storage, store).await;
    }
}
