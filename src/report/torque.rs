//! The torque plot: one SVG page with a header and two panels, for the
//! engineer who asks whether the gearbox is overloaded and the unit
//! balanced.
//!
//! - The header gives the peak and minimum net torque with their 95 %
//!   intervals (SI with the inch-pound twin field software shows), the
//!   gearbox loading and the probability that the rating is exceeded, the
//!   counterbalance in use (and where it came from) and the ideal one.
//! - Net, rod and counterbalance torque over API 11E's crank angle (from 12
//!   o'clock in the direction of rotation), the rating's lines at plus and
//!   minus the rating, and the net torque the ideal counterbalance would
//!   give: the gap between the two net curves is what rebalancing buys.
//! - The card, load over polished-rod position, inside its permissible
//!   load envelope (API 11E's net torque solved for the load at each crank
//!   angle, `envelope`'s rearrangement), with the samples that cross it
//!   ringed.

use bpu_ssp_core::torque::units::inch_pounds;
use bpu_ssp_core::torque::{
    analyse_record_with, Card, Extreme, LoadLimits, NotAnalysable, TorqueAnalysis, TorqueUnit,
};

use crate::jobs::model::{Job, JobId, JobInput};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::plot::{
    crank_axis, draw_mesh, fixed, font, padded_range, panel_chart, short_number, signed, text_width,
    truncated, wrapped, Area, CrankAxis, PlotError, GUIDE, INK, LEFT, MUTED,
};

/// The page's width (px).
pub const WIDTH: u32 = 1000;
/// The header's height above its notes (px): the notes' lines, one for the
/// work and as many as the warnings take, add to it.
const HEADER_HEIGHT: u32 = 178;
/// Height of each line of the header's notes (px).
const NOTE_LINE_HEIGHT: u32 = 16;
/// Where the first line of the notes sits (px from the top).
const NOTES_TOP: i32 = 154;
const TORQUE_HEIGHT: u32 = 400;
const CARD_HEIGHT: u32 = 400;

/// Legend label of the net torque.
pub const LEGEND_NET: &str = "net torque";
/// Legend label of the net torque under the ideal counterbalance.
pub const LEGEND_IDEAL: &str = "net, ideal counterbalance";
/// Legend label of the rod's torque.
pub const LEGEND_ROD: &str = "rod TF (W − SU)";
/// Legend label of the counterbalance torque.
pub const LEGEND_COUNTERBALANCE: &str = "counterbalance −M sin(θ + τ)";
/// The header's loading line without a gearbox rating.
pub const NO_RATING: &str =
    "No gearbox rating given (gearbox_rating_n_m or api_designation): the gearbox loading is not computed";

/// Legend label of the gearbox rating lines.
pub const LEGEND_RATING: &str = "± rating";
/// Legend label of the card.
pub const LEGEND_CARD: &str = "card";
/// Legend label of the envelope on the upstroke (a solid line).
pub const LEGEND_ENVELOPE_UP: &str = "permissible load, upstroke";
/// Legend label of the envelope on the downstroke (a dashed line): the
/// two strokes pass the same positions with different torque factors, so
/// their limits are two curves, which may cross.
pub const LEGEND_ENVELOPE_DOWN: &str = "permissible load, downstroke";
/// Legend label of the samples outside the envelope.
pub const LEGEND_OUTSIDE: &str = "outside the envelope";

const NET_COLOR: RGBColor = RGBColor(20, 20, 20);
const IDEAL_COLOR: RGBColor = RGBColor(44, 130, 60);
const ROD_COLOR: RGBColor = RGBColor(31, 119, 180);
const COUNTERBALANCE_COLOR: RGBColor = RGBColor(148, 103, 189);
/// The rating and the envelope: the limits, in one colour.
pub const LIMIT_COLOR: RGBColor = RGBColor(214, 39, 40);
const CARD_COLOR: RGBColor = RGBColor(31, 119, 180);

