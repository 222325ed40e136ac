//! The durable job store: an embedded redb database in the data directory
//! (`--data-dir`, file `jobs.redb`), so that accepted jobs survive a restart
//! or a crash (kill -9 included) and finished results are served unchanged.
//!
//! - Every insert and every change of status is committed with
//!   `Durability::Immediate` (fsync) before the call returns, so a job is on
//!   disk before its 202 goes out and a result before it is reported.
//!   Progress-only changes are committed with `Durability::None`: they are
//!   frequent, and after a crash the job runs again from the start anyway.
//! - Records are the service's JSON (the same serde types as the API), in a
//!   schema with a version number; a file of another version, a file redb
//!   cannot read, or a record that does not parse stops the start-up with a
//!   message naming the file, rather than starting empty.
//! - Finished jobs are indexed by the time they finished, so the retention
//!   purge reads only what it deletes.
//! - The per-status counts for metrics are computed once at open by a full
//!   scan (which also proves every record readable) and then kept in memory:
//!   redb's file lock makes this process the only writer.

use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

use chrono::{DateTime, Utc};
use redb::{Database, Durability, ReadableDatabase, ReadableTable, TableDefinition};
use uuid::Uuid;

use super::store::{JobStore, ListFilter, Page, StoreError, ALL_STATUSES};
use super::wire::{Job, JobRequest, JobStatus};

/// Job id -> job (JSON).
const JOBS: TableDefinition<u128, &[u8]> = TableDefinition::new("jobs");
/// Job id -> the request as received (JSON).
const REQUESTS: TableDefinition<u128, &[u8]> = TableDefinition::new("requests");
/// Submission sequence number -> job id: the listing order.
const ORDER: TableDefinition<u64, u128> = TableDefinition::new("order");
/// Job id -> its sequence number.
const SEQ_OF: TableDefinition<u128, u64> = TableDefinition::new("seq_of");
/// Idempotency key -> job id.
const KEYS: TableDefinition<&str, u128> = TableDefinition::new("idempotency_keys");
/// Job id -> its idempotency key.
const KEY_OF: TableDefinition<u128, &str> = TableDefinition::new("key_of");
/// (finished_at in ms since the epoch, job id) of finished jobs.
const FINISHED: TableDefinition<(i64, u128), u8> = TableDefinition::new("finished");
/// Schema version and the next sequence number.
const META: TableDefinition<&str, u64> = TableDefinition::new("meta");

/// The schema this code reads and writes.
pub const SCHEMA_VERSION: u64 = 1;
/// The database file inside the data directory.
pub const DB_FILE: &str = "jobs.redb";

/// Why the data directory cannot be used. The service refuses to start.
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    /// The directory cannot be created or is not a directory.
    #[error("data directory {path}: {source}")]
    Directory {
        /// The directory.
        path: PathBuf,
        /// What went wrong.
        source: std::io::Error,
    },
    /// redb cannot open the file: corrupt, not a redb file, locked by another
    /// process, or unreadable.
    #[error("job database {path} cannot be opened: {reason}")]
    Database {
        /// The file.
        path: PathBuf,
        /// What redb said.
        reason: String,
    },
    /// The file is of another schema version.
    #[error("job database {path} has schema version {found}, this build reads version {SCHEMA_VERSION}")]
    Schema {
        /// The file.
        path: PathBuf,
        /// Its version.
        found: u64,
    },
    /// A record does not parse.
    #[error("job database {path} is corrupt: {reason}")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// Which record and why.
        reason: String,
    },
}

/// Jobs in a redb database.
pub struct RedbStore {
    db: Database,
    /// Jobs per status, in the order of [`ALL_STATUSES`].
    counts: Mutex<[usize; 5]>,
}

fn backend(e: impl std::fmt::Display) -> StoreError {
    StoreError::Backend(e.to_string())
}

fn status_index(s: JobStatus) -> usize {
    ALL_STATUSES.iter().position(|x| *x == s).unwrap_or(0)
}

fn to_json<T: serde::Serialize>(v: &T) -> Result<Vec<u8>, StoreError> {
    serde_json::to_vec(v).map_err(backend)
}

