//! The history plot of a well: one SVG page with a header and two or three
//! panels, over the well's succeeded jobs in the order they finished.
//!
//! - The header names the well, the number of jobs and the dates, and says
//!   that R is the declared R_m (so fixed unless the declaration changed).
//! - The lengths L, P, H, L_B and L_A relative to the first job that has
//!   each (%), with their 95 % intervals as error bars: a crank pin moved
//!   to another hole with the declared radius left as it was shows as a
//!   step of every length by the same factor (the whole unit is scaled by
//!   R_m, eq 15), a change of the unit's geometry as a step of some.
//! - The counterbalance's maximum moment M of the jobs whose record had a
//!   load channel, with its 95 % interval when it was estimated from the
//!   motor's power: counterweights moved show as a step.
//! - For a well of which some job found its crank angle from the motor's
//!   speed or power, the drive ratio N those jobs used, with its 95 %
//!   interval when measured: a sheave of another size shows as a step.
//!
//! Jobs are placed by their index in the history (1 for the oldest shown),
//! evenly, so that jobs days apart and jobs minutes apart read alike.

use bpu_ssp_core::identify::uncertainty::interval_95;
use bpu_ssp_core::identify::Verdict;
use chrono::{DateTime, Utc};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::plot::{
    draw_mesh, fixed, font, padded_range, panel_chart, panel_title, truncated, Area, Mark, PlotError, GUIDE,
    INK, LEFT, MUTED, PANEL_TITLE_HEIGHT, WIDTH,
};
use crate::jobs::model::{Job, JobTorque};

const HEADER_HEIGHT: u32 = 92;
const LENGTHS_HEIGHT: u32 = 420;
const MOMENT_HEIGHT: u32 = 320;
const RATIO_HEIGHT: u32 = 320;
/// The page's height (px) without the drive ratio's panel.
pub const HISTORY_HEIGHT: u32 = HEADER_HEIGHT + LENGTHS_HEIGHT + MOMENT_HEIGHT;
/// The charts' width between their axes (px): the page less the margins
/// and the y labels of [`job_panel`].
const CHART_WIDTH: f64 = (WIDTH - 10 - 68 - 25) as f64;
/// The half-width of an error bar's caps, and the most the lengths at one
/// job are set apart (px): whatever the number of jobs.
const CAP_PX: f64 = 5.0;
const DODGE_PX: f64 = 9.0;
/// The height of the page without a job to plot (px).
const EMPTY_HEIGHT: u32 = HEADER_HEIGHT + 40;
/// Longest well id shown in full in the title (characters).
const MAX_TITLE_WELL_CHARS: usize = 48;

/// The lengths drawn, by symbol and name, with their colours.
const LENGTHS: [(&str, RGBColor); 5] = [
    ("L link", RGBColor(31, 119, 180)),
    ("P base", RGBColor(255, 127, 14)),
    ("H height", RGBColor(44, 160, 44)),
    ("L_B rear arm", RGBColor(148, 103, 189)),
    ("L_A front arm", RGBColor(140, 86, 75)),
];
const MOMENT_COLOR: RGBColor = RGBColor(20, 20, 20);
const RATIO_COLOR: RGBColor = RGBColor(23, 130, 140);
/// A job whose verdict is not `good` is drawn hollow.
const POINT_RADIUS: u32 = 4;

/// A value with its 95 % interval, when it has one.
type Estimate = (f64, Option<(f64, f64)>);

/// An estimate placed at a job's x, and whether the job's verdict is good.
type Placed = (f64, Estimate, bool);

/// What the plot shows of one succeeded job.
#[derive(Debug, Clone, PartialEq)]
pub struct HistoryPoint {
    /// When it finished.
    pub finished_at: DateTime<Utc>,
    /// Its verdict.
    pub verdict: Verdict,
    /// The crank radius (m): R_m as declared.
    pub crank_radius_m: f64,
    /// L, P, H, L_B and L_A (m); L_A none without displacement.
    pub lengths: [Option<Estimate>; 5],
    /// The counterbalance's maximum moment M (N m), for a job with an
    /// analysed torque.
    pub moment_n_m: Option<Estimate>,
    /// The drive ratio (motor turns per crank turn) a crank angle found
    /// from the motor's speed or power used; its interval when measured.
    pub drive_ratio: Option<Estimate>,
}