/// Room above each chart for its title, note and legend (px).
const TITLE_HEIGHT: u32 = 62;

/// A legend's mark.
#[derive(Clone, Copy)]
enum Mark {
    /// A line of this colour and width (px).
    Line(RGBColor, u32),
    /// A dashed line of this colour: dashes of `.1` px with gaps of `.2` px.
    Dashed(RGBColor, i32, i32),
    /// A ring of this colour.
    Ring(RGBColor),
}

/// A panel's title, with a note at its right, and its legend on a line
/// of its own under them: five entries do not fit beside a title.
fn panel_head(area: &Area, title: &str, note: &str, legend: &[(Mark, &str)]) -> Result<(), PlotError> {
    area.draw_text(title, &font(16, true, INK), (LEFT, 10))?;
    let right = area.dim_in_pixel().0 as i32 - 25;
    area.draw_text(note, &font(13, false, MUTED), (right - text_width(note, 13), 12))?;
    const MARK_WIDTH: i32 = 22;
    let (mut x, y) = (LEFT + 60, 44);
    for (mark, label) in legend {
        match *mark {
            Mark::Line(c, width) => area.draw(&PathElement::new(
                vec![(x, y), (x + MARK_WIDTH, y)],
                c.stroke_width(width),
            ))?,
            Mark::Dashed(c, dash, gap) => {
                let mut k = 0;
                while k < MARK_WIDTH {
                    let end = (k + dash).min(MARK_WIDTH);
                    area.draw(&PathElement::new(
                        vec![(x + k, y), (x + end, y)],
                        c.stroke_width(1),
                    ))?;
                    k += dash + gap;
                }
            }
            Mark::Ring(c) => area.draw(&Circle::new((x + MARK_WIDTH / 2, y), 5, c.stroke_width(2)))?,
        }
        area.draw_text(label, &font(13, false, INK), (x + MARK_WIDTH + 8, y - 8))?;
        x += MARK_WIDTH + 8 + text_width(label, 13) + 26;
    }
    Ok(())
}

/// Characters per line of the notes under the header (what fits the
/// page's width at their size).
const NOTE_LINE_CHARS: usize = 150;

/// The rating's dashes and gaps (px).
const RATING_DASH: (i32, i32) = (8, 5);
/// The downstroke envelope's dashes and gaps (px): shorter than the
/// rating's, so that neither is taken for the other.
const DOWNSTROKE_DASH: (i32, i32) = (4, 3);

/// The torque plot of one card: `caption` names the well or the job.
pub fn torque_plot_svg(
    caption: &str,
    unit: &TorqueUnit,
    card: &Card,
    analysis: &TorqueAnalysis,
) -> Result<String, PlotError> {
    let mut svg = String::new();
    {
        // Every warning is shown, whole: the header grows by their lines.
        let notes = notes(analysis);
        let header_height = HEADER_HEIGHT + NOTE_LINE_HEIGHT * notes.len().saturating_sub(1) as u32;
        let height = header_height + TORQUE_HEIGHT + CARD_HEIGHT;
        let root = SVGBackend::with_string(&mut svg, (WIDTH, height)).into_drawing_area();
        root.fill(&WHITE)?;
        let (header, rest) = root.split_vertically(header_height);
        let (torque, card_area) = rest.split_vertically(TORQUE_HEIGHT);
        draw_header(&header, caption, analysis, &notes)?;
        draw_torque(&torque, analysis, card.closed_by_first_sample())?;
        draw_card(&card_area, unit, card, analysis)?;
        root.present()?;
    }
    Ok(svg)
}

/// A torque in kN m with its inch-pound twin in thousands of in-lb.
fn torque_text(n_m: f64) -> String {
    format!(
        "{} kN·m ({} k in-lb)",
        fixed(n_m / 1e3, 2),
        fixed(inch_pounds(n_m) / 1e3, 1)
    )
}

