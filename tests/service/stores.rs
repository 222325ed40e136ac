//! The store conformance suite: every behaviour the runner relies on,
//! checked on every store (memory, the embedded redb database, and
//! PostgreSQL in [`postgres`], which the `postgres` test binary runs).

use std::sync::Arc;
use std::time::Duration;

use bpu_ssp::jobs::callback::{AttemptOutcome, Backoff, DeliveryState};
use bpu_ssp::jobs::model::{
    Fingerprint, Job, JobErrorCode, JobFailure, JobId, JobInput, JobStatus, NewJob, Outcome, Progress,
};
use bpu_ssp::jobs::store::{Cancelled, Inserted, JobStore, Lease, ListFilter, StoreError};
use bpu_ssp::storage::memory::MemoryStore;
use bpu_ssp::storage::redb_store::RedbStore;
use bpu_ssp_core::identify::{IdentifyConfig, Measurements};
use chrono::Utc;

const LEASE: Duration = Duration::from_secs(30);

/// A small valid record.
fn input(tag: f64) -> JobInput {
    let n = 40;
    let crank: Vec<f64> = (0..n).map(|i| 360.0 * i as f64 / n as f64).collect();
    let beam = crank.iter().map(|p| 20.0 * p.to_radians().cos() + tag).collect();
    JobInput::new(Measurements::new(beam, crank, None, None, 1.12).unwrap())
}

fn new_job(well: &str, key: Option<&str>, fingerprint: u8) -> NewJob {
    NewJob {
        job: Job::queued(
            Some(well.to_string()),
            IdentifyConfig::default().with_seed(fingerprint as u64),
            Fingerprint([fingerprint; 32]),
        ),
        input: input(fingerprint as f64),
        idempotency_key: key.map(str::to_string),
    }
}

fn insert(store: &dyn JobStore, well: &str) -> JobId {
    let new = new_job(well, None, 1);
    let id = new.job.id;
    assert_eq!(store.insert(new, 1000).unwrap(), Inserted::Created);
    id
}

fn counts(store: &dyn JobStore) -> [usize; 5] {
    store.counts().unwrap()
}

fn an_outcome() -> Outcome {
    Outcome::Failed(JobFailure::new(JobErrorCode::Internal, "a test outcome"))
}

/// Inserts keep the job as given, refuse a full queue, and answer a used
/// idempotency key with its job.
pub fn admission(store: &dyn JobStore) {
    let first = new_job("w", Some("key-1"), 7);
    let job = first.job.clone();
    assert_eq!(store.insert(first, 2).unwrap(), Inserted::Created);
    let back = store.get(job.id).unwrap().unwrap();
    assert_eq!(back, job, "a job is stored as given");
    let again = new_job("w", Some("key-1"), 8);
    match store.insert(again, 2).unwrap() {
        Inserted::Existing(existing) => assert_eq!(existing.id, job.id),
        other => panic!("{other:?}"),
    }
    insert(store, "w");
    assert_eq!(
        store.insert(new_job("w", None, 9), 2).unwrap(),
        Inserted::QueueFull
    );
    // A used key is answered even when the queue is full.
    assert!(matches!(
        store.insert(new_job("w", Some("key-1"), 9), 2).unwrap(),
        Inserted::Existing(_)
    ));
    assert_eq!(counts(store), [2, 0, 0, 0, 0]);
    assert_eq!(store.get(JobId::new()).unwrap(), None);
}

/// Workers claim the oldest queued job with its input; the lease belongs to
/// its owner; finishing, releasing and cancelling follow the owner.
pub fn queue_and_leases(store: &dyn JobStore) {
    let a = new_job("w", None, 1);
    let b = new_job("w", None, 2);
    let (ida, idb) = (a.job.id, b.job.id);
    let input_a = a.input.clone();
    store.insert(a, 10).unwrap();
    store.insert(b, 10).unwrap();
    let claimed = store.claim("one", LEASE).unwrap().expect("a queued job");
    assert_eq!(claimed.job.id, ida, "oldest first");
    assert_eq!(claimed.job.status, JobStatus::Running);
    assert!(claimed.job.started_at.is_some());
    assert_eq!(claimed.input, Ok(input_a));
    assert_eq!(counts(store), [1, 1, 0, 0, 0]);

    let progress = Progress {
        run: 0,
        iteration: 3,
        best_objective_deg: Some(0.5),
    };
    assert_eq!(
        store.heartbeat(ida, "one", Some(progress), LEASE).unwrap(),
        Lease::Held
    );
    assert_eq!(store.get(ida).unwrap().unwrap().progress, Some(progress));
    assert_eq!(store.heartbeat(ida, "two", None, LEASE).unwrap(), Lease::Lost);
    assert!(!store.finish(ida, "two", an_outcome()).unwrap(), "not the owner");
    assert_eq!(store.get(ida).unwrap().unwrap().status, JobStatus::Running);

    store.release(ida, "one").unwrap();
    let again = store.get(ida).unwrap().unwrap();
    assert_eq!((again.status, again.started_at), (JobStatus::Queued, None));
    assert_eq!(
        store.claim("two", LEASE).unwrap().unwrap().job.id,
        ida,
        "released to the front"
    );
    assert!(store.finish(ida, "two", an_outcome()).unwrap());
    let done = store.get(ida).unwrap().unwrap();
    assert_eq!(done.status, JobStatus::Failed);
    assert!(done.finished_at.is_some());
    assert_eq!(done.error.unwrap().code, JobErrorCode::Internal);
    assert_eq!(
        store.heartbeat(ida, "two", None, LEASE).unwrap(),
        Lease::Lost,
        "finished"
    );

    assert_eq!(store.claim("one", LEASE).unwrap().unwrap().job.id, idb);
    assert!(store.claim("one", LEASE).unwrap().is_none(), "the queue is empty");
    assert_eq!(counts(store), [0, 1, 0, 1, 0]);
}