impl HistoryPoint {
    /// The point of a succeeded job; none for a job without a result.
    pub fn of(job: &Job) -> Option<Self> {
        let r = job.result.as_deref()?;
        let id = &r.identification;
        let l = id.linkage;
        let with = |v: f64, se: Option<f64>| (v, se.map(|s| interval_95(v, s)));
        let uncertainty = r.length_uncertainty();
        let se = |i: usize| uncertainty.map(|u| u.lengths[i]);
        let moment = match &r.torque {
            Some(JobTorque::Analysed(a)) => {
                let cb = &a.counterbalance;
                Some((
                    cb.used.max_moment_n_m(),
                    cb.fit.as_ref().map(|f| f.interval_moment_n_m),
                ))
            }
            _ => None,
        };
        Some(HistoryPoint {
            finished_at: job.finished_at.unwrap_or(job.created_at),
            verdict: id.quality.verdict,
            crank_radius_m: l.crank_radius,
            lengths: [
                Some(with(l.link_length, se(1))),
                Some(with(l.base_length, se(2))),
                Some(with(l.height, se(3))),
                Some(with(l.rear_arm, se(4))),
                id.front_arm
                    .as_ref()
                    .map(|f| with(f.front_arm, uncertainty.and_then(|u| u.front_arm))),
            ],
            moment_n_m: moment,
            drive_ratio: r
                .crank_angle
                .as_ref()
                .and_then(|f| f.drive_ratio)
                .map(|n| with(n.ratio, n.measured().map(|(_, se)| se))),
        })
    }
}

/// The history plot of the well `well_id` from its points, oldest first;
/// `earlier` jobs came before the first one shown (not drawn, said in the
/// header).
pub fn history_plot_svg(well_id: &str, points: &[HistoryPoint], earlier: usize) -> Result<String, PlotError> {
    let mut svg = String::new();
    {
        let with_ratio = points.iter().any(|p| p.drive_ratio.is_some());
        let height = if points.is_empty() {
            EMPTY_HEIGHT
        } else if with_ratio {
            HISTORY_HEIGHT + RATIO_HEIGHT
        } else {
            HISTORY_HEIGHT
        };
        let root = SVGBackend::with_string(&mut svg, (WIDTH, height)).into_drawing_area();
        root.fill(&WHITE)?;
        let (header, rest) = root.split_vertically(HEADER_HEIGHT);
        draw_header(&header, well_id, points, earlier)?;
        if points.is_empty() {
            rest.draw_text(
                "No succeeded job of this well yet: nothing to plot.",
                &font(16, false, MUTED),
                (LEFT, 0),
            )?;
        } else {
            let (lengths, rest) = rest.split_vertically(LENGTHS_HEIGHT);
            let (moment, ratio) = rest.split_vertically(MOMENT_HEIGHT);
            draw_lengths(&lengths, points)?;
            draw_moment(&moment, points)?;
            if with_ratio {
                draw_drive_ratio(&ratio, points)?;
            }
        }
        root.present()?;
    }
    Ok(svg)
}

fn date(t: DateTime<Utc>) -> String {
    t.format("%Y-%m-%d %H:%M UTC").to_string()
}

fn draw_header(area: &Area, well_id: &str, points: &[HistoryPoint], earlier: usize) -> Result<(), PlotError> {
    let n = points.len();
    let title = format!(
        "Well {} · history of {n} succeeded job{}",
        truncated(well_id, MAX_TITLE_WELL_CHARS),
        if n == 1 { "" } else { "s" }
    );
    area.draw_text(&title, &font(20, true, INK), (LEFT, 12))?;
    if let (Some(first), Some(last)) = (points.first(), points.last()) {
        let shown = if earlier > 0 {
            format!(" (the latest {n}; {earlier} earlier not shown)")
        } else {
            String::new()
        };
        let (r_lo, r_hi) = points
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p.crank_radius_m), hi.max(p.crank_radius_m))
            });
        let radius = if r_hi - r_lo < 1e-9 {
            format!("R = R_m = {} m in every job", fixed(r_lo, 4))
        } else {
            format!("R = R_m declared from {} to {} m", fixed(r_lo, 4), fixed(r_hi, 4))
        };
        area.draw_text(
            &format!(
                "From {} to {}{shown} · {radius}",
                date(first.finished_at),
                date(last.finished_at)
            ),
            &font(14, false, INK),
            (LEFT, 44),
        )?;
        area.draw_text(
            "Error bars: 95 % intervals. Hollow: a job whose verdict is not good.",
            &font(13, false, MUTED),
            (LEFT, 66),
        )?;
    }
    Ok(())
}

