//! Throughput and latency of the whole service under load: 1,000 small jobs
//! from 25 concurrent clients on 127.0.0.1, two workers an instance,
//! (a) one instance on the embedded redb store, (b) two instances on one
//! PostgreSQL database (from `BPU_SSP_TEST_DATABASE_URL`, else the local
//! server; skipped without one), the clients spread over both. Prints submissions per second, the
//! POST latency (median and 99th percentile) and jobs per second end to
//! end, and checks that no job was lost or duplicated. Bounded (5 minutes
//! a run at most).
//!
//! Run with `cargo bench --bench load`.

#[path = "../tests/service/common/mod.rs"]
mod common;

use std::sync::Arc;
use std::time::Duration;

use bpu_ssp::config::{ServiceConfig, Storage};
use bpu_ssp::jobs::store::JobStore;
use bpu_ssp::storage::postgres::PostgresStore;
use common::load::{self, LoadReport};
use common::pg::TestDatabase;

const JOBS: usize = 1000;
const CLIENTS: usize = 25;

fn print(title: &str, r: &LoadReport) {
    let lost = r.accepted - r.distinct + r.missing + r.listed_twice;
    println!("{title}: {JOBS} jobs from {CLIENTS} concurrent clients, 2 workers an instance");
    println!(
        "  submitted in {:.2} s: {:.0} submissions/s; POST latency median {:.1} ms, p99 {:.1} ms",
        r.submit_time.as_secs_f64(),
        r.accepted as f64 / r.submit_time.as_secs_f64(),
        r.latency(0.5).as_secs_f64() * 1e3,
        r.latency(0.99).as_secs_f64() * 1e3,
    );
    println!(
        "  all finished in {:.2} s: {:.0} jobs/s end to end; succeeded {} of {}, lost or duplicated {lost}",
        r.total_time.as_secs_f64(),
        r.accepted as f64 / r.total_time.as_secs_f64(),
        r.succeeded,
        r.accepted
    );
    assert_eq!(lost, 0, "jobs lost or duplicated");
}

fn main() {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("a tokio runtime");
    runtime.block_on(async {
        let dir = tempfile::tempdir().expect("a temporary directory");
        let app = common::spawn_app_with(load::service_config(dir.path(), JOBS)).await;
        let r = load::run(&app, JOBS, CLIENTS, Duration::from_secs(300)).await;
        print("(a) one instance, redb", &r);
        drop(app);

        if let Err(why) = common::pg::server() {
            println!("(b) two instances on PostgreSQL: not run, {why}");
            return;
        }
        let db = TestDatabase::create("the PostgreSQL load");
        let config = ServiceConfig {
            storage: Storage::Postgres(db.url.clone()),
            ..load::service_config(dir.path(), JOBS)
        };
        let mut apps = Vec::new();
        for _ in 0..2 {
            let url = db.url.clone();
            let store: Arc<dyn JobStore> =
                tokio::task::spawn_blocking(move || Arc::new(PostgresStore::open(&url).unwrap()))
                    .await
                    .unwrap();
            apps.push(common::spawn_app_on(config.clone(), store).await);
        }
        let refs: Vec<&common::TestApp> = apps.iter().collect();
        let r = load::run_on(&refs, JOBS, CLIENTS, Duration::from_secs(300)).await;
        print("(b) two instances, one PostgreSQL database", &r);
        drop(refs);
        drop(apps);
        drop(db);
    });
}
