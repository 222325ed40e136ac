//! A long day on one instance: the real binary with two workers and a short
//! retention (`--retention 20s`, so the purge runs every 5 s and deletes
//! finished jobs while the run goes on), fed `N` jobs of 511 samples (the
//! Table 1 unit with noise) by 8 clients that each keep 6 jobs in flight
//! and poll them once a second until they finish. First on the embedded redb store (a
//! temporary `--data-dir`), then on PostgreSQL (a database of its own from
//! `BPU_SSP_TEST_DATABASE_URL`; skipped without it).
//!
//! Every 5,000 finished jobs it prints the jobs submitted and finished, the
//! server's resident memory (VmRSS of the child in /proc), the jobs the
//! store holds and the store's size on disk (redb: the data directory's
//! files; PostgreSQL: `pg_database_size` and its tables with their indexes
//! and TOAST). At the end: the jobs lost, and whether memory and store
//! size levelled off over the last three checkpoints.
//!
//! A job is lost when it was accepted (202 with an id) and then either
//! answered 404 before a poll saw it finished, or never seen finished
//! (at the cap, submissions stop and the jobs in flight are followed for
//! two minutes more); a POST left unanswered counts too, as it may have
//! been accepted unseen. A finished job is seen at its client's next poll,
//! about a second later and long before the 20 s retention could take it,
//! so a 404 means a job that vanished unfinished, not one purged.
//!
//! The jobs are cheap (population 4, one iteration, no restart, no
//! refinement): the soak is about the service, its store and its
//! retention, not about identification time.
//!
//! Bounded: 40 minutes a store at most (`--cap-minutes`) and two more for
//! the jobs then in flight; only 127.0.0.1;
//! the child is killed at the end.
//!
//! Run with `cargo bench --bench soak -- [JOBS] [--store redb|postgres|both] [--cap-minutes M]`
//! (default 10,000 jobs on both stores).

#[path = "../tests/service/common/mod.rs"]
mod common;

use std::collections::HashMap;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use common::binary::{self, Server};
use common::pg::TestDatabase;
use serde_json::{json, Value};

const CLIENTS: usize = 8;
/// Jobs a client keeps in flight: 48 over all clients keep both workers
/// busy without a backlog that would only measure the queue.
const WINDOW: usize = 6;
/// How long a client waits between polls of its jobs: a poll is a GET per
/// job in flight, and at 50 ms 32 jobs in flight could make 600 GETs a
/// second against under 20 jobs a second here, a soak of mostly polls.
const POLL: Duration = Duration::from_secs(1);
const CHECKPOINT: usize = 5_000;
/// Short enough that the purge (every quarter of it) deletes jobs all
/// through a run; long enough above the time from a job's end to its
/// client's next poll (one `POLL` and a round of GETs) that no job is
/// purged before its client saw it finished. Unfinished jobs are never
/// purged, so the time a job waits in the queue does not count.
const RETENTION: &str = "20s";
const RETENTION_SECS: u64 = 20;
/// How long the jobs in flight at the cap are still followed: 48 jobs at
/// the slowest rate seen here (about 4 a second) take 12 s.
const GRACE: Duration = Duration::from_secs(120);
/// Spread allowed over the last three checkpoints to call a figure level.
const LEVEL: f64 = 0.10;

#[derive(Default)]
struct Counters {
    submitted: AtomicUsize,
    accepted: AtomicUsize,
    /// Submissions answered other than 202 (retried: not accepted, so not lost).
    refused: AtomicUsize,
    /// POSTs without an answer: they may have been accepted unseen.
    post_errors: AtomicUsize,
    /// GETs without an answer (retried at the next poll).
    get_errors: AtomicUsize,
    finished: AtomicUsize,
    succeeded: AtomicUsize,
    /// Accepted, then 404 before seen finished.
    not_found: AtomicUsize,
}

struct Checkpoint {
    at: Duration,
    submitted: usize,
    finished: usize,
    rss_mib: f64,
    hwm_mib: f64,
    stored: f64,
    store_mib: f64,
    detail: String,
}

enum Store {
    Redb(tempfile::TempDir),
    Postgres(TestDatabase),
}

