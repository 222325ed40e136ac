//! The job runner: a bounded queue in front of a rayon pool.
//!
//! - Admission: a job is accepted only if a worker is free or the queue has
//!   room; the check, the store insert and the hand-over happen under one
//!   lock, so a full queue (503) stores nothing and an accepted job is never
//!   lost between the store and the queue.
//! - At most `workers` jobs run at once, each as one task on the pool of
//!   `workers` threads. `identify` evaluates its swarm with `par_iter`, which
//!   runs on the pool it is called from; because no more jobs are spawned
//!   than there are threads, a thread waiting inside a job's `par_iter`
//!   never picks up a whole other job and stalls its own (rayon's work
//!   stealing would otherwise nest jobs on one stack).
//! - A finishing job starts the next queued one itself: there is no
//!   dispatcher thread to stop or to lose.
//! - Cancellation: a queued job is taken out of the queue and never runs; a
//!   running job's observer sees its flag after the current iteration and
//!   stops it. The store records `cancelled` at once; a job's last write is
//!   made only if it is still `running`, so a final status is never
//!   overwritten.
//! - Short computations (`/v1/simulate`, `/v1/kinematics`) run on a second,
//!   small pool so that they are not stuck behind long identifications; the
//!   async handler awaits them through a oneshot channel.

use std::collections::{HashMap, VecDeque};
use std::ops::ControlFlow;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use chrono::Utc;
use uuid::Uuid;

use crate::identify::{identify, IdentifyConfig, IdentifyProgress};
use crate::input::Measurements;
use crate::optimize::Termination;

use super::convert::{job_error, job_result, Submission};
use super::error::ApiError;
use super::store::{JobStore, StoreError};
use super::wire::{Job, JobError, JobProgress, JobStatus};

/// How often a running job writes its progress to the store (it also writes
/// at the first iteration of every run).
pub const PROGRESS_INTERVAL: Duration = Duration::from_millis(200);
/// Seconds a client is asked to wait after a 503 for a full queue.
pub const RETRY_AFTER_SECS: u64 = 5;

/// What became of an accepted submission.
#[derive(Debug, Clone, PartialEq)]
pub enum Submitted {
    /// A new job was stored and queued (or started).
    Accepted(Job),
    /// The idempotency key was used before with the same request: this is
    /// that job, as it is now; nothing new was stored or queued.
    Replayed(Job),
}

/// Why a job was not accepted.
#[derive(Debug, Clone, PartialEq)]
pub enum SubmitError {
    /// Every worker is busy and the queue is full.
    QueueFull,
    /// The idempotency key belongs to a job with a different request.
    KeyReused(Uuid),
    /// The runner is shutting down.
    ShuttingDown,
    /// The store failed.
    Store(StoreError),
}

impl From<SubmitError> for ApiError {
    fn from(e: SubmitError) -> Self {
        match e {
            SubmitError::QueueFull => ApiError::QueueFull {
                retry_after_secs: RETRY_AFTER_SECS,
            },
            SubmitError::ShuttingDown => ApiError::ShuttingDown,
            SubmitError::KeyReused(id) => ApiError::IdempotencyKeyReused(id),
            SubmitError::Store(e) => e.into(),
        }
    }
}

/// Why a job could not be cancelled.
#[derive(Debug, Clone, PartialEq)]
pub enum CancelError {
    /// No such job.
    NotFound,
    /// The job had already finished.
    Finished(JobStatus),
    /// The store failed.
    Store(StoreError),
}

/// Counts for `/readyz`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunnerStats {
    /// Jobs waiting.
    pub queue_depth: usize,
    /// Most jobs that may wait.
    pub queue_capacity: usize,
    /// Jobs running.
    pub running: usize,
    /// Pool threads.
    pub workers: usize,
    /// Whether shutdown has begun.
    pub shutting_down: bool,
}

struct QueuedJob {
    id: Uuid,
    measurements: Measurements,
    config: IdentifyConfig,
    cancel: Arc<AtomicBool>,
}

