//! The tool routes: simulated records and the kinematic model. The work
//! runs on the runner's small pool; the handlers await it.

use axum::extract::State;
use axum::Json;
use bpu_ssp_core::synthetic::Synthetic;

use crate::http::convert::tools::{simulated_job, KinematicsJob};
use crate::http::error::ApiError;
use crate::http::examples;
use crate::http::extract::ApiJson;
use crate::http::wire::{ErrorBody, JobRequest, KinematicsRequest, KinematicsResponse, SimulateRequest};
use crate::http::AppState;

/// Simulate a record of a unit.
///
/// Samples the forward model of the given unit through a crank-angle sensor
/// with the given zero and direction, over the given turns, with optional
/// Gaussian noise and beam-angle spikes, and answers with a body that
/// `POST /v1/jobs` accepts as it is (crank radius, beam and crank angles and
/// displacement; nothing of the frame declared, so the service estimates
/// it): identifying it should give back the unit.
#[utoipa::path(
    post,
    path = "/v1/simulate",
    tag = "tools",
    request_body(content = SimulateRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "A job request for the simulated record.", body = JobRequest),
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
    let well_id = request.well_id;
    let job = state
        .runner()
        .compute(move || simulated_job(well_id, &synthetic))
        .await
        .map_err(ApiError::from)??;
    Ok(Json(job))
}

/// The unit's kinematics.
///
/// The unit is given in metres (`ssp`) or by its API 11E letters in inches
/// (`api_11e_in`). Forward (`crank_angle_deg`, or nothing for every 15
/// deg): beam angle, stroke, polished-rod position and torque factor (the
/// paper's in m, API 11E's in inches) at each crank angle, and with
/// `strokes_per_minute` the polished rod's velocity and acceleration at
/// constant crank speed. Inverse (`beam_angle_deg` with `stroke`): the
/// crank angle of each beam angle by the paper's model of eq 10, with the
/// same quantities. Crank angles are counted from `crank_angle_reference`
/// (`bdc` or API 11E's 12 o'clock) in the direction of `rotation`, seen
/// with the well on the right. Every answer has the stroke length, the
/// crank angles of both dead centres, and the torque-factor table every
/// 15 deg, laid out as API 11E's.
#[utoipa::path(
    post,
    path = "/v1/kinematics",
    tag = "tools",
    request_body(content = KinematicsRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "The motion at each angle.", body = KinematicsResponse),
        (status = 422, description = "A field breaks a rule.", body = ErrorBody,
         example = json!(examples::error("invalid_field",
            "api_11e_in: give either ssp (metres) or api_11e_in (inches), not both", Some("api_11e_in")))),
    )
)]
pub async fn kinematics(
    State(state): State<AppState>,
    ApiJson(request): ApiJson<KinematicsRequest>,
) -> Result<Json<KinematicsResponse>, ApiError> {
    let job = KinematicsJob::try_from(request)?;
    let response = state
        .runner()
        .compute(move || job.run())
        .await
        .map_err(ApiError::from)?;
    Ok(Json(response))
}