fn from_json<T: serde::de::DeserializeOwned>(bytes: &[u8], what: &str) -> Result<T, StoreError> {
    serde_json::from_slice(bytes).map_err(|e| StoreError::Backend(format!("{what} does not parse: {e}")))
}

fn finished_key(job: &Job) -> Option<(i64, u128)> {
    job.status.is_finished().then(|| {
        (
            job.finished_at.unwrap_or(job.created_at).timestamp_millis(),
            job.id.as_u128(),
        )
    })
}

fn encode_cursor(seq: u64) -> String {
    format!("r1-{seq:x}")
}

fn decode_cursor(s: &str) -> Result<u64, StoreError> {
    s.strip_prefix("r1-")
        .and_then(|h| u64::from_str_radix(h, 16).ok())
        .ok_or(StoreError::InvalidCursor)
}

impl RedbStore {
    /// Opens (or creates) the store in `dir`, checking the schema and that
    /// every job record parses.
    pub fn open(dir: &Path) -> Result<Self, OpenError> {
        if dir.exists() && !dir.is_dir() {
            return Err(OpenError::Directory {
                path: dir.to_path_buf(),
                source: std::io::Error::other("exists but is not a directory"),
            });
        }
        std::fs::create_dir_all(dir).map_err(|source| OpenError::Directory {
            path: dir.to_path_buf(),
            source,
        })?;
        let path = dir.join(DB_FILE);
        let db_err = |e: &dyn std::fmt::Display| OpenError::Database {
            path: path.clone(),
            reason: e.to_string(),
        };
        let db = Database::create(&path).map_err(|e| db_err(&e))?;
        let txn = db.begin_write().map_err(|e| db_err(&e))?;
        {
            let mut meta = txn.open_table(META).map_err(|e| db_err(&e))?;
            let version = meta
                .get("schema_version")
                .map_err(|e| db_err(&e))?
                .map(|v| v.value());
            match version {
                Some(SCHEMA_VERSION) => {}
                Some(found) => return Err(OpenError::Schema { path, found }),
                None => {
                    meta.insert("schema_version", SCHEMA_VERSION)
                        .map_err(|e| db_err(&e))?;
                }
            }
            for t in [JOBS, REQUESTS] {
                txn.open_table(t).map_err(|e| db_err(&e))?;
            }
            txn.open_table(ORDER).map_err(|e| db_err(&e))?;
            txn.open_table(SEQ_OF).map_err(|e| db_err(&e))?;
            txn.open_table(KEYS).map_err(|e| db_err(&e))?;
            txn.open_table(KEY_OF).map_err(|e| db_err(&e))?;
            txn.open_table(FINISHED).map_err(|e| db_err(&e))?;
        }
        txn.commit().map_err(|e| db_err(&e))?;

        let mut counts = [0usize; 5];
        let read = db.begin_read().map_err(|e| db_err(&e))?;
        let jobs = read.open_table(JOBS).map_err(|e| db_err(&e))?;
        for row in jobs.iter().map_err(|e| db_err(&e))? {
            let (id, bytes) = row.map_err(|e| db_err(&e))?;
            let job: Job = serde_json::from_slice(bytes.value()).map_err(|e| OpenError::Corrupt {
                path: path.clone(),
                reason: format!("job {} does not parse: {e}", Uuid::from_u128(id.value())),
            })?;
            counts[status_index(job.status)] += 1;
        }
        drop(jobs);
        drop(read);
        Ok(RedbStore {
            db,
            counts: Mutex::new(counts),
        })
    }

    fn counts(&self) -> MutexGuard<'_, [usize; 5]> {
        // Plain integers: a panic elsewhere cannot leave them half-written.
        self.counts.lock().unwrap_or_else(|e| e.into_inner())
    }
}