impl QueuedJob {
    /// Job `id` to run on `measurements` with `config`, not cancelled.
    fn new(id: Uuid, measurements: Measurements, config: IdentifyConfig) -> Self {
        QueuedJob {
            id,
            measurements,
            config,
            cancel: Arc::new(AtomicBool::new(false)),
        }
    }
}

#[derive(Default)]
struct State {
    queue: VecDeque<QueuedJob>,
    running: HashMap<Uuid, Arc<AtomicBool>>,
    shutting_down: bool,
}

struct Shared {
    pool: rayon::ThreadPool,
    quick: rayon::ThreadPool,
    store: Arc<dyn JobStore>,
    state: Mutex<State>,
    workers: usize,
    capacity: usize,
}

/// Runs identification jobs; cheap to clone.
#[derive(Clone)]
pub struct Runner {
    shared: Arc<Shared>,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, State> {
        // Every change under this lock is a push, pop or insert that cannot
        // be left half done, so a poisoned lock is still consistent.
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }
}

fn log_store_error(id: Uuid, what: &str, e: &StoreError) {
    tracing::error!(job_id = %id, error = %e, "job store failed to {what}");
}

impl Runner {
    /// A runner with a pool of `workers` threads (and most `workers` jobs at
    /// once) and room for `capacity` waiting jobs.
    pub fn new(workers: usize, capacity: usize, store: Arc<dyn JobStore>) -> Result<Self, String> {
        let workers = workers.max(1);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(workers)
            .thread_name(|i| format!("bpu-ssp-worker-{i}"))
            // Jobs catch their own panics; this is the last line, so that a
            // panic can never abort the process.
            .panic_handler(|_| tracing::error!("a worker task panicked"))
            .build()
            .map_err(|e| e.to_string())?;
        let quick = rayon::ThreadPoolBuilder::new()
            .num_threads(workers.min(2))
            .thread_name(|i| format!("bpu-ssp-quick-{i}"))
            .panic_handler(|_| tracing::error!("a quick task panicked"))
            .build()
            .map_err(|e| e.to_string())?;
        Ok(Runner {
            shared: Arc::new(Shared {
                pool,
                quick,
                store,
                state: Mutex::new(State::default()),
                workers,
                capacity,
            }),
        })
    }

    /// The store jobs are kept in.
    pub fn store(&self) -> &Arc<dyn JobStore> {
        &self.shared.store
    }

    /// Accepts `job` (status `queued`) for `submission`: stores it and
    /// starts it at once if a worker is free, else queues it. Nothing is
    /// stored when the answer is an error.
    ///
    /// With an idempotency key already stored, the same request gets the
    /// job made for it the first time ([`Submitted::Replayed`], even when
    /// the queue is full now) and a different request
    /// [`SubmitError::KeyReused`]. The runner's lock makes the look-up and
    /// the insert one step for concurrent submissions with the same key.
    pub fn submit(
        &self,
        job: Job,
        submission: Submission,
        idempotency_key: Option<&str>,
    ) -> Result<Submitted, SubmitError> {
        let shared = &self.shared;
        let mut state = shared.lock();
        if let Some(key) = idempotency_key {
            let store = &shared.store;
            if let Some(existing) = store.job_for_key(key).map_err(SubmitError::Store)? {
                let stored = store.request(existing).map_err(SubmitError::Store)?;
                if stored.as_ref() != Some(&submission.request) {
                    return Err(SubmitError::KeyReused(existing));
                }
                if let Some(job) = store.get(existing).map_err(SubmitError::Store)? {
                    return Ok(Submitted::Replayed(job));
                }
            }
        }
        if state.shutting_down {
            return Err(SubmitError::ShuttingDown);
        }
        let start_now = state.running.len() < shared.workers;
        if !start_now && state.queue.len() >= shared.capacity {
            return Err(SubmitError::QueueFull);
        }
        let id = job.id;
        let accepted = job.clone();
        let Submission {
            request,
            measurements,
            config,
            ..
        } = submission;
        shared
            .store
            .insert(job, request, idempotency_key)
            .map_err(SubmitError::Store)?;
        let queued = QueuedJob::new(id, measurements, config);
        if start_now {
            state.running.insert(id, queued.cancel.clone());
            drop(state);
            spawn_job(self.shared.clone(), queued);
        } else {
            state.queue.push_back(queued);
        }
        Ok(Submitted::Accepted(accepted))
    }

