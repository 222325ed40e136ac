//! The job model to the wire `Job`.

use bpu_ssp_core::identify::uncertainty::interval_95;
use bpu_ssp_core::identify::{Settings, Verdict};
use bpu_ssp_core::model::api11e::inches;

use super::job_request::effective_options;
use crate::http::wire::{
    Api11eStdError, Api11eView, CallbackStateName, CallbackView, CrankFrameView, IdentifiedSsp,
    Job as WireJob, JobError, JobOptions, JobProgress, JobResult as WireResult, JobStatusName, NoiseView,
    QualityName, Source, SspIntervals, SspNotDeterminedView, UnitCandidateView, UnitMatchView,
};
use crate::http::wire::{ChangeCrankRadiusView, ChangeKindName, ChangeView, MovedView};
use crate::http::wire::{
    CrankAngleSourceName, CrankAngleView, DriveRatioSourceName, EstimateView, InformationSetName,
    LengthBoundView, LengthsPctView, LoadDriveView,
};
use crate::jobs::callback::{Callback, DeliveryState};
use crate::jobs::model::{best_objective, Job, JobInput, JobResult, JobStatus, JobTorque, WellChange};
use bpu_ssp_core::changes::{ChangeKind, SIGNIFICANCE};
use bpu_ssp_core::crank_reading::{self, Found, Method, RatioOrigin};
use bpu_ssp_core::sensorless::crb::InformationSet;
use bpu_ssp_core::sensorless::load::Estimate;
use bpu_ssp_core::torque::{identified_unit, record_samples};

use super::torque::{torque_report, torque_row};
use crate::http::wire::torque::TorqueRow;

impl From<JobStatus> for JobStatusName {
    fn from(s: JobStatus) -> Self {
        match s {
            JobStatus::Queued => JobStatusName::Queued,
            JobStatus::Running => JobStatusName::Running,
            JobStatus::Succeeded => JobStatusName::Succeeded,
            JobStatus::Failed => JobStatusName::Failed,
            JobStatus::Cancelled => JobStatusName::Cancelled,
        }
    }
}

impl From<JobStatusName> for JobStatus {
    fn from(s: JobStatusName) -> Self {
        match s {
            JobStatusName::Queued => JobStatus::Queued,
            JobStatusName::Running => JobStatus::Running,
            JobStatusName::Succeeded => JobStatus::Succeeded,
            JobStatusName::Failed => JobStatus::Failed,
            JobStatusName::Cancelled => JobStatus::Cancelled,
        }
    }
}

impl From<DeliveryState> for CallbackStateName {
    fn from(s: DeliveryState) -> Self {
        match s {
            DeliveryState::Pending => CallbackStateName::Pending,
            DeliveryState::Delivered => CallbackStateName::Delivered,
            DeliveryState::Failed => CallbackStateName::Failed,
        }
    }
}

impl From<&Callback> for CallbackView {
    fn from(c: &Callback) -> Self {
        CallbackView {
            state: c.state.into(),
            attempts: c.attempts,
            last_error: c.last_error.clone(),
            next_attempt_at: match c.state {
                DeliveryState::Pending => c.next_attempt_at,
                _ => None,
            },
        }
    }
}

fn source(estimated: bool) -> Source {
    if estimated {
        Source::Estimated
    } else {
        Source::Declared
    }
}

