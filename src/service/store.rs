//! Job storage behind a small synchronous trait, [`JobStore`], with an
//! in-memory implementation, [`MemoryStore`].
//!
//! The trait is shaped for a durable embedded store (redb, SQLite) to come:
//! everything it stores is serde-serialisable ([`Job`] and the
//! [`JobRequest`] as received, kept apart because the request is large and
//! only needed to run or re-run the job), updates are read-modify-write
//! closures that a database runs in one transaction, and the list cursor is
//! an opaque string that each implementation defines.

use chrono::{DateTime, Utc};
use std::collections::{BTreeMap, HashMap, VecDeque};
use std::sync::{Mutex, MutexGuard};
use uuid::Uuid;

use super::wire::{Job, JobRequest, JobStatus};

/// A failed store operation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StoreError {
    /// The cursor was not made by this store.
    #[error("invalid cursor")]
    InvalidCursor,
    /// A job with this id exists already.
    #[error("job {0} exists already")]
    Duplicate(Uuid),
    /// The backend failed (I/O, corruption...).
    #[error("backend failure: {0}")]
    Backend(String),
}

/// Which jobs to list.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ListFilter {
    /// Only this well.
    pub well_id: Option<String>,
    /// Only this status.
    pub status: Option<JobStatus>,
}

impl ListFilter {
    pub(crate) fn matches(&self, job: &Job) -> bool {
        self.well_id
            .as_ref()
            .is_none_or(|w| job.well_id.as_ref() == Some(w))
            && self.status.is_none_or(|s| job.status == s)
    }
}

/// One page of a listing.
#[derive(Debug, Clone, PartialEq)]
pub struct Page {
    /// Jobs, newest first.
    pub jobs: Vec<Job>,
    /// Cursor of the next page, if there are more matching jobs.
    pub next_cursor: Option<String>,
}

/// Where jobs live. Methods are synchronous and short; implementations must
/// be safe to call from async handlers and worker threads at once.
pub trait JobStore: Send + Sync + 'static {
    /// Stores a new job and the request it came from, and, in the same
    /// atomic step, the client's idempotency key for it. The caller makes
    /// sure the key is not in use ([`JobStore::job_for_key`]). A durable
    /// store has the job on disk when this returns.
    fn insert(&self, job: Job, request: JobRequest, idempotency_key: Option<&str>) -> Result<(), StoreError>;
    /// The job stored under an idempotency key, if any.
    fn job_for_key(&self, key: &str) -> Result<Option<Uuid>, StoreError>;
    /// Every queued or running job with its request, oldest first: what a
    /// restarted service must run again.
    fn unfinished(&self) -> Result<Vec<(Job, JobRequest)>, StoreError>;
    /// Deletes the finished jobs (and their requests and idempotency keys)
    /// that finished before `cutoff`; never an unfinished job. Returns how
    /// many were deleted.
    fn purge_finished(&self, cutoff: DateTime<Utc>) -> Result<usize, StoreError>;
    /// The job, if it exists.
    fn get(&self, id: Uuid) -> Result<Option<Job>, StoreError>;
    /// The request a job came from, as received.
    fn request(&self, id: Uuid) -> Result<Option<JobRequest>, StoreError>;
    /// Applies `change` to the job atomically and returns the job after it,
    /// or `None` if there is no such job.
    fn update(&self, id: Uuid, change: &mut dyn FnMut(&mut Job)) -> Result<Option<Job>, StoreError>;
    /// Up to `limit` jobs matching `filter`, newest first, starting after
    /// `cursor` (a `next_cursor` of an earlier page).
    fn list(&self, filter: &ListFilter, cursor: Option<&str>, limit: usize) -> Result<Page, StoreError>;
    /// How many stored jobs are in each status (every status listed, zeros
    /// included), for metrics.
    fn count_by_status(&self) -> Result<Vec<(JobStatus, usize)>, StoreError>;
    /// Whether jobs outlive the process. A durable store keeps the jobs
    /// that a shutdown interrupts `queued`, for the next start to run.
    fn is_durable(&self) -> bool {
        false
    }
}

/// Every status, in lifecycle order.
pub const ALL_STATUSES: [JobStatus; 5] = [
    JobStatus::Queued,
    JobStatus::Running,
    JobStatus::Succeeded,
    JobStatus::Failed,
    JobStatus::Cancelled,
];

