//! The fit verdict: whether an identification can be trusted, by documented
//! rules, each reason given as a sentence.
//!
//! | Rule | questionable | poor |
//! |---|---|---|
//! | the identified linkage assembles and its crank turns a full circle | | fails |
//! | the model explains the beam angle: share of its variance explained | | < 99 % |
//! | estimated beam-angle noise, as a share of the beam swing | > 0.5 % | > 2 % |
//! | estimated crank-angle noise | > 1.5 deg | > 5 deg |
//! | systematic misfit: mean normalised residual over 24 crank-angle bins, chi^2 per bin | > 2 | > 5 |
//! | width of the intervals: largest standard error of a length, relative to it | > 1 % | > 5 % |
//! | samples rejected as outliers | > 2 % | > 10 % |
//! | largest length over smallest (an absurd unit) | | > 20 |
//! | a length at the edge of the search box | yes | |
//! | the other rotation fits almost as well (log-likelihood margin) | < 10 | |
//! | the restart criterion never met (paper: f <= Delta; field: a fit as close as a smooth curve's) | yes | |
//! | the result's distance from the best fit of the data, in standard errors (Mahalanobis, 4 lengths) | > 3.08 (the 95 % point) | |
//!
//! The verdict is the worst any rule gives; `good` when none fires.

use std::f64::consts::TAU;

use crate::model::Linkage;

use super::beam_fit::BeamFit;
use super::uncertainty::Uncertainty;

/// How far an identification can be trusted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Verdict {
    /// Every rule passes.
    Good,
    /// Usable with care: read the warnings.
    Questionable,
    /// Not to be used: the data do not support the result.
    Poor,
}

impl Verdict {
    /// The name used in the API.
    pub fn as_str(self) -> &'static str {
        match self {
            Verdict::Good => "good",
            Verdict::Questionable => "questionable",
            Verdict::Poor => "poor",
        }
    }

    /// Parses [`Verdict::as_str`].
    pub fn parse(s: &str) -> Option<Self> {
        [Verdict::Good, Verdict::Questionable, Verdict::Poor]
            .into_iter()
            .find(|v| v.as_str() == s)
    }
}

/// Share of the beam angle's variance the model must explain.
pub const MIN_EXPLAINED: f64 = 0.99;
/// Beam-angle noise as a share of the swing: questionable, poor.
pub const BEAM_NOISE_SHARE: (f64, f64) = (0.005, 0.02);
/// Crank-angle noise (deg): questionable, poor.
pub const CRANK_NOISE_DEG: (f64, f64) = (1.5, 5.0);
/// Crank-angle bins of the misfit test.
pub const MISFIT_BINS: usize = 24;
/// Chi^2 per bin of the misfit test: questionable, poor.
pub const MISFIT_CHI2: (f64, f64) = (2.0, 5.0);
/// Relative standard error of a length: questionable, poor.
pub const RELATIVE_STD_ERROR: (f64, f64) = (0.01, 0.05);
/// Share of samples rejected as outliers: questionable, poor.
pub const OUTLIER_SHARE: (f64, f64) = (0.02, 0.10);
/// Largest over smallest length beyond which a unit is absurd.
pub const MAX_LENGTH_RATIO: f64 = 20.0;
/// The front arm over the rear arm (API Spec 11E's A / C) outside which a
/// unit is questionable: twice as wide each way as the 1.0 to 1.4 of the
/// built-in unit library's units (Guo 2007 Table 12.1, a C-320D-256-120
/// and a Mark II M-912D-365-168). The four-bar's lengths come from the
/// beam angle alone and the front arm from the displacement, so a
/// displacement in feet or inches moves the front arm alone, by 3.28 or
/// 39.4 times, and the fit follows it as well as it follows metres.
pub const FRONT_TO_REAR_ARM: (f64, f64) = (0.5, 3.0);
/// Log-likelihood margin below which the rotation is ambiguous.
pub const ROTATION_MARGIN: f64 = 10.0;
/// Mahalanobis distance from the best fit beyond which a result is
/// questionable: the 95 % point of chi^2 with 4 degrees of freedom, square
/// rooted.
pub const MAX_DISTANCE_FROM_BEST_FIT: f64 = 3.08;