fn extreme_line(name: &str, e: &Extreme) -> String {
    let (lo, hi) = e.interval_95_n_m;
    format!(
        "{name} {} at θ = {}° · ± {} kN·m (1 s.e.) · 95 % interval {} to {} kN·m",
        torque_text(e.net_torque_n_m),
        fixed(e.crank_angle_deg, 0),
        fixed(e.std_error_n_m / 1e3, 2),
        fixed(lo / 1e3, 2),
        fixed(hi / 1e3, 2)
    )
}

/// The lines under the header: the work and power, then every warning of
/// the analysis, each from a line of its own and wrapped.
fn notes(a: &TorqueAnalysis) -> Vec<String> {
    let w = &a.work;
    let power = match (w.strokes_per_minute, w.polished_rod_power_w) {
        (Some(spm), Some(p)) => format!(
            " · {} strokes/min · polished-rod power {} kW",
            fixed(spm, 2),
            fixed(p / 1e3, 2)
        ),
        _ => String::new(),
    };
    let inertia = if a.inertia_included {
        "articulating inertia included"
    } else {
        "articulating inertia omitted"
    };
    let work = format!(
        "Polished-rod work {} kJ per stroke{power} · {inertia}",
        fixed(w.polished_rod_work_per_stroke_j / 1e3, 1)
    );
    std::iter::once(&work)
        .chain(&a.warnings)
        .flat_map(|text| wrapped(text, NOTE_LINE_CHARS, usize::MAX))
        .collect()
}

fn draw_header(area: &Area, caption: &str, a: &TorqueAnalysis, notes: &[String]) -> Result<(), PlotError> {
    area.draw_text(&truncated(caption, 80), &font(20, true, INK), (LEFT, 12))?;
    let (line, colour) = match &a.loading {
        Some(loading) => {
            let over = loading.probability_exceeds;
            (
                format!(
                    "Gearbox loading {} % of the {} rating · probability the rating is exceeded {} %",
                    fixed(loading.loading_percent, 0),
                    torque_text(loading.rating_n_m),
                    fixed(100.0 * over, 1)
                ),
                if loading.loading_percent > 100.0 || over > 0.05 {
                    LIMIT_COLOR
                } else {
                    INK
                },
            )
        }
        None => (NO_RATING.to_string(), INK),
    };
    area.draw_text(&line, &font(16, true, colour), (LEFT, 42))?;
    area.draw_text(&extreme_line("Peak", &a.peak), &font(14, false, INK), (LEFT, 68))?;
    area.draw_text(
        &extreme_line("Minimum", &a.minimum),
        &font(14, false, INK),
        (LEFT, 88),
    )?;
    let cb = &a.counterbalance;
    let source = match (&cb.fit, &cb.implied) {
        (Some(f), _) => format!(
            "estimated from motor power, ± {} kN·m and ± {}°",
            fixed(f.std_error_moment_n_m / 1e3, 2),
            fixed(f.std_error_offset_deg, 1)
        ),
        (None, Some(i)) => format!(
            "implied by the load method's fit, ± {} kN·m{}",
            fixed(i.std_error_moment_n_m / 1e3, 2),
            i.std_error_offset_deg
                .map_or(String::new(), |se| format!(" and ± {}°", fixed(se, 1)))
        ),
        (None, None) => "declared".to_string(),
    };
    area.draw_text(
        &format!(
            "Counterbalance M {} at τ = {}° ({source})",
            torque_text(cb.used.max_moment_n_m()),
            fixed(cb.used.offset_deg(), 1)
        ),
        &font(14, false, INK),
        (LEFT, 112),
    )?;
    let ideal = &a.ideal.ideal;
    area.draw_text(
        &format!(
            "Ideal M {} ({} kN·m) gives a peak of {} against {} now",
            torque_text(ideal.max_moment_n_m),
            signed(ideal.change_n_m / 1e3, 2),
            torque_text(ideal.peak_net_torque_n_m),
            torque_text(ideal.present_peak_net_torque_n_m)
        ),
        &font(14, false, IDEAL_COLOR),
        (LEFT, 132),
    )?;
    for (k, text) in notes.iter().enumerate() {
        area.draw_text(
            text,
            &font(12, false, MUTED),
            (LEFT, NOTES_TOP + NOTE_LINE_HEIGHT as i32 * k as i32),
        )?;
    }
    Ok(())
}

