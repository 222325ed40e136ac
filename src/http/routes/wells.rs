//! The well routes: a well's history, as JSON and as a plot. A well is the
//! `well_id` its jobs were submitted with; the store reads go to the
//! blocking pool and the conversion, the drawing and the serialisation to
//! the runner's pool.

use std::collections::VecDeque;

use axum::extract::State;
use axum::response::{IntoResponse, Response};
use axum::Json;

use crate::http::auth::Caller;
use crate::http::convert::history::history_entry;
use crate::http::error::ApiError;
use crate::http::examples;
use crate::http::extract::{HistoryParams, WellId, MAX_PAGE};
use crate::http::routes::plot::svg_answer;
use crate::http::state::AppState;
use crate::http::wire::wells::{HistoryQuery, WellHistory};
use crate::http::wire::ErrorBody;
use crate::jobs::store::HistoryFilter;
use crate::report::{history_plot_svg, HistoryPoint};

/// Most jobs the history plot draws: the latest, so that a well with years
/// of jobs still gives a page one can read.
pub const MAX_PLOTTED_JOBS: usize = 200;

/// The caller's view of the well: its own jobs (an admin key's, every
/// tenant's), as the job list scopes them.
fn filter(caller: &Caller, well_id: &str) -> HistoryFilter {
    HistoryFilter {
        well_id: well_id.to_string(),
        owner: caller.list_scope(),
    }
}

/// A well's history: its succeeded jobs, oldest first.
///
/// Each entry is what one succeeded job of the well found, in the order
/// the jobs finished: the lengths with their 95 % intervals, the lever
/// class, the crank-angle sensor's frame, how the crank angle was found
/// (with the drive ratio it was found with, for the motor's methods),
/// and for a record with a load channel the counterbalance (moment and
/// offset, with intervals when estimated), the peak net torque with its
/// interval and the gear reducer's loading. Queued, running, failed and
/// cancelled jobs are not in it. Page with `limit` and the `next_cursor`
/// of the previous page, as `GET /v1/jobs`; jobs that succeed later are
/// added at the end.
///
/// A well is the `well_id` its jobs were submitted with. A well without a
/// succeeded job (a name never used, or only by another tenant) has an
/// empty history: 200 with no entries, as `GET /v1/jobs?well_id=` lists
/// none, so that another tenant's wells do not show. A tenant's API key
/// reads that tenant's jobs of the well only; an admin key every tenant's.
#[utoipa::path(
    get,
    path = "/v1/wells/{well_id}/history",
    tag = "wells",
    params(
        ("well_id" = String, Path, description = "The well, as its jobs' `well_id`: 1 to 128 characters, none a control character (percent-encode it in the path).",
         example = "W-17"),
        HistoryQuery,
    ),
    responses(
        (status = 200, description = "One page of the well's history (empty for a well without a succeeded job).", body = WellHistory),
        (status = 400, description = "The well id breaks its rule, or a query parameter is invalid.", body = ErrorBody,
         examples(
            ("invalid_well_id" = (value = json!(examples::error("invalid_well_id",
                "well_id: must be 1 to 128 characters without control characters, got \"W\\u{1}\"", Some("well_id"))))),
            ("invalid_query" = (value = json!(examples::error("invalid_query",
                "limit: must be an integer from 1 to 100, got \"0\"", Some("limit"))))),
         )),
        (status = 503, description = "The store is unavailable.", body = ErrorBody,
         headers(("Retry-After" = u64, description = "Seconds to wait before retrying"))),
    )
)]
pub async fn well_history(
    State(state): State<AppState>,
    caller: Caller,
    WellId(well_id): WellId,
    params: HistoryParams,
) -> Result<Response, ApiError> {
    let runner = state.runner();
    let page = runner
        .history(filter(&caller, &well_id), params.cursor, params.limit)
        .await?;
    let next_cursor = page.next_cursor;
    let jobs = page.jobs;
    runner
        .compute(move || {
            let entries = jobs.iter().filter_map(history_entry).collect();
            Json(WellHistory {
                well_id,
                entries,
                next_cursor,
            })
            .into_response()
        })
        .await
        .map_err(ApiError::from)
}

/// A well's history as a plot (SVG).
///
/// Two panels over the well's succeeded jobs in the order they finished
/// (the latest 200): the lengths L, P, H, L_B and L_A relative to the
/// first job (%), and the counterbalance's maximum moment M of the jobs
/// whose record had a load channel, each with its 95 % interval as error
/// bars; a third, the drive ratio N, when a job found its crank angle
/// from the motor's speed or power. A crank pin moved to another hole
/// while the declared crank radius stayed shows as every length stepping
/// by the same factor; counterweights moved, as a step of M; a sheave of
/// another size, as a step of N. A well without a succeeded job gives a
/// page that says so. Open it in a browser, or `curl -o history.svg`.
#[utoipa::path(
    get,
    path = "/v1/wells/{well_id}/history.svg",
    tag = "wells",
    params(
        ("well_id" = String, Path, description = "The well, as its jobs' `well_id`: 1 to 128 characters, none a control character (percent-encode it in the path).",
         example = "W-17"),
    ),
    responses(
        (status = 200, description = "The history plot (an SVG document).", content_type = "image/svg+xml", body = String),
        (status = 400, description = "The well id breaks its rule.", body = ErrorBody,
         example = json!(examples::error("invalid_well_id",
            "well_id: must be 1 to 128 characters without control characters, got \"W\\u{1}\"", Some("well_id")))),
        (status = 503, description = "The store is unavailable.", body = ErrorBody,
         headers(("Retry-After" = u64, description = "Seconds to wait before retrying"))),
    )
)]
pub async fn well_history_plot(
    State(state): State<AppState>,
    caller: Caller,
    WellId(well_id): WellId,
) -> Result<Response, ApiError> {
    let runner = state.runner();
    let filter = filter(&caller, &well_id);
    // The whole history, page by page, keeping the latest jobs only.
    let mut latest = VecDeque::with_capacity(MAX_PLOTTED_JOBS + MAX_PAGE);
    let mut earlier = 0;
    let mut cursor = None;
    loop {
        let page = runner.history(filter.clone(), cursor, MAX_PAGE).await?;
        latest.extend(page.jobs);
        while latest.len() > MAX_PLOTTED_JOBS {
            latest.pop_front();
            earlier += 1;
        }
        match page.next_cursor {
            Some(next) => cursor = Some(next),
            None => break,
        }
    }
    let well = well_id.clone();
    let svg = runner
        .compute(move || {
            let points: Vec<HistoryPoint> = latest.iter().filter_map(HistoryPoint::of).collect();
            history_plot_svg(&well, &points, earlier)
        })
        .await
        .map_err(ApiError::from)?
        .map_err(|e| ApiError::Internal(e.to_string()))?;
    let name: String = well_id
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    svg_answer(&format!("history-{name}.svg"), svg)
}