/// A verdict and its reasons.
#[derive(Debug, Clone, PartialEq)]
pub struct Quality {
    /// The verdict.
    pub verdict: Verdict,
    /// One sentence per rule that fired.
    pub reasons: Vec<String>,
}

impl Quality {
    fn new() -> Self {
        Quality {
            verdict: Verdict::Good,
            reasons: Vec::new(),
        }
    }

    /// Makes the verdict at least as bad as `verdict`, for `reason`.
    pub fn flag(&mut self, verdict: Verdict, reason: String) {
        self.verdict = self.verdict.max(verdict);
        self.reasons.push(reason);
    }

    fn grade(&mut self, value: f64, (q, p): (f64, f64), reason: impl FnOnce(&str) -> String) {
        if value > p || value.is_nan() {
            self.flag(Verdict::Poor, reason("poor"));
        } else if value > q {
            self.flag(Verdict::Questionable, reason("questionable"));
        }
    }
}

/// What the rules look at.
pub struct Evidence<'a> {
    /// The identified lengths.
    pub linkage: &'a Linkage,
    /// The front arm, if estimated.
    pub front_arm: Option<f64>,
    /// The beam-angle assessment at the result, if the linkage assembles.
    pub fit: Option<&'a BeamFit>,
    /// Standard errors, if assessed.
    pub uncertainty: Option<&'a Uncertainty>,
    /// Beam angles (deg) and the paper-frame crank angles (rad) of the
    /// samples, for the variance and the misfit bins.
    pub beam_angle_deg: &'a [f64],
    /// Crank angle of each sample in the paper's frame at the result (rad).
    pub crank_angle: &'a [f64],
    /// Lengths at the edge of the search box.
    pub at_edge: Vec<&'static str>,
    /// Log-likelihood margin over the other rotation, if both were tried.
    pub rotation_margin: Option<f64>,
    /// Log-likelihood margin over the beam angle read with the other sign,
    /// if both were tried.
    pub sign_margin: Option<f64>,
    /// Findings that make the result poor whatever the fit: sentences.
    pub contradictions: Vec<String>,
    /// The restart criterion that no run met, if any: a sentence.
    pub unmet: Option<&'static str>,
    /// How far the result lies from the best beam-angle fit of the same
    /// data, in standard errors, if it is not that fit itself.
    pub distance_from_best_fit: Option<f64>,
}

/// Why a front arm `a` (m) is doubtful beside the rear arm `rear` (m):
/// outside [`FRONT_TO_REAR_ARM`] of it, naming the displacement's units
/// that would bring it within.
fn front_arm_doubt(a: f64, rear: f64) -> Option<String> {
    let (lo, hi) = FRONT_TO_REAR_ARM;
    let ratio = a / rear;
    if !ratio.is_finite() || (lo..=hi).contains(&ratio) {
        return None;
    }
    let read_as: Vec<String> = [("feet", 0.3048), ("inches", 0.0254), ("millimetres", 0.001)]
        .into_iter()
        .filter(|(_, m)| (lo..=hi).contains(&(ratio * m)))
        .map(|(unit, m)| format!("read in {unit} it would be {:.3} m", a * m))
        .collect();
    let hint = if read_as.is_empty() {
        "check cycle.displacement_m's unit and scale".to_string()
    } else {
        format!("is cycle.displacement_m in metres? {}", read_as.join(", "))
    };
    Some(format!(
        "The front arm L_A ({a:.3} m, from cycle.displacement_m) is {ratio:.2} times the rear arm L_B \
         ({rear:.3} m), where a pumping unit's front arm is {lo} to {hi} times its rear arm (1.0 to 1.4 in \
         the unit library's API 11E units): {hint}."
    ))
}

/// `value > limit`, counting NaN (no value at all) as over.
fn exceeds(value: f64, limit: f64) -> bool {
    value.is_nan() || value > limit
}