/// The wire result of a job's result.
pub fn result(r: &JobResult) -> WireResult {
    let id = &r.identification;
    let l = id.linkage;
    let la = id.front_arm.as_ref();
    let ssp = IdentifiedSsp {
        crank_radius_m: l.crank_radius,
        link_length_m: l.link_length,
        base_length_m: l.base_length,
        height_m: l.height,
        rear_arm_m: l.rear_arm,
        front_arm_m: la.map(|f| f.front_arm),
    };
    // A `time` reading's lengths have no standard errors to report
    // (crank_reading::LENGTHS_NOT_DETERMINED); the BDC reading's stays.
    // Read from the stored method, so that results kept before the rule
    // show it too.
    let determined = r.lengths_determined();
    let uncertainty = r.length_uncertainty();
    let ssp_not_determined = (!determined).then(|| SspNotDeterminedView {
        lengths: ["link_length_m", "base_length_m", "height_m", "rear_arm_m"]
            .map(String::from)
            .to_vec(),
        reason: crank_reading::LENGTHS_NOT_DETERMINED.to_string(),
    });
    let (ssp_std_error, ssp_interval_95) = match &uncertainty {
        Some(u) => {
            let se = IdentifiedSsp {
                crank_radius_m: u.lengths[0],
                link_length_m: u.lengths[1],
                base_length_m: u.lengths[2],
                height_m: u.lengths[3],
                rear_arm_m: u.lengths[4],
                front_arm_m: u.front_arm,
            };
            let iv = |v: f64, s: f64| {
                let (lo, hi) = interval_95(v, s);
                [lo, hi]
            };
            let intervals = SspIntervals {
                crank_radius_m: iv(l.crank_radius, u.lengths[0]),
                link_length_m: iv(l.link_length, u.lengths[1]),
                base_length_m: iv(l.base_length, u.lengths[2]),
                height_m: iv(l.height, u.lengths[3]),
                rear_arm_m: iv(l.rear_arm, u.lengths[4]),
                front_arm_m: la.zip(u.front_arm).map(|(f, s)| iv(f.front_arm, s)),
            };
            (Some(se), Some(intervals))
        }
        None => (None, None),
    };
    let api_11e_in = Api11eView {
        a: la.map(|f| inches(f.front_arm)),
        c: inches(l.rear_arm),
        i: inches(l.horizontal_offset()),
        k: inches(l.base_length),
        p: inches(l.link_length),
        r: inches(l.crank_radius),
        h_minus_g: inches(l.height),
    };
    let api_11e_std_error_in = uncertainty.map(|u| Api11eStdError {
        a: u.front_arm.map(inches),
        c: inches(u.lengths[4]),
        i: u.horizontal_offset.map(inches),
        k: inches(u.lengths[2]),
        p: inches(u.lengths[1]),
        r: inches(u.lengths[0]),
        h_minus_g: inches(u.lengths[3]),
    });
    let bdc_se = id.uncertainty.map_or(0.0, |u| u.bdc_reading_deg);
    let unit_frame = id.unit_frame();
    let (lo, hi) = interval_95(unit_frame.bdc_reading_deg, bdc_se);
    // Where the class is undetermined, so are the horsehead's bottom and
    // the rotation's name, unless declared: the frame is Class I's.
    let undetermined = id.lever.class.is_none();
    let frame_source = |estimated: bool| {
        if estimated && undetermined {
            Source::Undetermined
        } else {
            source(estimated)
        }
    };
    WireResult {
        ssp,
        ssp_std_error,
        ssp_interval_95,
        api_11e_in,
        api_11e_std_error_in,
        ssp_not_determined,
        crank_frame: CrankFrameView {
            crank_angle_at_bdc_deg: unit_frame.bdc_reading_deg,
            crank_angle_at_bdc_std_error_deg: bdc_se,
            crank_angle_at_bdc_interval_95_deg: [lo, hi],
            crank_angle_at_bdc_source: frame_source(id.offset_estimated),
            rotation: unit_frame.rotation.into(),
            rotation_source: frame_source(id.rotation_estimated),
        },
        lever_class: id.lever.class.map(Into::into),
        lever_class_source: id.lever.class_source.into(),
        beam_angle_positive: id.lever.tilt.into(),
        beam_angle_positive_source: id.lever.tilt_source.into(),
        quality: match id.quality.verdict {
            Verdict::Good => QualityName::Good,
            Verdict::Questionable => QualityName::Questionable,
            Verdict::Poor => QualityName::Poor,
        },
        warnings: id.warnings.clone(),
        noise: id.noise.map(|n| NoiseView {
            beam_angle_deg: n.beam_angle_deg,
            crank_angle_deg: n.crank_angle_deg,
            displacement_m: id.displacement_noise_m(),
        }),
        preset: id.preset.into(),
        beam_rms_deg: id.beam_rms_deg,
        objective_deg: id.objective_deg,
        outliers: id.outliers.clone(),
        tolerance_met: id.tolerance_met,
        restarts: id.restarts as u32,
        iterations: id.iterations as u64,
        evaluations: id.evaluations as u64,
        elapsed_ms: r.elapsed_ms,
        convergence: id.convergence.iter().map(|c| best_objective(*c)).collect(),
        refined: id.refined,
        strokes_detected: id.strokes_detected,
        scale_factor: id.scale,
        turns: id.turns,
        front_arm_method: la.map(|f| f.method.into()),
        torque: match &r.torque {
            Some(JobTorque::Analysed(a)) => {
                match identified_unit(id, a.counterbalance.structural_unbalance_n) {
                    Ok(unit) => {
                        let mut report = torque_report(&unit, a);
                        report.samples = None;
                        Some(report)
                    }
                    Err(_) => None,
                }
            }
            _ => None,
        },
        torque_unavailable: match &r.torque {
            Some(JobTorque::Unavailable(why)) => Some(why.clone()),
            _ => None,
        },
        crank_angle_source: r
            .crank_angle
            .as_ref()
            .map_or(CrankAngleSourceName::Measured, |f| f.method.into()),
        crank_angle: r.crank_angle.as_ref().map(crank_angle_view),
        unit_match: r
            .unit_match
            .as_ref()
            .filter(|_| determined)
            .map(|m| UnitMatchView {
                fits: m.fits,
                lengths: m.lengths.iter().map(|l| l.to_string()).collect(),
                candidates: m
                    .candidates
                    .iter()
                    .map(|c| UnitCandidateView {
                        designation: c.designation.clone(),
                        class: c.class.into(),
                        crank_hole: c.hole as u32,
                        crank_radius_in: c.crank_radius_in,
                        distance_se: c.distance_se.is_finite().then_some(c.distance_se),
                        chi_square: c.chi_square,
                        degrees_of_freedom: c.degrees_of_freedom as u32,
                    })
                    .collect(),
            }),
        changes: r.changes.as_ref().map(|c| c.iter().map(change_view).collect()),
    }
}