/// The points `(x, y)` of a path split where the crank angle goes round
/// (a jump of more than half a turn), so that no line is drawn across the
/// panel from 360 deg back to 0.
fn turns_of(points: impl Iterator<Item = (f64, f64)>) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    for p in points.filter(|p| p.0.is_finite() && p.1.is_finite()) {
        match out.last_mut() {
            Some(current) if current.last().is_none_or(|q| (p.0 - q.0).abs() <= 180.0) => current.push(p),
            _ => out.push(vec![p]),
        }
    }
    out.retain(|p| p.len() > 1);
    out
}

type TorqueChart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<CrankAxis, RangedCoordf64>>;

fn lines(
    chart: &mut TorqueChart<'_, '_>,
    paths: Vec<Vec<(f64, f64)>>,
    style: ShapeStyle,
) -> Result<(), PlotError> {
    for path in paths {
        chart.draw_series(LineSeries::new(path, style))?;
    }
    Ok(())
}

fn draw_torque(area: &Area, a: &TorqueAnalysis, closed: bool) -> Result<(), PlotError> {
    let mut legend = vec![
        (Mark::Line(NET_COLOR, 2), LEGEND_NET),
        (Mark::Line(IDEAL_COLOR, 2), LEGEND_IDEAL),
        (Mark::Line(ROD_COLOR, 1), LEGEND_ROD),
        (Mark::Line(COUNTERBALANCE_COLOR, 1), LEGEND_COUNTERBALANCE),
    ];
    if a.loading.is_some() {
        legend.push((
            Mark::Dashed(LIMIT_COLOR, RATING_DASH.0, RATING_DASH.1),
            LEGEND_RATING,
        ));
    }
    panel_head(
        area,
        "Gearbox torque over crank angle",
        "net = rod + counterbalance; positive while the gearbox drives the crank",
        &legend,
    )?;
    let ideal_cb = a.counterbalance.used.with_moment(a.ideal.ideal.max_moment_n_m);
    let kilo = |v: f64| v / 1e3;
    let ideal_net = |s: &bpu_ssp_core::torque::TorqueSample| {
        s.net_torque_n_m - s.counterbalance_torque_n_m + ideal_cb.torque_n_m(s.crank_angle_deg)
    };
    let ratings: Vec<f64> = a
        .loading
        .iter()
        .flat_map(|l| [kilo(l.rating_n_m), -kilo(l.rating_n_m)])
        .collect();
    let (lo, hi) = padded_range(
        a.samples
            .iter()
            .flat_map(|s| {
                [
                    s.net_torque_n_m,
                    s.rod_torque_n_m,
                    s.counterbalance_torque_n_m,
                    ideal_net(s),
                ]
            })
            .map(kilo)
            .chain(ratings.iter().copied()),
        0.05,
    );
    let mut chart = panel_chart(area, TITLE_HEIGHT).build_cartesian_2d(crank_axis(), lo..hi)?;
    draw_mesh(
        chart
            .configure_mesh()
            .x_desc("API crank angle θ from 12 o'clock in the direction of rotation (deg)")
            .y_desc("torque (kN·m)")
            .x_label_formatter(&|x| format!("{x:.0}"))
            .y_label_formatter(&|y| short_number(*y)),
    )?;
    chart.draw_series(LineSeries::new(
        vec![(0.0, 0.0), (360.0, 0.0)],
        GUIDE.stroke_width(1),
    ))?;
    for &r in &ratings {
        chart.draw_series(DashedLineSeries::new(
            vec![(0.0, r), (360.0, r)],
            RATING_DASH.0 as u32,
            RATING_DASH.1 as u32,
            LIMIT_COLOR.stroke_width(1),
        ))?;
    }
    // A card of one turn closed by its first sample runs on to 360 deg.
    let closing = closed.then(|| a.samples.first()).flatten();
    let series = |f: &dyn Fn(&bpu_ssp_core::torque::TorqueSample) -> f64| {
        // After the last sample the first comes again, a turn on unless
        // the record wrapped past 360 deg on the way.
        let end = closing.map(|s| {
            let last = a.samples.last().map_or(0.0, |l| l.crank_angle_deg);
            let turn = if last > s.crank_angle_deg { 360.0 } else { 0.0 };
            (s.crank_angle_deg + turn, kilo(f(s)))
        });
        turns_of(
            a.samples
                .iter()
                .map(|s| (s.crank_angle_deg, kilo(f(s))))
                .chain(end),
        )
    };
    lines(
        &mut chart,
        series(&|s| s.counterbalance_torque_n_m),
        COUNTERBALANCE_COLOR.stroke_width(1),
    )?;
    lines(
        &mut chart,
        series(&|s| s.rod_torque_n_m),
        ROD_COLOR.stroke_width(1),
    )?;
    lines(&mut chart, series(&ideal_net), IDEAL_COLOR.stroke_width(2))?;
    lines(
        &mut chart,
        series(&|s| s.net_torque_n_m),
        NET_COLOR.stroke_width(2),
    )?;
    for e in [&a.peak, &a.minimum] {
        let (lo, hi) = e.interval_95_n_m;
        let x = e.crank_angle_deg;
        chart.draw_series(LineSeries::new(
            vec![(x, kilo(lo)), (x, kilo(hi))],
            NET_COLOR.stroke_width(3),
        ))?;
        chart.draw_series(std::iter::once(
            EmptyElement::at((x, kilo(e.net_torque_n_m)))
                + Circle::new((0, 0), 4, NET_COLOR.filled())
                + Text::new(
                    format!("{:.1}", kilo(e.net_torque_n_m)),
                    (7, if e.net_torque_n_m >= 0.0 { -18 } else { 4 }),
                    font(12, true, NET_COLOR),
                ),
        ))?;
    }
    Ok(())
}

