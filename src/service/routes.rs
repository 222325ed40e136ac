//! The handlers. They convert (cheaply), hand CPU work to the runner's
//! pools and await it; none of them computes.

use axum::extract::State;
use axum::http::{header, HeaderMap, HeaderName, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use chrono::Utc;
use uuid::Uuid;

use crate::synthetic::Synthetic;

use super::convert::{KinematicsJob, Submission};
use super::error::ApiError;
use super::examples;
use super::extract::{ApiJson, JobId, ListParams};
use super::runner::{CancelError, Submitted};
use super::store::ListFilter;
use super::wire::{
    Cycle, ErrorBody, Health, Job, JobList, JobRequest, JobStatus, KinematicsRequest, KinematicsResponse,
    ListQuery, Readiness, SimulateRequest,
};
use super::AppState;

/// Submit one identification.
///
/// Validates the cycle and the options, then queues the job (or starts it at
/// once if a worker is free). The answer is the job as accepted, with its
/// effective options: a seed is drawn when none is given. Poll the
/// `Location` until `status` is `succeeded`, `failed` or `cancelled`.
///
/// Limits: 32 to 8192 samples; beam angles within +-80 deg swinging at
/// least 1 deg; crank angles in [0, 360] deg covering the turn with no gap
/// over 45 deg; displacements within +-50 m; crank radius in (0, 10] m;
/// options as described under `JobOptions` (population <= 1000,
/// max_iterations <= 5000, max_restarts <= 50, at most 4e9 model
/// evaluations per job).
///
/// Idempotency: send an `Idempotency-Key` header (1 to 255 visible ASCII
/// characters, e.g. a UUID) to make retries safe. A retry with the same key
/// and the same body returns the job the first request made (202 with
/// `Idempotent-Replayed: true`, even when the queue is full) instead of a
/// new job; the same key with a different body is a 422. Keys are kept as
/// long as their job (see `--retention`).
#[utoipa::path(
    post,
    path = "/v1/jobs",
    tag = "jobs",
    params(
        ("Idempotency-Key" = Option<String>, Header,
         description = "Makes retries safe: the same key and body return the same job.",
         example = "6f1c2a9e-5b7d-4e0a-9c3b-2d8f1e4a7b60"),
    ),
    request_body(content = JobRequest, content_type = "application/json"),
    responses(
        (status = 202, description = "Accepted: the job is queued or running (or, for a replayed Idempotency-Key, the job made the first time).", body = Job,
         headers(
            ("Location" = String, description = "Path of the job, /v1/jobs/{id}"),
            ("Idempotent-Replayed" = bool, description = "Present (true) when this is the job of an earlier request with the same Idempotency-Key"),
         ),
         example = json!(examples::job_queued())),
        (status = 400, description = "The Idempotency-Key header is invalid.", body = ErrorBody,
         example = json!(examples::error("invalid_header",
            "Idempotency-Key: must be 1 to 255 visible ASCII characters", Some("Idempotency-Key")))),
        (status = 422, description = "A field breaks a rule, or the job would be too large.", body = ErrorBody,
         examples(
            ("invalid_field" = (value = json!(examples::error("invalid_field",
                "cycle.crank_angle_deg: must have as many samples as cycle.beam_angle_deg (511), got 510",
                Some("cycle.crank_angle_deg"))))),
            ("invalid_option" = (value = json!(examples::error("invalid_field",
                "options.population: must be at least 2", Some("options.population"))))),
            ("idempotency_key_reused" = (value = json!(examples::error("idempotency_key_reused",
                "this Idempotency-Key was used for job 18edb105-8978-4987-9cc6-4d8400056041 with a different request; use a new key for a new request",
                Some("Idempotency-Key"))))),
            ("job_too_large" = (value = json!(examples::error("job_too_large",
                "options: the job could take up to 2.046e10 model evaluations ((1 + max_restarts) x evaluations per run x 511 samples), more than the limit of 4e9; lower population, max_iterations or max_restarts",
                Some("options")))))
         )),
        (status = 503, description = "The queue is full (nothing was stored), or the service is shutting down.",
         body = ErrorBody,
         headers(("Retry-After" = u64, description = "Seconds to wait before retrying")),
         example = json!(examples::error("queue_full", "the job queue is full; retry in 5 s", None))),
    )
)]
pub async fn submit_job(
    State(state): State<AppState>,
    headers: HeaderMap,
    ApiJson(request): ApiJson<JobRequest>,
) -> Result<Response, ApiError> {
    let key = idempotency_key(&headers)?;
    let submission = Submission::try_from(request)?;
    let job = Job {
        id: Uuid::new_v4(),
        well_id: submission.request.well_id.clone(),
        status: JobStatus::Queued,
        created_at: Utc::now(),
        started_at: None,
        finished_at: None,
        options: submission.effective.clone(),
        progress: None,
        result: None,
        error: None,
    };
    let (job, replayed) = match state.runner().submit(job, submission, key)? {
        Submitted::Accepted(job) => (job, false),
        Submitted::Replayed(job) => (job, true),
    };
    let id = job.id;
    tracing::info!(job_id = %id, well_id = job.well_id.as_deref().unwrap_or(""), replayed, "job accepted");
    let mut response = (
        StatusCode::ACCEPTED,
        [(header::LOCATION, format!("/v1/jobs/{id}"))],
        Json(job),
    )
        .into_response();
    if replayed {
        response
            .headers_mut()
            .insert(IDEMPOTENT_REPLAYED, HeaderValue::from_static("true"));
    }
    Ok(response)
}

