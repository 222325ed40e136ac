//! The job model: what a job is, independent of how the API shows it and of
//! how a store keeps it. The HTTP layer converts its wire types into these
//! at the edge; each store converts these into its own versioned records.

use std::fmt;
use std::str::FromStr;

use std::borrow::Cow;

use bpu_ssp_core::changes::Change;
use bpu_ssp_core::crank_angle::CrankAngleError;
use bpu_ssp_core::crank_reading::{self, CrankChannels, Found, Method};
use bpu_ssp_core::drive::InductionMotor;
use bpu_ssp_core::identify::uncertainty::Uncertainty;
use bpu_ssp_core::identify::{Identification, IdentifyConfig, Measurements};
use bpu_ssp_core::torque::{ImpliedDrive, NotAnalysable, RecordAnalysis, RecordTorque, TorqueAnalysis};
use bpu_ssp_core::unit_library::UnitMatch;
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

impl fmt::Display for JobStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Why a job's state cannot change as asked. The stores turn a refusal
/// into their answer (a lost lease, an outcome not recorded, a cancel of a
/// finished job); it is never an error of the store.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Refusal {
    /// The job has finished, with this status.
    #[error("the job has finished ({0})")]
    Finished(JobStatus),
    /// The job is not running (it is queued).
    #[error("the job is {0}, not running")]
    NotRunning(JobStatus),
    /// The job runs under another owner's lease (or, to a claim, under a
    /// lease that has not lapsed).
    #[error("another worker holds the job's lease")]
    HeldByAnother,
}

/// A cancel refused: the job had finished, with this status.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the job has finished ({0})")]
pub struct AlreadyFinished(pub JobStatus);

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
    /// The crank angle of a record without one could not be found from
    /// its channels.
    CrankAngleNotFound,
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
    pub const ALL: [JobErrorCode; 7] = [
        JobErrorCode::StrokeDetectionFailed,
        JobErrorCode::DegenerateScale,
        JobErrorCode::InvalidSettings,
        JobErrorCode::CrankAngleNotFound,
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
            JobErrorCode::CrankAngleNotFound => "crank_angle_not_found",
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
            JobErrorCode::CrankAngleNotFound => {
                "the crank angle of a cycle without crank_angle_deg could not be found from its channels"
            }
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
    /// Wall time of the identification and the torque analysis (ms).
    pub elapsed_ms: u64,
    /// The gearbox torque, for a record with a load channel.
    pub torque: Option<JobTorque>,
    /// How the crank angle was found, for a record without one (none:
    /// measured).
    pub crank_angle: Option<Found>,
    /// The units of the unit library nearest the identified one; absent
    /// when the identification has no standard errors to judge by, and
    /// from the results kept by builds before the library.
    pub unit_match: Option<UnitMatch>,
    /// What changed on the well since its last comparable job (docs/api.md,
    /// "Changes"): empty when it was compared and nothing changed; none
    /// when the job has no well, no earlier comparable job, or was kept by
    /// a build before the comparison.
    pub changes: Option<Vec<WellChange>>,
}

impl JobResult {
    /// Whether the record determines the lengths' standard errors: not for
    /// a crank angle taken at constant speed
    /// ([`crank_reading::LENGTHS_NOT_DETERMINED`]). Read from the stored
    /// method, so results kept before the rule answer the same.
    pub fn lengths_determined(&self) -> bool {
        self.crank_angle
            .as_ref()
            .is_none_or(|f| f.method.determines_length_intervals())
    }

    /// The identification's uncertainty where the lengths are determined
    /// ([`JobResult::lengths_determined`]); what every view of the lengths'
    /// standard errors reads.
    pub fn length_uncertainty(&self) -> Option<Uncertainty> {
        self.identification
            .uncertainty
            .filter(|_| self.lengths_determined())
    }
}

/// A change of a well, with the job it was found against.
#[derive(Debug, Clone, PartialEq)]
pub struct WellChange {
    /// The earlier job compared with: the last comparable one, or the
    /// well's first for the loading.
    pub compared_with: JobId,
    /// What changed.
    pub change: Change,
}