fn draw_card(area: &Area, unit: &TorqueUnit, card: &Card, a: &TorqueAnalysis) -> Result<(), PlotError> {
    let crossings = a.envelope.as_ref().map(|e| e.crossings()).unwrap_or_default();
    let note = if a.envelope.is_none() {
        "No gearbox rating was given, so there is no permissible load envelope to draw.".to_string()
    } else if crossings.is_empty() {
        "The whole card is inside the envelope: the net torque stays within the rating.".to_string()
    } else {
        format!(
            "{} of {} samples outside the envelope: the net torque exceeds the rating there.",
            crossings.len(),
            card.len()
        )
    };
    let kilo = |v: f64| v / 1e3;
    let position = |deg: f64| unit.position(deg);
    let card_points: Vec<(f64, f64)> = card
        .crank_angle_deg()
        .iter()
        .zip(card.load_n())
        .map(|(&deg, &w)| (position(deg), kilo(w)))
        .collect();
    let (load_lo, load_hi) = padded_range(card_points.iter().map(|p| p.1), 0.0);
    // The envelope runs off to infinity at the dead centres (TF -> 0): the
    // panel shows a band of the card's own span around it.
    let span = (load_hi - load_lo).max(1.0);
    let (lo, hi) = (load_lo - 0.6 * span, load_hi + 0.6 * span);
    let (x_lo, x_hi) = padded_range(card_points.iter().map(|p| p.0), 0.03);
    let (up, down) = envelope_paths(a, &position, |v| v > lo && v < hi);
    // A legend entry only for a curve the panel shows: the envelope of a
    // well-balanced unit may lie wholly outside the band.
    let mut legend = vec![(Mark::Line(CARD_COLOR, 2), LEGEND_CARD)];
    if !up.is_empty() {
        legend.push((Mark::Line(LIMIT_COLOR, 1), LEGEND_ENVELOPE_UP));
    }
    if !down.is_empty() {
        legend.push((
            Mark::Dashed(LIMIT_COLOR, DOWNSTROKE_DASH.0, DOWNSTROKE_DASH.1),
            LEGEND_ENVELOPE_DOWN,
        ));
    }
    let title = match &a.envelope {
        Some(_) => {
            legend.push((Mark::Ring(LIMIT_COLOR), LEGEND_OUTSIDE));
            "Card inside the permissible load envelope"
        }
        None => "Card",
    };
    panel_head(area, title, &note, &legend)?;
    let mut chart = panel_chart(area, TITLE_HEIGHT).build_cartesian_2d(x_lo..x_hi, lo..hi)?;
    draw_mesh(
        chart
            .configure_mesh()
            .x_desc("polished-rod position above the bottom of the stroke (m)")
            .y_desc("polished-rod load (kN)")
            .x_label_formatter(&|x| short_number(*x))
            .y_label_formatter(&|y| short_number(*y)),
    )?;
    for path in up {
        chart.draw_series(LineSeries::new(path, LIMIT_COLOR.stroke_width(1)))?;
    }
    for path in down {
        chart.draw_series(DashedLineSeries::new(
            path,
            DOWNSTROKE_DASH.0 as u32,
            DOWNSTROKE_DASH.1 as u32,
            LIMIT_COLOR.stroke_width(1),
        ))?;
    }
    let mut closed = card_points.clone();
    if card.closed_by_first_sample() {
        if let Some(first) = card_points.first() {
            closed.push(*first);
        }
    }
    chart.draw_series(LineSeries::new(closed, CARD_COLOR.stroke_width(2)))?;
    chart.draw_series(
        crossings
            .iter()
            .filter_map(|&i| card_points.get(i))
            .map(|&p| Circle::new(p, 5, LIMIT_COLOR.stroke_width(2))),
    )?;
    Ok(())
}