impl JobStore for RedbStore {
    fn insert(&self, job: Job, request: JobRequest, idempotency_key: Option<&str>) -> Result<(), StoreError> {
        let id = job.id.as_u128();
        let job_bytes = to_json(&job)?;
        let request_bytes = to_json(&request)?;
        let txn = self.db.begin_write().map_err(backend)?;
        {
            let mut jobs = txn.open_table(JOBS).map_err(backend)?;
            if jobs.get(id).map_err(backend)?.is_some() {
                return Err(StoreError::Duplicate(job.id));
            }
            jobs.insert(id, job_bytes.as_slice()).map_err(backend)?;
            txn.open_table(REQUESTS)
                .map_err(backend)?
                .insert(id, request_bytes.as_slice())
                .map_err(backend)?;
            let mut meta = txn.open_table(META).map_err(backend)?;
            let seq = meta.get("next_seq").map_err(backend)?.map_or(0, |v| v.value());
            meta.insert("next_seq", seq + 1).map_err(backend)?;
            txn.open_table(ORDER)
                .map_err(backend)?
                .insert(seq, id)
                .map_err(backend)?;
            txn.open_table(SEQ_OF)
                .map_err(backend)?
                .insert(id, seq)
                .map_err(backend)?;
            if let Some(key) = idempotency_key {
                txn.open_table(KEYS)
                    .map_err(backend)?
                    .insert(key, id)
                    .map_err(backend)?;
                txn.open_table(KEY_OF)
                    .map_err(backend)?
                    .insert(id, key)
                    .map_err(backend)?;
            }
            if let Some(k) = finished_key(&job) {
                txn.open_table(FINISHED)
                    .map_err(backend)?
                    .insert(k, 0)
                    .map_err(backend)?;
            }
        }
        txn.commit().map_err(backend)?;
        self.counts()[status_index(job.status)] += 1;
        Ok(())
    }

    fn get(&self, id: Uuid) -> Result<Option<Job>, StoreError> {
        let txn = self.db.begin_read().map_err(backend)?;
        let table = txn.open_table(JOBS).map_err(backend)?;
        let bytes = table.get(id.as_u128()).map_err(backend)?;
        bytes.map(|b| from_json(b.value(), "job")).transpose()
    }

    fn request(&self, id: Uuid) -> Result<Option<JobRequest>, StoreError> {
        let txn = self.db.begin_read().map_err(backend)?;
        let table = txn.open_table(REQUESTS).map_err(backend)?;
        let bytes = table.get(id.as_u128()).map_err(backend)?;
        bytes.map(|b| from_json(b.value(), "request")).transpose()
    }

    fn update(&self, id: Uuid, change: &mut dyn FnMut(&mut Job)) -> Result<Option<Job>, StoreError> {
        let mut txn = self.db.begin_write().map_err(backend)?;
        let (before, after) = {
            let mut jobs = txn.open_table(JOBS).map_err(backend)?;
            let Some(bytes) = jobs.get(id.as_u128()).map_err(backend)? else {
                return Ok(None);
            };
            let before: Job = from_json(bytes.value(), "job")?;
            drop(bytes);
            let mut after = before.clone();
            change(&mut after);
            // The id is the key: a change may not move the job.
            after.id = id;
            if after == before {
                return Ok(Some(after));
            }
            jobs.insert(id.as_u128(), to_json(&after)?.as_slice())
                .map_err(backend)?;
            if let (None, Some(k)) = (finished_key(&before), finished_key(&after)) {
                txn.open_table(FINISHED)
                    .map_err(backend)?
                    .insert(k, 0)
                    .map_err(backend)?;
            }
            (before, after)
        };
        if before.status == after.status {
            // Progress only: cheap, and worthless after a crash (the job
            // restarts), so it need not reach the disk now.
            txn.set_durability(Durability::None).map_err(backend)?;
        }
        txn.commit().map_err(backend)?;
        if before.status != after.status {
            let mut counts = self.counts();
            counts[status_index(before.status)] -= 1;
            counts[status_index(after.status)] += 1;
        }
        Ok(Some(after))
    }