/// The torque analysis of a job's record.
#[derive(Debug, Clone, PartialEq)]
pub enum JobTorque {
    /// Analysed on the identified unit (whose SU is the analysis's). The
    /// per-sample rows (`samples`, and the envelope's) are not kept: a
    /// job shown whole computes them again from its record, so that the
    /// job's record and its list pages stay small (once per instance: the
    /// HTTP layer keeps them in memory, `http::torque_rows`).
    Analysed(Box<TorqueAnalysis>),
    /// The record has a load channel, but the torque could not be
    /// computed: why (also in the verdict's reasons).
    Unavailable(String),
}

impl JobTorque {
    /// The outcome of [`analyse_record`](bpu_ssp_core::torque::analyse_record)
    /// as a job keeps it.
    pub fn of(outcome: Result<RecordAnalysis, NotAnalysable>) -> Self {
        match outcome {
            Ok(r) => {
                let mut a = r.analysis;
                a.samples = Vec::new();
                if let Some(e) = a.envelope.as_mut() {
                    e.samples = Vec::new();
                }
                JobTorque::Analysed(Box::new(a))
            }
            Err(why) => JobTorque::Unavailable(why.to_string()),
        }
    }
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
    /// The tenant that submitted it; none for the default tenant (and for
    /// the jobs of builds before tenants).
    pub owner: Option<String>,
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
            owner: None,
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

    /// Whether `owner` holds the job's lease, given who the store says
    /// holds it (`holder`): the job must be running under that owner.
    pub fn check_held(&self, holder: Option<&str>, owner: &str) -> Result<(), Refusal> {
        match self.status {
            JobStatus::Running if holder == Some(owner) => Ok(()),
            JobStatus::Running => Err(Refusal::HeldByAnother),
            s if s.is_finished() => Err(Refusal::Finished(s)),
            s => Err(Refusal::NotRunning(s)),
        }
    }

    /// The job claimed by a worker at `now`: a queued job, or a running one
    /// whose lease `lapsed` (its worker stopped renewing it), starts again
    /// from the beginning, with no progress.
    pub fn claimed(&self, now: DateTime<Utc>, lapsed: bool) -> Result<Job, Refusal> {
        match self.status {
            JobStatus::Queued => {}
            JobStatus::Running if lapsed => {}
            JobStatus::Running => return Err(Refusal::HeldByAnother),
            s => return Err(Refusal::Finished(s)),
        }
        Ok(Job {
            status: JobStatus::Running,
            started_at: Some(now),
            progress: None,
            ..self.clone()
        })
    }

    /// The job after a heartbeat of `owner` (its lease renewed), with
    /// `progress` if some. Progress never goes back: the lease keeper and
    /// the worker's last write may cross, and the later iteration wins.
    pub fn heartbeat(
        &self,
        holder: Option<&str>,
        owner: &str,
        progress: Option<Progress>,
    ) -> Result<Job, Refusal> {
        self.check_held(holder, owner)?;
        let progress = match (progress, self.progress) {
            (Some(new), Some(old)) if (new.run, new.iteration) < (old.run, old.iteration) => Some(old),
            (new, old) => new.or(old),
        };
        Ok(Job {
            progress,
            ..self.clone()
        })
    }

    /// The job ended by `outcome` at `now`, if `owner` still holds it (a job
    /// cancelled meanwhile keeps its final status).
    pub fn finished(
        &self,
        holder: Option<&str>,
        owner: &str,
        outcome: Outcome,
        now: DateTime<Utc>,
    ) -> Result<Job, Refusal> {
        self.check_held(holder, owner)?;
        let mut job = self.clone();
        outcome.apply(&mut job, now);
        Ok(job)
    }

    /// The job back in the queue as if never started, given up by `owner`
    /// (a graceful shutdown of a durable store).
    pub fn released(&self, holder: Option<&str>, owner: &str) -> Result<Job, Refusal> {
        self.check_held(holder, owner)?;
        Ok(self.unstarted())
    }

    /// The job back in the queue after the process that ran it stopped
    /// (whoever held it: this is for the only process using the store).
    pub fn requeued(&self) -> Result<Job, Refusal> {
        match self.status {
            JobStatus::Running => Ok(self.unstarted()),
            s if s.is_finished() => Err(Refusal::Finished(s)),
            s => Err(Refusal::NotRunning(s)),
        }
    }

    /// The job cancelled at `now`; refused once it has finished.
    pub fn cancelled(&self, now: DateTime<Utc>) -> Result<Job, AlreadyFinished> {
        if self.status.is_finished() {
            return Err(AlreadyFinished(self.status));
        }
        let mut job = self.clone();
        job.end(JobStatus::Cancelled, now);
        Ok(job)
    }