/// A curve's points on a chart.
type Path = Vec<(f64, f64)>;

/// The envelope's curves `(upstroke, downstroke)` as paths of `(position
/// (m), load (kN))`, one turn in crank-angle order, each path a run of one
/// stroke's largest or smallest permitted load where `shown` holds. The up
/// and the down stroke pass the same positions with different torque
/// factors, so each has limits of its own.
fn envelope_paths(
    a: &TorqueAnalysis,
    position: &dyn Fn(f64) -> f64,
    shown: impl Fn(f64) -> bool,
) -> (Vec<Path>, Vec<Path>) {
    let mut limits = a.envelope.as_ref().map(|e| e.samples.clone()).unwrap_or_default();
    limits.sort_by(|p, q| p.crank_angle_deg.total_cmp(&q.crank_angle_deg));
    limits.dedup_by(|p, q| (p.crank_angle_deg - q.crank_angle_deg).abs() < 1e-9);
    let (mut up, mut down) = (Vec::new(), Vec::new());
    for pick in [
        (|l: &LoadLimits| l.max_load_n) as fn(&LoadLimits) -> Option<f64>,
        |l| l.min_load_n,
    ] {
        // The stroke of the path being built (true: up) and its points.
        let mut path: Option<(bool, Path)> = None;
        let mut flush = |path: &mut Option<(bool, Path)>| {
            if let Some((upstroke, points)) = path.take().filter(|(_, p)| p.len() > 1) {
                if upstroke {
                    up.push(points);
                } else {
                    down.push(points);
                }
            }
        };
        for l in &limits {
            let upstroke = l.torque_factor_m > 0.0;
            let value = pick(l).map(|w| w / 1e3).filter(|v| shown(*v));
            match (value, &mut path) {
                (Some(v), Some((stroke, points))) if *stroke == upstroke => {
                    points.push((position(l.crank_angle_deg), v))
                }
                (Some(v), _) => {
                    flush(&mut path);
                    path = Some((upstroke, vec![(position(l.crank_angle_deg), v)]));
                }
                (None, _) => flush(&mut path),
            }
        }
        flush(&mut path);
    }
    (up, down)
}

