//! The job runner: workers that claim jobs from the store and run them on a
//! rayon pool.
//!
//! - The queue is the store's: a submission is one atomic insert that also
//!   enforces the queue's capacity and the idempotency key, and wakes a
//!   worker. Nothing about a queued job is held in memory, so a backlog of
//!   thousands costs disk, not RAM.
//! - `workers` dispatcher threads each claim the oldest queued job (or one
//!   whose lease lapsed, when the store is shared by several instances),
//!   run it on the pool of `workers` threads, and record its outcome.
//! - The numeric loop on the pool never calls the store: its observer only
//!   publishes the latest progress into a slot and reads a stop flag. A
//!   lease keeper beside the dispatcher renews the lease and writes that
//!   progress a few times a second, so a slow store cannot slow an
//!   iteration; when the store says the lease is lost (cancelled here or by
//!   another instance, or deleted), it raises the flag and the job stops
//!   within an iteration.
//! - No lock of the runner is held across a store call, and every store
//!   call of an async caller runs on tokio's blocking pool.
//! - After the computation, still on the pool, the job is compared with
//!   its well's earlier jobs ([`super::changes`]): one read of the store,
//!   after the numeric loop, never during it.
//! - Short computations (`/v1/simulate`, `/v1/kinematics`) run on a second,
//!   small pool so that they are not stuck behind long identifications.
//! - Shutdown: no new claims; running jobs are asked to stop; a durable
//!   store gets them back as queued (the next start runs them again from
//!   the same seed), an in-memory one marks them cancelled with code
//!   `shutdown`. The caller awaits the last worker, not a timer.

use std::collections::HashMap;
use std::ops::ControlFlow;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, RecvTimeoutError};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use bpu_ssp_core::identify::{identify, IdentifyError, IdentifyProgress};
use chrono::Utc;
use tokio::sync::{watch, Notify};

use std::borrow::Cow;

use bpu_ssp_core::crank_angle::CrankAngleError;
use bpu_ssp_core::crank_reading::{self, Found, Method, RatioOrigin};
use bpu_ssp_core::drive::MIN_SYNCHRONOUS_RPM;
use bpu_ssp_core::identify::uncertainty::Z_95;
use bpu_ssp_core::identify::{Measurements, Verdict};
use bpu_ssp_core::sensorless::crb::InformationSet;
use bpu_ssp_core::sensorless::load::{moments_apart, DECLARED_MOMENT_Z, DECLARED_OFFSET_DEG};

use super::changes::{with_changes, Subject};
pub use super::model::Computed;
use super::model::{
    best_objective, Job, JobErrorCode, JobFailure, JobId, JobInput, JobResult, JobStatus, JobTorque, NewJob,
    Outcome, Progress,
};
use crate::jobs::store::{Cancelled, Claimed, Inserted, JobStore, Lease, StatusCounts, StoreError};
use crate::observability::metrics;
use bpu_ssp_core::identify::{Identification, IdentifyConfig};
use bpu_ssp_core::torque::{analyse_record_with, grade};
use bpu_ssp_core::unit_library::UnitLibrary;

/// How often a running job renews its lease and writes its progress.
pub const HEARTBEAT_INTERVAL: Duration = Duration::from_millis(200);
/// How often an idle worker looks for work it was not told about: jobs
/// submitted to another instance, leases that lapsed.
pub const SHARED_POLL_INTERVAL: Duration = Duration::from_millis(250);
/// The same for a store only this process uses (every submission wakes a
/// worker, so this is only a safety net).
pub const LOCAL_POLL_INTERVAL: Duration = Duration::from_secs(5);
/// Seconds a client is asked to wait after a 503 for a full queue.
pub const RETRY_AFTER_SECS: u64 = 5;
/// How long a worker retries recording an outcome the store refused.
const FINISH_RETRY: Duration = Duration::from_secs(30);
/// Longest wait for the store's answer to a health probe: well within the
/// 3 s that `bpu-ssp healthcheck` gives `/healthz`, so that a database that
/// hangs makes the probe say `down` rather than time out.
pub const STORE_PROBE_WAIT: Duration = Duration::from_secs(1);

/// What the runner needs to know.
#[derive(Debug, Clone, PartialEq)]
pub struct RunnerConfig {
    /// Pool threads, and the most jobs this instance runs at once.
    pub workers: usize,
    /// Most jobs that may wait in the queue (over all instances of a shared
    /// store).
    pub queue_capacity: usize,
    /// How long a claimed job's lease lasts without renewal.
    pub lease: Duration,
    /// This instance's name in the leases.
    pub instance: String,
    /// The units a succeeded job's identification is checked against.
    pub unit_library: Arc<UnitLibrary>,
}

/// What became of an accepted submission.
#[derive(Debug, Clone, PartialEq)]
pub enum Submitted {
    /// A new job was stored and queued.
    Accepted(Box<Job>),
    /// The idempotency key was used before with the same request: this is
    /// that job, as it is now; nothing new was stored.
    Replayed(Box<Job>),
}