impl Store {
    fn name(&self) -> &'static str {
        match self {
            Store::Redb(_) => "redb",
            Store::Postgres(_) => "PostgreSQL",
        }
    }

    fn args(&self) -> Vec<std::ffi::OsString> {
        match self {
            Store::Redb(dir) => binary::args([std::ffi::OsString::from("--data-dir"), dir.path().into()]),
            Store::Postgres(db) => binary::args(["--database-url", db.url.as_str()]),
        }
    }

    /// The store's size in MiB and what it is made of.
    async fn size(&self) -> (f64, String) {
        match self {
            Store::Redb(dir) => {
                let bytes = dir_bytes(dir.path());
                (mib(bytes), format!("{} B in the data directory", bytes))
            }
            Store::Postgres(db) => {
                let (client, connection) = tokio_postgres::connect(&db.url, tokio_postgres::NoTls)
                    .await
                    .expect("connect to the soak database");
                let driver = tokio::spawn(connection);
                let row = client
                    .query_one(
                        "SELECT pg_database_size(current_database()), \
                         (SELECT coalesce(sum(pg_total_relation_size(c.oid)), 0)::bigint FROM pg_class c \
                          JOIN pg_namespace n ON n.oid = c.relnamespace \
                          WHERE n.nspname = 'public' AND c.relkind = 'r'), \
                         (SELECT n_dead_tup FROM pg_stat_user_tables WHERE relname = 'bpu_ssp_jobs'), \
                         (SELECT autovacuum_count FROM pg_stat_user_tables WHERE relname = 'bpu_ssp_jobs')",
                        &[],
                    )
                    .await
                    .expect("the database's size");
                drop(client);
                let _ = driver.await;
                let (database, tables): (i64, i64) = (row.get(0), row.get(1));
                let dead: Option<i64> = row.get(2);
                let vacuums: Option<i64> = row.get(3);
                (
                    mib(tables as u64),
                    format!(
                        "database {:.1} MiB, dead rows {}, autovacuums {}",
                        mib(database as u64),
                        dead.unwrap_or(0),
                        vacuums.unwrap_or(0)
                    ),
                )
            }
        }
    }
}

fn mib(bytes: u64) -> f64 {
    bytes as f64 / (1024.0 * 1024.0)
}

fn dir_bytes(dir: &Path) -> u64 {
    std::fs::read_dir(dir)
        .map(|entries| {
            entries
                .filter_map(Result::ok)
                .filter_map(|e| e.metadata().ok())
                .filter(|m| m.is_file())
                .map(|m| m.len())
                .sum()
        })
        .unwrap_or(0)
}

/// The jobs the store holds, from the `bpu_ssp_jobs` gauges of /metrics.
async fn stored_jobs(server: &Server) -> f64 {
    let text = server.get("/metrics").await.text().await.unwrap_or_default();
    text.lines()
        .filter(|l| l.starts_with("bpu_ssp_jobs{"))
        .filter_map(|l| l.rsplit(' ').next()?.parse::<f64>().ok())
        .sum()
}

async fn checkpoint(server: &Server, store: &Store, counters: &Counters, started: Instant) -> Checkpoint {
    let (rss_mib, hwm_mib) = common::binary::memory(server.pid());
    let stored = stored_jobs(server).await;
    let (store_mib, detail) = store.size().await;
    let c = Checkpoint {
        at: started.elapsed(),
        submitted: counters.submitted.load(Ordering::Relaxed),
        finished: counters.finished.load(Ordering::Relaxed),
        rss_mib,
        hwm_mib,
        stored,
        store_mib,
        detail,
    };
    println!(
        "  {:>7.1} s  submitted {:>6}  finished {:>6}  RSS {:>6.1} MiB (peak {:>6.1})  stored jobs {:>6}  store {:>7.2} MiB ({})",
        c.at.as_secs_f64(),
        c.submitted,
        c.finished,
        c.rss_mib,
        c.hwm_mib,
        c.stored,
        c.store_mib,
        c.detail
    );
    c
}