    /// Puts every job that was queued or running when the service last
    /// stopped (cleanly or not) back in the queue, oldest first and beyond
    /// the queue's capacity if need be, and starts as many as there are
    /// workers. A job that was running starts again from the beginning; it
    /// is rebuilt from its stored request with its effective options (seed
    /// included), so it computes exactly what it would have. Returns the
    /// number of jobs recovered.
    pub fn recover(&self) -> Result<usize, StoreError> {
        let shared = &self.shared;
        let unfinished = shared.store.unfinished()?;
        let mut recovered = 0;
        for (job, request) in unfinished {
            let id = job.id;
            let mut rerun = request;
            rerun.options = Some(job.options.clone());
            let submission = match Submission::try_from(rerun) {
                Ok(s) => s,
                Err(e) => {
                    // Only possible if validation became stricter between
                    // versions: say so on the job instead of dropping it.
                    tracing::error!(job_id = %id, error = %e.message(), "a stored job is no longer valid");
                    shared.store.update(id, &mut |j| {
                        j.status = JobStatus::Failed;
                        j.finished_at = Some(Utc::now());
                        j.error = Some(JobError {
                            code: "not_recoverable".into(),
                            message: format!("the stored request is no longer valid: {}", e.message()),
                        });
                    })?;
                    continue;
                }
            };
            shared.store.update(id, &mut |j| {
                j.status = JobStatus::Queued;
                j.started_at = None;
                j.progress = None;
            })?;
            shared
                .lock()
                .queue
                .push_back(QueuedJob::new(id, submission.measurements, submission.config));
            recovered += 1;
        }
        loop {
            let next = take_next(&mut shared.lock(), shared.workers);
            match next {
                Some(n) => spawn_job(shared.clone(), n),
                None => break,
            }
        }
        Ok(recovered)
    }

    /// Deletes the jobs that finished more than `retention` ago.
    pub fn purge(&self, retention: Duration) -> Result<usize, StoreError> {
        let cutoff = Utc::now() - chrono::Duration::from_std(retention).unwrap_or(chrono::Duration::MAX);
        self.shared.store.purge_finished(cutoff)
    }

    /// Cancels a queued or running job and returns it, now `cancelled`.
    pub fn cancel(&self, id: Uuid) -> Result<Job, CancelError> {
        let shared = &self.shared;
        let running_flag = {
            let mut state = shared.lock();
            if let Some(pos) = state.queue.iter().position(|q| q.id == id) {
                state.queue.remove(pos);
                None
            } else {
                state.running.get(&id).cloned()
            }
        };
        let mut final_status = None;
        let job = shared
            .store
            .update(id, &mut |j| {
                if j.status.is_finished() {
                    final_status = Some(j.status);
                } else {
                    j.status = JobStatus::Cancelled;
                    j.finished_at = Some(Utc::now());
                }
            })
            .map_err(CancelError::Store)?
            .ok_or(CancelError::NotFound)?;
        // Only now stop the run: the store already says `cancelled`, so the
        // job's own last write (which happens only while it is `running`)
        // cannot turn this DELETE into a 409.
        if let Some(flag) = running_flag {
            flag.store(true, Ordering::Relaxed);
        }
        match final_status {
            Some(s) => Err(CancelError::Finished(s)),
            None => {
                tracing::info!(job_id = %id, "job cancelled");
                Ok(job)
            }
        }
    }

