//! A database outage under a stream of submissions, with the real binary:
//! two instances reach PostgreSQL through a proxy that, in the middle of
//! the stream, drops every connection and refuses new ones for 10 s. Every
//! submission is answered 202 or 503 (with `Retry-After`), never a 500;
//! every accepted job succeeds and is listed once; submissions are
//! accepted again soon after the database returns; `/healthz` and
//! `/metrics` say what happened. The figures are printed (`--nocapture`).
//! Without a PostgreSQL server the harness reports it ignored.

use std::collections::BTreeSet;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde_json::{json, Value};

use crate::common::binary::Server;
use crate::common::pg::TestDatabase;
use crate::common::proxy::in_front_of;

/// Clients submitting at once, each to both instances in turn.
const CLIENTS: usize = 3;
/// A client's pause between two submissions: a steady stream of about
/// `CLIENTS / PAUSE` submissions a second, light enough for two cores.
const PAUSE: Duration = Duration::from_millis(400);
/// The stream's phases: the database up, away, and back. Up long enough
/// for about twenty submissions to be accepted and some to be in flight at
/// the cut; back for two seconds past [`RECOVERY`], whose submissions must
/// all be accepted.
const BEFORE: Duration = Duration::from_secs(3);
const OUTAGE: Duration = Duration::from_secs(10);
const AFTER: Duration = Duration::from_secs(7);
/// Longest wait after the database's return for submissions to be
/// accepted again.
const RECOVERY: Duration = Duration::from_secs(5);

async fn instance(url: &str) -> Server {
    crate::instances::instance(url, "3s").await
}

/// One submission as its client saw it.
#[derive(Debug, Clone)]
struct Answer {
    instance: usize,
    sent: Instant,
    answered: Instant,
    /// `None` if no HTTP answer came at all.
    status: Option<u16>,
    retry_after: bool,
    code: Option<String>,
    id: Option<String>,
}

async fn submit(server: &Server, instance: usize, body: &Value) -> Answer {
    let sent = Instant::now();
    let r = server
        .client
        .post(format!("{}/v1/jobs", server.base))
        .json(body)
        .send()
        .await;
    let (status, retry_after, json) = match r {
        Ok(r) => {
            let status = r.status().as_u16();
            let retry_after = r.headers().contains_key("retry-after");
            (Some(status), retry_after, r.json::<Value>().await.ok())
        }
        Err(_) => (None, false, None),
    };
    let json = json.unwrap_or(Value::Null);
    Answer {
        instance,
        sent,
        answered: Instant::now(),
        status,
        retry_after,
        code: json["error"]["code"].as_str().map(str::to_string),
        id: (status == Some(202))
            .then(|| json["id"].as_str().map(str::to_string))
            .flatten(),
    }
}

/// The value of the series `name{labels}` in a Prometheus text body, 0 if
/// it is not there (a counter never incremented is not rendered).
fn sample(text: &str, name: &str, labels: &[(&str, &str)]) -> f64 {
    text.lines()
        .filter(|l| !l.starts_with('#'))
        .filter_map(|l| l.rsplit_once(' '))
        .filter(|(series, _)| match series.strip_prefix(name) {
            Some("") => labels.is_empty(),
            Some(rest) => rest
                .strip_prefix('{')
                .and_then(|r| r.strip_suffix('}'))
                .is_some_and(|inner| {
                    let got: BTreeSet<&str> = inner.split(',').collect();
                    labels
                        .iter()
                        .all(|(k, v)| got.contains(format!("{k}=\"{v}\"").as_str()))
                }),
            None => false,
        })
        .map(|(_, v)| v.parse::<f64>().unwrap())
        .sum()
}

async fn scrape(server: &Server) -> String {
    let r = server.get("/metrics").await;
    assert_eq!(r.status(), 200, "/metrics answers, the store up or not");
    r.text().await.unwrap()
}

fn failed_inserts(metrics: &str) -> f64 {
    sample(
        metrics,
        "bpu_ssp_store_errors_total",
        &[("operation", "insert"), ("error", "unavailable")],
    )
}

async fn health(server: &Server) -> Value {
    let r = server.get("/healthz").await;
    assert_eq!(r.status(), 200, "alive, whatever the store");
    r.json().await.unwrap()
}