/// The x axis: job 1 to n, with room for the error bars of the ends.
fn job_range(n: usize) -> std::ops::Range<f64> {
    0.5..n as f64 + 0.5
}

/// `pixels` on the x axis of `n` jobs, in jobs.
fn in_jobs(n: usize, pixels: f64) -> f64 {
    pixels * n as f64 / CHART_WIDTH
}

/// Decimals that tell apart ticks about a tenth of `span` apart.
fn tick_decimals(span: f64) -> usize {
    if !(span.is_finite() && span > 0.0) {
        return 0;
    }
    (-(span / 10.0).log10().floor()).clamp(0.0, 6.0) as usize
}

fn job_panel<'a, 'b>(
    area: &'a Area<'b>,
    n: usize,
    y_desc: &str,
    lo: f64,
    hi: f64,
) -> Result<ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>, PlotError> {
    let decimals = tick_decimals(hi - lo);
    let mut chart = panel_chart(area, PANEL_TITLE_HEIGHT).build_cartesian_2d(job_range(n), lo..hi)?;
    draw_mesh(
        chart
            .configure_mesh()
            .x_desc("job, in the order they finished")
            .y_desc(y_desc)
            .x_labels(n.clamp(2, 20))
            // Whole jobs only: a tick between two jobs names none.
            .x_label_formatter(&|x| {
                if (x - x.round()).abs() < 1e-6 && *x >= 1.0 {
                    format!("{x:.0}")
                } else {
                    String::new()
                }
            })
            .y_label_formatter(&|y| fixed(*y, decimals)),
    )?;
    Ok(chart)
}

/// Draws `values` (x, estimate) as joined points with error bars.
fn draw_estimates(
    chart: &mut ChartContext<'_, SVGBackend<'_>, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    n: usize,
    values: &[Placed],
    color: RGBColor,
) -> Result<(), PlotError> {
    let cap = in_jobs(n, CAP_PX).min(0.06);
    chart.draw_series(LineSeries::new(
        values.iter().map(|(x, (v, _), _)| (*x, *v)),
        color.mix(0.6).stroke_width(1),
    ))?;
    for (x, (_, interval), _) in values {
        if let Some((lo, hi)) = interval {
            let bar = color.stroke_width(1);
            chart.draw_series([
                PathElement::new(vec![(*x, *lo), (*x, *hi)], bar),
                PathElement::new(vec![(x - cap, *lo), (x + cap, *lo)], bar),
                PathElement::new(vec![(x - cap, *hi), (x + cap, *hi)], bar),
            ])?;
        }
    }
    chart.draw_series(values.iter().map(|(x, (v, _), good)| {
        let style = if *good { color.filled() } else { WHITE.filled() };
        Circle::new((*x, *v), POINT_RADIUS, style)
    }))?;
    // The hollow points' rims.
    chart.draw_series(
        values
            .iter()
            .filter(|(_, _, good)| !good)
            .map(|(x, (v, _), _)| Circle::new((*x, *v), POINT_RADIUS, color.stroke_width(2))),
    )?;
    Ok(())
}

