//! The job model: what a job is, independent of how the API shows it and of
//! how a store keeps it. The HTTP layer converts its wire types into these
//! at the edge; each store converts these into its own versioned records.

use std::fmt;
use std::str::FromStr;

use bpu_ssp_core::identify::{Identification, IdentifyConfig, Measurements};
use chrono::{DateTime, Utc};
use uuid::Uuid;

use super::callback::{Attempt, AttemptOutcome, Callback, DeliveryState};

/// A job's id.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct JobId(pub Uuid);

impl JobId {
    /// A fresh random id.
    pub fn new() -> Self {
        JobId(Uuid::new_v4())
    }
}

impl Default for JobId {
    fn default() -> Self {
        Self::new()
    }
}

impl fmt::Display for JobId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.0.fmt(f)
    }
}

impl FromStr for JobId {
    type Err = uuid::Error;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Uuid::parse_str(s).map(JobId)
    }
}

/// Where a job is in its life. `Queued` and `Running` can be cancelled; the
/// other three are final.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum JobStatus {
    /// Waiting for a worker.
    Queued,
    /// Being identified.
    Running,
    /// Finished with a result.
    Succeeded,
    /// Finished with an error.
    Failed,
    /// Cancelled before it finished.
    Cancelled,
}

impl JobStatus {
    /// Every status, in lifecycle order.
    pub const ALL: [JobStatus; 5] = [
        JobStatus::Queued,
        JobStatus::Running,
        JobStatus::Succeeded,
        JobStatus::Failed,
        JobStatus::Cancelled,
    ];

    /// Whether the status is final.
    pub fn is_finished(self) -> bool {
        matches!(
            self,
            JobStatus::Succeeded | JobStatus::Failed | JobStatus::Cancelled
        )
    }

    /// The name used in the API, the stores and the metrics.
    pub fn as_str(self) -> &'static str {
        match self {
            JobStatus::Queued => "queued",
            JobStatus::Running => "running",
            JobStatus::Succeeded => "succeeded",
            JobStatus::Failed => "failed",
            JobStatus::Cancelled => "cancelled",
        }
    }

    /// Parses [`JobStatus::as_str`].
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|v| v.as_str() == s)
    }

    /// Its position in [`JobStatus::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }
}

/// Why a job failed, or was cancelled by a shutdown.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum JobErrorCode {
    /// The dead centres could not be located in the data.
    StrokeDetectionFailed,
    /// The paper preset's optimiser ended at a crank radius of about zero,
    /// so eq 15 has no scale.
    DegenerateScale,
    /// The settings cannot be used on this record.
    InvalidSettings,
    /// A stored job could not be rebuilt after a restart (its record is of
    /// a form this version no longer accepts).
    NotRecoverable,
    /// The service shut down before the job finished (in-memory store only;
    /// a durable store keeps such jobs queued).
    Shutdown,
    /// A bug; the log says more.
    Internal,
}

impl JobErrorCode {
    /// Every code.
    pub const ALL: [JobErrorCode; 6] = [
        JobErrorCode::StrokeDetectionFailed,
        JobErrorCode::DegenerateScale,
        JobErrorCode::InvalidSettings,
        JobErrorCode::NotRecoverable,
        JobErrorCode::Shutdown,
        JobErrorCode::Internal,
    ];

    /// The name used in the API and the stores.
    pub fn as_str(self) -> &'static str {
        match self {
            JobErrorCode::StrokeDetectionFailed => "stroke_detection_failed",
            JobErrorCode::DegenerateScale => "degenerate_scale",
            JobErrorCode::InvalidSettings => "invalid_settings",
            JobErrorCode::NotRecoverable => "not_recoverable",
            JobErrorCode::Shutdown => "shutdown",
            JobErrorCode::Internal => "internal",
        }
    }

    /// Parses [`JobErrorCode::as_str`].
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|v| v.as_str() == s)
    }

    /// What the code means, for the docs.
    pub fn meaning(self) -> &'static str {
        match self {
            JobErrorCode::StrokeDetectionFailed => {
                "the dead centres could not be located in the data; give cycle.stroke"
            }
            JobErrorCode::DegenerateScale => {
                "the paper preset ended at a crank radius of about zero, so eq 15 has no scale"
            }
            JobErrorCode::InvalidSettings => "the options cannot be used on this record",
            JobErrorCode::NotRecoverable => "a stored job could not be rebuilt after a restart",
            JobErrorCode::Shutdown => "the service shut down before the job finished (in-memory store only)",
            JobErrorCode::Internal => "a bug; the log says more",
        }
    }
}