    fn list(&self, filter: &ListFilter, cursor: Option<&str>, limit: usize) -> Result<Page, StoreError> {
        let before = cursor.map(decode_cursor).transpose()?.unwrap_or(u64::MAX);
        let txn = self.db.begin_read().map_err(backend)?;
        let order = txn.open_table(ORDER).map_err(backend)?;
        let jobs = txn.open_table(JOBS).map_err(backend)?;
        let mut page = Vec::with_capacity(limit.min(128));
        let mut last_seq = None;
        let mut more = false;
        for row in order.range(..before).map_err(backend)?.rev() {
            let (seq, id) = row.map_err(backend)?;
            let Some(bytes) = jobs.get(id.value()).map_err(backend)? else {
                continue;
            };
            let job: Job = from_json(bytes.value(), "job")?;
            if !filter.matches(&job) {
                continue;
            }
            if page.len() == limit {
                more = true;
                break;
            }
            page.push(job);
            last_seq = Some(seq.value());
        }
        Ok(Page {
            jobs: page,
            next_cursor: if more { last_seq.map(encode_cursor) } else { None },
        })
    }

    fn count_by_status(&self) -> Result<Vec<(JobStatus, usize)>, StoreError> {
        let counts = self.counts();
        Ok(ALL_STATUSES
            .iter()
            .zip(counts.iter())
            .map(|(s, n)| (*s, *n))
            .collect())
    }

    fn is_durable(&self) -> bool {
        true
    }

    fn job_for_key(&self, key: &str) -> Result<Option<Uuid>, StoreError> {
        let txn = self.db.begin_read().map_err(backend)?;
        let keys = txn.open_table(KEYS).map_err(backend)?;
        let id = keys
            .get(key)
            .map_err(backend)?
            .map(|v| Uuid::from_u128(v.value()));
        Ok(id)
    }

    fn unfinished(&self) -> Result<Vec<(Job, JobRequest)>, StoreError> {
        let txn = self.db.begin_read().map_err(backend)?;
        let order = txn.open_table(ORDER).map_err(backend)?;
        let jobs = txn.open_table(JOBS).map_err(backend)?;
        let requests = txn.open_table(REQUESTS).map_err(backend)?;
        let mut out = Vec::new();
        for row in order.iter().map_err(backend)? {
            let (_, id) = row.map_err(backend)?;
            let Some(bytes) = jobs.get(id.value()).map_err(backend)? else {
                continue;
            };
            let job: Job = from_json(bytes.value(), "job")?;
            if job.status.is_finished() {
                continue;
            }
            let request = requests
                .get(id.value())
                .map_err(backend)?
                .ok_or_else(|| StoreError::Backend(format!("job {} has no stored request", job.id)))?;
            out.push((job, from_json(request.value(), "request")?));
        }
        Ok(out)
    }