fn draw_lengths(area: &Area, points: &[HistoryPoint]) -> Result<(), PlotError> {
    let legend: Vec<(Mark, &str)> = LENGTHS
        .iter()
        .enumerate()
        .filter(|(k, _)| points.iter().any(|p| p.lengths[*k].is_some()))
        .map(|(_, (name, color))| (Mark::Line(*color, 3), *name))
        .collect();
    panel_title(area, "Lengths relative to the first job (%)", &legend)?;
    // Each length against its first value, and its interval against the
    // same; the lengths side by side at each job so that their bars show.
    let series: Vec<(RGBColor, Vec<Placed>)> = LENGTHS
        .iter()
        .enumerate()
        .map(|(k, (_, color))| {
            let first = points.iter().find_map(|p| p.lengths[k]).map(|(v, _)| v);
            let percent = |v: f64| first.map_or(0.0, |f| 100.0 * (v / f - 1.0));
            let dodge = (k as f64 - 2.0) * in_jobs(points.len(), DODGE_PX).min(0.07);
            let values = points
                .iter()
                .enumerate()
                .filter_map(|(i, p)| {
                    let (v, iv) = p.lengths[k]?;
                    Some((
                        (i + 1) as f64 + dodge,
                        (percent(v), iv.map(|(lo, hi)| (percent(lo), percent(hi)))),
                        p.verdict == Verdict::Good,
                    ))
                })
                .collect();
            (*color, values)
        })
        .collect();
    let (lo, hi) = padded_range(
        series.iter().flat_map(|(_, values)| {
            values.iter().flat_map(|(_, (v, iv), _)| {
                [Some(*v), iv.map(|i| i.0), iv.map(|i| i.1)].into_iter().flatten()
            })
        }),
        0.08,
    );
    let mut chart = job_panel(area, points.len(), "change from the first job (%)", lo, hi)?;
    chart.draw_series(LineSeries::new(
        vec![
            (job_range(points.len()).start, 0.0),
            (job_range(points.len()).end, 0.0),
        ],
        GUIDE.stroke_width(1),
    ))?;
    for (color, values) in &series {
        draw_estimates(&mut chart, points.len(), values, *color)?;
    }
    Ok(())
}

fn draw_moment(area: &Area, points: &[HistoryPoint]) -> Result<(), PlotError> {
    let kilo = |(m, iv): Estimate| (m / 1000.0, iv.map(|(lo, hi)| (lo / 1000.0, hi / 1000.0)));
    draw_one(
        area,
        points,
        |p| p.moment_n_m.map(kilo),
        OnePanel {
            title: "Counterbalance: maximum moment M (kN m)",
            legend: "M, estimated from the motor's power or declared",
            y_desc: "M (kN m)",
            none: Some("No job of this well had a load channel: no counterbalance to show."),
            color: MOMENT_COLOR,
        },
    )
}

fn draw_drive_ratio(area: &Area, points: &[HistoryPoint]) -> Result<(), PlotError> {
    draw_one(
        area,
        points,
        |p| p.drive_ratio,
        OnePanel {
            title: "Drive ratio N (motor turns per crank turn)",
            legend: "N, measured from the motor's speed or power, or declared",
            y_desc: "N",
            // Drawn only for a well that has one.
            none: None,
            color: RATIO_COLOR,
        },
    )
}

/// The words and colour of a panel of one quantity over the jobs.
struct OnePanel {
    title: &'static str,
    legend: &'static str,
    y_desc: &'static str,
    /// What the panel says when no job has the quantity, if it is drawn
    /// then.
    none: Option<&'static str>,
    color: RGBColor,
}

/// A panel of the one quantity `of` each point has, with its intervals.
fn draw_one(
    area: &Area,
    points: &[HistoryPoint],
    of: impl Fn(&HistoryPoint) -> Option<Estimate>,
    panel: OnePanel,
) -> Result<(), PlotError> {
    let values: Vec<Placed> = points
        .iter()
        .enumerate()
        .filter_map(|(i, p)| Some(((i + 1) as f64, of(p)?, p.verdict == Verdict::Good)))
        .collect();
    panel_title(area, panel.title, &[(Mark::Line(panel.color, 3), panel.legend)])?;
    if values.is_empty() {
        if let Some(none) = panel.none {
            area.draw_text(
                none,
                &font(14, false, MUTED),
                (LEFT, PANEL_TITLE_HEIGHT as i32 + 20),
            )?;
        }
        return Ok(());
    }
    let (lo, hi) = padded_range(
        values
            .iter()
            .flat_map(|(_, (v, iv), _)| [Some(*v), iv.map(|i| i.0), iv.map(|i| i.1)].into_iter().flatten()),
        0.1,
    );
    let mut chart = job_panel(area, points.len(), panel.y_desc, lo, hi)?;
    draw_estimates(&mut chart, points.len(), &values, panel.color)?;
    Ok(())
}