/// One client: `share` jobs, at most `WINDOW` in flight, each polled until
/// it is seen finished or answers 404. After `stop` it submits no more but
/// still follows its jobs in flight, so that the cap does not count them
/// lost; after `give_up` it returns the ids still in flight.
async fn client(
    server: Arc<Server>,
    body: Value,
    share: usize,
    counters: Arc<Counters>,
    stop: Arc<AtomicBool>,
    give_up: Arc<AtomicBool>,
) -> Vec<String> {
    let url = format!("{}/v1/jobs", server.base);
    let mut sent = 0;
    let mut in_flight: Vec<String> = Vec::with_capacity(WINDOW);
    let more = |sent: usize| sent < share && !stop.load(Ordering::Relaxed);
    while (more(sent) || !in_flight.is_empty()) && !give_up.load(Ordering::Relaxed) {
        while in_flight.len() < WINDOW && more(sent) {
            counters.submitted.fetch_add(1, Ordering::Relaxed);
            sent += 1;
            match server.client.post(&url).json(&body).send().await {
                Ok(r) if r.status() == 202 => {
                    let job: Value = r.json().await.expect("a job");
                    in_flight.push(job["id"].as_str().expect("an id").to_string());
                    counters.accepted.fetch_add(1, Ordering::Relaxed);
                }
                Ok(_) => {
                    // Not accepted: submit it again after a pause.
                    counters.refused.fetch_add(1, Ordering::Relaxed);
                    sent -= 1;
                    tokio::time::sleep(Duration::from_millis(200)).await;
                    break;
                }
                Err(_) => {
                    counters.post_errors.fetch_add(1, Ordering::Relaxed);
                }
            }
        }
        tokio::time::sleep(POLL).await;
        let mut still = Vec::with_capacity(WINDOW);
        for id in in_flight.drain(..) {
            match server.client.get(format!("{url}/{id}")).send().await {
                Ok(r) if r.status() == 404 => {
                    counters.not_found.fetch_add(1, Ordering::Relaxed);
                }
                Ok(r) if r.status() == 200 => {
                    let job: Value = r.json().await.expect("a job");
                    match job["status"].as_str() {
                        Some("queued" | "running") => still.push(id),
                        Some(status) => {
                            counters.finished.fetch_add(1, Ordering::Relaxed);
                            if status == "succeeded" {
                                counters.succeeded.fetch_add(1, Ordering::Relaxed);
                            }
                        }
                        None => panic!("a job without a status: {job}"),
                    }
                }
                _ => {
                    counters.get_errors.fetch_add(1, Ordering::Relaxed);
                    still.push(id);
                }
            }
        }
        in_flight = still;
    }
    in_flight
}

/// Whether the last three values lie within `LEVEL` of their largest.
fn level(values: &[f64]) -> Option<bool> {
    let last = values.get(values.len().checked_sub(3)?..)?;
    let max = last.iter().cloned().fold(f64::MIN, f64::max);
    let min = last.iter().cloned().fold(f64::MAX, f64::min);
    Some(max - min <= LEVEL * max)
}

fn verdict(values: &[f64]) -> String {
    let shown: Vec<String> = values
        .iter()
        .rev()
        .take(3)
        .rev()
        .map(|v| format!("{v:.1}"))
        .collect();
    match level(values) {
        Some(true) => format!("levelled off (last three {})", shown.join(", ")),
        Some(false) => format!("NOT level (last three {})", shown.join(", ")),
        None => "too few checkpoints to judge".to_string(),
    }
}