    fn unstarted(&self) -> Job {
        Job {
            status: JobStatus::Queued,
            started_at: None,
            progress: None,
            ..self.clone()
        }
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

/// What a worker needs besides the job: the measurements and, with a
/// load channel, what the torque analysis takes.
#[derive(Debug, Clone, PartialEq)]
pub struct JobInput {
    /// The record to identify.
    pub measurements: Measurements,
    /// Its load channels and the unit's data, if it has a load channel.
    pub torque: Option<RecordTorque>,
    /// What the crank angle is found from, for a record without one: then
    /// the measurements' crank angle is only a stand-in (one turn at
    /// constant speed over the record, which the record's checks need) that
    /// the crank-angle stage replaces before the identification.
    pub crank: Option<CrankInput>,
    /// What the request sent that only finds a crank angle (wire names,
    /// `cycle.motor_speed_rpm`, `drive_ratio`), beside a measured one,
    /// which is used as it is: the result's warnings name them.
    pub crank_unused: Vec<String>,
    /// The time stamps of a record with a measured crank angle and no load
    /// channel (a load's record keeps its own in `torque`, a found crank
    /// angle's in `crank`): the identification does not use them, the
    /// crank-speed plot does.
    pub time_s: Option<Vec<f64>>,
}

impl JobInput {
    /// The input of a record without a load channel.
    pub fn new(measurements: Measurements) -> Self {
        JobInput {
            measurements,
            torque: None,
            crank: None,
            crank_unused: Vec::new(),
            time_s: None,
        }
    }

    /// The record's time stamps, wherever it keeps them: with the channels
    /// its crank angle is found from, with its load, or on their own.
    pub fn time_s(&self) -> Option<&[f64]> {
        match (&self.crank, &self.torque) {
            (Some(c), _) => Some(&c.time_s),
            (None, Some(t)) => t.channels().time_s.as_deref(),
            (None, None) => self.time_s.as_deref(),
        }
    }

    /// The measurements as the job identified them: with the crank angle
    /// `found` built again (without searching) for a record that had none.
    pub fn measurements_as_run(
        &self,
        found: Option<&Found>,
    ) -> Result<Cow<'_, Measurements>, CrankAngleError> {
        match found.and_then(|f| self.with_crank_channels(|ch| crank_reading::reading(ch, f, None))) {
            Some(reading) => Ok(Cow::Owned(self.measurements.clone().with_crank_angle(reading?)?)),
            None => Ok(Cow::Borrowed(&self.measurements)),
        }
    }

    /// The counterbalance's offset the `load` method takes (deg, API Spec
    /// 11E's): the unit data's, else 0 for a unit whose designation is a
    /// conventional crank-balanced one (type C carries its weights in line
    /// with the crank pin; a phased crank is a Reverse Mark or a Mark II,
    /// [`bpu_ssp_core::model::UnitType`]), else none (estimated). The
    /// declared offset pins the Table 1 unit's lengths where the estimated
    /// one leaves them 2 % to 3 % wide (docs/crank-angle.md).
    pub fn load_counterbalance_offset_deg(&self) -> Option<f64> {
        let data = self.torque.as_ref().map(|t| t.data())?;
        data.counterbalance.map(|c| c.offset_deg()).or_else(|| {
            data.designation
                .filter(|d| d.unit_type() == bpu_ssp_core::model::UnitType::Conventional)
                .map(|_| 0.0)
        })
    }

    /// What the crank angle `found` for this record implies about its
    /// drive, which its torque analysis takes ([`Found::implied_drive`], at
    /// the offset the `load` method took); nothing for a measured one.
    pub fn implied_drive(&self, found: Option<&Found>) -> ImpliedDrive {
        found
            .map(|f| f.implied_drive(self.load_counterbalance_offset_deg()))
            .unwrap_or_default()
    }

    /// Whether the `load` method's offset is the designation's 0 rather
    /// than a declared one ([`JobInput::load_counterbalance_offset_deg`]).
    pub fn load_offset_from_designation(&self) -> bool {
        self.torque
            .as_ref()
            .is_some_and(|t| t.data().counterbalance.is_none())
            && self.load_counterbalance_offset_deg().is_some()
    }

    /// Runs `f` on the core's view of the channels a crank angle is found
    /// from ([`CrankInput::with_channels`]), with the record's beam angle,
    /// displacement, crank radius, load and the unit data's counterbalance
    /// offset and SU; none for a record with a
    /// measured crank angle.
    pub fn with_crank_channels<R>(&self, f: impl FnOnce(&CrankChannels) -> R) -> Option<R> {
        let crank = self.crank.as_ref()?;
        let m = &self.measurements;
        let load = self
            .torque
            .as_ref()
            .map(|t| t.channels().polished_rod_load_n.as_slice());
        let data = self.torque.as_ref().map(|t| t.data());
        Some(crank.with_channels(m.beam_angle_deg(), |c| {
            f(&CrankChannels {
                polished_rod_load_n: load,
                counterbalance_offset_deg: self.load_counterbalance_offset_deg(),
                structural_unbalance_n: data.and_then(|d| d.structural_unbalance_n).unwrap_or(0.0),
                displacement_m: m.displacement_m(),
                crank_radius_m: m.crank_radius_m(),
                ..*c
            })
        }))
    }
}

/// The degrees the stand-in crank angle of a record without one turns
/// through over the record ([`CrankInput::stand_in_crank_angle`]): short
/// of a whole turn, so that its first and last samples stay apart.
pub const STAND_IN_TURN_DEG: f64 = 359.0;

/// The channels and the drive's data a record without a crank angle has,
/// checked at submission: the stage before the identification finds its
/// crank angle from them ([`crank_reading::find`]).
#[derive(Debug, Clone, PartialEq)]
pub struct CrankInput {
    /// Time per sample (s), increasing.
    pub time_s: Vec<f64>,
    /// The motor's speed per sample (rpm).
    pub motor_speed_rpm: Option<Vec<f64>>,
    /// The motor's input power per sample (W).
    pub motor_power_w: Option<Vec<f64>>,
    /// The crank switch's firings (s from the first time stamp).
    pub crank_switch_times_s: Option<Vec<f64>>,
    /// The motor's nameplate.
    pub motor: Option<InductionMotor>,
    /// Motor turns per crank turn, if given.
    pub drive_ratio: Option<f64>,
}

impl CrankInput {
    /// The method the crank angle will be found by, with the load or not
    /// ([`Method::allowed`]).
    pub fn method(&self, load: bool) -> Method {
        Method::allowed(
            self.motor_speed_rpm.is_some(),
            self.motor_power_w.is_some() && self.motor.is_some(),
            load,
        )
    }