struct Entry {
    seq: u64,
    job: Job,
    request: JobRequest,
    key: Option<String>,
}

#[derive(Default)]
struct Inner {
    next_seq: u64,
    jobs: HashMap<Uuid, Entry>,
    /// seq -> id, for newest-first listing.
    order: BTreeMap<u64, Uuid>,
    /// Finished jobs in the order they finished, for eviction.
    finished: VecDeque<Uuid>,
    /// Idempotency key -> job.
    keys: HashMap<String, Uuid>,
}

/// Jobs in memory, lost on restart. Keeps every unfinished job and the
/// `retention` most recently finished ones; older finished jobs are evicted
/// (and then answer 404), so that memory stays bounded however long the
/// service runs.
pub struct MemoryStore {
    retention: usize,
    inner: Mutex<Inner>,
}

impl MemoryStore {
    /// A store keeping up to `retention` finished jobs.
    pub fn new(retention: usize) -> Self {
        MemoryStore {
            retention,
            inner: Mutex::new(Inner::default()),
        }
    }

    fn lock(&self) -> MutexGuard<'_, Inner> {
        // A panic while holding the lock cannot leave a half-applied change
        // (each change is one assignment of plain data), so poisoning is
        // ignored rather than turned into a panic of every later request.
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }
}

impl Inner {
    fn remove(&mut self, id: Uuid) {
        if let Some(e) = self.jobs.remove(&id) {
            self.order.remove(&e.seq);
            if let Some(k) = e.key {
                self.keys.remove(&k);
            }
        }
    }

    fn evict(&mut self, retention: usize) {
        while self.finished.len() > retention {
            if let Some(id) = self.finished.pop_front() {
                self.remove(id);
            }
        }
    }
}

/// The in-memory store's cursor: the sequence number of the last job on the
/// page, in hex with a version prefix (opaque to clients).
fn encode_cursor(seq: u64) -> String {
    format!("m1-{seq:x}")
}

fn decode_cursor(s: &str) -> Result<u64, StoreError> {
    s.strip_prefix("m1-")
        .and_then(|h| u64::from_str_radix(h, 16).ok())
        .ok_or(StoreError::InvalidCursor)
}

impl JobStore for MemoryStore {
    fn insert(&self, job: Job, request: JobRequest, idempotency_key: Option<&str>) -> Result<(), StoreError> {
        let mut inner = self.lock();
        if inner.jobs.contains_key(&job.id) {
            return Err(StoreError::Duplicate(job.id));
        }
        let seq = inner.next_seq;
        inner.next_seq += 1;
        inner.order.insert(seq, job.id);
        let (id, finished) = (job.id, job.status.is_finished());
        let key = idempotency_key.map(str::to_string);
        if let Some(k) = &key {
            inner.keys.insert(k.clone(), id);
        }
        inner.jobs.insert(
            id,
            Entry {
                seq,
                job,
                request,
                key,
            },
        );
        if finished {
            inner.finished.push_back(id);
            inner.evict(self.retention);
        }
        Ok(())
    }

    fn get(&self, id: Uuid) -> Result<Option<Job>, StoreError> {
        Ok(self.lock().jobs.get(&id).map(|e| e.job.clone()))
    }

    fn request(&self, id: Uuid) -> Result<Option<JobRequest>, StoreError> {
        Ok(self.lock().jobs.get(&id).map(|e| e.request.clone()))
    }

    fn update(&self, id: Uuid, change: &mut dyn FnMut(&mut Job)) -> Result<Option<Job>, StoreError> {
        let mut inner = self.lock();
        let Some(entry) = inner.jobs.get_mut(&id) else {
            return Ok(None);
        };
        let was_finished = entry.job.status.is_finished();
        change(&mut entry.job);
        // The id is the key: a change may not move the job.
        entry.job.id = id;
        let job = entry.job.clone();
        if !was_finished && job.status.is_finished() {
            inner.finished.push_back(id);
            inner.evict(self.retention);
        }
        Ok(Some(job))
    }