fn change_view(w: &WellChange) -> ChangeView {
    let c = &w.change;
    ChangeView {
        kind: match c.kind {
            ChangeKind::Geometry => ChangeKindName::Geometry,
            ChangeKind::CrankFrame => ChangeKindName::CrankFrame,
            ChangeKind::TiltSign => ChangeKindName::TiltSign,
            ChangeKind::LeverClass => ChangeKindName::LeverClass,
            ChangeKind::Counterbalance => ChangeKindName::Counterbalance,
            ChangeKind::DriveRatio => ChangeKindName::DriveRatio,
            ChangeKind::Loading => ChangeKindName::Loading,
        },
        compared_with: w.compared_with.0,
        moved: c
            .moved
            .iter()
            .map(|m| MovedView {
                name: m.name.to_string(),
                before: m.before,
                after: m.after,
                difference: m.difference,
                std_error: m.std_error,
                std_errors: m.std_errors,
            })
            .collect(),
        statistic: c.statistic,
        degrees_of_freedom: c.degrees_of_freedom.map(|d| d as u32),
        p_value: c.p_value,
        significance: SIGNIFICANCE,
        crank_radius: c.crank_radius.map(|r| ChangeCrankRadiusView {
            scale: r.scale,
            scale_std_error: r.scale_std_error,
            residual_chi_square: r.residual_chi_square,
            residual_p_value: r.residual_p_value,
            declared_m: r.declared_m,
            crank_radius_m: r.crank_radius_m,
            std_error_m: r.std_error_m,
            interval_95_m: [r.interval_95_m.0, r.interval_95_m.1],
        }),
        check: c.check.clone(),
    }
}

impl From<Method> for CrankAngleSourceName {
    fn from(m: Method) -> Self {
        match m {
            Method::Measured => CrankAngleSourceName::Measured,
            Method::MotorSpeed => CrankAngleSourceName::MotorSpeed,
            Method::MotorPower => CrankAngleSourceName::MotorPower,
            Method::Load => CrankAngleSourceName::Load,
            Method::Time => CrankAngleSourceName::Time,
        }
    }
}

fn crank_angle_view(f: &Found) -> CrankAngleView {
    CrankAngleView {
        method: f.method.into(),
        drive_ratio: f.drive_ratio.map(|d| d.ratio),
        drive_ratio_std_error: f.drive_ratio.and_then(|d| d.std_error),
        drive_ratio_source: f.drive_ratio.map(|d| match d.origin {
            RatioOrigin::Given => DriveRatioSourceName::Given,
            RatioOrigin::BeamAngle => DriveRatioSourceName::BeamAngle,
            RatioOrigin::Switch => DriveRatioSourceName::Switch,
        }),
        period_s: f.period_s,
        speed_variation_pct: f.speed_variation.map(|v| 100.0 * v),
        speed_residual_rpm: f.speed_residual_rpm,
        zero_at_switch: f.zero_at_switch,
        beam_residual_deg: f.load.as_ref().map(|l| l.beam_rms_deg),
        drive: f.load.as_ref().map(|l| {
            let d = &l.drive;
            let rpm = 60.0 / std::f64::consts::TAU;
            let est = |e: &Estimate, k: f64| EstimateView {
                value: k * e.value,
                std_error: k * e.std_error,
            };
            LoadDriveView {
                zero_torque_crank_rpm: est(&d.zero_torque_speed_rad_s, rpm),
                load_coefficient: est(&d.load_coefficient, 1.0),
                time_constant_s: d.time_constant_s.as_ref().map(|e| est(e, 1.0)),
                reference_load_n: d.reference_load_n,
                counterbalance_max_moment_n_m: d.counterbalance_moment_n_m.as_ref().map(|e| est(e, 1.0)),
                counterbalance_offset_deg: d.counterbalance_offset_deg.as_ref().map(|e| est(e, 1.0)),
                rotary_inertia_kg_m2: d.rotary_inertia_kg_m2.as_ref().map(|e| est(e, 1.0)),
            }
        }),
        length_half_width_pct: f.length_half_width.map(|h| lengths_pct(&h)),
        lengths_pinned: match (f.method, f.length_half_width) {
            (Method::Time, _) => Some(false),
            (_, h) => h.map(|h| crank_reading::pinned(&h)),
        },
        length_bounds: f.load.as_ref().map(|l| {
            l.bounds
                .iter()
                .map(|(set, h)| LengthBoundView {
                    information_set: (*set).into(),
                    half_width_pct: lengths_pct(h),
                    pinned: crank_reading::pinned(h),
                })
                .collect()
        }),
        samples_deg: None,
    }
}