/// Cancelling stops the lease and is final; finished jobs cannot be
/// cancelled; deleting removes a finished job and frees its key.
pub fn cancel_and_delete(store: &dyn JobStore) {
    let queued = insert(store, "w");
    let keyed = new_job("w", Some("k"), 3);
    let running = keyed.job.id;
    store.insert(keyed, 10).unwrap();
    assert_eq!(store.claim("one", LEASE).unwrap().unwrap().job.id, queued);
    assert_eq!(store.claim("one", LEASE).unwrap().unwrap().job.id, running);
    match store.cancel(running).unwrap() {
        Cancelled::Done(job) => {
            assert_eq!(job.status, JobStatus::Cancelled);
            assert!(job.finished_at.is_some());
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(store.heartbeat(running, "one", None, LEASE).unwrap(), Lease::Lost);
    assert!(
        !store.finish(running, "one", an_outcome()).unwrap(),
        "cancel is final"
    );
    assert_eq!(store.get(running).unwrap().unwrap().status, JobStatus::Cancelled);
    assert_eq!(
        store.cancel(running).unwrap(),
        Cancelled::AlreadyFinished(JobStatus::Cancelled)
    );
    assert_eq!(store.cancel(JobId::new()).unwrap(), Cancelled::NotFound);

    assert_eq!(
        store.delete(queued).unwrap(),
        Some(JobStatus::Running),
        "not deleted while running"
    );
    assert!(store.get(queued).unwrap().is_some());
    assert_eq!(store.delete(running).unwrap(), Some(JobStatus::Cancelled));
    assert_eq!(store.get(running).unwrap(), None);
    assert_eq!(store.delete(running).unwrap(), None);
    assert_eq!(
        store.insert(new_job("w", Some("k"), 4), 10).unwrap(),
        Inserted::Created,
        "the key is free again"
    );
    assert_eq!(counts(store), [1, 1, 0, 0, 0]);
}

/// Pages run newest first, filter, end without a cursor, and reject a
/// foreign cursor.
pub fn listing(store: &dyn JobStore) {
    let made: Vec<JobId> = (0..5)
        .map(|i| insert(store, if i % 2 == 0 { "a" } else { "b" }))
        .collect();
    let all = ListFilter::default();
    let ids = |p: &bpu_ssp::jobs::store::Page| p.jobs.iter().map(|j| j.id).collect::<Vec<_>>();
    let p1 = store.list(&all, None, 2).unwrap();
    assert_eq!(ids(&p1), vec![made[4], made[3]]);
    let p2 = store.list(&all, p1.next_cursor.as_deref(), 2).unwrap();
    assert_eq!(ids(&p2), vec![made[2], made[1]]);
    let p3 = store.list(&all, p2.next_cursor.as_deref(), 2).unwrap();
    assert_eq!(ids(&p3), vec![made[0]]);
    assert_eq!(p3.next_cursor, None);
    let a = ListFilter {
        well_id: Some("a".into()),
        ..ListFilter::default()
    };
    let pa = store.list(&a, None, 3).unwrap();
    assert_eq!(ids(&pa), vec![made[4], made[2], made[0]]);
    assert_eq!(pa.next_cursor, None, "exactly a full page has no next page");
    let running = ListFilter {
        status: Some(JobStatus::Running),
        ..ListFilter::default()
    };
    assert!(store.list(&running, None, 10).unwrap().jobs.is_empty());
    assert!(matches!(
        store.list(&all, Some("bogus"), 2),
        Err(StoreError::InvalidCursor)
    ));
}

/// A result to finish jobs with: one identification of the Table 1 unit,
/// made once.
fn a_result() -> Outcome {
    use bpu_ssp::jobs::model::JobResult;
    use std::sync::OnceLock;
    static FOUND: OnceLock<bpu_ssp_core::identify::Identification> = OnceLock::new();
    let identification = FOUND
        .get_or_init(|| {
            let data = bpu_ssp_core::synthetic::Synthetic::table1()
                .generate()
                .unwrap()
                .measurements(false)
                .unwrap();
            let config = IdentifyConfig::field().with_seed(1);
            bpu_ssp_core::identify::identify(&data, &config, &mut bpu_ssp_core::optimize::NoObserver).unwrap()
        })
        .clone();
    Outcome::Succeeded(Box::new(JobResult {
        identification,
        elapsed_ms: 1,
        torque: None,
        crank_angle: None,
        unit_match: None,
        changes: None,
    }))
}

/// A well's history holds its succeeded jobs of one owner in the order
/// they finished (not the order they were submitted), page by page; not
/// another well's, nor another tenant's (unless asked for every tenant's),
/// nor a failed one, nor a deleted one.
pub fn history(store: &dyn JobStore) {
    let submit = |well: &str, owner: Option<&str>| {
        let mut new = new_job(well, None, 1);
        new.job.owner = owner.map(str::to_string);
        let id = new.job.id;
        assert_eq!(store.insert(new, 1000).unwrap(), Inserted::Created);
        id
    };
    let first = submit("h", None);
    let second = submit("h", None);
    let elsewhere = submit("other", None);
    let theirs = submit("h", Some("ops-north"));
    let failed = submit("h", None);
    for _ in 0..5 {
        store.claim("one", LEASE).unwrap().unwrap();
    }
    // The second submitted finishes first.
    for (id, outcome) in [
        (second, a_result()),
        (first, a_result()),
        (elsewhere, a_result()),
        (theirs, a_result()),
        (failed, an_outcome()),
    ] {
        std::thread::sleep(Duration::from_millis(3));
        assert!(store.finish(id, "one", outcome).unwrap());
    }
    use bpu_ssp::jobs::store::HistoryFilter;
    let mine = HistoryFilter {
        well_id: "h".into(),
        owner: Some(None),
    };
    let ids = |p: &bpu_ssp::jobs::store::HistoryPage| p.jobs.iter().map(|j| j.id).collect::<Vec<_>>();
    let all = store.history(&mine, None, 10).unwrap();
    assert_eq!(ids(&all), vec![second, first]);
    assert_eq!(all.next_cursor, None);
    let p1 = store.history(&mine, None, 1).unwrap();
    assert_eq!(ids(&p1), vec![second]);
    let p2 = store.history(&mine, p1.next_cursor.as_deref(), 1).unwrap();
    assert_eq!(ids(&p2), vec![first]);
    assert_eq!(p2.next_cursor, None, "exactly a full page has no next page");
    let everyone = HistoryFilter {
        well_id: "h".into(),
        owner: None,
    };
    assert_eq!(
        ids(&store.history(&everyone, None, 10).unwrap()),
        vec![second, first, theirs]
    );
    let north = HistoryFilter {
        well_id: "h".into(),
        owner: Some(Some("ops-north".into())),
    };
    assert_eq!(ids(&store.history(&north, None, 10).unwrap()), vec![theirs]);
    let none = HistoryFilter {
        well_id: "never".into(),
        owner: Some(None),
    };
    assert!(store.history(&none, None, 10).unwrap().jobs.is_empty());
    for bad in ["bogus", "c1-1"] {
        assert!(matches!(
            store.history(&mine, Some(bad), 1),
            Err(StoreError::InvalidCursor)
        ));
    }
    assert_eq!(store.delete(second).unwrap(), Some(JobStatus::Succeeded));
    assert_eq!(ids(&store.history(&mine, None, 10).unwrap()), vec![first]);
    // A page's cursor still holds when its last job is deleted.
    assert_eq!(
        ids(&store.history(&mine, p1.next_cursor.as_deref(), 10).unwrap()),
        vec![first]
    );
}

/// A well's history read backwards is its succeeded jobs of one owner
/// newest first, a bounded read at a time from before a place in it, the
/// history's order reversed; not another well's, another tenant's (unless
/// asked for every tenant's), a failed one or a deleted one.
pub fn history_backwards(store: &dyn JobStore) {
    use bpu_ssp::jobs::store::{HistoryFilter, HistoryKey};
    let submit = |well: &str, owner: Option<&str>| {
        let mut new = new_job(well, None, 1);
        new.job.owner = owner.map(str::to_string);
        let id = new.job.id;
        assert_eq!(store.insert(new, 1000).unwrap(), Inserted::Created);
        id
    };
    let mine: Vec<JobId> = (0..5).map(|_| submit("h", None)).collect();
    let elsewhere = submit("other", None);
    let theirs = submit("h", Some("ops-north"));
    let failed = submit("h", None);
    for _ in 0..8 {
        store.claim("one", LEASE).unwrap().unwrap();
    }
    // Finished in another order than submitted: the fourth first.
    let order = [
        mine[3], mine[0], elsewhere, theirs, mine[4], failed, mine[1], mine[2],
    ];
    for id in order {
        std::thread::sleep(Duration::from_millis(3));
        let outcome = if id == failed { an_outcome() } else { a_result() };
        assert!(store.finish(id, "one", outcome).unwrap());
    }
    let filter = HistoryFilter {
        well_id: "h".into(),
        owner: Some(None),
    };
    let ids = |rows: &[(HistoryKey, Job)]| rows.iter().map(|(_, j)| j.id).collect::<Vec<_>>();
    let newest_first = vec![mine[2], mine[1], mine[4], mine[0], mine[3]];
    assert_eq!(
        ids(&store.history_before(&filter, None, 10).unwrap()),
        newest_first
    );
    let forwards = store.history(&filter, None, 10).unwrap();
    let mut reversed: Vec<JobId> = forwards.jobs.iter().map(|j| j.id).collect();
    reversed.reverse();
    assert_eq!(reversed, newest_first, "the history's order reversed");
    // Read two at a time from before the last read's oldest.
    let mut walked = Vec::new();
    let mut before = None;
    loop {
        let rows = store.history_before(&filter, before, 2).unwrap();
        assert!(rows.len() <= 2);
        walked.extend(ids(&rows));
        match rows.last() {
            Some((key, _)) if rows.len() == 2 => before = Some(*key),
            _ => break,
        }
    }
    assert_eq!(walked, newest_first);
    let everyone = HistoryFilter {
        well_id: "h".into(),
        owner: None,
    };
    assert_eq!(
        ids(&store.history_before(&everyone, None, 10).unwrap()),
        vec![mine[2], mine[1], mine[4], theirs, mine[0], mine[3]]
    );
    let north = HistoryFilter {
        well_id: "h".into(),
        owner: Some(Some("ops-north".into())),
    };
    assert_eq!(
        ids(&store.history_before(&north, None, 10).unwrap()),
        vec![theirs]
    );
    let none = HistoryFilter {
        well_id: "never".into(),
        owner: Some(None),
    };
    assert!(store.history_before(&none, None, 10).unwrap().is_empty());
    assert!(store.history_before(&filter, None, 0).unwrap().is_empty());
    let first = store.history_before(&filter, None, 10).unwrap();
    let oldest = first.last().unwrap().0;
    assert!(store
        .history_before(&filter, Some(oldest), 10)
        .unwrap()
        .is_empty());
    assert_eq!(store.delete(mine[1]).unwrap(), Some(JobStatus::Succeeded));
    // A place still holds when its job is deleted.
    let after_second = first[1].0;
    assert_eq!(
        ids(&store.history_before(&filter, Some(after_second), 10).unwrap()),
        vec![mine[4], mine[0], mine[3]]
    );
    assert_eq!(
        ids(&store.history_before(&filter, None, 2).unwrap()),
        vec![mine[2], mine[4]]
    );
}

/// The purge deletes only jobs finished before the cutoff, with their keys;
/// a stopped process's running jobs go back to the queue.
pub fn purge_and_recovery(store: &dyn JobStore) {
    let old = new_job("w", Some("old-key"), 5);
    let old_id = old.job.id;
    store.insert(old, 10).unwrap();
    let queued = insert(store, "w");
    assert_eq!(store.claim("one", LEASE).unwrap().unwrap().job.id, old_id);
    store.finish(old_id, "one", an_outcome()).unwrap();
    assert_eq!(
        store
            .purge_finished(Utc::now() - chrono::Duration::days(1))
            .unwrap(),
        0
    );
    assert_eq!(
        store
            .purge_finished(Utc::now() + chrono::Duration::seconds(1))
            .unwrap(),
        1
    );
    assert_eq!(store.get(old_id).unwrap(), None);
    assert_eq!(
        store.insert(new_job("w", Some("old-key"), 6), 10).unwrap(),
        Inserted::Created
    );
    assert!(store.get(queued).unwrap().is_some(), "never an unfinished job");
    assert_eq!(store.claim("one", LEASE).unwrap().unwrap().job.id, queued);
    if store.is_durable() && !store.is_shared() {
        assert_eq!(store.requeue_running().unwrap(), 1);
        assert_eq!(store.get(queued).unwrap().unwrap().status, JobStatus::Queued);
    }
}

/// A job's input is kept as submitted while the job is queued, running and
/// finished, and goes with the job when it is deleted or purged.
pub fn inputs(store: &dyn JobStore) {
    let a = new_job("w", None, 1);
    let b = new_job("w", None, 2);
    let (ida, idb) = (a.job.id, b.job.id);
    let (input_a, input_b) = (a.input.clone(), b.input.clone());
    assert_ne!(input_a, input_b, "the two records differ");
    store.insert(a, 10).unwrap();
    store.insert(b, 10).unwrap();
    assert_eq!(store.input(ida).unwrap(), Some(input_a.clone()), "queued");
    assert_eq!(store.input(idb).unwrap(), Some(input_b.clone()));
    assert_eq!(store.input(JobId::new()).unwrap(), None, "no such job");
    store.claim("one", LEASE).unwrap();
    assert_eq!(store.input(ida).unwrap(), Some(input_a.clone()), "running");
    store.finish(ida, "one", an_outcome()).unwrap();
    assert_eq!(store.input(ida).unwrap(), Some(input_a), "finished");
    assert_eq!(store.delete(ida).unwrap(), Some(JobStatus::Failed));
    assert_eq!(store.input(ida).unwrap(), None, "deleted with its job");
    assert_eq!(
        store.input(idb).unwrap(),
        Some(input_b),
        "the other job keeps its own"
    );
    store.claim("one", LEASE).unwrap();
    store.finish(idb, "one", an_outcome()).unwrap();
    store
        .purge_finished(Utc::now() + chrono::Duration::seconds(1))
        .unwrap();
    assert_eq!(store.input(idb).unwrap(), None, "purged with its job");
}

/// A job with a callback, queued.
fn with_callback(fingerprint: u8) -> NewJob {
    let mut new = new_job("w", None, fingerprint);
    new.job = new.job.with_callback("https://example.com/hook");
    new
}

/// An attempt's outcome: `error` none for a 2xx; the next attempt due at
/// once after a failure (`soon`) or an hour later.
fn attempt(owner: &str, number: u32, error: Option<&str>, soon: bool) -> AttemptOutcome {
    let wait = if soon {
        Duration::ZERO
    } else {
        Duration::from_secs(3600)
    };
    AttemptOutcome {
        owner: owner.into(),
        number,
        error: error.map(str::to_string),
        backoff: Backoff {
            first: wait,
            cap: wait,
            ..Backoff::STANDARD
        },
    }
}

/// A callback is due once its job ends (by its outcome or a cancel), one
/// owner at a time takes it under a lease and counts the attempt, only the
/// holder's outcome is recorded, a failure waits for its next attempt, a
/// pending callback keeps its job from the purge, and a durable store only
/// one process uses makes the attempts a stopped process had in flight due
/// again.
pub fn deliveries(store: &dyn JobStore) {
    let new = with_callback(1);
    let id = new.job.id;
    store.insert(new, 10).unwrap();
    assert!(store.claim_delivery("one", LEASE).unwrap().is_none(), "queued");
    assert_eq!(store.claim("one", LEASE).unwrap().unwrap().job.id, id);
    assert!(store.claim_delivery("one", LEASE).unwrap().is_none(), "running");
    assert!(store.finish(id, "one", an_outcome()).unwrap());

    let taken = store
        .claim_delivery("one", LEASE)
        .unwrap()
        .expect("due once ended");
    assert_eq!((taken.job.id, taken.attempt.number), (id, 1));
    assert_eq!(taken.job.status, JobStatus::Failed);
    assert_eq!(taken.attempt.url, "https://example.com/hook");
    assert!(store.claim_delivery("two", LEASE).unwrap().is_none(), "leased");
    let stored = store.get(id).unwrap().unwrap().callback.unwrap();
    assert_eq!((stored.attempts, stored.state), (1, DeliveryState::Pending));
    assert_eq!(
        store.finish_delivery(id, &attempt("two", 1, None, true)).unwrap(),
        None,
        "not the holder"
    );
    assert_eq!(
        store
            .finish_delivery(id, &attempt("one", 1, Some("answered 500"), false))
            .unwrap(),
        Some(DeliveryState::Pending)
    );
    assert!(
        store.claim_delivery("two", LEASE).unwrap().is_none(),
        "the next attempt is an hour away"
    );
    let waiting = store.get(id).unwrap().unwrap().callback.unwrap();
    assert_eq!(waiting.last_error.as_deref(), Some("answered 500"));
    assert!(waiting.next_attempt_at.unwrap() > Utc::now() + chrono::Duration::minutes(59));
    assert_eq!(waiting.lease, None);
    assert_eq!(
        store
            .purge_finished(Utc::now() + chrono::Duration::seconds(1))
            .unwrap(),
        0,
        "a pending callback keeps its job"
    );

    // A cancelled job is due too; a failure due again at once is taken
    // again as the next attempt, and a 2xx delivers it.
    let cancelled = with_callback(2);
    let cid = cancelled.job.id;
    store.insert(cancelled, 10).unwrap();
    assert!(matches!(store.cancel(cid).unwrap(), Cancelled::Done(_)));
    let taken = store
        .claim_delivery("one", LEASE)
        .unwrap()
        .expect("due once cancelled");
    assert_eq!((taken.job.id, taken.job.status), (cid, JobStatus::Cancelled));
    if store.is_durable() && !store.is_shared() {
        // As at the start of a new process: the attempt in flight is lost.
        assert_eq!(store.release_deliveries().unwrap(), 1);
    } else {
        assert_eq!(store.release_deliveries().unwrap(), 0);
        store
            .finish_delivery(cid, &attempt("one", 1, Some("reset"), true))
            .unwrap()
            .unwrap();
    }
    let again = store.claim_delivery("two", LEASE).unwrap().expect("due again");
    assert_eq!((again.job.id, again.attempt.number), (cid, 2));
    assert_eq!(
        store
            .finish_delivery(cid, &attempt("two", 2, None, true))
            .unwrap(),
        Some(DeliveryState::Delivered)
    );
    let delivered = store.get(cid).unwrap().unwrap().callback.unwrap();
    assert_eq!(
        (delivered.state, delivered.attempts, delivered.last_error),
        (DeliveryState::Delivered, 2, None)
    );
    assert!(store.claim_delivery("two", LEASE).unwrap().is_none());
    assert_eq!(
        store
            .purge_finished(Utc::now() + chrono::Duration::seconds(1))
            .unwrap(),
        1,
        "a delivered callback lets its job go"
    );
    assert_eq!(store.get(cid).unwrap(), None);
    assert!(store.get(id).unwrap().is_some());
    assert_eq!(store.delete(id).unwrap(), Some(JobStatus::Failed));
    assert!(
        store.claim_delivery("one", LEASE).unwrap().is_none(),
        "a deleted job's callback goes with it"
    );
}

/// Every check on a fresh store from `make`.
pub fn conformance(make: &dyn Fn() -> Arc<dyn JobStore>) {
    for check in [
        admission,
        queue_and_leases,
        cancel_and_delete,
        listing,
        history,
        history_backwards,
        purge_and_recovery,
        inputs,
        deliveries,
    ] {
        check(make().as_ref());
    }
}

#[test]
fn the_memory_store_conforms() {
    conformance(&|| Arc::new(MemoryStore::new(100)));
}

#[test]
fn the_redb_store_conforms() {
    let dirs = std::cell::RefCell::new(Vec::new());
    conformance(&|| {
        let dir = tempfile::tempdir().unwrap();
        let store = Arc::new(RedbStore::open(dir.path()).unwrap());
        dirs.borrow_mut().push(dir);
        store
    });
}

#[test]
fn the_redb_store_keeps_jobs_inputs_and_keys_across_a_reopen() {
    let dir = tempfile::tempdir().unwrap();
    let new = new_job("w", Some("key"), 3);
    let (id, input) = (new.job.id, new.input.clone());
    {
        let store = RedbStore::open(dir.path()).unwrap();
        store.insert(new, 10).unwrap();
        store.claim("one", LEASE).unwrap();
    }
    let store = RedbStore::open(dir.path()).unwrap();
    assert_eq!(store.counts().unwrap(), [0, 1, 0, 0, 0]);
    assert_eq!(store.requeue_running().unwrap(), 1);
    let claimed = store.claim("two", LEASE).unwrap().unwrap();
    assert_eq!((claimed.job.id, claimed.input), (id, Ok(input)));
    assert!(matches!(
        store.insert(new_job("w", Some("key"), 4), 10).unwrap(),
        Inserted::Existing(_)
    ));
}

#[test]
fn the_memory_store_keeps_only_the_most_recently_finished_jobs() {
    let store = MemoryStore::new(1);
    let (a, b) = (insert(&store, "w"), insert(&store, "w"));
    store.claim("o", LEASE).unwrap();
    store.claim("o", LEASE).unwrap();
    store.finish(a, "o", an_outcome()).unwrap();
    assert!(store.get(a).unwrap().is_some());
    store.finish(b, "o", an_outcome()).unwrap();
    assert!(
        store.get(a).unwrap().is_none(),
        "the older finished job is evicted"
    );
    assert!(store.get(b).unwrap().is_some());
    assert_eq!(store.counts().unwrap(), [0, 0, 0, 1, 0]);
}

#[test]
fn the_memory_store_keeps_a_finished_job_beyond_its_retention_while_its_callback_is_pending() {
    let store = MemoryStore::new(1);
    let called = with_callback(1);
    let a = called.job.id;
    store.insert(called, 10).unwrap();
    let b = insert(&store, "w");
    store.claim("o", LEASE).unwrap();
    store.claim("o", LEASE).unwrap();
    store.finish(a, "o", an_outcome()).unwrap();
    store.finish(b, "o", an_outcome()).unwrap();
    assert!(store.get(a).unwrap().is_some(), "kept for its callback");
    assert!(store.get(b).unwrap().is_some());
    let taken = store.claim_delivery("o", LEASE).unwrap().unwrap();
    assert_eq!(taken.job.id, a);
    store
        .finish_delivery(a, &attempt("o", 1, None, true))
        .unwrap()
        .unwrap();
    // Delivered, it is the most recent to count against the retention.
    assert!(store.get(a).unwrap().is_some());
    assert!(store.get(b).unwrap().is_none(), "the older one is evicted");
    assert_eq!(store.counts().unwrap(), [0, 0, 0, 1, 0]);
}

/// The conformance suite and the leases on PostgreSQL. Run by the `postgres` test binary
/// (`tests/postgres/main.rs`), whose harness reports them ignored when no
/// server answers, which cargo's harness (this binary's) cannot; compiled
/// here, never run.
#[allow(dead_code)]
pub(crate) mod postgres {
    use super::*;
    use crate::common::pg::TestDatabase;

    pub(crate) fn the_postgres_store_conforms() {
        use bpu_ssp::storage::postgres::PostgresStore;
        let databases = std::cell::RefCell::new(Vec::new());
        conformance(&|| {
            let db = TestDatabase::create("the_postgres_store_conforms");
            let store = Arc::new(PostgresStore::open(&db.url).expect("the test database opens"));
            databases.borrow_mut().push(db);
            store
        });
    }

    pub(crate) fn a_lapsed_lease_on_postgres_passes_the_job_to_another_instance_and_the_first_one_loses_it() {
        use bpu_ssp::storage::postgres::PostgresStore;
        let db = TestDatabase::create("a_lapsed_lease_on_postgres_passes_the_job_to_another_instance");
        let (a, b) = (
            PostgresStore::open(&db.url).unwrap(),
            PostgresStore::open(&db.url).unwrap(),
        );
        let id = insert(&a, "w");
        let short = Duration::from_millis(300);
        assert_eq!(a.claim("one", short).unwrap().unwrap().job.id, id);
        assert!(b.claim("two", short).unwrap().is_none(), "the lease holds");
        std::thread::sleep(Duration::from_millis(600));
        let again = b.claim("two", LEASE).unwrap().expect("the lapsed job");
        assert_eq!((again.job.id, again.job.status), (id, JobStatus::Running));
        assert_eq!(a.heartbeat(id, "one", None, LEASE).unwrap(), Lease::Lost);
        assert!(!a.finish(id, "one", an_outcome()).unwrap());
        assert!(b.finish(id, "two", an_outcome()).unwrap());
        drop((a, b));
    }

    pub(crate) fn a_lapsed_callback_lease_on_postgres_passes_the_attempt_to_another_instance() {
        use bpu_ssp::storage::postgres::PostgresStore;
        let db = TestDatabase::create("a_lapsed_callback_lease_on_postgres");
        let (a, b) = (
            PostgresStore::open(&db.url).unwrap(),
            PostgresStore::open(&db.url).unwrap(),
        );
        let new = with_callback(3);
        let id = new.job.id;
        a.insert(new, 10).unwrap();
        a.cancel(id).unwrap();
        let short = Duration::from_millis(300);
        assert_eq!(a.claim_delivery("one", short).unwrap().unwrap().attempt.number, 1);
        assert!(
            b.claim_delivery("two", LEASE).unwrap().is_none(),
            "the lease holds"
        );
        std::thread::sleep(Duration::from_millis(600));
        let again = b
            .claim_delivery("two", LEASE)
            .unwrap()
            .expect("the lapsed attempt");
        assert_eq!(again.attempt.number, 2);
        assert_eq!(
            a.finish_delivery(id, &attempt("one", 1, None, true)).unwrap(),
            None,
            "the first one's late outcome does not count"
        );
        assert_eq!(
            b.finish_delivery(id, &attempt("two", 2, None, true)).unwrap(),
            Some(DeliveryState::Delivered)
        );
        drop((a, b));
    }

    pub(crate) fn a_database_of_schema_1_is_migrated_and_its_jobs_read_back() {
        use bpu_ssp::storage::postgres::{PostgresStore, MIGRATIONS};
        use bpu_ssp::storage::record::{encode_input, encode_job};
        let db = TestDatabase::create("a_database_of_schema_1_is_migrated");
        // What a build before callbacks left: schema 1 and a finished job
        // whose record has no callback.
        let new = new_job("w", Some("old-key"), 4);
        let job = new.job.cancelled(Utc::now()).unwrap();
        let hex = |b: Vec<u8>| b.iter().map(|x| format!("{x:02x}")).collect::<String>();
        db.execute(&format!(
            "CREATE TABLE bpu_ssp_schema (version bigint NOT NULL); INSERT INTO bpu_ssp_schema VALUES (1); {}          INSERT INTO bpu_ssp_jobs (id, well_id, status, record, input, idempotency_key, finished_at)          VALUES ('{}', 'w', 'cancelled', decode('{}', 'hex'), decode('{}', 'hex'), 'old-key', now());",
            MIGRATIONS[0],
            job.id,
            hex(encode_job(&job)),
            hex(encode_input(&new.input)),
        ));
        let store = PostgresStore::open(&db.url).expect("migrated");
        assert_eq!(store.get(job.id).unwrap(), Some(job.clone()));
        assert!(store.claim_delivery("one", LEASE).unwrap().is_none());
        assert!(matches!(
            store.insert(new_job("w", Some("old-key"), 5), 10).unwrap(),
            Inserted::Existing(_)
        ));
        // And the migrated database takes callbacks.
        let called = with_callback(6);
        let id = called.job.id;
        store.insert(called, 10).unwrap();
        store.cancel(id).unwrap();
        assert_eq!(store.claim_delivery("one", LEASE).unwrap().unwrap().job.id, id);
        drop(store);
        // A second start finds the schema current.
        PostgresStore::open(&db.url).expect("opens again");
    }

    pub(crate) fn instances_on_postgres_claim_every_job_once_and_share_idempotency_keys() {
        use bpu_ssp::storage::postgres::PostgresStore;
        let db = TestDatabase::create("instances_on_postgres_claim_every_job_once");
        let stores: Vec<Arc<PostgresStore>> = (0..2)
            .map(|_| Arc::new(PostgresStore::open(&db.url).unwrap()))
            .collect();
        let mut made = std::collections::BTreeSet::new();
        for i in 0..40 {
            made.insert(insert(stores[i % 2].as_ref(), "w"));
        }
        // Four workers over two instances claim at once.
        let claimed: Vec<JobId> = std::thread::scope(|s| {
            let handles: Vec<_> = (0..4)
                .map(|w| {
                    let store = stores[w % 2].clone();
                    s.spawn(move || {
                        let mut mine = Vec::new();
                        while let Some(c) = store.claim(&format!("worker-{w}"), LEASE).unwrap() {
                            mine.push(c.job.id);
                        }
                        mine
                    })
                })
                .collect();
            handles.into_iter().flat_map(|h| h.join().unwrap()).collect()
        });
        assert_eq!(claimed.len(), 40, "no job claimed twice");
        assert_eq!(
            claimed.into_iter().collect::<std::collections::BTreeSet<_>>(),
            made
        );
        // The same key at both instances at once: one job.
        let results: Vec<Inserted> = std::thread::scope(|s| {
            let handles: Vec<_> = (0..8)
                .map(|i| {
                    let store = stores[i % 2].clone();
                    s.spawn(move || store.insert(new_job("w", Some("shared-key"), 9), 100).unwrap())
                })
                .collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        });
        assert_eq!(
            results.iter().filter(|r| **r == Inserted::Created).count(),
            1,
            "{results:?}"
        );
        assert_eq!(stores[0].counts().unwrap()[JobStatus::Queued.index()], 1);
        drop(stores);
    }

    pub(crate) fn a_postgres_store_queries_on_the_runtime_it_was_opened_from_and_is_unavailable_once_that_stops(
    ) {
        use bpu_ssp::storage::postgres::PostgresStore;
        let db = TestDatabase::create("a_postgres_store_queries_on_the_runtime_it_was_opened_from");
        let service = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .enable_all()
            .build()
            .unwrap();
        let url = db.url.clone();
        let store = service
            .block_on(async { tokio::task::spawn_blocking(move || PostgresStore::open(&url)).await })
            .unwrap()
            .expect("the test database opens");
        // From a thread of no runtime, as a worker calls it.
        let id = insert(&store, "w");
        assert_eq!(store.get(id).unwrap().map(|j| j.status), Some(JobStatus::Queued));
        service.shutdown_timeout(Duration::from_secs(5));
        // No runtime of the store's own answers in its place.
        assert!(
            matches!(store.get(id), Err(StoreError::Unavailable(_))),
            "the service's runtime has stopped"
        );
    }
}