    fn list(&self, filter: &ListFilter, cursor: Option<&str>, limit: usize) -> Result<Page, StoreError> {
        let before = cursor.map(decode_cursor).transpose()?.unwrap_or(u64::MAX);
        let inner = self.lock();
        let mut jobs = Vec::with_capacity(limit.min(inner.jobs.len()));
        let mut last_seq = None;
        let mut more = false;
        for (seq, id) in inner.order.range(..before).rev() {
            let Some(entry) = inner.jobs.get(id) else { continue };
            if !filter.matches(&entry.job) {
                continue;
            }
            if jobs.len() == limit {
                more = true;
                break;
            }
            jobs.push(entry.job.clone());
            last_seq = Some(*seq);
        }
        Ok(Page {
            jobs,
            next_cursor: if more { last_seq.map(encode_cursor) } else { None },
        })
    }

    fn job_for_key(&self, key: &str) -> Result<Option<Uuid>, StoreError> {
        Ok(self.lock().keys.get(key).copied())
    }

    fn unfinished(&self) -> Result<Vec<(Job, JobRequest)>, StoreError> {
        let inner = self.lock();
        Ok(inner
            .order
            .values()
            .filter_map(|id| inner.jobs.get(id))
            .filter(|e| !e.job.status.is_finished())
            .map(|e| (e.job.clone(), e.request.clone()))
            .collect())
    }

    fn purge_finished(&self, cutoff: DateTime<Utc>) -> Result<usize, StoreError> {
        let mut inner = self.lock();
        let old: Vec<Uuid> = inner
            .jobs
            .values()
            .filter(|e| e.job.status.is_finished() && e.job.finished_at.is_some_and(|t| t < cutoff))
            .map(|e| e.job.id)
            .collect();
        for id in &old {
            inner.remove(*id);
        }
        inner.finished.retain(|id| !old.contains(id));
        Ok(old.len())
    }

    fn count_by_status(&self) -> Result<Vec<(JobStatus, usize)>, StoreError> {
        let inner = self.lock();
        Ok(ALL_STATUSES
            .iter()
            .map(|s| (*s, inner.jobs.values().filter(|e| e.job.status == *s).count()))
            .collect())
    }
}

/// Checks that every [`JobStore`] must pass, run by the tests of each
/// implementation.
#[cfg(test)]
pub(crate) mod conformance {
    use super::*;
    use crate::service::wire::{Cycle, JobOptions};

    /// A job of `well` in `status` and the request it came from.
    pub fn job(well: &str, status: JobStatus, finished_at: Option<DateTime<Utc>>) -> (Job, JobRequest) {
        let job = Job {
            id: Uuid::new_v4(),
            well_id: Some(well.to_string()),
            status,
            created_at: Utc::now(),
            started_at: None,
            finished_at,
            options: JobOptions::default(),
            progress: None,
            result: None,
            error: None,
        };
        let request = JobRequest {
            well_id: job.well_id.clone(),
            crank_radius_m: 1.12,
            cycle: Cycle {
                beam_angle_deg: vec![1.0, 2.5],
                crank_angle_deg: vec![0.0, 180.0],
                displacement_m: None,
                stroke: None,
            },
            options: None,
        };
        (job, request)
    }

    fn ids(page: &Page) -> Vec<Uuid> {
        page.jobs.iter().map(|j| j.id).collect()
    }

    fn counts(store: &dyn JobStore) -> Vec<usize> {
        store
            .count_by_status()
            .unwrap()
            .into_iter()
            .map(|(_, n)| n)
            .collect()
    }

    /// Pages run newest first, filter, end without a cursor, and reject a
    /// foreign cursor; ids are unique.
    pub fn listing(store: &dyn JobStore) {
        let made: Vec<Uuid> = (0..5)
            .map(|i| {
                let (j, r) = job(if i % 2 == 0 { "a" } else { "b" }, JobStatus::Queued, None);
                let id = j.id;
                store.insert(j, r, None).unwrap();
                id
            })
            .collect();
        let all = ListFilter::default();
        let p1 = store.list(&all, None, 2).unwrap();
        assert_eq!(ids(&p1), vec![made[4], made[3]]);
        let p2 = store.list(&all, p1.next_cursor.as_deref(), 2).unwrap();
        assert_eq!(ids(&p2), vec![made[2], made[1]]);
        let p3 = store.list(&all, p2.next_cursor.as_deref(), 2).unwrap();
        assert_eq!(ids(&p3), vec![made[0]]);
        assert_eq!(p3.next_cursor, None);
        let a = ListFilter {
            well_id: Some("a".into()),
            status: None,
        };
        let pa = store.list(&a, None, 3).unwrap();
        assert_eq!(ids(&pa), vec![made[4], made[2], made[0]]);
        assert_eq!(pa.next_cursor, None, "exactly a full page has no next page");
        assert_eq!(store.list(&all, Some("bogus"), 2), Err(StoreError::InvalidCursor));
        let again = store.get(made[0]).unwrap().unwrap();
        assert_eq!(
            store.insert(again, job("a", JobStatus::Queued, None).1, None),
            Err(StoreError::Duplicate(made[0]))
        );
    }

