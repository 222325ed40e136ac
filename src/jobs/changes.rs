//! The changes of a job's well since its earlier jobs
//! ([`bpu_ssp_core::changes`]), found on the pool at the end of the job's
//! computation: the store is read after the numeric loop, through the
//! well's history index ([`JobStore::history_before`] and
//! [`JobStore::history`]), for the well's last comparable job and its first.
//!
//! An earlier job is comparable when it is of the same well and the same
//! tenant, succeeded, was submitted before this one, has its lengths
//! identified with their covariance and a verdict other than `poor` (as
//! this one must), and had its crank angle from the same
//! class of source: measured, or found from another channel (the motor's
//! speed or power, or time). A found crank angle starts at an arbitrary
//! reading in every record, so its frame cannot be compared with a
//! measured one's, and its lengths carry errors of another kind (the drive
//! ratio's, the speed model's).
//!
//! The last comparable job is the one that finished last, the first the one
//! that finished first (the history's order). Each is looked for among at
//! most [`WALK`] of the well's succeeded jobs, from its end and from its
//! start, so that what a job reads does not grow with its well's history:
//! a well whose last [`WALK`] jobs are none comparable is compared with
//! nothing, and one whose first [`WALK`] are none has its loading compared
//! with the last comparable job.

use std::panic::{catch_unwind, AssertUnwindSafe};

use bpu_ssp_core::changes::{compare, grade, ChangeKind, Snapshot};
use bpu_ssp_core::crank_reading::Found;
use chrono::{DateTime, Utc};

use super::model::{Computed, Job, JobId, JobResult, JobTorque, WellChange};
use super::store::{HistoryFilter, JobStore, StoreError};

/// How many of a well's succeeded jobs are read, at most, looking for its
/// last comparable job (newest first), and as many for its first (oldest
/// first).
pub const WALK: usize = 100;

/// Jobs a read of the walk asks for: the last comparable job is most often
/// the newest, so the first read is short.
const WALK_PAGE: usize = 10;

/// What of the job being computed the comparison needs.
#[derive(Debug, Clone)]
pub struct Subject {
    id: JobId,
    well_id: Option<String>,
    owner: Option<String>,
    created_at: DateTime<Utc>,
}

impl Subject {
    /// The job's id, well, tenant and submission time.
    pub fn of(job: &Job) -> Self {
        Subject {
            id: job.id,
            well_id: job.well_id.clone(),
            owner: job.owner.clone(),
            created_at: job.created_at,
        }
    }
}

fn torque(t: &Option<JobTorque>) -> Option<&bpu_ssp_core::torque::TorqueAnalysis> {
    match t {
        Some(JobTorque::Analysed(a)) => Some(a),
        _ => None,
    }
}

/// The counterbalance's moment and its standard error that the `load`
/// method implied, if the crank angle was found by it.
fn implied_moment(found: &Option<Found>) -> Option<(f64, f64)> {
    let m = found.as_ref()?.load.as_ref()?.drive.counterbalance_moment_n_m?;
    Some((m.value, m.std_error))
}

/// The drive ratio and its standard error the record measured, if its
/// crank angle was found from the motor's speed or power without a
/// declared ratio.
fn measured_drive_ratio(found: &Option<Found>) -> Option<(f64, f64)> {
    found.as_ref()?.drive_ratio?.measured()
}

fn snapshot(r: &JobResult) -> Snapshot<'_> {
    Snapshot {
        identification: &r.identification,
        torque: torque(&r.torque),
        crank_measured: r.crank_angle.is_none(),
        implied_moment_n_m: implied_moment(&r.crank_angle),
        drive_ratio: measured_drive_ratio(&r.crank_angle),
    }
}