/// Applies the rules: to the result itself, then to its fit of the beam
/// angles, then to its standard errors.
pub fn assess(e: &Evidence) -> Quality {
    let mut q = Quality::new();
    judge_result(&mut q, e);
    let Some(fit) = e.fit else {
        q.flag(
            Verdict::Poor,
            "No fit of the beam angles could be assessed, so the result has no uncertainty.".into(),
        );
        return q;
    };
    judge_fit(&mut q, e, fit);
    judge_uncertainty(&mut q, e);
    q
}

/// The rules on the result whatever its fit: a working, sane linkage
/// inside the search box, runs that met their criterion, clear margins
/// over the other readings, no contradiction.
fn judge_result(q: &mut Quality, e: &Evidence) {
    if let Err(err) = e.linkage.check() {
        q.flag(
            Verdict::Poor,
            format!("The identified linkage is not a working unit: {err}."),
        );
    }
    let lengths: Vec<f64> = e
        .linkage
        .to_vector()
        .into_iter()
        .filter(|v| *v > 0.0)
        .chain(e.front_arm)
        .collect();
    let (lo, hi) = lengths
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), v| (lo.min(*v), hi.max(*v)));
    if exceeds(hi / lo, MAX_LENGTH_RATIO) {
        q.flag(
            Verdict::Poor,
            format!(
                "The identified lengths are absurd: the longest is {:.1} times the shortest (at most {MAX_LENGTH_RATIO} in any real unit).",
                hi / lo
            ),
        );
    }
    if let Some(a) = e.front_arm {
        if let Some(reason) = front_arm_doubt(a, e.linkage.rear_arm) {
            q.flag(Verdict::Questionable, reason);
        }
    }
    for name in &e.at_edge {
        q.flag(
            Verdict::Questionable,
            format!("{name} lies at the edge of the search box: widen options.bounds_ratio or check R_m."),
        );
    }
    if let Some(reason) = e.unmet {
        q.flag(Verdict::Questionable, reason.into());
    }
    if let Some(d) = e.distance_from_best_fit {
        if exceeds(d, MAX_DISTANCE_FROM_BEST_FIT) {
            q.flag(
                Verdict::Questionable,
                format!(
                    "The result lies {d:.1} standard errors from the best fit of these data (at most {MAX_DISTANCE_FROM_BEST_FIT} expected): the method stopped short of it, so its errors exceed its intervals; the field preset reaches it."
                ),
            );
        }
    }
    if let Some(m) = e.rotation_margin {
        if m < ROTATION_MARGIN {
            q.flag(
                Verdict::Questionable,
                format!(
                    "The other rotation fits almost as well (log-likelihood margin {m:.1}, at least {ROTATION_MARGIN} wanted): declare cycle.rotation if it is known."
                ),
            );
        }
    }
    if let Some(m) = e.sign_margin {
        if m < ROTATION_MARGIN {
            q.flag(
                Verdict::Questionable,
                format!(
                    "The beam angle read with the other sign fits almost as well (log-likelihood margin {m:.1}, at least {ROTATION_MARGIN} wanted): declare cycle.beam_angle_positive or unit_class if either is known."
                ),
            );
        }
    }
    for reason in &e.contradictions {
        q.flag(Verdict::Poor, reason.clone());
    }
}