/// Why a job was not accepted.
#[derive(Debug, thiserror::Error)]
pub enum SubmitError {
    /// The queue is full; nothing was stored.
    #[error("the job queue is full")]
    QueueFull,
    /// The idempotency key belongs to a job with a different request.
    #[error("the idempotency key belongs to job {0}, of a different request")]
    KeyReused(JobId),
    /// The runner is shutting down.
    #[error("the service is shutting down")]
    ShuttingDown,
    /// The store failed; nothing was stored.
    #[error(transparent)]
    Store(#[from] StoreError),
}

/// Why the runner could not start.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// The jobs a stopped process left running could not be put back in
    /// the queue.
    #[error("cannot recover the stored jobs: {0}")]
    Recover(#[source] StoreError),
    /// A thread pool could not be built.
    #[error("cannot start the worker pool: {0}")]
    Pool(#[from] rayon::ThreadPoolBuildError),
    /// A dispatcher thread could not be started.
    #[error("cannot start a worker: {0}")]
    Thread(#[source] std::io::Error),
}

/// Why a short computation ([`Runner::compute`]) gave no value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ComputeError {
    /// It panicked (a bug).
    #[error("a computation panicked")]
    Panicked,
    /// The pool dropped it (the runner is going away).
    #[error("the computation was dropped")]
    Dropped,
}

/// What became of a delete.
#[derive(Debug, Clone, PartialEq)]
pub enum Deleted {
    /// The job is gone; it had this status (a job that had not finished
    /// was cancelled first).
    Done(JobStatus),
    /// No such job.
    NotFound,
}

/// Counts for `/readyz` and `/metrics`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunnerStats {
    /// Jobs in the store by status.
    pub counts: StatusCounts,
    /// Most jobs that may wait.
    pub queue_capacity: usize,
    /// Jobs this instance runs now.
    pub running_here: usize,
    /// Pool threads.
    pub workers: usize,
    /// Whether shutdown has begun.
    pub shutting_down: bool,
}

struct Inner {
    store: Arc<dyn JobStore>,
    pool: rayon::ThreadPool,
    quick: rayon::ThreadPool,
    config: RunnerConfig,
    /// Submissions not yet taken up by a worker (a wake-up counter).
    tickets: Mutex<usize>,
    wake: Condvar,
    running: Mutex<HashMap<JobId, Arc<AtomicBool>>>,
    shutting_down: AtomicBool,
    /// Dispatchers still alive; the last one out sends 0.
    alive: Arc<watch::Sender<usize>>,
    /// Notified whenever a job of this instance ends, so that its callback
    /// goes out at once rather than at the next poll.
    ended: Arc<Notify>,
}

/// Runs identification jobs; cheap to clone.
#[derive(Clone)]
pub struct Runner {
    inner: Arc<Inner>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // Every change under these locks is a single insert, remove or
    // increment, which a panic cannot leave half done.
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// Runs the store call `f` on tokio's blocking pool and awaits it. A call
/// that panicked is [`StoreError::Panicked`], a bug rather than a store
/// that is down: retrying would not help.
async fn blocking<T, E>(f: impl FnOnce() -> Result<T, E> + Send + 'static) -> Result<T, E>
where
    T: Send + 'static,
    E: From<StoreError> + Send + 'static,
{
    match tokio::task::spawn_blocking(f).await {
        Ok(r) => r,
        Err(e) if e.is_panic() => Err(StoreError::Panicked.into()),
        Err(e) => Err(StoreError::unavailable(e).into()),
    }
}

impl Runner {
    /// Starts a runner on `store`: puts back in the queue the jobs a stopped
    /// process left running (unless the store is shared, where leases do
    /// that) and starts the workers. Returns the runner and how many jobs it
    /// put back.
    pub fn start(config: RunnerConfig, store: Arc<dyn JobStore>) -> Result<(Runner, usize), StartError> {
        let workers = config.workers.max(1);
        let requeued = if store.is_shared() {
            0
        } else {
            store.requeue_running().map_err(StartError::Recover)?
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(workers)
            .thread_name(|i| format!("bpu-ssp-worker-{i}"))
            // Jobs catch their own panics; this is the last line, so that a
            // panic can never abort the process.
            .panic_handler(|_| tracing::error!("a worker task panicked"))
            .build()?;
        let quick = rayon::ThreadPoolBuilder::new()
            .num_threads(workers.min(2))
            .thread_name(|i| format!("bpu-ssp-quick-{i}"))
            .panic_handler(|_| tracing::error!("a quick task panicked"))
            .build()?;
        let alive = Arc::new(watch::channel(workers).0);
        let inner = Arc::new(Inner {
            store,
            pool,
            quick,
            config: RunnerConfig { workers, ..config },
            tickets: Mutex::new(0),
            wake: Condvar::new(),
            running: Mutex::new(HashMap::new()),
            shutting_down: AtomicBool::new(false),
            alive: alive.clone(),
            ended: Arc::new(Notify::new()),
        });
        for i in 0..workers {
            let inner = inner.clone();
            let alive = alive.clone();
            std::thread::Builder::new()
                .name(format!("bpu-ssp-dispatch-{i}"))
                .spawn(move || {
                    inner.dispatch();
                    // Let go of the store before saying so: whoever awaits
                    // the workers may reopen it next.
                    drop(inner);
                    alive.send_modify(|n| *n -= 1);
                })
                .map_err(StartError::Thread)?;
        }
        Ok((Runner { inner }, requeued))
    }

    /// The store jobs are kept in.
    pub fn store(&self) -> &Arc<dyn JobStore> {
        &self.inner.store
    }

    /// Notified (with a permit kept if no one waits) whenever a job ends
    /// here, by its outcome or by a cancel: its callback is due.
    pub fn job_ended(&self) -> Arc<Notify> {
        self.inner.ended.clone()
    }

    /// Accepts `new`: stores it (queued) unless the queue is full, or
    /// returns the job its idempotency key already names.
    pub async fn submit(&self, new: NewJob) -> Result<Submitted, SubmitError> {
        if self.inner.shutting_down.load(Ordering::SeqCst) {
            return Err(SubmitError::ShuttingDown);
        }
        let inner = self.inner.clone();
        blocking(move || inner.submit(new)).await
    }

    /// The job, from the store.
    pub async fn get(&self, id: JobId) -> Result<Option<Job>, StoreError> {
        let store = self.inner.store.clone();
        blocking(move || store.get(id)).await
    }

    /// The job's measurements, from the store.
    pub async fn input(&self, id: JobId) -> Result<Option<JobInput>, StoreError> {
        let store = self.inner.store.clone();
        blocking(move || store.input(id)).await
    }

    /// One page of a well's history, from the store.
    pub async fn history(
        &self,
        filter: crate::jobs::store::HistoryFilter,
        cursor: Option<String>,
        limit: usize,
    ) -> Result<crate::jobs::store::HistoryPage, StoreError> {
        let store = self.inner.store.clone();
        blocking(move || store.history(&filter, cursor.as_deref(), limit)).await
    }

    /// One page of jobs, from the store.
    pub async fn list(
        &self,
        filter: crate::jobs::store::ListFilter,
        cursor: Option<String>,
        limit: usize,
    ) -> Result<crate::jobs::store::Page, StoreError> {
        let store = self.inner.store.clone();
        blocking(move || store.list(&filter, cursor.as_deref(), limit)).await
    }

    /// Cancels a queued or running job (here or on another instance).
    pub async fn cancel(&self, id: JobId) -> Result<Cancelled, StoreError> {
        let inner = self.inner.clone();
        blocking(move || inner.cancel(id)).await
    }

    /// Deletes a job and its input, cancelling it first if it has not
    /// finished.
    pub async fn delete(&self, id: JobId) -> Result<Deleted, StoreError> {
        let inner = self.inner.clone();
        blocking(move || {
            if let Cancelled::NotFound = inner.cancel(id)? {
                return Ok(Deleted::NotFound);
            }
            Ok(match inner.store.delete(id)? {
                Some(status) => Deleted::Done(status),
                None => Deleted::NotFound,
            })
        })
        .await
    }

    /// Deletes the jobs that finished more than `retention` ago.
    pub async fn purge(&self, retention: Duration) -> Result<usize, StoreError> {
        let store = self.inner.store.clone();
        let cutoff = Utc::now() - chrono::Duration::from_std(retention).unwrap_or(chrono::Duration::MAX);
        blocking(move || store.purge_finished(cutoff)).await
    }

    /// Jobs in the store by status.
    pub async fn counts(&self) -> Result<StatusCounts, StoreError> {
        let store = self.inner.store.clone();
        blocking(move || store.counts()).await
    }

    /// Counts for `/readyz`.
    pub async fn stats(&self) -> Result<RunnerStats, StoreError> {
        let store = self.inner.store.clone();
        let counts = blocking(move || store.counts()).await?;
        Ok(RunnerStats {
            counts,
            queue_capacity: self.inner.config.queue_capacity,
            running_here: lock(&self.inner.running).len(),
            workers: self.inner.config.workers,
            shutting_down: self.inner.shutting_down.load(Ordering::SeqCst),
        })
    }

    /// Whether the store answers a probe within [`STORE_PROBE_WAIT`]. A
    /// store that does not answer in time counts as down: the probe must
    /// answer quickly even when the database hangs rather than refuses.
    pub async fn store_up(&self) -> bool {
        let store = self.inner.store.clone();
        matches!(
            tokio::time::timeout(STORE_PROBE_WAIT, blocking(move || store.ping())).await,
            Ok(Ok(()))
        )
    }

    /// Most jobs that may wait.
    pub fn queue_capacity(&self) -> usize {
        self.inner.config.queue_capacity
    }

    /// Jobs this instance runs now.
    pub fn running_here(&self) -> usize {
        lock(&self.inner.running).len()
    }

    /// Threads of the worker pool.
    pub fn workers(&self) -> usize {
        self.inner.config.workers
    }

    /// Whether shutdown has begun.
    pub fn is_shutting_down(&self) -> bool {
        self.inner.shutting_down.load(Ordering::SeqCst)
    }

    /// Runs a short computation on the worker side and awaits it: async
    /// handlers call this instead of computing.
    pub async fn compute<T, F>(&self, f: F) -> Result<T, ComputeError>
    where
        T: Send + 'static,
        F: FnOnce() -> T + Send + 'static,
    {
        let (tx, rx) = tokio::sync::oneshot::channel();
        self.inner.quick.spawn(move || {
            let _ = tx.send(catch_unwind(AssertUnwindSafe(f)));
        });
        match rx.await {
            Ok(Ok(v)) => Ok(v),
            Ok(Err(_)) => Err(ComputeError::Panicked),
            Err(_) => Err(ComputeError::Dropped),
        }
    }

    /// Stops claiming jobs, asks the running ones to stop, and waits up to
    /// `wait` for every worker to finish. Returns the number still working
    /// after the wait.
    pub async fn shutdown(&self, wait: Duration) -> usize {
        self.begin_shutdown();
        let mut alive = self.inner.alive.subscribe();
        let _ = tokio::time::timeout(wait, alive.wait_for(|n| *n == 0)).await;
        let left = *alive.borrow();
        left
    }

    /// The first half of [`Runner::shutdown`], for callers that cannot
    /// await: no more claims, running jobs stop within an iteration.
    pub fn begin_shutdown(&self) {
        let inner = &self.inner;
        inner.shutting_down.store(true, Ordering::SeqCst);
        for flag in lock(&inner.running).values() {
            flag.store(true, Ordering::SeqCst);
        }
        let _tickets = lock(&inner.tickets);
        inner.wake.notify_all();
    }
}

impl Inner {
    fn submit(&self, new: NewJob) -> Result<Submitted, SubmitError> {
        let fingerprint = new.job.fingerprint;
        let accepted = new.job.clone();
        match self.store.insert(new, self.config.queue_capacity)? {
            Inserted::Created => {
                *lock(&self.tickets) += 1;
                self.wake.notify_one();
                Ok(Submitted::Accepted(Box::new(accepted)))
            }
            Inserted::Existing(job) if job.fingerprint == fingerprint => Ok(Submitted::Replayed(job)),
            Inserted::Existing(job) => Err(SubmitError::KeyReused(job.id)),
            Inserted::QueueFull => Err(SubmitError::QueueFull),
        }
    }

    fn cancel(&self, id: JobId) -> Result<Cancelled, StoreError> {
        let r = self.store.cancel(id)?;
        if let Cancelled::Done(_) = &r {
            // Only after the store says `cancelled`, so that the job's own
            // last write (made only while it runs) cannot undo it.
            if let Some(flag) = lock(&self.running).get(&id) {
                flag.store(true, Ordering::SeqCst);
            }
            self.ended.notify_one();
            tracing::info!(job_id = %id, "job cancelled");
        }
        Ok(r)
    }

    fn poll_interval(&self) -> Duration {
        if self.store.is_shared() {
            SHARED_POLL_INTERVAL
        } else {
            LOCAL_POLL_INTERVAL
        }
    }

    /// Waits for a submission's wake-up, a shutdown, or the poll interval.
    fn wait_for_work(&self) {
        let mut tickets = lock(&self.tickets);
        if *tickets == 0 && !self.shutting_down.load(Ordering::SeqCst) {
            tickets = self
                .wake
                .wait_timeout(tickets, self.poll_interval())
                .map(|(g, _)| g)
                .unwrap_or_else(|e| e.into_inner().0);
        }
        *tickets = tickets.saturating_sub(1);
    }

    /// A worker's life: claim, run, record, until shutdown.
    fn dispatch(&self) {
        let owner = self.config.instance.clone();
        while !self.shutting_down.load(Ordering::SeqCst) {
            match guarded(|| self.store.claim(&owner, self.config.lease)) {
                Ok(Some(claimed)) => self.run(claimed, &owner),
                Ok(None) => self.wait_for_work(),
                Err(e) => {
                    tracing::error!(error = %e, "cannot claim a job");
                    self.wait_for_work();
                }
            }
        }
    }

    /// Records `outcome`, retrying while the store is unavailable (a result
    /// is not given up because the database blinked).
    fn finish(&self, id: JobId, owner: &str, outcome: Outcome) {
        let deadline = Instant::now() + FINISH_RETRY;
        let mut pause = Duration::from_millis(50);
        loop {
            match guarded(|| self.store.finish(id, owner, outcome.clone())) {
                Ok(recorded) => {
                    if recorded {
                        self.ended.notify_one();
                    }
                    return;
                }
                Err(e) if Instant::now() < deadline => {
                    tracing::warn!(job_id = %id, error = %e, "cannot record a job's outcome yet; retrying");
                    std::thread::sleep(pause);
                    pause = (pause * 2).min(Duration::from_secs(2));
                }
                Err(e) => {
                    tracing::error!(job_id = %id, error = %e, "cannot record a job's outcome; it will run again");
                    return;
                }
            }
        }
    }

    fn run(&self, claimed: Claimed, owner: &str) {
        let Claimed { job, input } = claimed;
        let id = job.id;
        if let Some(u) = &job.unusable_settings {
            // Never run with settings the job did not ask for.
            let message = format!("the stored options cannot be used: {}", u.reason);
            self.finish(
                id,
                owner,
                Outcome::Failed(JobFailure::new(JobErrorCode::InvalidSettings, message)),
            );
            return;
        }
        let input = match input {
            Ok(i) => i,
            Err(why) => {
                tracing::error!(job_id = %id, reason = %why, "a stored job cannot be rebuilt");
                let message = format!("the stored job cannot be rebuilt: {why}");
                self.finish(
                    id,
                    owner,
                    Outcome::Failed(JobFailure::new(JobErrorCode::NotRecoverable, message)),
                );
                return;
            }
        };
        let cancel = Arc::new(AtomicBool::new(self.shutting_down.load(Ordering::SeqCst)));
        lock(&self.running).insert(id, cancel.clone());
        tracing::info!(job_id = %id, samples = input.measurements.len(), "job started");
        let slot = Arc::new(Mutex::new(None));
        let (done, computed) = mpsc::sync_channel(1);
        {
            let (cancel, slot, config) = (cancel.clone(), slot.clone(), job.config.clone());
            let library = self.config.unit_library.clone();
            let (store, subject) = (self.store.clone(), Subject::of(&job));
            self.pool.spawn(move || {
                let clock = Instant::now();
                let identified = catch_unwind(AssertUnwindSafe(|| {
                    compute(&input, &config, &library, &mut publisher(&cancel, &slot))
                        .map(|c| with_changes(c, &*store, &subject))
                }));
                // Let go of the store before the job is seen to end: the
                // workers' end is awaited by whoever reopens it next.
                drop(store);
                let _ = done.send((identified.ok(), clock.elapsed()));
            });
        }
        let (stop, stopped) = mpsc::channel::<()>();
        std::thread::scope(|scope| {
            let keeper = std::thread::Builder::new()
                .name(format!("bpu-ssp-lease-{id}"))
                .spawn_scoped(scope, || self.keep_lease(id, owner, &slot, &cancel, stopped));
            if let Err(e) = keeper {
                tracing::error!(job_id = %id, error = %e, "cannot start a job's lease keeper; its lease may lapse");
            }
            // A pool that drops the task without running it has lost it:
            // the same as a panic.
            let (identified, elapsed) = computed.recv().unwrap_or((None, Duration::ZERO));
            // The keeper stops at its next beat; the outcome does not wait
            // for a heartbeat in flight.
            drop(stop);
            let latest = *lock(&slot);
            self.record(id, owner, identified, elapsed, latest);
        });
        lock(&self.running).remove(&id);
    }

    /// The lease keeper of job `id`, beside its numeric loop: every beat,
    /// renews the lease and writes the progress published since the last
    /// write, until `stopped` says the job has ended; raises `cancel` when
    /// the store says the lease is lost.
    fn keep_lease(
        &self,
        id: JobId,
        owner: &str,
        slot: &Mutex<Option<Progress>>,
        cancel: &AtomicBool,
        stopped: mpsc::Receiver<()>,
    ) {
        let lease = self.config.lease;
        let beat = HEARTBEAT_INTERVAL.min(lease / 3);
        let mut written = None;
        while let Err(RecvTimeoutError::Timeout) = stopped.recv_timeout(beat) {
            let latest = *lock(slot);
            let fresh = latest.filter(|_| latest != written);
            match guarded(|| self.store.heartbeat(id, owner, fresh, lease)) {
                Ok(Lease::Held) => written = latest,
                Ok(Lease::Lost) => {
                    cancel.store(true, Ordering::SeqCst);
                    return;
                }
                Err(e) => tracing::warn!(job_id = %id, error = %e, "cannot renew a job's lease"),
            }
        }
    }

    /// Records how the identification of job `id` went: `identified` is
    /// none if it panicked; `latest` is the last progress it published.
    fn record(
        &self,
        id: JobId,
        owner: &str,
        identified: Option<Result<Computed, ComputeFailure>>,
        elapsed: Duration,
        latest: Option<Progress>,
    ) {
        let interrupted = self.shutting_down.load(Ordering::SeqCst);
        let outcome = match identified {
            Some(Ok(c)) => Some(Outcome::Succeeded(Box::new(JobResult {
                identification: c.identification,
                elapsed_ms: elapsed.as_millis() as u64,
                torque: c.torque,
                crank_angle: c.crank_angle,
                unit_match: c.unit_match,
                changes: c.changes,
            }))),
            Some(Err(ComputeFailure::Identify(IdentifyError::Cancelled)))
                if interrupted && self.store.is_durable() =>
            {
                // Back to the queue; the next start runs it from the
                // beginning, with the same seed.
                if let Err(e) = guarded(|| self.store.release(id, owner)) {
                    tracing::error!(job_id = %id, error = %e, "cannot put an interrupted job back in the queue");
                }
                None
            }
            Some(Err(ComputeFailure::Identify(IdentifyError::Cancelled))) if interrupted => {
                Some(Outcome::Cancelled(JobFailure::new(
                    JobErrorCode::Shutdown,
                    "the service shut down before the job finished",
                )))
            }
            // Cancelled or deleted through the store, or taken over: the
            // store has the final word already.
            Some(Err(ComputeFailure::Identify(IdentifyError::Cancelled))) => None,
            Some(Err(ComputeFailure::Identify(e))) => Some(Outcome::Failed(failure(&e))),
            Some(Err(e @ ComputeFailure::CrankAngle(_))) => Some(Outcome::Failed(JobFailure::new(
                JobErrorCode::CrankAngleNotFound,
                e.to_string(),
            ))),
            None => {
                tracing::error!(job_id = %id, "identification panicked");
                Some(Outcome::Failed(JobFailure::new(
                    JobErrorCode::Internal,
                    "internal error",
                )))
            }
        };
        let status = outcome.as_ref().map_or(JobStatus::Cancelled, Outcome::status);
        // Before the store says finished, so that a client that saw it finds the sample.
        metrics::record_job_duration(status.as_str(), elapsed);
        if let Some(outcome) = outcome {
            // The last progress too, so that a finished job shows where its
            // global stage ended.
            if latest.is_some() {
                if let Err(e) = guarded(|| self.store.heartbeat(id, owner, latest, self.config.lease)) {
                    tracing::warn!(job_id = %id, error = %e, "cannot record a job's last progress");
                }
            }
            self.finish(id, owner, outcome);
        }
        tracing::info!(job_id = %id, status = status.as_str(), elapsed_ms = elapsed.as_millis() as u64, "job ended");
    }
}

/// A store call of a worker thread; one that panics is
/// [`StoreError::Panicked`], so that a bug in a store cannot take a worker
/// (and its place in the shutdown count) with it.
fn guarded<T>(call: impl FnOnce() -> Result<T, StoreError>) -> Result<T, StoreError> {
    catch_unwind(AssertUnwindSafe(call)).unwrap_or(Err(StoreError::Panicked))
}

/// The observer of a job's numeric loop: publishes each iteration's
/// progress into `slot` and stops once `cancel` is raised. It never waits
/// on anything but the slot's lock, which the lease keeper holds only to
/// copy the value out.
fn publisher<'a>(
    cancel: &'a AtomicBool,
    slot: &'a Mutex<Option<Progress>>,
) -> impl FnMut(&IdentifyProgress) -> ControlFlow<()> + 'a {
    move |p: &IdentifyProgress| {
        if cancel.load(Ordering::Relaxed) {
            return ControlFlow::Break(());
        }
        *lock(slot) = Some(Progress {
            run: p.restart as u32,
            iteration: p.iteration as u32,
            best_objective_deg: best_objective(p.best_objective_deg),
        });
        ControlFlow::Continue(())
    }
}

/// Why a job's computation stopped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ComputeFailure {
    /// The identification failed, or was stopped.
    #[error(transparent)]
    Identify(#[from] IdentifyError),
    /// The crank angle of a record without one could not be found.
    #[error("the crank angle could not be found from the record's channels: {0}")]
    CrankAngle(#[from] CrankAngleError),
}

/// What a job computes, in named stages passing the record: its crank
/// angle, for a record without one ([`crank_angle_stage`]); the
/// identification, with the crank angle's share of the lengths'
/// uncertainty and verdict ([`crank_angle_findings`]); with a load
/// channel, the gearbox torque of the unit identified, whose findings (an
/// overload, or no torque) join the verdict; then the units of `library`
/// nearest the identified one, a contradicted designation among the
/// warnings. `observer` sees the identification's iterations and can stop
/// it.
pub fn compute(
    input: &JobInput,
    config: &IdentifyConfig,
    library: &UnitLibrary,
    observer: &mut impl FnMut(&IdentifyProgress) -> ControlFlow<()>,
) -> Result<Computed, ComputeFailure> {
    let (measurements, mut found) = crank_angle_stage(input, config, observer)?;
    let mut identification = identify(&measurements, config, observer)?;
    if let Some(found) = found.as_mut() {
        crank_angle_findings(&mut identification, input, found);
    }
    if let Some(said) = unused_crank_sources(&input.crank_unused) {
        identification.warnings.push(said);
    }
    let torque = input.torque.as_ref().map(|record| {
        let implied = input.implied_drive(found.as_ref());
        let outcome = analyse_record_with(&identification, measurements.crank_angle_deg(), record, implied);
        // The warnings start with the verdict's reasons; the torque's
        // join them there.
        let before = identification.quality.reasons.len();
        grade(&mut identification.quality, &outcome);
        let added: Vec<String> = identification.quality.reasons[before..].to_vec();
        identification.warnings.splice(before..before, added);
        JobTorque::of(outcome)
    });
    let declared = input
        .torque
        .as_ref()
        .and_then(|t| t.data().designation)
        .map(|d| d.to_string());
    // The match is a distance in the lengths' standard errors, which a
    // `time` reading does not have (crank_reading::LENGTHS_NOT_DETERMINED).
    let unit_match = found
        .as_ref()
        .is_none_or(|f| f.method.determines_length_intervals())
        .then(|| library.match_identification(&identification, declared.as_deref()))
        .flatten();
    if let Some(m) = &unit_match {
        identification.warnings.extend(m.warnings.iter().cloned());
    }
    Ok(Computed {
        identification,
        torque,
        crank_angle: found,
        unit_match,
        changes: None,
    })
}

/// The crank-angle stage: the record's measurements with the crank angle
/// found by the best method its channels allow, for a record without one
/// (the measured one as it is otherwise). The `load` method's joint fit
/// starts from an identification by the job's `config` (its seed and
/// preset); `observer` is asked before each of its starts and walks along
/// the valley, and a stop there fails the job as a cancelled
/// identification.
pub fn crank_angle_stage<'a>(
    input: &'a JobInput,
    config: &IdentifyConfig,
    observer: &mut impl FnMut(&IdentifyProgress) -> ControlFlow<()>,
) -> Result<(Cow<'a, Measurements>, Option<Found>), ComputeFailure> {
    // The `load` method's fit asks the job's observer before each of its
    // starts and walks (a few milliseconds apart), so a cancel reaches
    // inside it.
    let start = IdentifyProgress {
        restart: 0,
        iteration: 0,
        best_objective_deg: f64::INFINITY,
    };
    let mut keep_going = || observer(&start).is_continue();
    let Some(found) = input.with_crank_channels(|c| crank_reading::find_observed(c, config, &mut keep_going))
    else {
        return Ok((Cow::Borrowed(&input.measurements), None));
    };
    let (found, reading) = match found {
        Err(CrankAngleError::Identify(IdentifyError::Cancelled)) => {
            return Err(ComputeFailure::Identify(IdentifyError::Cancelled))
        }
        other => other?,
    };
    let measurements = input
        .measurements
        .clone()
        .with_crank_angle(reading)
        .map_err(CrankAngleError::from)?;
    Ok((Cow::Owned(measurements), Some(found)))
}

/// The motor speed's variation within the turn (relative amplitude) below
/// which a record whose lengths do not fit is warned that its speed may be
/// a drive's reference rather than the shaft's: a third of the least an
/// induction motor's slip gives under a pumping load (3 %, and 4 % on the
/// simulated units of docs/api.md).
const STEADY_MOTOR_SPEED: f64 = 0.005;

/// What the crank angle found adds to the identification: the crank
/// reading's uncertainty carried into the lengths' (the drive ratio's
/// standard error, [`crank_reading::ratio_sensitivity`]; the `load`
/// method's joint covariance, [`crank_reading::add_joint_uncertainty`]);
/// for the time method, a `poor` verdict with the channel that would pin
/// the lengths (constant speed put 47 of 50 simulated records' lengths
/// more than 1.5 % off, the worst 180 %: docs/crank-angle.md); for every
/// other method, at most `questionable` unless every length is pinned
/// ([`pin_findings`]); for the motor's power, that the lengths rest on the
/// nameplate's slip.
fn crank_angle_findings(id: &mut Identification, input: &JobInput, found: &mut Found) {
    if let Some(load) = &found.load {
        crank_reading::add_joint_uncertainty(id, load);
    } else if let Some(Some(shift)) =
        input.with_crank_channels(|c| crank_reading::ratio_sensitivity(c, found, id))
    {
        crank_reading::add_ratio_uncertainty(id, &shift);
    }
    // The time method's covariance cannot carry the speed's variation,
    // which it assumes away: it has no half-widths to judge by (its
    // information sets pin no length, docs/crank-angle.md).
    found.length_half_width = match found.method {
        Method::Time => None,
        _ => crank_reading::relative_half_widths(id),
    };
    let offset_used = found.load.as_ref().map(|l| l.drive.counterbalance_cos.is_none());
    if offset_used == Some(true) && input.load_offset_from_designation() {
        id.warnings.push(
            "The load method took the counterbalance's offset as 0 deg, a conventional unit's by its \
             api_designation: declare counterbalance.offset_deg if its cranks are phased."
                .to_string(),
        );
    }
    if offset_used == Some(false) && input.load_counterbalance_offset_deg().is_some() {
        id.warnings.push(
            "The load method estimated the counterbalance's offset rather than take the one given: on a \
             Class III lever its fits with the offset given hold the truth in their intervals less often \
             than they say (docs/crank-angle.md)."
                .to_string(),
        );
    }
    declared_counterbalance_findings(id, input, found);
    let power_without_nameplate = input
        .crank
        .as_ref()
        .is_some_and(|c| c.motor_power_w.is_some() && c.motor.is_none() && c.motor_speed_rpm.is_none());
    if power_without_nameplate {
        id.warnings.push(format!(
            "cycle.motor_power_w came without motor, the nameplate (synchronous_rpm, rated_rpm, \
             rated_power_w), so the crank angle was found from {} instead of from the power: with the \
             nameplate the power gives the crank's speed through the motor's slip line (docs/api.md, \
             \"Wells without a crank sensor\").",
            match found.method {
                Method::Load => "the polished-rod load",
                _ => "the time stamps",
            }
        ));
    }
    let switch_silent = input
        .crank
        .as_ref()
        .is_some_and(|c| c.crank_switch_times_s.as_ref().is_some_and(Vec::is_empty));
    if switch_silent {
        // No firing in a record of a turn or more is a switch that is
        // disconnected, or misread, and the user is counting on it.
        id.warnings.push(
            "cycle.crank_switch_times_s holds no firing (in CSV, the crank_switch column marks none): a \
             once-per-turn switch fires once in every turn of a record, so check its \
             wiring and how it is logged; the crank angle was found without it."
                .to_string(),
        );
    }
    if let Some(m) = &found.switch_ignored {
        let reason = format!(
            "cycle.crank_switch_times_s[{}] fired {:.3} s after the firing before it, where the beam angle repeats \
             every {:.3} s: a once-per-turn switch fires once a turn (a bouncing contact fires twice, a missed \
             firing leaves two turns), so the switch was left out and the crank angle found without it.",
            m.index, m.interval_s, m.period_s
        );
        id.quality.flag(Verdict::Questionable, reason.clone());
        id.warnings.push(reason);
    }
    if let (Some(r), Some(declared)) = (&found.ratio_contradicted, &found.drive_ratio) {
        let se = r.std_error.map(|se| format!(" +- {se:.3}")).unwrap_or_default();
        let reason = format!(
            "drive_ratio declares {} motor turns per crank turn, where the record's {} gives {:.3}{se}: \
             the crank angle from the declared ratio drifts by {:.1} % of a turn each turn. Check the \
             sheaves and the gear reducer's ratio, or leave drive_ratio out to use the record's (belts \
             slip a little under load).",
            declared.ratio,
            match r.origin {
                RatioOrigin::Switch => "switch",
                _ => "beam angle",
            },
            r.ratio,
            100.0 * (declared.ratio - r.ratio).abs() / r.ratio
        );
        id.quality.flag(Verdict::Questionable, reason.clone());
        id.warnings.push(reason);
    }
    if let Some(why) = &found.load_failure {
        id.warnings.push(format!(
            "The load method's joint fit of the lengths and the crank's speed failed ({why}): the crank \
             angle was taken at constant crank speed instead."
        ));
    }
    // A drive's speed reference or output frequency logged as the motor's
    // speed holds still while the crank slows under the load, and the
    // misfit it leaves then has a cause the user can check. A speed held
    // by a drive's closed loop is steady too, but its record fits.
    let steady = found.speed_variation.is_some_and(|v| v < STEADY_MOTOR_SPEED);
    if found.method == Method::MotorSpeed && steady && id.quality.verdict == Verdict::Poor {
        id.warnings.push(format!(
            "cycle.motor_speed_rpm varies only {:.2} % within the turn and the lengths do not fit the record: \
             if it is a drive's speed reference or output frequency rather than the shaft's measured speed, \
             it leaves out the crank's slowing under the load (3 % to 15 % on an induction motor's slip); \
             send the shaft's speed, or cycle.motor_power_w with motor.",
            100.0 * found.speed_variation.unwrap_or(0.0)
        ));
    }
    // A speed in Hz (a drive's output frequency) or in % of the base
    // speed reads slower than any motor turns: the crank angle takes only
    // the speed's shape, so the lengths stand, but not the drive ratio.
    let mean_rpm = input
        .crank
        .as_ref()
        .and_then(|c| c.motor_speed_rpm.as_ref())
        .filter(|_| found.method == Method::MotorSpeed)
        .map(|v| v.iter().sum::<f64>() / v.len().max(1) as f64);
    if let Some(mean) = mean_rpm.filter(|m| *m < MIN_SYNCHRONOUS_RPM) {
        id.warnings.push(format!(
            "cycle.motor_speed_rpm averages {mean:.1}, slower than any motor the service takes \
             ({MIN_SYNCHRONOUS_RPM} rpm and up): is it a drive's output frequency in Hz, or a speed in % of \
             the base speed? The crank angle uses the speed's shape alone, so the lengths stand, but the drive \
             ratio is in the channel's unit, not motor turns per crank turn."
        ));
    }
    pin_findings(id, found, input.measurements.len());
    match found.method {
        Method::Time => {
            let reason = format!(
                "The crank angle was taken at constant crank speed ({}): the crank's speed varies 3 % to 15 % \
                 within a turn with the load, which puts the lengths off by 5 % to over 100 % on simulated \
                 records, so the verdict is poor. cycle.motor_speed_rpm, or cycle.motor_power_w with motor \
                 (the nameplate), would pin the lengths.",
                if found.period_s.is_some() {
                    "over the record, at the beam angle's period"
                } else {
                    "between the crank switch's firings"
                }
            );
            // The verdict's reasons lead the warnings, as the torque's join
            // them.
            let before = id.quality.reasons.len();
            id.quality.flag(Verdict::Poor, reason.clone());
            let at = before.min(id.warnings.len());
            id.warnings.insert(at, reason);
            id.warnings
                .insert(at + 1, crank_reading::LENGTHS_NOT_DETERMINED.to_string());
        }
        Method::MotorPower => id.warnings.push(
            "The crank angle was found from the motor's power through the nameplate's slip line: the lengths \
             are only as good as motor.rated_rpm (a rated slip 20 % off moved them up to 10 % on simulated \
             records); cycle.motor_speed_rpm would not depend on it."
                .to_string(),
        ),
        Method::Measured | Method::MotorSpeed | Method::Load => {}
    }
}

/// The names of the channels that pin the lengths, by information set
/// ([`InformationSet`]), best first.
const PINNING_CHANNELS: [(InformationSet, &str); 3] = [
    (InformationSet::MotorSpeed, "cycle.motor_speed_rpm"),
    (
        InformationSet::MotorPowerNameplate,
        "cycle.motor_power_w with motor",
    ),
    (
        InformationSet::CrankEncoder,
        "cycle.crank_angle_deg (a crank encoder)",
    ),
];

/// The declared counterbalance against the one the `load` method's fit
/// implies ([`bpu_ssp_core::sensorless::load::Counterbalance`]): a moment
/// apart by [`moments_apart`] (beyond [`DECLARED_MOMENT_Z`] standard errors
/// and [`bpu_ssp_core::sensorless::load::DECLARED_MOMENT_FRACTION`] of the
/// implied moment), or an estimated
/// offset beyond [`DECLARED_OFFSET_DEG`], makes the result, whose torque
/// analysis takes the declared counterbalance, at most questionable.
fn declared_counterbalance_findings(id: &mut Identification, input: &JobInput, found: &Found) {
    let (Some(load), Some(declared)) = (
        &found.load,
        input.torque.as_ref().and_then(|t| t.data().counterbalance),
    ) else {
        return;
    };
    let mut apart = Vec::new();
    if let Some(m) = &load.drive.counterbalance_moment_n_m {
        let z = (declared.max_moment_n_m() - m.value) / m.std_error;
        // The declared offset's term with the sign reversed is the same
        // model half a turn on: the lengths are unchanged, the torque
        // analysis is not.
        if m.value < 0.0 && (m.value / m.std_error).abs() > DECLARED_MOMENT_Z {
            apart.push(format!(
                "an offset of {:.0} deg, where counterbalance.offset_deg declares {:.0} (most likely half a turn \
                 off: the counterbalance's torque has the opposite sign to the declared one's), and a maximum \
                 moment of {:.0} N m",
                (declared.offset_deg() + 360.0).rem_euclid(360.0) - 180.0,
                declared.offset_deg(),
                -m.value
            ));
        } else if moments_apart(declared.max_moment_n_m(), m.value, m.std_error) {
            apart.push(format!(
                "a maximum moment of {:.0} N m (95 % interval {:.0} to {:.0}), where \
                 counterbalance.max_moment_n_m declares {:.0}: {:.1} standard errors apart",
                m.value,
                m.value - Z_95 * m.std_error,
                m.value + Z_95 * m.std_error,
                declared.max_moment_n_m(),
                z.abs()
            ));
        }
    }
    if let Some(o) = &load.drive.counterbalance_offset_deg {
        let d = (declared.offset_deg() - o.value + 540.0).rem_euclid(360.0) - 180.0;
        if d.abs() > DECLARED_OFFSET_DEG {
            apart.push(format!(
                "an offset of {:.1} deg, where counterbalance.offset_deg declares {:.1}: a fit this far from \
                 the declared offset is most likely in the wrong minimum, its lengths far off",
                o.value,
                declared.offset_deg()
            ));
        }
    }
    if apart.is_empty() {
        return;
    }
    let reason = format!(
        "The load method's fit of this record implies a counterbalance with {}. The torque analysis takes \
         the declared counterbalance, so its net torque is questionable too: check the counterbalance data \
         (weights moved since it was measured, or a moment in other units).",
        apart.join(", and ")
    );
    let before = id.quality.reasons.len();
    id.quality.flag(Verdict::Questionable, reason.clone());
    id.warnings.insert(before.min(id.warnings.len()), reason);
}

/// The verdict of a record without a crank sensor by how well its
/// information set pins the lengths: never `good` unless the 99 %
/// half-width of every length ([`crank_reading::may_be_good`]), from the
/// covariance that carries the crank reading's uncertainty, is within
/// [`crank_reading::PIN_FRACTION`] of it (the project's target for a field
/// identification; docs/crank-angle.md, "The Cramer-Rao bound per
/// information set"). Otherwise `questionable`,
/// with the channel that would pin them: by the Cramer-Rao bound at the
/// `load` method's estimate, the sets whose bound pins every length; the
/// motor's speed and power (which pinned every length of the simulated
/// records) for the others; for a `load` record that a longer one could
/// make good, how many samples it would take
/// ([`crank_reading::load_samples_to_pin`]). The time method is `poor`
/// already.
fn pin_findings(id: &mut Identification, found: &Found, samples: usize) {
    if found.method == Method::Time {
        return;
    }
    if crank_reading::may_be_good(found, id) {
        return;
    }
    let half = found.length_half_width;
    let longer = longer_record(found, id, samples);
    if found.method != Method::Measured && half.is_some_and(|h| crank_reading::pinned(&h)) {
        let reason = if found.method == Method::Load {
            format!(
                "Without a crank sensor the verdict is at most questionable: the lengths' 95 % intervals from \
                 the polished-rod load are within {pin:.1} % of them, but a good verdict from the load needs its \
                 99 % intervals within {pin:.1} % and a lever other than Class III: near the limit a 95 % interval \
                 leaves one length in twenty beyond it (a simulated record good by the 95 % intervals alone was \
                 1.96 % off), and Class III intervals from the load hold the truth less often than they \
                 say.{longer}",
                pin = 100.0 * crank_reading::PIN_FRACTION,
            )
        } else {
            format!(
                "Without a crank sensor the verdict is at most questionable: the lengths' 95 % intervals from \
                 {} are within {pin:.1} % of them, but a good verdict needs their 99 % intervals within \
                 {pin:.1} %: near the limit a 95 % interval leaves one length in twenty beyond it (on simulated \
                 records of one turn the 95 % intervals alone made a few good whose lengths were more than \
                 {pin:.1} % off). A record of more turns narrows them.",
                found.method.channels_named(),
                pin = 100.0 * crank_reading::PIN_FRACTION,
            )
        };
        let before = id.quality.reasons.len();
        id.quality.flag(Verdict::Questionable, reason.clone());
        id.warnings.insert(before.min(id.warnings.len()), reason);
        return;
    }
    let widths = match half {
        Some(h) => format!(
            "L {:.2} %, P {:.2} %, H {:.2} %, L_B {:.2} %",
            100.0 * h[0],
            100.0 * h[1],
            100.0 * h[2],
            100.0 * h[3]
        ),
        None => "none, the result has no standard errors".to_string(),
    };
    let would_pin: Vec<&str> = match &found.load {
        Some(load) => PINNING_CHANNELS
            .iter()
            .filter(|(set, _)| {
                load.bounds
                    .iter()
                    .any(|(s, h)| s == set && crank_reading::pinned(h))
            })
            .map(|(_, name)| *name)
            .collect(),
        None if found.method == Method::MotorPower => vec![PINNING_CHANNELS[0].1, PINNING_CHANNELS[2].1],
        None if found.method == Method::MotorSpeed => vec![PINNING_CHANNELS[2].1],
        None => PINNING_CHANNELS.iter().map(|(_, n)| *n).take(2).collect(),
    };
    let named = match would_pin.split_last() {
        None => " No channel a controller records pins them at this record's noise, by the Cramer-Rao \
                  bounds of result.crank_angle.length_bounds."
            .to_string(),
        Some((only, [])) => format!(" {only} would pin the lengths."),
        Some((last, rest)) => format!(" {}, or {last}, would pin the lengths.", rest.join(", or ")),
    };
    let reason = format!(
        "Without a crank sensor the verdict is at most questionable unless every length's 95 % interval is \
         within {:.1} % of it; with the crank angle found from {} the half-widths, which carry the crank \
         angle's uncertainty, are {widths}.{named}{longer}",
        100.0 * crank_reading::PIN_FRACTION,
        found.method.channels_named(),
    );
    let before = id.quality.reasons.len();
    id.quality.flag(Verdict::Questionable, reason.clone());
    id.warnings.insert(before.min(id.warnings.len()), reason);
}

/// The sentence of [`pin_findings`] saying how long a `load` record would
/// have to be for its lengths to be good, or that no job takes one that
/// long; empty when a longer record would not help.
fn longer_record(found: &Found, id: &Identification, samples: usize) -> String {
    use bpu_ssp_core::identify::input::MAX_SAMPLES;
    let Some(needed) = crank_reading::load_samples_to_pin(found, id, samples) else {
        return String::new();
    };
    if needed > MAX_SAMPLES {
        return format!(
            " At this record's noise even a job's largest record, {MAX_SAMPLES} samples, would leave the \
             lengths' 99 % intervals wider than {:.1} % (about {needed} would be needed).",
            100.0 * crank_reading::PIN_FRACTION
        );
    }
    format!(
        " A longer record would narrow them enough for a good verdict: about {needed} samples at this one's \
         noise ({:.1} times its {samples}), since the half-widths shrink as one over the square root of the \
         samples (docs/crank-angle.md, \"Longer records\").",
        needed as f64 / samples as f64
    )
}

/// The warning naming what the request sent only to find a crank angle
/// beside a measured one ([`JobInput::crank_unused`]), none if nothing.
fn unused_crank_sources(unused: &[String]) -> Option<String> {
    let (last, rest) = unused.split_last()?;
    let named = match rest {
        [] => last.clone(),
        _ => format!("{} and {last}", rest.join(", ")),
    };
    Some(format!(
        "The crank angle is the cycle's measured crank_angle_deg, used as it is: {named}, which only \
         find the crank angle of a record without one, {} not used.",
        if rest.is_empty() { "was" } else { "were" }
    ))
}

/// The job failure of an identification error.
pub fn failure(e: &IdentifyError) -> JobFailure {
    let code = match e {
        IdentifyError::StrokeDetection => JobErrorCode::StrokeDetectionFailed,
        IdentifyError::DegenerateScale(_) => JobErrorCode::DegenerateScale,
        IdentifyError::Config(_) | IdentifyError::TooMuchWork(_) => JobErrorCode::InvalidSettings,
        IdentifyError::Cancelled => JobErrorCode::Shutdown,
        IdentifyError::Internal(_) => JobErrorCode::Internal,
    };
    JobFailure::new(code, e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::jobs::model::{Fingerprint, JobInput};
    use crate::storage::memory::MemoryStore;
    use bpu_ssp_core::identify::IdentifyConfig;
    use bpu_ssp_core::synthetic::Synthetic;

    fn runner(workers: usize, capacity: usize) -> Runner {
        let config = RunnerConfig {
            workers,
            queue_capacity: capacity,
            lease: Duration::from_secs(30),
            instance: "test".into(),
            unit_library: Arc::new(UnitLibrary::built_in()),
        };
        Runner::start(config, Arc::new(MemoryStore::new(100))).unwrap().0
    }

    fn new_job(config: IdentifyConfig, key: Option<&str>, fingerprint: u8) -> NewJob {
        let mut s = Synthetic::table1();
        s.samples = 128;
        let measurements = s.generate().unwrap().measurements(false).unwrap();
        NewJob {
            job: Job::queued(None, config, Fingerprint([fingerprint; 32])),
            input: JobInput::new(measurements),
            idempotency_key: key.map(str::to_string),
        }
    }

    fn long() -> IdentifyConfig {
        use bpu_ssp_core::identify::Algorithm;
        use bpu_ssp_core::optimize::{Cepso, SwarmConfig};
        let big = Cepso::new()
            .with_population(400)
            .unwrap()
            .with_max_iterations(5000)
            .unwrap();
        IdentifyConfig::paper()
            .with_algorithm(Algorithm::Cepso(big))
            .unwrap()
            .with_max_restarts(0)
            .unwrap()
    }

    async fn wait_for(runner: &Runner, id: JobId, done: impl Fn(&Job) -> bool) -> Job {
        let deadline = Instant::now() + Duration::from_secs(60);
        loop {
            let job = runner.get(id).await.unwrap().unwrap();
            if done(&job) {
                return job;
            }
            assert!(Instant::now() < deadline, "{job:?}");
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
    }

    /// A memory store whose first heartbeat hangs until the job's outcome is
    /// recorded (or `HANG` has passed), as a database that stalls would.
    struct StallingHeartbeat {
        inner: MemoryStore,
        heartbeats: Mutex<usize>,
        finished: Mutex<bool>,
        on_finish: Condvar,
        /// Whether the hanging heartbeat was let go by the outcome rather
        /// than by the time limit.
        released_by_outcome: Mutex<Option<bool>>,
    }

    const HANG: Duration = Duration::from_secs(30);

    impl JobStore for StallingHeartbeat {
        fn insert(&self, new: NewJob, cap: usize) -> Result<Inserted, StoreError> {
            self.inner.insert(new, cap)
        }
        fn get(&self, id: JobId) -> Result<Option<Job>, StoreError> {
            self.inner.get(id)
        }
        fn input(&self, id: JobId) -> Result<Option<JobInput>, StoreError> {
            self.inner.input(id)
        }
        fn list(
            &self,
            f: &crate::jobs::store::ListFilter,
            c: Option<&str>,
            l: usize,
        ) -> Result<crate::jobs::store::Page, StoreError> {
            self.inner.list(f, c, l)
        }
        fn history(
            &self,
            f: &crate::jobs::store::HistoryFilter,
            c: Option<&str>,
            l: usize,
        ) -> Result<crate::jobs::store::HistoryPage, StoreError> {
            self.inner.history(f, c, l)
        }
        fn history_before(
            &self,
            f: &crate::jobs::store::HistoryFilter,
            b: Option<crate::jobs::store::HistoryKey>,
            l: usize,
        ) -> Result<Vec<(crate::jobs::store::HistoryKey, Job)>, StoreError> {
            self.inner.history_before(f, b, l)
        }
        fn claim(&self, owner: &str, lease: Duration) -> Result<Option<Claimed>, StoreError> {
            self.inner.claim(owner, lease)
        }
        fn heartbeat(
            &self,
            id: JobId,
            o: &str,
            p: Option<Progress>,
            l: Duration,
        ) -> Result<Lease, StoreError> {
            let first = {
                let mut n = lock(&self.heartbeats);
                *n += 1;
                *n == 1
            };
            if first {
                let finished = lock(&self.finished);
                let (finished, _) = self
                    .on_finish
                    .wait_timeout_while(finished, HANG, |f| !*f)
                    .unwrap();
                *lock(&self.released_by_outcome) = Some(*finished);
            }
            self.inner.heartbeat(id, o, p, l)
        }
        fn finish(&self, id: JobId, o: &str, outcome: Outcome) -> Result<bool, StoreError> {
            let r = self.inner.finish(id, o, outcome);
            *lock(&self.finished) = true;
            self.on_finish.notify_all();
            r
        }
        fn release(&self, id: JobId, o: &str) -> Result<(), StoreError> {
            self.inner.release(id, o)
        }
        fn cancel(&self, id: JobId) -> Result<Cancelled, StoreError> {
            self.inner.cancel(id)
        }
        fn delete(&self, id: JobId) -> Result<Option<JobStatus>, StoreError> {
            self.inner.delete(id)
        }
        fn requeue_running(&self) -> Result<usize, StoreError> {
            self.inner.requeue_running()
        }
        fn purge_finished(&self, cutoff: chrono::DateTime<Utc>) -> Result<usize, StoreError> {
            self.inner.purge_finished(cutoff)
        }
        fn claim_delivery(
            &self,
            owner: &str,
            lease: Duration,
        ) -> Result<Option<crate::jobs::store::ClaimedDelivery>, StoreError> {
            self.inner.claim_delivery(owner, lease)
        }
        fn finish_delivery(
            &self,
            id: JobId,
            outcome: &crate::jobs::callback::AttemptOutcome,
        ) -> Result<Option<crate::jobs::callback::DeliveryState>, StoreError> {
            self.inner.finish_delivery(id, outcome)
        }
        fn release_deliveries(&self) -> Result<usize, StoreError> {
            self.inner.release_deliveries()
        }
        fn counts(&self) -> Result<StatusCounts, StoreError> {
            self.inner.counts()
        }
        fn is_durable(&self) -> bool {
            false
        }
        fn kind(&self) -> &'static str {
            "memory"
        }
    }

    #[tokio::test]
    async fn a_heartbeat_that_hangs_until_the_job_ends_does_not_hold_up_its_iterations() {
        use bpu_ssp_core::identify::Algorithm;
        use bpu_ssp_core::optimize::{Cepso, SwarmConfig};
        // Long enough (well over a heartbeat interval) that the lease
        // keeper's beat comes while the swarm is still iterating: 500
        // iterations took 0.25 s on a fast machine, close enough to the
        // 200 ms interval that a job once finished before its first beat.
        const ITERATIONS: usize = 2_000;
        let swarm = Cepso::new()
            .with_population(100)
            .unwrap()
            .with_max_iterations(ITERATIONS)
            .unwrap();
        let config = IdentifyConfig::paper()
            .with_algorithm(Algorithm::Cepso(swarm))
            .unwrap()
            .with_tolerance(None)
            .unwrap()
            .with_max_restarts(0)
            .unwrap();
        let store = Arc::new(StallingHeartbeat {
            inner: MemoryStore::new(100),
            heartbeats: Mutex::new(0),
            finished: Mutex::new(false),
            on_finish: Condvar::new(),
            released_by_outcome: Mutex::new(None),
        });
        let r = Runner::start(
            RunnerConfig {
                workers: 1,
                queue_capacity: 4,
                lease: Duration::from_secs(60),
                instance: "test".into(),
                unit_library: Arc::new(UnitLibrary::built_in()),
            },
            store.clone(),
        )
        .unwrap()
        .0;
        let Submitted::Accepted(job) = r.submit(new_job(config, None, 1)).await.unwrap() else {
            panic!("accepted")
        };
        let done = wait_for(&r, job.id, |j| j.status.is_finished()).await;
        assert_eq!(done.status, JobStatus::Succeeded, "{:?}", done.error);
        // Every iteration ran while the first heartbeat hung: had the
        // numeric loop waited on it, the job could not have finished before
        // the heartbeat gave up.
        assert_eq!(
            *lock(&store.released_by_outcome),
            Some(true),
            "the hanging heartbeat was let go by the job's outcome"
        );
        let result = done.result.unwrap();
        assert_eq!(result.identification.iterations, ITERATIONS);
        assert_eq!(
            done.progress.map(|p| p.iteration as usize),
            Some(ITERATIONS),
            "the last progress is the last iteration"
        );
        let beats = *lock(&store.heartbeats);
        assert!(
            (2..=3).contains(&beats),
            "the hanging beat, the last progress and at most one more: {beats}"
        );
        r.shutdown(Duration::from_secs(5)).await;
    }

    #[tokio::test]
    async fn a_submitted_job_is_claimed_run_and_recorded() {
        let r = runner(1, 4);
        let Submitted::Accepted(job) = r
            .submit(new_job(IdentifyConfig::default(), None, 1))
            .await
            .unwrap()
        else {
            panic!("accepted")
        };
        let done = wait_for(&r, job.id, |j| j.status.is_finished()).await;
        assert_eq!(done.status, JobStatus::Succeeded);
        let result = done.result.unwrap();
        assert_eq!(
            result.identification.quality.verdict,
            bpu_ssp_core::identify::Verdict::Good
        );
        assert!(done.progress.is_some(), "the last progress is kept");
        r.shutdown(Duration::from_secs(5)).await;
    }

    #[tokio::test]
    async fn a_job_whose_stored_settings_no_longer_validate_fails_with_invalid_settings() {
        let r = runner(1, 4);
        let mut new = new_job(IdentifyConfig::default(), None, 1);
        new.job.unusable_settings = Some(crate::jobs::model::UnusableSettings {
            stored: vec![("population".into(), serde_json::json!(1))],
            reason: "population: must be between 2 and 1000, got 1".into(),
        });
        let Submitted::Accepted(job) = r.submit(new).await.unwrap() else {
            panic!("accepted")
        };
        let done = wait_for(&r, job.id, |j| j.status.is_finished()).await;
        assert_eq!(done.status, JobStatus::Failed);
        let error = done.error.unwrap();
        assert_eq!(error.code, JobErrorCode::InvalidSettings);
        assert!(error.message.contains("population"), "{}", error.message);
        assert!(done.result.is_none(), "never run with the defaults");
        r.shutdown(Duration::from_secs(5)).await;
    }

    #[tokio::test]
    async fn the_same_key_replays_or_refuses_and_a_full_queue_refuses() {
        let r = runner(1, 1);
        let running = match r.submit(new_job(long(), None, 1)).await.unwrap() {
            Submitted::Accepted(j) => j.id,
            other => panic!("{other:?}"),
        };
        wait_for(&r, running, |j| j.status == JobStatus::Running).await;
        let first = r.submit(new_job(long(), Some("k"), 2)).await.unwrap();
        let again = r.submit(new_job(long(), Some("k"), 2)).await.unwrap();
        match (first, again) {
            (Submitted::Accepted(a), Submitted::Replayed(b)) => assert_eq!(a.id, b.id),
            other => panic!("{other:?}"),
        }
        assert!(matches!(
            r.submit(new_job(long(), Some("k"), 3)).await,
            Err(SubmitError::KeyReused(_))
        ));
        assert!(matches!(
            r.submit(new_job(long(), None, 4)).await,
            Err(SubmitError::QueueFull)
        ));
        r.shutdown(Duration::from_secs(5)).await;
    }

    #[tokio::test]
    async fn a_cancelled_running_job_stops_and_stays_cancelled() {
        let r = runner(1, 4);
        let Submitted::Accepted(job) = r.submit(new_job(long(), None, 1)).await.unwrap() else {
            panic!("accepted")
        };
        wait_for(&r, job.id, |j| j.progress.is_some()).await;
        assert!(matches!(r.cancel(job.id).await.unwrap(), Cancelled::Done(_)));
        let deadline = Instant::now() + Duration::from_secs(30);
        while r.stats().await.unwrap().running_here > 0 {
            assert!(Instant::now() < deadline, "the job kept running");
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        assert_eq!(r.get(job.id).await.unwrap().unwrap().status, JobStatus::Cancelled);
        assert_eq!(
            r.delete(job.id).await.unwrap(),
            Deleted::Done(JobStatus::Cancelled)
        );
        assert_eq!(r.get(job.id).await.unwrap(), None);
        r.shutdown(Duration::from_secs(5)).await;
    }

    #[tokio::test]
    async fn shutdown_stops_a_running_in_memory_job_with_the_shutdown_code_and_awaits_the_workers() {
        let r = runner(2, 4);
        let Submitted::Accepted(job) = r.submit(new_job(long(), None, 1)).await.unwrap() else {
            panic!("accepted")
        };
        wait_for(&r, job.id, |j| j.status == JobStatus::Running).await;
        assert_eq!(
            r.shutdown(Duration::from_secs(30)).await,
            0,
            "every worker stopped"
        );
        let job = r.get(job.id).await.unwrap().unwrap();
        assert_eq!(job.status, JobStatus::Cancelled);
        assert_eq!(job.error.unwrap().code, JobErrorCode::Shutdown);
        assert!(matches!(
            r.submit(new_job(long(), None, 2)).await,
            Err(SubmitError::ShuttingDown)
        ));
    }
}