/// Runs the soak on `store`; returns the jobs lost.
async fn soak(store: Store, jobs: usize, cap: Duration) -> usize {
    let mut args = binary::args(["--workers", "2", "--retention", RETENTION]);
    args.extend(store.args());
    let server = Arc::new(binary::start(&args).await);
    let mut body = server.record(511, 1).await;
    body["options"] =
        json!({"population": 4, "max_iterations": 1, "max_restarts": 0, "refine": false, "seed": 1});
    body["well_id"] = json!("soak");
    println!(
        "{}: {jobs} jobs of 511 samples, {CLIENTS} clients x {WINDOW} in flight, 2 workers, --retention {RETENTION}, cap {} min",
        store.name(),
        cap.as_secs() / 60
    );
    let counters = Arc::new(Counters::default());
    let stop = Arc::new(AtomicBool::new(false));
    let give_up = Arc::new(AtomicBool::new(false));
    let started = Instant::now();
    let mut checkpoints = vec![checkpoint(&server, &store, &counters, started).await];
    let mut tasks = Vec::new();
    for c in 0..CLIENTS {
        let share = jobs / CLIENTS + usize::from(c < jobs % CLIENTS);
        tasks.push(tokio::spawn(client(
            server.clone(),
            body.clone(),
            share,
            counters.clone(),
            stop.clone(),
            give_up.clone(),
        )));
    }
    let mut next = CHECKPOINT;
    let mut capped = false;
    while !tasks.iter().all(|t| t.is_finished()) {
        tokio::time::sleep(Duration::from_millis(200)).await;
        let finished = counters.finished.load(Ordering::Relaxed);
        if finished >= next {
            checkpoints.push(checkpoint(&server, &store, &counters, started).await);
            next += CHECKPOINT;
        }
        if started.elapsed() > cap && !capped {
            println!(
                "  the cap of {} min is reached: no more submissions, the jobs in flight are followed for {} s more",
                cap.as_secs() / 60,
                GRACE.as_secs()
            );
            stop.store(true, Ordering::Relaxed);
            capped = true;
        }
        if started.elapsed() > cap + GRACE {
            give_up.store(true, Ordering::Relaxed);
        }
    }
    let mut unfinished = 0;
    for t in tasks {
        unfinished += t.await.expect("a client").len();
    }
    let elapsed = started.elapsed();
    if checkpoints
        .last()
        .is_none_or(|c| c.finished != counters.finished.load(Ordering::Relaxed))
    {
        checkpoints.push(checkpoint(&server, &store, &counters, started).await);
    }
    let finished = counters.finished.load(Ordering::Relaxed);
    println!(
        "  all clients done in {:.1} s ({:.1} jobs/s)",
        elapsed.as_secs_f64(),
        finished as f64 / elapsed.as_secs_f64()
    );
    // Past the retention and one purge interval, every job must be gone.
    tokio::time::sleep(Duration::from_secs(RETENTION_SECS + RETENTION_SECS / 4 + 2)).await;
    println!("  after the retention and a purge more:");
    let drained = checkpoint(&server, &store, &counters, started).await;
    let listed = server
        .get("/v1/jobs?limit=100")
        .await
        .json::<Value>()
        .await
        .expect("a listing");
    let listed = listed["jobs"].as_array().map_or(0, Vec::len);

    let c = |a: &AtomicUsize| a.load(Ordering::Relaxed);
    let lost = c(&counters.not_found) + unfinished + c(&counters.post_errors);
    println!(
        "  submitted {}, accepted {}, refused {} (resubmitted), finished {} (succeeded {}), \
         404 before finishing {}, unfinished at the end {unfinished}, POSTs unanswered {}, GETs unanswered {}",
        c(&counters.submitted),
        c(&counters.accepted),
        c(&counters.refused),
        finished,
        c(&counters.succeeded),
        c(&counters.not_found),
        c(&counters.post_errors),
        c(&counters.get_errors),
    );
    println!(
        "  jobs lost: {lost}; jobs listed after the run: {listed}, held per /metrics: {}",
        drained.stored
    );
    // The first checkpoint is the idle service: judge the run's own.
    let run = &checkpoints[1..];
    let rss: Vec<f64> = run.iter().map(|c| c.rss_mib).collect();
    let size: Vec<f64> = run.iter().map(|c| c.store_mib).collect();
    println!("  resident memory: {}", verdict(&rss));
    println!("  store size: {}", verdict(&size));
    drop(server);
    drop(store);
    lost
}

struct Args {
    jobs: usize,
    stores: Vec<&'static str>,
    cap: Duration,
}

fn parse_args() -> Args {
    let mut args = Args {
        jobs: 10_000,
        stores: vec!["redb", "postgres"],
        cap: Duration::from_secs(40 * 60),
    };
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        match a.as_str() {
            // What `cargo bench` passes to every bench binary.
            "--bench" => {}
            "--store" => {
                args.stores = match it.next().as_deref() {
                    Some("redb") => vec!["redb"],
                    Some("postgres") => vec!["postgres"],
                    Some("both") => vec!["redb", "postgres"],
                    other => panic!("--store takes redb, postgres or both, got {other:?}"),
                }
            }
            "--cap-minutes" => {
                let m: u64 = it
                    .next()
                    .and_then(|m| m.parse().ok())
                    .expect("--cap-minutes takes a number");
                args.cap = Duration::from_secs(m * 60);
            }
            n => args.jobs = n.parse().unwrap_or_else(|_| panic!("unknown argument {n:?}")),
        }
    }
    args
}

fn main() {
    let args = parse_args();
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("a tokio runtime");
    let mut lost = HashMap::new();
    runtime.block_on(async {
        for store in &args.stores {
            let store = match *store {
                "redb" => Store::Redb(tempfile::tempdir().expect("a temporary directory")),
                _ => match common::pg::server() {
                    Ok(_) => Store::Postgres(TestDatabase::create("the PostgreSQL soak")),
                    Err(why) => {
                        println!("postgres: not run, {why}");
                        continue;
                    }
                },
            };
            let name = store.name();
            lost.insert(name, soak(store, args.jobs, args.cap).await);
        }
    });
    assert!(lost.values().all(|&n| n == 0), "jobs lost: {lost:?}");
}