/// The rules on the fit of the beam angles: the variance it explains, the
/// noise it finds, the residuals' pattern and the outliers.
fn judge_fit(q: &mut Quality, e: &Evidence, fit: &BeamFit) {
    let n = e.beam_angle_deg.len() as f64;
    let mean = e.beam_angle_deg.iter().sum::<f64>() / n;
    let var = e
        .beam_angle_deg
        .iter()
        .map(|t| (t - mean) * (t - mean))
        .sum::<f64>()
        / n;
    let res = fit.residual_deg.iter().map(|r| r * r).sum::<f64>() / n;
    let explained = 1.0 - res / var;
    if explained.is_nan() || explained < MIN_EXPLAINED {
        q.flag(
            Verdict::Poor,
            format!(
                "The model explains only {:.1} % of the beam angle's variance (at least {} % wanted): no linkage fits this record.",
                100.0 * explained.max(0.0),
                100.0 * MIN_EXPLAINED
            ),
        );
    }
    let swing = e.beam_angle_deg.iter().fold(f64::NEG_INFINITY, |a, b| a.max(*b))
        - e.beam_angle_deg.iter().fold(f64::INFINITY, |a, b| a.min(*b));
    let share = fit.noise.beam_angle_deg / swing;
    q.grade(share, BEAM_NOISE_SHARE, |_| {
        format!(
            "The beam-angle noise is estimated at {:.3} deg, {:.2} % of the swing (more than {} % is suspect).",
            fit.noise.beam_angle_deg,
            100.0 * share,
            100.0 * BEAM_NOISE_SHARE.0
        )
    });
    q.grade(fit.noise.crank_angle_deg, CRANK_NOISE_DEG, |_| {
        format!(
            "The crank-angle noise is estimated at {:.2} deg (more than {} deg is suspect: is the crank angle interpolated from time?).",
            fit.noise.crank_angle_deg, CRANK_NOISE_DEG.0
        )
    });
    let chi2 = misfit_chi2(&fit.normalized, &fit.inlier, e.crank_angle);
    q.grade(chi2, MISFIT_CHI2, |_| {
        format!(
            "The residuals are systematic: their mean over crank-angle bins gives chi^2 = {chi2:.1} per bin (about 1 when the model fits): the model does not follow the data everywhere."
        )
    });
    let outliers = fit.outliers() as f64 / n;
    q.grade(outliers, OUTLIER_SHARE, |_| {
        format!(
            "{} of {} samples ({:.1} %) were rejected as outliers.",
            fit.outliers(),
            n,
            100.0 * outliers
        )
    });
}

/// The rules on the standard errors: computable, and narrow enough.
fn judge_uncertainty(q: &mut Quality, e: &Evidence) {
    if e.uncertainty.is_some_and(|u| !u.is_finite()) {
        q.flag(
            Verdict::Poor,
            "The standard errors cannot be computed: the data do not determine the dimensions (the fit's \
             information matrix is singular), so the result has no uncertainty."
                .into(),
        );
    } else if let Some(u) = e.uncertainty {
        let l = e.linkage.to_vector();
        let mut worst = (0.0, "");
        for (j, name) in ["link_length", "base_length", "height", "rear_arm"]
            .iter()
            .enumerate()
        {
            let rel = u.lengths[j + 1] / l[j + 1].abs();
            if exceeds(rel, worst.0) {
                worst = (rel, name);
            }
        }
        if let (Some(se), Some(la)) = (u.front_arm, e.front_arm) {
            let rel = se / la.abs();
            if exceeds(rel, worst.0) {
                worst = (rel, "front_arm");
            }
        }
        q.grade(worst.0, RELATIVE_STD_ERROR, |_| {
            format!(
                "The data pin {} down only to {:.2} % (standard error): the intervals are wide.",
                worst.1,
                100.0 * worst.0
            )
        });
    }
}

/// Chi^2 per bin of the inliers' mean normalised residual over
/// [`MISFIT_BINS`] equal bins of crank angle: about 1 for a model that fits,
/// large when the residuals follow the crank angle.
pub fn misfit_chi2(normalized: &[f64], inlier: &[bool], crank_angle: &[f64]) -> f64 {
    let mut sum = [0.0; MISFIT_BINS];
    let mut count = [0usize; MISFIT_BINS];
    for ((z, keep), phi) in normalized.iter().zip(inlier).zip(crank_angle) {
        if *keep {
            let b = ((phi.rem_euclid(TAU) / TAU) * MISFIT_BINS as f64) as usize;
            let b = b.min(MISFIT_BINS - 1);
            sum[b] += z;
            count[b] += 1;
        }
    }
    let used = count.iter().filter(|c| **c > 0).count().max(1);
    let chi2: f64 = sum
        .iter()
        .zip(&count)
        .filter(|(_, c)| **c > 0)
        .map(|(s, c)| s * s / *c as f64)
        .sum();
    chi2 / used as f64
}