    /// The stand-in crank angle of the record's checks (see
    /// [`JobInput::crank`]): one turn at constant speed over the time
    /// stamps.
    pub fn stand_in_crank_angle(&self) -> Vec<f64> {
        let t = &self.time_s;
        let (Some(first), Some(last)) = (t.first(), t.last()) else {
            return Vec::new();
        };
        let span = (last - first).max(f64::MIN_POSITIVE);
        t.iter().map(|v| STAND_IN_TURN_DEG * (v - first) / span).collect()
    }

    /// Runs `f` on the core's view of the channels with `beam_angle_deg`,
    /// the switch's firings on the time stamps' clock.
    pub fn with_channels<R>(&self, beam_angle_deg: &[f64], f: impl FnOnce(&CrankChannels) -> R) -> R {
        let first = self.time_s.first().copied().unwrap_or(0.0);
        let switch: Option<Vec<f64>> = self
            .crank_switch_times_s
            .as_ref()
            .map(|s| s.iter().map(|t| first + t).collect());
        f(&CrankChannels {
            beam_angle_deg,
            time_s: &self.time_s,
            motor_speed_rpm: self.motor_speed_rpm.as_deref(),
            motor_power_w: self.motor_power_w.as_deref(),
            switch_times_s: switch.as_deref(),
            motor: self.motor,
            drive_ratio: self.drive_ratio,
            ..CrankChannels::default()
        })
    }
}

/// A job to accept, with its input and the client's idempotency key.
#[derive(Debug, Clone, PartialEq)]
pub struct NewJob {
    /// The job, `queued`.
    pub job: Job,
    /// Its measurements.
    pub input: JobInput,
    /// The client's `Idempotency-Key`, if it sent one, scoped to the job's
    /// owner (see `crate::http::auth::scoped_idempotency_key`).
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