/// `computed` with the changes of its well since its last comparable job
/// (and, for the loading, its first), the verdict made at least
/// questionable by a change of the lengths or the class. A job without a
/// well, or without an earlier comparable job, has none; so has one whose
/// store could not be read (logged: the result does not wait for it).
pub fn with_changes(mut computed: Computed, store: &dyn JobStore, subject: &Subject) -> Computed {
    let Some(well) = &subject.well_id else {
        return computed;
    };
    let current = Snapshot {
        identification: &computed.identification,
        torque: torque(&computed.torque),
        crank_measured: computed.crank_angle.is_none(),
        implied_moment_n_m: implied_moment(&computed.crank_angle),
        drive_ratio: measured_drive_ratio(&computed.crank_angle),
    };
    if !current.usable() {
        return computed;
    }
    let filter = HistoryFilter {
        well_id: well.clone(),
        owner: Some(subject.owner.clone()),
    };
    let earlier = |job: &Job| {
        job.id != subject.id
            && job.created_at < subject.created_at
            && job
                .result
                .as_ref()
                .is_some_and(|r| current.comparable_with(&snapshot(r)))
    };
    let found = catch_unwind(AssertUnwindSafe(|| -> Result<_, StoreError> {
        let Some(last) = walk_back(store, &filter, &earlier)? else {
            return Ok(None);
        };
        let first = walk_forward(store, &filter, &earlier)?;
        Ok(Some((last, first)))
    }));
    let found = match found {
        Ok(Ok(found)) => found,
        Ok(Err(e)) => {
            tracing::warn!(job_id = %subject.id, error = %e, "cannot read the well's earlier jobs; no changes");
            return computed;
        }
        Err(_) => {
            tracing::error!(job_id = %subject.id, "reading the well's earlier jobs panicked; no changes");
            return computed;
        }
    };
    let Some((last, first)) = found else {
        return computed;
    };
    let last_id = last.id;
    let Some(last) = last.result else {
        return computed;
    };
    // Not found among the first jobs walked: the loading is compared with
    // the last.
    let (first_id, first) = match first {
        Some(Job {
            id, result: Some(r), ..
        }) => (id, Some(r)),
        _ => (last_id, None),
    };
    let earlier = snapshot(&last);
    let first = first.as_deref().map(snapshot).unwrap_or(earlier);
    let changes = compare(&earlier, &current, Some(&first));
    let id = &mut computed.identification;
    // The verdict's reasons lead the warnings.
    let before = id.quality.reasons.len();
    let added = grade(&mut id.quality, &changes);
    let at = before.min(id.warnings.len());
    id.warnings.splice(at..at, added);
    computed.changes = Some(
        changes
            .into_iter()
            .map(|change| WellChange {
                compared_with: if change.kind == ChangeKind::Loading {
                    first_id
                } else {
                    last_id
                },
                change,
            })
            .collect(),
    );
    computed
}

/// The newest of the well's jobs (of `filter`) that is `earlier`, among
/// its newest [`WALK`].
fn walk_back(
    store: &dyn JobStore,
    filter: &HistoryFilter,
    earlier: &dyn Fn(&Job) -> bool,
) -> Result<Option<Job>, StoreError> {
    let mut before = None;
    let mut read = 0;
    while read < WALK {
        let ask = WALK_PAGE.min(WALK - read);
        let page = store.history_before(filter, before, ask)?;
        read += page.len();
        let end = page.len() < ask;
        before = page.last().map(|(key, _)| *key);
        if let Some((_, job)) = page.into_iter().find(|(_, j)| earlier(j)) {
            return Ok(Some(job));
        }
        if end {
            break;
        }
    }
    Ok(None)
}