    /// Runs a short computation on the worker side and awaits it: async
    /// handlers call this instead of computing.
    pub async fn compute<T, F>(&self, f: F) -> Result<T, ApiError>
    where
        T: Send + 'static,
        F: FnOnce() -> T + Send + 'static,
    {
        let (tx, rx) = tokio::sync::oneshot::channel();
        self.shared.quick.spawn(move || {
            let _ = tx.send(catch_unwind(AssertUnwindSafe(f)));
        });
        match rx.await {
            Ok(Ok(v)) => Ok(v),
            Ok(Err(_)) => Err(ApiError::Internal("a computation panicked".into())),
            Err(_) => Err(ApiError::Internal("the computation was dropped".into())),
        }
    }

    /// Queue and worker counts.
    pub fn stats(&self) -> RunnerStats {
        let state = self.shared.lock();
        RunnerStats {
            queue_depth: state.queue.len(),
            queue_capacity: self.shared.capacity,
            running: state.running.len(),
            workers: self.shared.workers,
            shutting_down: state.shutting_down,
        }
    }

    /// Stops accepting jobs, asks the running ones to stop, and waits up to
    /// `wait` for them to. With a durable store the queued and the
    /// interrupted jobs stay `queued` on disk, so that the next start runs
    /// them; in memory they are cancelled (error `shutdown`).
    /// Returns the number still running after the wait.
    pub fn shutdown(&self, wait: Duration) -> usize {
        let queued: Vec<QueuedJob> = {
            let mut state = self.shared.lock();
            state.shutting_down = true;
            for flag in state.running.values() {
                flag.store(true, Ordering::Relaxed);
            }
            state.queue.drain(..).collect()
        };
        let durable = self.shared.store.is_durable();
        for q in queued {
            if durable {
                // Still `queued` on disk: the next start runs it.
                continue;
            }
            let r = self.shared.store.update(q.id, &mut |j| {
                if !j.status.is_finished() {
                    j.status = JobStatus::Cancelled;
                    j.finished_at = Some(Utc::now());
                    j.error = Some(shutdown_error());
                }
            });
            if let Err(e) = r {
                log_store_error(q.id, "cancel a queued job at shutdown", &e);
            }
        }
        let deadline = Instant::now() + wait;
        loop {
            let running = self.shared.lock().running.len();
            if running == 0 || Instant::now() >= deadline {
                return running;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

fn shutdown_error() -> JobError {
    JobError {
        code: "shutdown".into(),
        message: "the service shut down before the job finished".into(),
    }
}

fn spawn_job(shared: Arc<Shared>, job: QueuedJob) {
    let pool_shared = shared.clone();
    shared.pool.spawn(move || {
        let id = job.id;
        if catch_unwind(AssertUnwindSafe(|| run_job(&pool_shared, job))).is_err() {
            tracing::error!(job_id = %id, "job runner panicked");
            let _ = pool_shared.store.update(id, &mut |j| {
                if !j.status.is_finished() {
                    j.status = JobStatus::Failed;
                    j.finished_at = Some(Utc::now());
                    j.error = Some(internal_error());
                }
            });
        }
        finish_job(&pool_shared, id);
    });
}

fn internal_error() -> JobError {
    JobError {
        code: "internal".into(),
        message: "internal error".into(),
    }
}

/// The next queued job, now counted as running, if a worker is free and the
/// runner is not shutting down.
fn take_next(state: &mut State, workers: usize) -> Option<QueuedJob> {
    if state.shutting_down || state.running.len() >= workers {
        return None;
    }
    let next = state.queue.pop_front()?;
    state.running.insert(next.id, next.cancel.clone());
    Some(next)
}

/// Frees the job's worker slot and starts the next queued job, if any.
fn finish_job(shared: &Arc<Shared>, id: Uuid) {
    let next = {
        let mut state = shared.lock();
        state.running.remove(&id);
        take_next(&mut state, shared.workers)
    };
    if let Some(n) = next {
        spawn_job(shared.clone(), n);
    }
}

/// Observes a running job: writes progress now and then, stops on cancel.
struct JobObserver<'a> {
    store: &'a dyn JobStore,
    id: Uuid,
    cancel: &'a AtomicBool,
    last_write: Option<(Instant, usize)>,
    latest: Option<IdentifyProgress>,
}

fn wire_progress(p: &IdentifyProgress) -> JobProgress {
    JobProgress {
        restart: p.restart as u32,
        iteration: p.iteration as u32,
        best_objective_deg: p.best_objective_deg,
    }
}

impl JobObserver<'_> {
    fn observe(&mut self, p: &IdentifyProgress) -> ControlFlow<()> {
        self.latest = Some(*p);
        if self.cancel.load(Ordering::Relaxed) {
            return ControlFlow::Break(());
        }
        let now = Instant::now();
        let due = self
            .last_write
            .is_none_or(|(at, restart)| restart != p.restart || now.duration_since(at) >= PROGRESS_INTERVAL);
        if due {
            self.last_write = Some((now, p.restart));
            let progress = wire_progress(p);
            let r = self.store.update(self.id, &mut |j| {
                if j.status == JobStatus::Running {
                    j.progress = Some(progress);
                }
            });
            if let Err(e) = r {
                log_store_error(self.id, "record progress", &e);
            }
        }
        ControlFlow::Continue(())
    }
}

fn run_job(shared: &Shared, job: QueuedJob) {
    let store = &*shared.store;
    let id = job.id;
    let mut started = false;
    let r = store.update(id, &mut |j| {
        if j.status == JobStatus::Queued {
            j.status = JobStatus::Running;
            j.started_at = Some(Utc::now());
            started = true;
        }
    });
    if let Err(e) = r {
        log_store_error(id, "start a job", &e);
        return;
    }
    if !started || job.cancel.load(Ordering::Relaxed) {
        return;
    }
    tracing::info!(job_id = %id, samples = job.measurements.len(), "job started");
    let clock = Instant::now();
    let mut observer = JobObserver {
        store,
        id,
        cancel: &job.cancel,
        last_write: None,
        latest: None,
    };
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        identify(&job.measurements, &job.config, &mut |p: &IdentifyProgress| {
            observer.observe(p)
        })
    }));
    let elapsed_ms = clock.elapsed().as_millis() as u64;
    let progress = observer.latest.as_ref().map(wire_progress);
    let (status, result, error) = match &outcome {
        Ok(Ok(ident)) if ident.termination == Termination::Cancelled => (JobStatus::Cancelled, None, None),
        Ok(Ok(ident)) => (JobStatus::Succeeded, Some(job_result(ident, elapsed_ms)), None),
        Ok(Err(e)) => (JobStatus::Failed, None, Some(job_error(e))),
        Err(_) => {
            tracing::error!(job_id = %id, "identification panicked");
            (JobStatus::Failed, None, Some(internal_error()))
        }
    };
    // Before the store says finished, so that a client that saw it finds the sample.
    super::telemetry::record_job_duration(status, clock.elapsed());
    let mut result = result;
    let mut error = error;
    // A run stopped while the store still says `running` was not cancelled
    // by a DELETE (which writes `cancelled` first): the service is stopping.
    let interrupted = status == JobStatus::Cancelled && shared.lock().shutting_down;
    let durable = store.is_durable();
    let r = store.update(id, &mut |j| {
        // Cancelled meanwhile (DELETE or shutdown): that status is final.
        if j.status != JobStatus::Running {
            return;
        }
        if interrupted && durable {
            // Back to the queue on disk; the next start runs it from the
            // beginning, with the same seed.
            j.status = JobStatus::Queued;
            j.started_at = None;
            j.progress = None;
            return;
        }
        if interrupted {
            error = Some(shutdown_error());
        }
        j.status = status;
        j.finished_at = Some(Utc::now());
        j.progress = progress.or(j.progress);
        j.result = result.take();
        j.error = error.take();
    });
    if let Err(e) = r {
        log_store_error(id, "record a result", &e);
    }
    tracing::info!(job_id = %id, status = status.as_str(), elapsed_ms, "job finished");
}