/// Relative values of `[L, P, H, L_B]` in %.
fn lengths_pct(h: &[f64; 4]) -> LengthsPctView {
    LengthsPctView {
        link_length: 100.0 * h[0],
        base_length: 100.0 * h[1],
        height: 100.0 * h[2],
        rear_arm: 100.0 * h[3],
    }
}

impl From<InformationSet> for InformationSetName {
    fn from(s: InformationSet) -> Self {
        match s {
            InformationSet::CrankEncoder => InformationSetName::CrankEncoder,
            InformationSet::MotorSpeed => InformationSetName::MotorSpeed,
            InformationSet::MotorPowerNameplate => InformationSetName::MotorPowerNameplate,
            InformationSet::LoadSwitch => InformationSetName::LoadSwitch,
            InformationSet::LoadTime => InformationSetName::LoadTime,
            InformationSet::SwitchOnly => InformationSetName::SwitchOnly,
            InformationSet::TimeOnly => InformationSetName::TimeOnly,
        }
    }
}

/// The crank angle per sample of a job whose record had none, built again
/// from its record (CPU work: call it on the runner's pool).
pub fn crank_angle_samples(job: &Job, input: &JobInput) -> Option<Vec<f64>> {
    let found = job.result.as_deref()?.crank_angle.as_ref()?;
    let m = input.measurements_as_run(Some(found)).ok()?;
    Some(m.crank_angle_deg().to_vec())
}

/// The per-sample torque of a job shown whole, computed again from its
/// record on the unit it identified (CPU work: call it on the runner's
/// pool, and keep it in [`TorqueRowsCache`](crate::http::torque_rows::TorqueRowsCache)).
/// None for a job without an analysed torque.
pub fn torque_samples(job: &Job, input: &JobInput) -> Option<Vec<TorqueRow>> {
    let r = job.result.as_deref()?;
    let Some(JobTorque::Analysed(a)) = &r.torque else {
        return None;
    };
    let record = input.torque.as_ref()?;
    let cb = &a.counterbalance;
    let measurements = input.measurements_as_run(r.crank_angle.as_ref()).ok()?;
    let rows = record_samples(
        &r.identification,
        measurements.crank_angle_deg(),
        record,
        &cb.used,
        cb.structural_unbalance_n,
        a.rotary.map(|r| r.inertia_kg_m2),
    )
    .ok()?;
    Some(rows.iter().map(torque_row).collect())
}

impl From<&Job> for WireJob {
    fn from(j: &Job) -> Self {
        WireJob {
            id: j.id.0,
            well_id: j.well_id.clone(),
            status: j.status.into(),
            created_at: j.created_at,
            started_at: j.started_at,
            finished_at: j.finished_at,
            options: match &j.unusable_settings {
                Some(u) => JobOptions::from_entries(u.stored.clone()),
                None => effective_options(&Settings::from(&j.config)),
            },
            progress: j.progress.map(|p| JobProgress {
                restart: p.run,
                iteration: p.iteration,
                best_objective_deg: p.best_objective_deg,
            }),
            result: j.result.as_deref().map(result),
            error: j.error.as_ref().map(|e| JobError {
                code: e.code.as_str().to_string(),
                message: e.message.clone(),
            }),
            callback: j.callback.as_ref().map(CallbackView::from),
        }
    }
}