/// The oldest of the well's jobs (of `filter`) that is `earlier`, among
/// its oldest [`WALK`].
fn walk_forward(
    store: &dyn JobStore,
    filter: &HistoryFilter,
    earlier: &dyn Fn(&Job) -> bool,
) -> Result<Option<Job>, StoreError> {
    let mut cursor: Option<String> = None;
    let mut read = 0;
    while read < WALK {
        let page = store.history(filter, cursor.as_deref(), WALK_PAGE.min(WALK - read))?;
        read += page.jobs.len();
        if let Some(job) = page.jobs.into_iter().find(|j| earlier(j)) {
            return Ok(Some(job));
        }
        match page.next_cursor {
            Some(c) => cursor = Some(c),
            None => break,
        }
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use std::time::Duration;

    use bpu_ssp_core::identify::{identify_quietly, IdentifyConfig};
    use bpu_ssp_core::model::{CrankFrame, Rotation};
    use bpu_ssp_core::synthetic::{Noise, Synthetic};

    use super::*;
    use crate::jobs::model::{Fingerprint, JobInput, NewJob, Outcome};
    use crate::storage::memory::MemoryStore;

    /// A noisy record of the Table 1 unit whose crank sensor reads `bdc`
    /// at BDC, identified.
    fn computed(bdc: f64, seed: u64) -> (JobInput, Computed) {
        let mut s = Synthetic::table1();
        s.samples = 767;
        s.turns = 1.5;
        s.noise = Noise::REALISTIC;
        s.frame = CrankFrame::new(bdc, Rotation::Clockwise);
        s.seed = seed;
        let m = s.generate().unwrap().measurements(false).unwrap();
        let identification = identify_quietly(&m, &IdentifyConfig::default().with_seed(seed)).unwrap();
        let c = Computed {
            identification,
            torque: None,
            crank_angle: None,
            unit_match: None,
            changes: None,
        };
        (JobInput::new(m), c)
    }

    /// A job of `well` and `owner`, queued now.
    fn queued(well: &str, owner: Option<&str>, seed: u64) -> Job {
        let mut job = Job::queued(
            Some(well.into()),
            IdentifyConfig::default(),
            Fingerprint([seed as u8; 32]),
        );
        job.owner = owner.map(str::to_string);
        job
    }

    /// Stores `job` and runs it to success with the record of `bdc`.
    fn succeed(store: &MemoryStore, job: Job, bdc: f64, seed: u64) -> JobId {
        let (input, c) = computed(bdc, seed);
        succeed_with(store, job, input, result(&c))
    }

    /// `c` as a job's result.
    fn result(c: &Computed) -> JobResult {
        JobResult {
            identification: c.identification.clone(),
            elapsed_ms: 1,
            torque: None,
            crank_angle: None,
            unit_match: None,
            changes: None,
        }
    }

    /// `c` as a job's result judged poor: never comparable.
    fn poor(c: &Computed) -> JobResult {
        let mut r = result(c);
        r.identification.quality.verdict = bpu_ssp_core::identify::quality::Verdict::Poor;
        r
    }

    /// Stores `job` with `input` and runs it to success with `result`.
    fn succeed_with(store: &MemoryStore, job: Job, input: JobInput, result: JobResult) -> JobId {
        let id = job.id;
        store
            .insert(
                NewJob {
                    job,
                    input,
                    idempotency_key: None,
                },
                100,
            )
            .unwrap();
        let claimed = store.claim("test", Duration::from_secs(30)).unwrap().unwrap();
        assert_eq!(claimed.job.id, id);
        assert!(store
            .finish(id, "test", Outcome::Succeeded(Box::new(result)))
            .unwrap());
        id
    }

    #[test]
    fn the_last_comparable_job_is_found_behind_newer_ones_that_are_not_and_the_first_ahead_of_older_ones() {
        let store = MemoryStore::new(1000);
        let (input, old) = computed(40.0, 1);
        succeed_with(&store, queued("W-1", None, 1), input.clone(), poor(&old));
        let first = succeed_with(&store, queued("W-1", None, 2), input.clone(), result(&old));
        let (input, moved) = computed(70.0, 2);
        let last = succeed_with(&store, queued("W-1", None, 3), input.clone(), result(&moved));
        // More than one read of the walk's.
        for i in 0..WALK_PAGE + 5 {
            succeed_with(
                &store,
                queued("W-1", None, 4 + i as u64),
                input.clone(),
                poor(&moved),
            );
        }
        let subject = Subject::of(&queued("W-1", None, 99));
        let (_, c) = computed(40.0, 3);
        let changes = with_changes(c.clone(), &store, &subject)
            .changes
            .expect("compared");
        assert_eq!(changes.len(), 1, "{changes:?}");
        assert_eq!(changes[0].change.kind, ChangeKind::CrankFrame);
        assert_eq!(changes[0].compared_with, last);

        let current = snapshot_of(&c);
        let filter = HistoryFilter {
            well_id: "W-1".into(),
            owner: Some(None),
        };
        let earlier = |job: &Job| {
            job.created_at < subject.created_at
                && job
                    .result
                    .as_ref()
                    .is_some_and(|r| current.comparable_with(&snapshot(r)))
        };
        let found = walk_forward(&store, &filter, &earlier).unwrap().map(|j| j.id);
        assert_eq!(found, Some(first));
    }

    fn snapshot_of(c: &Computed) -> Snapshot<'_> {
        Snapshot {
            identification: &c.identification,
            torque: None,
            crank_measured: true,
            implied_moment_n_m: None,
            drive_ratio: None,
        }
    }

    #[test]
    fn a_well_whose_last_walk_of_jobs_are_none_comparable_is_compared_with_nothing() {
        let (input, old) = computed(70.0, 1);
        let (_, c) = computed(40.0, 2);
        for newer in [WALK - 1, WALK] {
            let store = MemoryStore::new(1000);
            let comparable = succeed_with(&store, queued("W-1", None, 1), input.clone(), result(&old));
            for i in 0..newer {
                succeed_with(
                    &store,
                    queued("W-1", None, 2 + i as u64),
                    input.clone(),
                    poor(&old),
                );
            }
            let subject = Subject::of(&queued("W-1", None, 0));
            let changes = with_changes(c.clone(), &store, &subject).changes;
            if newer < WALK {
                let changes = changes.expect("found among the last WALK");
                assert_eq!(changes[0].compared_with, comparable);
            } else {
                assert_eq!(changes, None, "past the walk's bound");
            }
        }
    }

    #[test]
    fn a_job_is_compared_with_its_wells_last_job_of_its_tenant_submitted_before_it() {
        let store = MemoryStore::new(100);
        succeed(&store, queued("W-1", Some("a"), 1), 40.0, 1);
        let last = succeed(&store, queued("W-1", Some("a"), 2), 40.0, 2);
        // Of another tenant and of another well: the sensor as it is now,
        // which would hide the change if they were compared with.
        succeed(&store, queued("W-1", Some("b"), 3), 70.0, 3);
        succeed(&store, queued("W-2", Some("a"), 4), 70.0, 4);
        let subject = Subject::of(&queued("W-1", Some("a"), 5));
        let (_, c) = computed(70.0, 5);
        let changes = with_changes(c, &store, &subject).changes.expect("compared");
        assert_eq!(changes.len(), 1, "{changes:?}");
        assert_eq!(changes[0].change.kind, ChangeKind::CrankFrame);
        assert_eq!(changes[0].compared_with, last);
    }

    #[test]
    fn jobs_submitted_after_it_or_without_a_well_are_compared_with_nothing() {
        let store = MemoryStore::new(100);
        let subject = Subject::of(&queued("W-1", None, 1));
        succeed(&store, queued("W-1", None, 2), 40.0, 2);
        let (_, c) = computed(70.0, 3);
        assert_eq!(with_changes(c, &store, &subject).changes, None);

        let mut no_well = queued("W-1", None, 4);
        no_well.well_id = None;
        let (_, c) = computed(70.0, 4);
        assert_eq!(with_changes(c, &store, &Subject::of(&no_well)).changes, None);
    }

    #[test]
    fn a_job_of_an_unchanged_well_has_an_empty_list_and_keeps_its_verdict() {
        let store = MemoryStore::new(100);
        succeed(&store, queued("W-1", None, 1), 40.0, 1);
        let subject = Subject::of(&queued("W-1", None, 2));
        let (_, c) = computed(40.0, 2);
        let verdict = c.identification.quality.verdict;
        let c = with_changes(c, &store, &subject);
        assert_eq!(c.changes, Some(Vec::new()));
        assert_eq!(c.identification.quality.verdict, verdict);
    }
}