/// Every job in the store, paged through both instances in turn (the
/// cursor is the database's, so either instance continues the other's).
async fn all_jobs(servers: &[Arc<Server>]) -> Vec<Value> {
    let mut out = Vec::new();
    let mut cursor: Option<String> = None;
    for page_no in 0.. {
        let server = &servers[page_no % servers.len()];
        let path = match &cursor {
            Some(c) => format!("/v1/jobs?limit=25&cursor={c}"),
            None => "/v1/jobs?limit=25".to_string(),
        };
        let r = server.get(&path).await;
        assert_eq!(r.status(), 200, "GET {path}");
        let page: Value = r.json().await.unwrap();
        out.extend(page["jobs"].as_array().unwrap().iter().cloned());
        match page["next_cursor"].as_str() {
            Some(c) => cursor = Some(c.to_string()),
            None => break,
        }
    }
    out
}

fn secs(d: Duration) -> f64 {
    d.as_secs_f64()
}

pub(crate) async fn a_ten_second_database_outage_under_a_stream_of_submissions_to_two_instances_answers_503s_and_loses_no_accepted_job(
) {
    const NAME: &str = "a_ten_second_database_outage";
    let db = TestDatabase::create(NAME);
    let (proxy, url) = in_front_of(&db).await;
    let servers = [Arc::new(instance(&url).await), Arc::new(instance(&url).await)];
    let record = servers[0].record(64, 7).await;
    for s in &servers {
        assert_eq!(health(s).await["store"], "up");
    }
    let inserts_before: Vec<f64> = {
        let mut v = Vec::new();
        for s in &servers {
            v.push(failed_inserts(&scrape(s).await));
        }
        v
    };

    let begun = Instant::now();
    let ends = begun + BEFORE + OUTAGE + AFTER;
    let answers = Arc::new(Mutex::new(Vec::<Answer>::new()));
    let mut clients = Vec::new();
    for c in 0..CLIENTS {
        let (servers, answers, record) = (servers.clone(), answers.clone(), record.clone());
        clients.push(tokio::spawn(async move {
            let mut n = 0u64;
            while Instant::now() < ends {
                let i = (c + n as usize) % servers.len();
                let seed = c as u64 * 100_000 + n;
                let mut body = record.clone();
                body["options"] =
                    json!({"population": 10, "max_iterations": 10, "max_restarts": 0, "seed": seed});
                let answer = submit(&servers[i], i, &body).await;
                answers.lock().unwrap().push(answer);
                n += 1;
                tokio::time::sleep(PAUSE).await;
            }
        }));
    }

    tokio::time::sleep_until((begun + BEFORE).into()).await;
    proxy.cut();
    let cut_at = Instant::now();
    // Mid-outage, every instance says so, on /healthz and /readyz, and its
    // metrics still answer, with the store's failures counted.
    tokio::time::sleep(Duration::from_secs(2)).await;
    let scraped_during = Instant::now();
    let mut inserts_during = Vec::new();
    for s in &servers {
        let h = health(s).await;
        assert_eq!(h["store"], "down", "{h}");
        assert_eq!(s.get("/readyz").await.status(), 503);
        let m = scrape(s).await;
        assert_eq!(sample(&m, "bpu_ssp_store_up", &[]), 0.0, "{m}");
        assert!(
            sample(&m, "bpu_ssp_store_errors_total", &[("operation", "ping")]) >= 1.0,
            "the probe's failure is counted: {m}"
        );
        inserts_during.push(failed_inserts(&m));
    }
    tokio::time::sleep_until((cut_at + OUTAGE).into()).await;
    proxy.restore();
    let restored_at = Instant::now();
    // The store's state comes back on /healthz by itself.
    let mut healthy_again = Vec::new();
    for s in &servers {
        loop {
            if health(s).await["store"] == "up" {
                healthy_again.push(restored_at.elapsed());
                break;
            }
            assert!(
                restored_at.elapsed() < RECOVERY,
                "/healthz still says the store is down {RECOVERY:?} after its return"
            );
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }

    for c in clients {
        c.await.unwrap();
    }
    let answers = answers.lock().unwrap().clone();

    // Every submission had an answer, 202 or 503; every 503 the store's,
    // in the one error shape, with Retry-After.
    let by_status = |s: u16| answers.iter().filter(|a| a.status == Some(s)).count();
    let unanswered = answers.iter().filter(|a| a.status.is_none()).count();
    let server_errors_but_503 = answers
        .iter()
        .filter(|a| a.status.is_some_and(|s| s >= 500 && s != 503))
        .count();
    let (accepted, refused, internal) = (by_status(202), by_status(503), by_status(500));
    assert_eq!(unanswered, 0, "every submission is answered");
    for a in &answers {
        assert!(matches!(a.status, Some(202 | 503)), "{a:?}");
        if a.status == Some(503) {
            assert!(a.retry_after, "a 503 without Retry-After: {a:?}");
            assert_eq!(a.code.as_deref(), Some("store_unavailable"), "{a:?}");
        }
    }
    // Up, the database takes every submission; away, it takes none.
    for a in &answers {
        if a.answered < cut_at {
            assert_eq!(a.status, Some(202), "refused before the outage: {a:?}");
        }
        if a.sent >= cut_at && a.answered < restored_at {
            assert_eq!(a.status, Some(503), "accepted during the outage: {a:?}");
        }
        if a.sent >= restored_at + RECOVERY {
            assert_eq!(a.status, Some(202), "refused after the recovery: {a:?}");
        }
    }
    let first_accepted_after = answers
        .iter()
        .filter(|a| a.sent >= restored_at && a.status == Some(202))
        .map(|a| a.answered - restored_at)
        .min()
        .expect("a submission accepted after the return");
    assert!(
        first_accepted_after < RECOVERY,
        "first acceptance {first_accepted_after:?} after the return"
    );
    assert!(refused > 0, "the outage was seen");

    // Each refused submission is one failed insert on its instance, counted.
    let mut counted = Vec::new();
    for (i, s) in servers.iter().enumerate() {
        let refused_here = answers
            .iter()
            .filter(|a| a.instance == i && a.status == Some(503))
            .count() as f64;
        let grown = failed_inserts(&scrape(s).await) - inserts_before[i];
        assert_eq!(grown, refused_here, "instance {i}: failed inserts counted");
        counted.push(grown);
        let refused_by_then = answers
            .iter()
            .filter(|a| a.instance == i && a.status == Some(503) && a.answered < scraped_during)
            .count() as f64;
        assert!(
            inserts_during[i] - inserts_before[i] >= refused_by_then,
            "instance {i}: the failures are counted while the store is down"
        );
    }

    // Every accepted job finishes, succeeded, and is listed exactly once.
    let ids: Vec<&str> = answers.iter().filter_map(|a| a.id.as_deref()).collect();
    assert_eq!(ids.len(), accepted, "every 202 carries an id");
    for (n, id) in ids.iter().enumerate() {
        servers[n % 2].wait_succeeded(id).await;
    }
    let listed = all_jobs(&servers).await;
    let listed_ids: Vec<&str> = listed.iter().map(|j| j["id"].as_str().unwrap()).collect();
    let distinct: BTreeSet<&str> = listed_ids.iter().copied().collect();
    assert_eq!(distinct.len(), listed_ids.len(), "a job listed twice");
    let accepted_ids: BTreeSet<&str> = ids.iter().copied().collect();
    assert_eq!(accepted_ids.len(), ids.len(), "two 202s with one id");
    let missing: Vec<&&str> = accepted_ids.difference(&distinct).collect();
    assert!(missing.is_empty(), "accepted jobs not listed: {missing:?}");
    // A submission whose answer was lost as the connection dropped may have
    // been committed all the same (its client got a 503 and would retry,
    // with an Idempotency-Key to be safe): at most one per submission in
    // flight at the cut. Such a job is a job like any other and runs too.
    let in_flight_at_cut = answers
        .iter()
        .filter(|a| a.sent < cut_at && a.answered >= cut_at && a.status == Some(503))
        .count();
    let unacknowledged = distinct.len() - accepted_ids.len();
    assert!(
        unacknowledged <= in_flight_at_cut,
        "{unacknowledged} jobs stored that no one was told of, {in_flight_at_cut} in flight at the cut"
    );
    let not_succeeded: Vec<&Value> = listed.iter().filter(|j| j["status"] != "succeeded").collect();
    assert!(not_succeeded.is_empty(), "{not_succeeded:?}");

    println!(
        "database outage of {:.1} s under {} submissions ({CLIENTS} clients, 2 instances): \
         accepted {accepted}, 503 {refused}, 500 {internal}, other 5xx {server_errors_but_503}, unanswered {unanswered}; \
         first acceptance {:.2} s after the return; /healthz up again after {:.2} s and {:.2} s; \
         jobs finished {}/{accepted} succeeded, listed once {}, stored but answered 503 {unacknowledged}; \
         failed inserts counted {} + {}; proxy connections {}",
        secs(restored_at - cut_at),
        answers.len(),
        secs(first_accepted_after),
        secs(healthy_again[0]),
        secs(healthy_again[1]),
        ids.len(),
        listed.len(),
        counted[0],
        counted[1],
        proxy.connections(),
    );
}