const IDEMPOTENCY_KEY: &str = "Idempotency-Key";
const IDEMPOTENT_REPLAYED: HeaderName = HeaderName::from_static("idempotent-replayed");
/// Longest accepted `Idempotency-Key`.
pub const MAX_IDEMPOTENCY_KEY_LEN: usize = 255;

/// The `Idempotency-Key` header, if sent: 1 to 255 visible ASCII characters.
fn idempotency_key(headers: &HeaderMap) -> Result<Option<&str>, ApiError> {
    let Some(value) = headers.get(IDEMPOTENCY_KEY) else {
        return Ok(None);
    };
    let bad = || ApiError::InvalidHeader {
        name: IDEMPOTENCY_KEY,
        message: format!("must be 1 to {MAX_IDEMPOTENCY_KEY_LEN} visible ASCII characters"),
    };
    let key = value.to_str().map_err(|_| bad())?;
    if key.is_empty() || key.len() > MAX_IDEMPOTENCY_KEY_LEN || !key.bytes().all(|b| b.is_ascii_graphic()) {
        return Err(bad());
    }
    Ok(Some(key))
}

/// List jobs, newest first.
///
/// Filter by `well_id` and `status`; page with `limit` and the `next_cursor`
/// of the previous page. Every unfinished job is listed; finished ones are
/// kept for `--retention` (default 30 days) after they finished.
#[utoipa::path(
    get,
    path = "/v1/jobs",
    tag = "jobs",
    params(ListQuery),
    responses(
        (status = 200, description = "One page of jobs.", body = JobList),
        (status = 400, description = "A query parameter is invalid.", body = ErrorBody,
         example = json!(examples::error("invalid_query", "limit: must be an integer from 1 to 100, got \"0\"", Some("limit")))),
    )
)]
pub async fn list_jobs(State(state): State<AppState>, params: ListParams) -> Result<Json<JobList>, ApiError> {
    let filter = ListFilter {
        well_id: params.well_id,
        status: params.status,
    };
    let page = state
        .store()
        .list(&filter, params.cursor.as_deref(), params.limit)?;
    Ok(Json(JobList {
        jobs: page.jobs,
        next_cursor: page.next_cursor,
    }))
}

/// Get one job: status, progress, and the result once it has succeeded.
#[utoipa::path(
    get,
    path = "/v1/jobs/{id}",
    tag = "jobs",
    params(("id" = Uuid, Path, description = "The job's id")),
    responses(
        (status = 200, description = "The job.", body = Job, example = json!(examples::job_succeeded())),
        (status = 400, description = "The id is not a UUID.", body = ErrorBody,
         example = json!(examples::error("invalid_job_id", "the job id must be a UUID, got \"42\"", Some("id")))),
        (status = 404, description = "No job has this id.", body = ErrorBody,
         example = json!(examples::error("job_not_found", "no job has the id 0b9f6a4e-5f43-4c3e-9d6c-2f1f7a0f3b11", None))),
    )
)]
pub async fn get_job(State(state): State<AppState>, JobId(id): JobId) -> Result<Json<Job>, ApiError> {
    state.store().get(id)?.map(Json).ok_or(ApiError::JobNotFound(id))
}