    fn progress(run: u32, iteration: u32) -> Option<Progress> {
        Some(Progress {
            run,
            iteration,
            best_objective_deg: None,
        })
    }

    #[test]
    fn a_queued_job_is_claimed_then_held_only_by_its_owner() {
        let now = Utc::now();
        let queued = Job::queued(None, IdentifyConfig::default(), Fingerprint([0; 32]));
        let running = queued.claimed(now, false).unwrap();
        assert_eq!(
            (running.status, running.started_at),
            (JobStatus::Running, Some(now))
        );
        assert_eq!(running.claimed(now, false), Err(Refusal::HeldByAnother));
        let beat = running.heartbeat(Some("a"), "a", progress(0, 3)).unwrap();
        assert_eq!(beat.progress, progress(0, 3));
        assert_eq!(
            running.heartbeat(Some("b"), "a", None),
            Err(Refusal::HeldByAnother)
        );
        assert_eq!(
            queued.heartbeat(None, "a", None),
            Err(Refusal::NotRunning(JobStatus::Queued))
        );
        let retaken = beat.claimed(now, true).unwrap();
        assert_eq!(
            retaken.progress, None,
            "a lapsed job starts again from the beginning"
        );
    }

    #[test]
    fn progress_never_goes_back() {
        let running = Job::queued(None, IdentifyConfig::default(), Fingerprint([0; 32]))
            .claimed(Utc::now(), false)
            .unwrap();
        let later = running.heartbeat(Some("a"), "a", progress(1, 2)).unwrap();
        let crossed = later.heartbeat(Some("a"), "a", progress(0, 90)).unwrap();
        assert_eq!(crossed.progress, progress(1, 2));
        assert_eq!(
            later.heartbeat(Some("a"), "a", None).unwrap().progress,
            progress(1, 2)
        );
    }

    #[test]
    fn only_the_owner_finishes_or_releases_a_job_and_a_finished_job_cannot_be_cancelled() {
        let now = Utc::now();
        let running = Job::queued(None, IdentifyConfig::default(), Fingerprint([0; 32]))
            .claimed(now, false)
            .unwrap()
            .heartbeat(Some("a"), "a", progress(0, 5))
            .unwrap();
        let outcome = || Outcome::Failed(JobFailure::new(JobErrorCode::Internal, "x"));
        assert_eq!(
            running.finished(Some("b"), "a", outcome(), now),
            Err(Refusal::HeldByAnother)
        );
        let failed = running.finished(Some("a"), "a", outcome(), now).unwrap();
        assert_eq!(failed.status, JobStatus::Failed);
        assert_eq!(
            failed.finished(Some("a"), "a", outcome(), now),
            Err(Refusal::Finished(JobStatus::Failed))
        );
        assert_eq!(failed.cancelled(now), Err(AlreadyFinished(JobStatus::Failed)));
        assert_eq!(failed.requeued(), Err(Refusal::Finished(JobStatus::Failed)));
        for back in [
            running.released(Some("a"), "a").unwrap(),
            running.requeued().unwrap(),
        ] {
            assert_eq!(
                (back.status, back.started_at, back.progress),
                (JobStatus::Queued, None, None)
            );
        }
        assert_eq!(running.released(Some("b"), "a"), Err(Refusal::HeldByAnother));
        assert_eq!(running.cancelled(now).unwrap().status, JobStatus::Cancelled);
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
        let cancelled = queued().cancelled(now).unwrap();
        assert_eq!(cancelled.status, JobStatus::Cancelled);
        assert_eq!(cancelled.finished_at, Some(now));
        for job in [failed, cancelled] {
            let c = job.callback.unwrap();
            assert_eq!((c.state, c.due_at()), (DeliveryState::Pending, Some(now)));
        }
    }
}

/// What a job computes.
#[derive(Debug, Clone, PartialEq)]
pub struct Computed {
    /// The identification.
    pub identification: Identification,
    /// The gearbox torque, with a load channel.
    pub torque: Option<JobTorque>,
    /// How the crank angle was found, for a record without one.
    pub crank_angle: Option<Found>,
    /// The nearest units of the library.
    pub unit_match: Option<UnitMatch>,
    /// What changed on the well since its earlier jobs ([`super::changes::with_changes`]).
    pub changes: Option<Vec<WellChange>>,
}