    fn purge_finished(&self, cutoff: DateTime<Utc>) -> Result<usize, StoreError> {
        let txn = self.db.begin_write().map_err(backend)?;
        let mut purged = Vec::new();
        {
            let mut finished = txn.open_table(FINISHED).map_err(backend)?;
            let old: Vec<(i64, u128)> = finished
                .range(..(cutoff.timestamp_millis(), 0u128))
                .map_err(backend)?
                .map(|row| row.map(|(k, _)| k.value()))
                .collect::<Result<_, _>>()
                .map_err(backend)?;
            let mut jobs = txn.open_table(JOBS).map_err(backend)?;
            let mut requests = txn.open_table(REQUESTS).map_err(backend)?;
            let mut order = txn.open_table(ORDER).map_err(backend)?;
            let mut seq_of = txn.open_table(SEQ_OF).map_err(backend)?;
            let mut keys = txn.open_table(KEYS).map_err(backend)?;
            let mut key_of = txn.open_table(KEY_OF).map_err(backend)?;
            for k in old {
                finished.remove(k).map_err(backend)?;
                let id = k.1;
                let Some(bytes) = jobs.get(id).map_err(backend)? else {
                    continue;
                };
                let job: Job = from_json(bytes.value(), "job")?;
                drop(bytes);
                if !job.status.is_finished() {
                    // Never purge an unfinished job.
                    continue;
                }
                jobs.remove(id).map_err(backend)?;
                requests.remove(id).map_err(backend)?;
                if let Some(seq) = seq_of.remove(id).map_err(backend)? {
                    order.remove(seq.value()).map_err(backend)?;
                }
                if let Some(key) = key_of.remove(id).map_err(backend)? {
                    keys.remove(key.value()).map_err(backend)?;
                }
                purged.push(job.status);
            }
        }
        txn.commit().map_err(backend)?;
        let mut counts = self.counts();
        for s in &purged {
            counts[status_index(*s)] -= 1;
        }
        Ok(purged.len())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::service::store::conformance::{self, job};

    #[test]
    fn jobs_requests_and_keys_survive_reopening_the_directory() {
        let dir = tempfile::tempdir().unwrap();
        let (j, r) = job("w1", JobStatus::Queued, None);
        let id = j.id;
        {
            let store = RedbStore::open(dir.path()).unwrap();
            store.insert(j.clone(), r.clone(), Some("key-1")).unwrap();
            store
                .update(id, &mut |j| {
                    j.status = JobStatus::Running;
                    j.started_at = Some(Utc::now());
                })
                .unwrap();
        }
        let store = RedbStore::open(dir.path()).unwrap();
        let back = store.get(id).unwrap().unwrap();
        assert_eq!(back.status, JobStatus::Running);
        assert_eq!(store.request(id).unwrap(), Some(r));
        assert_eq!(store.job_for_key("key-1").unwrap(), Some(id));
        assert_eq!(store.job_for_key("key-2").unwrap(), None);
        assert_eq!(store.count_by_status().unwrap()[1], (JobStatus::Running, 1));
        let unfinished = store.unfinished().unwrap();
        assert_eq!(unfinished.len(), 1);
        assert_eq!(unfinished[0].0.id, id);
    }

    #[test]
    fn listing_runs_newest_first_with_filters_and_cursors() {
        let dir = tempfile::tempdir().unwrap();
        conformance::listing(&RedbStore::open(dir.path()).unwrap());
    }

    #[test]
    fn the_purge_deletes_only_jobs_finished_before_the_cutoff_with_their_keys() {
        let dir = tempfile::tempdir().unwrap();
        conformance::purge_and_keys(&RedbStore::open(dir.path()).unwrap());
    }

    #[test]
    fn a_file_that_is_not_a_redb_database_stops_the_open_with_its_path() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join(DB_FILE), b"this is not a database").unwrap();
        let e = RedbStore::open(dir.path()).err().expect("must not open");
        assert!(matches!(e, OpenError::Database { .. }), "{e}");
        assert!(e.to_string().contains(DB_FILE), "{e}");
    }

    #[test]
    fn a_data_directory_that_is_a_file_stops_the_open() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("data");
        std::fs::write(&file, b"x").unwrap();
        let e = RedbStore::open(&file).err().expect("must not open");
        assert!(e.to_string().contains("not a directory"), "{e}");
    }

    #[test]
    fn a_record_that_does_not_parse_stops_the_open_instead_of_being_skipped() {
        let dir = tempfile::tempdir().unwrap();
        {
            let store = RedbStore::open(dir.path()).unwrap();
            let txn = store.db.begin_write().unwrap();
            txn.open_table(JOBS)
                .unwrap()
                .insert(7u128, b"{not json".as_slice())
                .unwrap();
            txn.commit().unwrap();
        }
        let e = RedbStore::open(dir.path()).err().expect("must not open");
        assert!(matches!(e, OpenError::Corrupt { .. }), "{e}");
    }

    #[test]
    fn another_schema_version_stops_the_open() {
        let dir = tempfile::tempdir().unwrap();
        {
            let store = RedbStore::open(dir.path()).unwrap();
            let txn = store.db.begin_write().unwrap();
            txn.open_table(META)
                .unwrap()
                .insert("schema_version", 99)
                .unwrap();
            txn.commit().unwrap();
        }
        let e = RedbStore::open(dir.path()).err().expect("must not open");
        assert!(matches!(e, OpenError::Schema { found: 99, .. }), "{e}");
    }
}