/// A job's error.
#[derive(Debug, Clone, PartialEq)]
pub struct JobFailure {
    /// Stable code.
    pub code: JobErrorCode,
    /// What happened, in words.
    pub message: String,
}

impl JobFailure {
    /// A failure with `code` and `message`.
    pub fn new(code: JobErrorCode, message: impl Into<String>) -> Self {
        JobFailure {
            code,
            message: message.into(),
        }
    }
}

/// The latest iteration a running job reported.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Run of the global stage over the whole job (restarts and rotations),
    /// from 0.
    pub run: u32,
    /// Iteration within the run, from 1.
    pub iteration: u32,
    /// Best objective so far in this run (deg), by [`best_objective`].
    pub best_objective_deg: Option<f64>,
}

/// A best objective (deg) as jobs keep and report it: `None` while no
/// linkage the swarm has tried assembles (the solver counts those as an
/// infinite cost, which JSON has no number for).
pub fn best_objective(cost: f64) -> Option<f64> {
    cost.is_finite().then_some(cost)
}

/// The outcome of a succeeded job.
#[derive(Debug, Clone, PartialEq)]
pub struct JobResult {
    /// What the identification found.
    pub identification: Identification,
    /// Wall time of the identification (ms).
    pub elapsed_ms: u64,
}

/// A digest of the request as the client sent it (its canonical form), so
/// that an idempotent retry can be told from a different request.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Fingerprint(pub [u8; 32]);

/// One identification job, without its measurements (which only a worker
/// needs; see [`JobInput`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Job {
    /// The job's id.
    pub id: JobId,
    /// The caller's name for the well.
    pub well_id: Option<String>,
    /// Where the job is.
    pub status: JobStatus,
    /// When it was accepted.
    pub created_at: DateTime<Utc>,
    /// When a worker (last) started it.
    pub started_at: Option<DateTime<Utc>>,
    /// When it succeeded, failed or was cancelled.
    pub finished_at: Option<DateTime<Utc>>,
    /// The effective settings, seed included: what the job runs with.
    pub config: IdentifyConfig,
    /// The latest progress of a started job.
    pub progress: Option<Progress>,
    /// The result of a succeeded job.
    pub result: Option<Box<JobResult>>,
    /// The error of a failed job (or of one a shutdown cancelled).
    pub error: Option<JobFailure>,
    /// The request's fingerprint, for idempotent retries.
    pub fingerprint: Fingerprint,
    /// Where the job's view is POSTed once it has ended, and how that
    /// delivery stands; none without a `callback_url`.
    pub callback: Option<Callback>,
    /// Settings a store kept that this version no longer accepts; `config`
    /// then holds the preset's defaults, which the job never runs with.
    pub unusable_settings: Option<UnusableSettings>,
}

/// A stored job's settings that no longer validate: shown as they were
/// stored, and failed with `invalid_settings` should the job have to run.
#[derive(Debug, Clone, PartialEq)]
pub struct UnusableSettings {
    /// The options as stored, by name, as the API writes them.
    pub stored: Vec<(String, serde_json::Value)>,
    /// The rule they break.
    pub reason: String,
}

impl Job {
    /// A job just accepted.
    pub fn queued(well_id: Option<String>, config: IdentifyConfig, fingerprint: Fingerprint) -> Self {
        Job {
            id: JobId::new(),
            well_id,
            status: JobStatus::Queued,
            created_at: Utc::now(),
            started_at: None,
            finished_at: None,
            config,
            progress: None,
            result: None,
            error: None,
            fingerprint,
            callback: None,
            unusable_settings: None,
        }
    }

    /// The job with a callback to `url`.
    pub fn with_callback(mut self, url: impl Into<String>) -> Self {
        self.callback = Some(Callback::new(url));
        self
    }

    /// The job ends at `now` with `status` (succeeded, failed or
    /// cancelled): its callback becomes due.
    fn end(&mut self, status: JobStatus, now: DateTime<Utc>) {
        debug_assert!(status.is_finished());
        self.status = status;
        self.finished_at = Some(now);
        if let Some(c) = self.callback.as_mut() {
            c.schedule(now);
        }
    }