    /// The purge deletes only jobs finished before the cutoff, with their
    /// requests and idempotency keys; counts follow every change.
    pub fn purge_and_keys(store: &dyn JobStore) {
        let long_ago = Utc::now() - chrono::Duration::days(40);
        let (old, r1) = job("w", JobStatus::Succeeded, Some(long_ago));
        let (recent, r2) = job("w", JobStatus::Failed, Some(Utc::now()));
        let (queued, r3) = job("w", JobStatus::Queued, None);
        let (running, r4) = job("w", JobStatus::Queued, None);
        let made = [old.id, recent.id, queued.id, running.id];
        store.insert(old, r1, Some("old-key")).unwrap();
        store.insert(recent, r2, None).unwrap();
        store.insert(queued, r3, None).unwrap();
        store.insert(running, r4, None).unwrap();
        store
            .update(made[3], &mut |j| j.status = JobStatus::Running)
            .unwrap();
        assert_eq!(store.job_for_key("old-key").unwrap(), Some(made[0]));
        assert_eq!(counts(store), vec![1, 1, 1, 1, 0]);
        let unfinished: Vec<Uuid> = store.unfinished().unwrap().iter().map(|(j, _)| j.id).collect();
        assert_eq!(unfinished, vec![made[2], made[3]], "oldest first");
        assert_eq!(
            store
                .purge_finished(Utc::now() - chrono::Duration::days(30))
                .unwrap(),
            1
        );
        assert!(store.get(made[0]).unwrap().is_none());
        assert!(store.request(made[0]).unwrap().is_none());
        assert_eq!(store.job_for_key("old-key").unwrap(), None);
        for id in &made[1..] {
            assert!(store.get(*id).unwrap().is_some());
        }
        assert_eq!(counts(store), vec![1, 1, 0, 1, 0]);
        // Even a cutoff in the future leaves the unfinished jobs alone.
        assert_eq!(
            store
                .purge_finished(Utc::now() + chrono::Duration::days(1))
                .unwrap(),
            1
        );
        assert_eq!(counts(store), vec![1, 1, 0, 0, 0]);
        assert_eq!(
            store.list(&ListFilter::default(), None, 10).unwrap().jobs.len(),
            2
        );
    }
}

#[cfg(test)]
mod tests {
    use super::conformance::{self, job};
    use super::*;

    #[test]
    fn pages_run_newest_first_and_end_without_a_cursor() {
        conformance::listing(&MemoryStore::new(100));
    }

    #[test]
    fn the_purge_deletes_only_jobs_finished_before_the_cutoff_with_their_keys() {
        conformance::purge_and_keys(&MemoryStore::new(100));
    }

    #[test]
    fn only_the_most_recently_finished_jobs_are_retained() {
        let store = MemoryStore::new(1);
        let (a, ra) = job("w", JobStatus::Queued, None);
        let (b, rb) = job("w", JobStatus::Queued, None);
        let (ida, idb) = (a.id, b.id);
        store.insert(a, ra, None).unwrap();
        store.insert(b, rb, None).unwrap();
        store
            .update(ida, &mut |j| j.status = JobStatus::Succeeded)
            .unwrap();
        assert!(store.get(ida).unwrap().is_some());
        store.update(idb, &mut |j| j.status = JobStatus::Failed).unwrap();
        assert!(
            store.get(ida).unwrap().is_none(),
            "the older finished job is evicted"
        );
        assert!(store.get(idb).unwrap().is_some());
        assert!(store.request(ida).unwrap().is_none());
    }
}