/// The torque plot of a succeeded job with an analysed torque: the
/// analysis computed again from its record on the unit it identified (the
/// per-sample rows the job does not keep), captioned with the well and the
/// job.
pub fn job_torque_plot_svg(job: &Job, input: &JobInput) -> Result<String, JobTorquePlotError> {
    let r = job
        .result
        .as_deref()
        .ok_or(JobTorquePlotError::NoResult(job.id))?;
    let record = input
        .torque
        .as_ref()
        .ok_or(JobTorquePlotError::NoLoadChannel(job.id))?;
    let measurements = input
        .measurements_as_run(r.crank_angle.as_ref())
        .map_err(|e| PlotError::CrankAngle(job.id, e))?;
    let implied = input.implied_drive(r.crank_angle.as_ref());
    let analysed = analyse_record_with(&r.identification, measurements.crank_angle_deg(), record, implied)?;
    let well = job.well_id.as_deref().unwrap_or("unnamed well");
    let unit = match &record.data().designation {
        Some(d) => format!(" ({d})"),
        None => String::new(),
    };
    let caption = format!("Torque of well {well}{unit}, job {}", job.id);
    Ok(torque_plot_svg(
        &caption,
        &analysed.unit,
        &analysed.card,
        &analysed.analysis,
    )?)
}

