//! The fit plot route: a picture of a succeeded job's fit for an operator
//! with curl or a browser. The store reads go to the blocking pool and the
//! drawing to the runner's pool; the handler only awaits them.

use axum::extract::State;
use axum::http::{header, HeaderValue};
use axum::response::{IntoResponse, Response};

use crate::http::auth::Caller;
use crate::http::error::ApiError;
use crate::http::examples;
use crate::http::extract::JobId;
use crate::http::routes::jobs::visible_job;
use crate::http::wire::ErrorBody;
use crate::http::AppState;
use crate::jobs::JobStatus;
use crate::report::fit_plot_svg;

const SVG: HeaderValue = HeaderValue::from_static("image/svg+xml");

/// The fit plot of a succeeded job, as SVG.
///
/// One page to judge the fit by eye: the measured beam angle with the
/// identified unit's curve over the crank angle phi from BDC (in the
/// identified frame, so every turn of the record falls on one), the
/// residuals with the samples the fit rejected ringed, and the convergence
/// of the global stage on a log scale. The title gives the well, the job,
/// the verdict and the identified lengths with their 95 % intervals. Open
/// it in a browser, or `curl -o fit.svg`.
#[utoipa::path(
    get,
    path = "/v1/jobs/{id}/plot.svg",
    tag = "jobs",
    params(("id" = uuid::Uuid, Path, description = "The job's id")),
    responses(
        (status = 200, description = "The fit plot (an SVG document).", content_type = "image/svg+xml", body = String),
        (status = 400, description = "The id is not a UUID.", body = ErrorBody,
         example = json!(examples::error("invalid_job_id", "the job id must be a UUID, got \"42\"", Some("id")))),
        (status = 404, description = "No job has this id (or it was deleted, or it is another tenant's).", body = ErrorBody,
         example = json!(examples::error("job_not_found", "no job has the id 0b9f6a4e-5f43-4c3e-9d6c-2f1f7a0f3b11", None))),
        (status = 409, description = "The job has not succeeded (queued, running, failed or cancelled), so there is no fit to plot.",
         body = ErrorBody,
         example = json!(examples::error("job_not_succeeded",
            "job 0b9f6a4e-5f43-4c3e-9d6c-2f1f7a0f3b11 is running: it has no fit to plot until it has succeeded; poll GET /v1/jobs/0b9f6a4e-5f43-4c3e-9d6c-2f1f7a0f3b11", None))),
        (status = 503, description = "The store is unavailable.", body = ErrorBody,
         headers(("Retry-After" = u64, description = "Seconds to wait before retrying"))),
    )
)]
pub async fn fit_plot(
    State(state): State<AppState>,
    caller: Caller,
    JobId(id): JobId,
) -> Result<Response, ApiError> {
    let runner = state.runner();
    let job = visible_job(&state, &caller, id).await?;
    if job.status != JobStatus::Succeeded {
        return Err(ApiError::JobNotSucceeded {
            id,
            status: job.status,
        });
    }
    // A delete between the two reads takes the input with the job.
    let input = runner.input(id).await?.ok_or(ApiError::JobNotFound(id))?;
    let svg = runner
        .compute(move || fit_plot_svg(&job, &input))
        .await
        .map_err(ApiError::from)?
        .map_err(|e| ApiError::Internal(e.to_string()))?;
    let disposition = HeaderValue::from_str(&format!("inline; filename=\"fit-{id}.svg\""))
        .map_err(|e| ApiError::Internal(e.to_string()))?;
    Ok((
        [
            (header::CONTENT_TYPE, SVG),
            (header::CONTENT_DISPOSITION, disposition),
        ],
        svg,
    )
        .into_response())
}