/// Cancel a queued or running job.
///
/// A queued job is taken off the queue and never runs; a running one stops
/// within one iteration of its optimiser. The answer is the job, now
/// `cancelled`.
#[utoipa::path(
    delete,
    path = "/v1/jobs/{id}",
    tag = "jobs",
    params(("id" = Uuid, Path, description = "The job's id")),
    responses(
        (status = 200, description = "Cancelled.", body = Job),
        (status = 400, description = "The id is not a UUID.", body = ErrorBody,
         example = json!(examples::error("invalid_job_id", "the job id must be a UUID, got \"42\"", Some("id")))),
        (status = 404, description = "No job has this id.", body = ErrorBody,
         example = json!(examples::error("job_not_found", "no job has the id 0b9f6a4e-5f43-4c3e-9d6c-2f1f7a0f3b11", None))),
        (status = 409, description = "The job has already finished.", body = ErrorBody,
         example = json!(examples::error("job_finished",
            "job 0b9f6a4e-5f43-4c3e-9d6c-2f1f7a0f3b11 has already finished (succeeded) and cannot be cancelled", None))),
    )
)]
pub async fn cancel_job(State(state): State<AppState>, JobId(id): JobId) -> Result<Json<Job>, ApiError> {
    match state.runner().cancel(id) {
        Ok(job) => Ok(Json(job)),
        Err(CancelError::NotFound) => Err(ApiError::JobNotFound(id)),
        Err(CancelError::Finished(status)) => Err(ApiError::JobFinished { id, status }),
        Err(CancelError::Store(e)) => Err(e.into()),
    }
}

/// Simulate one cycle of a unit.
///
/// Samples the forward model of the given unit, with optional Gaussian
/// sensor noise, and answers with a body that `POST /v1/jobs` accepts as it
/// is (crank radius, beam and crank angles and displacement; no stroke
/// flags, so the service detects them): identifying it should give back the
/// unit.
#[utoipa::path(
    post,
    path = "/v1/simulate",
    tag = "tools",
    request_body(content = SimulateRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "A job request for the simulated cycle.", body = JobRequest),
        (status = 422, description = "A field breaks a rule.", body = ErrorBody,
         example = json!(examples::error("invalid_field",
            "ssp: the crank cannot turn a full circle: requires R + P < L + L_B, but 6.5440 m >= 6.1450 m", Some("ssp")))),
    )
)]
pub async fn simulate(
    State(state): State<AppState>,
    ApiJson(request): ApiJson<SimulateRequest>,
) -> Result<Json<JobRequest>, ApiError> {
    let synthetic = Synthetic::try_from(&request)?;
    let cycle = state.runner().compute(move || synthetic.generate()).await??;
    Ok(Json(JobRequest {
        well_id: request.well_id,
        crank_radius_m: cycle.linkage.crank_radius,
        cycle: Cycle {
            beam_angle_deg: cycle.beam_angle_deg,
            crank_angle_deg: cycle.crank_angle_deg,
            displacement_m: Some(cycle.displacement_m),
            stroke: None,
        },
        options: None,
    }))
}

/// The unit's kinematics.
///
/// Forward (`crank_angle_deg`, or nothing for every 15 deg): beam angle,
/// polished-rod position and torque factor at each crank angle. Inverse
/// (`beam_angle_deg` with `stroke`): the crank angle of each beam angle by
/// the paper's model of eq 10, with the same quantities. Both give the
/// stroke length and the crank angle of top dead centre.
#[utoipa::path(
    post,
    path = "/v1/kinematics",
    tag = "tools",
    request_body(content = KinematicsRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "The motion at each angle.", body = KinematicsResponse),
        (status = 422, description = "A field breaks a rule.", body = ErrorBody,
         example = json!(examples::error("invalid_field",
            "stroke: is required with beam_angle_deg: each beam angle occurs once on each stroke", Some("stroke")))),
    )
)]
pub async fn kinematics(
    State(state): State<AppState>,
    ApiJson(request): ApiJson<KinematicsRequest>,
) -> Result<Json<KinematicsResponse>, ApiError> {
    let job = KinematicsJob::try_from(request)?;
    Ok(Json(state.runner().compute(move || job.run()).await?))
}

/// Liveness: the process answers.
#[utoipa::path(
    get,
    path = "/healthz",
    tag = "operations",
    responses((status = 200, description = "Alive.", body = Health))
)]
pub async fn healthz() -> Json<Health> {
    Json(Health { status: "ok".into() })
}

/// Readiness, with the queue depth and the worker count.
#[utoipa::path(
    get,
    path = "/readyz",
    tag = "operations",
    responses(
        (status = 200, description = "Ready to accept jobs.", body = Readiness),
        (status = 503, description = "Shutting down.", body = Readiness),
    )
)]
pub async fn readyz(State(state): State<AppState>) -> (StatusCode, Json<Readiness>) {
    let s = state.runner().stats();
    let status = if s.shutting_down {
        StatusCode::SERVICE_UNAVAILABLE
    } else {
        StatusCode::OK
    };
    (
        status,
        Json(Readiness {
            status: if s.shutting_down { "shutting_down" } else { "ready" }.into(),
            queue_depth: s.queue_depth,
            queue_capacity: s.queue_capacity,
            running: s.running,
            workers: s.workers,
        }),
    )
}