/// Why a job's torque plot could not be drawn: the route checks that the
/// job has an analysed torque first, so each is a bug or a record changed
/// under it.
#[derive(Debug, Clone, thiserror::Error)]
pub enum JobTorquePlotError {
    /// The job has no result.
    #[error("job {0} has no result")]
    NoResult(JobId),
    /// The job's record has no load channel.
    #[error("job {0}'s record has no load channel")]
    NoLoadChannel(JobId),
    /// The analysis of its record failed.
    #[error(transparent)]
    Analysis(#[from] NotAnalysable),
    /// The drawing failed.
    #[error(transparent)]
    Drawing(#[from] PlotError),
}

#[cfg(test)]
mod tests {
    use bpu_ssp_core::model::{LeverClass, Linkage, PumpingUnit, Rotation};
    use bpu_ssp_core::torque::units::newtons;
    use bpu_ssp_core::torque::{
        analyse, simulate, Card, Counterbalance, CounterbalanceSource, Designation, RodString, Simulation,
        TorqueInput, Well,
    };

    use super::*;

    const INCH: f64 = 0.0254;

    /// A C-320D-256-120 on its 42 in hole (A 155, C 111.06, I 111.02,
    /// H - G 135.99, P 132.01, R 42.01 in, as a manufacturer's catalogue
    /// quotes it) pumping 1,200 m of 7/8 and 3/4 in rods.
    fn case(moment_n_m: f64) -> (TorqueUnit, Card, TorqueAnalysis) {
        case_rated(moment_n_m, true)
    }

    /// [`case`], its unit's designation (and so its ratings) given or not.
    fn case_rated(moment_n_m: f64, rated: bool) -> (TorqueUnit, Card, TorqueAnalysis) {
        let k = (111.02f64.powi(2) + 135.99f64.powi(2)).sqrt();
        let unit = PumpingUnit {
            linkage: Linkage {
                crank_radius: 42.01 * INCH,
                link_length: 132.01 * INCH,
                base_length: k * INCH,
                height: 135.99 * INCH,
                rear_arm: 111.06 * INCH,
            },
            front_arm: 155.0 * INCH,
        };
        let unit = TorqueUnit::new(unit, LeverClass::I, Rotation::Clockwise, newtons(450.0)).unwrap();
        let (rods, well) = (RodString::example(), Well::EXAMPLE);
        let sim = Simulation {
            strokes_per_minute: 7.0,
            ..Simulation::DEFAULT
        };
        let s = simulate(&unit, &rods, &well, &sim).unwrap();
        let card = Card::new(s.polished_rod_load_n, s.crank_angle_deg, s.time_s).unwrap();
        let input = TorqueInput {
            designation: rated.then(|| Designation::parse("C-320D-256-120").unwrap()),
            ..TorqueInput::new(
                unit,
                card.clone(),
                CounterbalanceSource::Declared(Counterbalance::new(moment_n_m, 0.0).unwrap()),
            )
        };
        let analysis = analyse(&input).unwrap();
        (unit, card, analysis)
    }

    #[test]
    fn the_torque_plot_names_each_curve_and_rings_every_sample_outside_the_envelope() {
        // Far too little counterbalance: the upstroke overloads the gearbox.
        let (unit, card, analysis) = case(5_000.0);
        assert!(
            !analysis.envelope.as_ref().unwrap().crossings().is_empty(),
            "the case must cross its envelope"
        );
        let svg = torque_plot_svg("Well W-1", &unit, &card, &analysis).unwrap();
        for label in [
            LEGEND_NET,
            LEGEND_IDEAL,
            LEGEND_ROD,
            LEGEND_RATING,
            LEGEND_CARD,
            LEGEND_ENVELOPE_UP,
            LEGEND_ENVELOPE_DOWN,
        ] {
            assert!(svg.contains(label), "the legend names {label:?}");
        }
        let rings = svg.matches(r#"r="5""#).count();
        // The legend's ring is one more.
        assert_eq!(rings, analysis.envelope.as_ref().unwrap().crossings().len() + 1);
        assert!(svg.contains("outside the envelope: the net torque exceeds the rating there"));
    }

    #[test]
    fn a_card_inside_its_envelope_is_said_to_be_so_and_has_no_ring_but_the_legends() {
        let (unit, card, analysis) = case(0.0);
        let (unit, card, analysis) = {
            let ideal = analysis.ideal.ideal.max_moment_n_m;
            let _ = (unit, card);
            case(ideal)
        };
        assert!(analysis.envelope.as_ref().unwrap().crossings().is_empty());
        let svg = torque_plot_svg("Well W-1", &unit, &card, &analysis).unwrap();
        assert_eq!(svg.matches(r#"r="5""#).count(), 1);
        assert!(svg.contains("The whole card is inside the envelope"));
    }

    #[test]
    fn a_plot_without_a_gearbox_rating_says_so_and_draws_neither_the_rating_nor_the_envelope() {
        let (unit, card, analysis) = case_rated(5_000.0, false);
        assert!(analysis.loading.is_none() && analysis.envelope.is_none());
        let svg = torque_plot_svg("Well W-1", &unit, &card, &analysis).unwrap();
        assert!(svg.contains("No gearbox rating given"), "the header says why");
        assert!(svg.contains("no permissible load envelope to draw"));
        for label in [
            LEGEND_RATING,
            LEGEND_ENVELOPE_UP,
            LEGEND_ENVELOPE_DOWN,
            LEGEND_OUTSIDE,
        ] {
            assert!(!svg.contains(label), "no legend for {label:?}");
        }
        // The card and the torques are drawn as with a rating.
        for label in [LEGEND_NET, LEGEND_IDEAL, LEGEND_ROD, LEGEND_CARD] {
            assert!(svg.contains(label), "the legend names {label:?}");
        }
        assert_eq!(svg.matches(r#"r="5""#).count(), 0);
    }
}