    /// Cancels the job at `now` (the caller has checked that it had not
    /// finished).
    pub fn cancel(&mut self, now: DateTime<Utc>) {
        self.end(JobStatus::Cancelled, now);
    }

    /// `owner` takes the job's due callback at `now` for `lease`
    /// ([`Callback::claim`]); none if it has none due.
    pub fn claim_callback(
        &mut self,
        owner: &str,
        now: DateTime<Utc>,
        lease: std::time::Duration,
    ) -> Option<Attempt> {
        self.callback.as_mut()?.claim(owner, now, lease)
    }

    /// Records how an attempt on the job's callback went
    /// ([`AttemptOutcome::apply`]); returns the delivery's state then, or
    /// none if the attempt's lease was no longer held.
    pub fn record_attempt(&mut self, outcome: &AttemptOutcome, now: DateTime<Utc>) -> Option<DeliveryState> {
        let c = self.callback.as_mut()?;
        outcome.apply(c, now).then_some(c.state)
    }
}

/// What a worker needs besides the job: the measurements.
#[derive(Debug, Clone, PartialEq)]
pub struct JobInput {
    /// The record to identify.
    pub measurements: Measurements,
}

/// A job to accept, with its input and the client's idempotency key.
#[derive(Debug, Clone, PartialEq)]
pub struct NewJob {
    /// The job, `queued`.
    pub job: Job,
    /// Its measurements.
    pub input: JobInput,
    /// The client's `Idempotency-Key`, if it sent one.
    pub idempotency_key: Option<String>,
}

/// How a job ended, as a worker reports it.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// With a result.
    Succeeded(Box<JobResult>),
    /// With an error.
    Failed(JobFailure),
    /// Stopped: by a shutdown of an in-memory service (a durable one puts
    /// the job back in the queue instead).
    Cancelled(JobFailure),
}

impl Outcome {
    /// The status the outcome gives the job.
    pub fn status(&self) -> JobStatus {
        match self {
            Outcome::Succeeded(_) => JobStatus::Succeeded,
            Outcome::Failed(_) => JobStatus::Failed,
            Outcome::Cancelled(_) => JobStatus::Cancelled,
        }
    }

    /// Applies the outcome to `job` at `now`.
    pub fn apply(self, job: &mut Job, now: DateTime<Utc>) {
        job.end(self.status(), now);
        match self {
            Outcome::Succeeded(r) => job.result = Some(r),
            Outcome::Failed(e) | Outcome::Cancelled(e) => job.error = Some(e),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_for_every_status_and_error_code() {
        for s in JobStatus::ALL {
            assert_eq!(JobStatus::parse(s.as_str()), Some(s));
            assert_eq!(JobStatus::ALL[s.index()], s);
        }
        for c in JobErrorCode::ALL {
            assert_eq!(JobErrorCode::parse(c.as_str()), Some(c));
            assert!(!c.meaning().is_empty());
        }
        assert_eq!(JobStatus::parse("done"), None);
    }

    #[test]
    fn an_outcome_finishes_the_job_with_its_status() {
        let mut job = Job::queued(None, IdentifyConfig::default(), Fingerprint([0; 32]));
        Outcome::Failed(JobFailure::new(JobErrorCode::Internal, "x")).apply(&mut job, Utc::now());
        assert_eq!(job.status, JobStatus::Failed);
        assert!(job.finished_at.is_some());
        assert_eq!(job.error.unwrap().code, JobErrorCode::Internal);
    }

    #[test]
    fn a_job_that_ends_in_any_way_makes_its_callback_due() {
        use super::super::callback::DeliveryState;
        let queued = || {
            Job::queued(None, IdentifyConfig::default(), Fingerprint([0; 32]))
                .with_callback("https://example.com/hook")
        };
        let now = Utc::now();
        let mut failed = queued();
        assert_eq!(
            failed.callback.as_ref().unwrap().due_at(),
            None,
            "not while queued"
        );
        Outcome::Failed(JobFailure::new(JobErrorCode::Internal, "x")).apply(&mut failed, now);
        let mut cancelled = queued();
        cancelled.cancel(now);
        assert_eq!(cancelled.status, JobStatus::Cancelled);
        assert_eq!(cancelled.finished_at, Some(now));
        for job in [failed, cancelled] {
            let c = job.callback.unwrap();
            assert_eq!((c.state, c.due_at()), (DeliveryState::Pending, Some(now)));
        }
    }
}
