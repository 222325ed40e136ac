//! The peak and the minimum of the net torque, each with a standard error
//! and a 95 % interval, and the gear reducer's loading against its rating.
//!
//! # The estimate
//!
//! The largest sample of a noisy card overstates the peak: it is the
//! largest of many draws of noise around it. So the extremes are found in
//! two steps, the samples of every turn of the record pooled by crank
//! angle:
//!
//! 1. locate: the net torque smoothed at every [`GRID_STEP_DEG`] by a
//!    least-squares quadratic in crank angle over +-[`LOCATE_HALF_WINDOW_DEG`];
//!    its local extremes are the curve's bumps;
//! 2. measure: at each bump, the vertex of a least-squares quadratic over
//!    +-[`PEAK_HALF_WINDOW_DEG`] about it.
//!
//! Measuring in a window that the noise itself placed (the top of a
//! narrowly smoothed curve, or a window moved toward its own vertex) lifts
//! the estimate: over 400 seeded cards with 600 N of load noise, by half a
//! standard error. Locating with the wider smoothing leaves a lift of a
//! few percent of one. The narrow quadratic rounds a smooth peak by a few
//! N m (a harmonic of order k and amplitude A by about `A (k h)^4 / 280`,
//! h the half window in radians) and a corner of the curve, where the
//! valves act, by more.
//!
//! The vertex's value is a linear combination `sum c_j T_j`
//! of the samples' torques, so its errors propagate exactly to first order
//! (the delta method):
//!
//! - from the samples' own noise: the load channel's sigma_W (estimated
//!   from the card by [`super::card::Card::load_noise_n`], or declared) and,
//!   when the angles are readings, the readings' sigma_theta through the
//!   load's slope W' ([`CrankAngleNoise`]): `sum c_j^2 TF_j^2 (sigma_W^2 +
//!   W'_j^2 sigma_theta^2)`;
//! - from the geometry, with `C` the covariance of `[L, P, H, L_B, L_A]`
//!   and `g = sum c_j (W_j - SU) grad TF_j` (the gradient of the torque
//!   factor by central differences in each length, the crank radius held
//!   at R_m): `g^T C g`;
//! - from a counterbalance estimated from motor power, with the covariance
//!   of `(M cos tau, M sin tau, SU)`: the same quadratic form with the
//!   derivatives `-(sin theta_j, cos theta_j, TF_j)`.
//!
//! The three are independent, so their variances add.
//!
//! # A top sharper than the window
//!
//! A rod-string card turns corners where the valves act, and a net torque
//! whose top is such a corner is rounded off by any quadratic over +-10
//! deg: on the Gibbs card of the record tests, by 1.1 kN m of a 29.2 kN m
//! top. Where it matters is told by the fit itself: the window's residual
//! sum of squares against what the samples' noise alone leaves, `sum
//! var_j (1 - h_jj)` (h_jj the fit's leverage), the chi-square's
//! expectation. Residuals beyond it by three of its standard deviations
//! (`sqrt(2 / (n - 3))` of it) and by more than [`ROUNDING_TOLERANCE`] of
//! the extreme's torque in root mean square call the top a corner, and a
//! corner is measured again: located by the highest point, within
//! +-[`CORNER_SEARCH_DEG`] of the wide smoothing's top, of a quadratic
//! smoothing over +-[`CORNER_LOCATE_HALF_WINDOW_DEG`], then measured by a
//! kinked quadratic over +-[`CORNER_HALF_WINDOW_DEG`] (two slopes meeting
//! at a kink placed by least squares, and a common curvature), whose top
//! is the estimate; [`Extreme::corner`] keeps what the quadratic gave. On
//! the drive simulator's cards the quadratic was up to 39 % low, the
//! corner's fit 7 % low to 2.5 % high. Where the kinked fit too leaves
//! residuals beyond the noise, the extreme has a `misfit_n_m`: the
//! analysis warns that the estimate and its interval round a corner off,
//! and a record whose corner sample exceeds the rating while the estimate
//! does not is at most questionable. The switch is taken on that test
//! alone, which smooth tops seldom fail; a weaker one would be taken by
//! their noise. Narrowing the quadratic's window about the vertex instead
//! was tried and rejected: where it stops depends on the noise, and it
//! wandered off corners it did not straddle.
//!
//! # Several tops
//!
//! A balanced unit has its upstroke and downstroke peaks close by design,
//! and noise can make either the larger: the largest of several estimates
//! is then lifted, and the interval of the top one alone misses the truth
//! too often. So every other bump of the smoothed curve whose 95 %
//! interval reaches the top's is kept as a competitor, and with K
//! candidates the interval is simultaneous: each candidate's bounds
//! `T_k -+ z se_k` with `Phi(z) = 0.975^(1/K)`, so that all hold with at
//! least 95 %, and the true extreme lies between the largest lower bound
//! and the largest upper bound. With one top (K = 1) this is `T -+ 1.96
//! se`.
//!
//! # The probability of exceeding the rating
//!
//! By the normal approximation: the probability that the top or a
//! competitor lies above the rating in truth, `1 - prod_k Phi((rating -
//! T_k) / se_k)`, the candidates taken as independent (their windows do
//! not overlap); the minimum's below minus the rating likewise, and the two
//! combined as independent.

use crate::shown::Shown;
use nalgebra::{Matrix3, Matrix4, Vector3, Vector4};

use crate::identify::input::InputError;
use crate::identify::uncertainty::Z_95;
use crate::model::angles::wrap_pi;

use super::card::Card;
use super::net::{TorqueSample, TorqueUnit};

/// Half the width of the window the peak's quadratic is fitted over (deg).
pub const PEAK_HALF_WINDOW_DEG: f64 = 10.0;
/// Half the width of the window of the wider smoothing that locates the
/// extremes (deg).
pub const LOCATE_HALF_WINDOW_DEG: f64 = 25.0;
/// The span, as a fraction of the card's samples, on either side of a
/// sample over which the load's slope is taken: about 1.5 deg of a card of
/// hundreds of samples per turn.
pub const SLOPE_SPAN: f64 = 1.0 / 240.0;
/// The root-mean-square misfit, as a fraction of the extreme's torque,
/// that the quadratic may leave beyond the samples' noise before the
/// extreme is said to be rounded off.
pub const ROUNDING_TOLERANCE: f64 = 0.002;
/// Half the window of the kinked quadratic that measures a corner (deg).
pub const CORNER_HALF_WINDOW_DEG: f64 = 5.0;
/// Half the window of the narrow smoothing that locates a corner (deg).
pub const CORNER_LOCATE_HALF_WINDOW_DEG: f64 = 3.0;
/// How far from the wide smoothing's top a corner is sought (deg).
pub const CORNER_SEARCH_DEG: f64 = 20.0;
/// How far from the window's centre the kinked quadratic's kink may lie,
/// as a fraction of the half window.
pub const KINK_REACH: f64 = 0.6;
/// The step of the kink's placement (deg).
pub const KINK_STEP_DEG: f64 = 0.25;
/// Fewest samples the quadratic is fitted to; with fewer the extreme
/// sample itself is the estimate.
pub const MIN_WINDOW_SAMPLES: usize = 5;

/// The field of the API that holds the covariance of the lengths.
pub const COVARIANCE_FIELD: &str = "geometry_covariance_m2";

/// The covariance of the identified lengths `[L, P, H, L_B, L_A]` (m^2):
/// the four-bar's lengths as [`crate::identify::uncertainty::length_covariance`]
/// gives them (the crank radius's uncertainty included by the scale of eq
/// 15) and the front arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LengthCovariance {
    matrix: [[f64; 5]; 5],
}

impl LengthCovariance {
    /// No uncertainty: the lengths are known.
    pub const ZERO: LengthCovariance = LengthCovariance {
        matrix: [[0.0; 5]; 5],
    };

    /// Checks the matrix: finite, symmetric (to 1e-9 of its largest
    /// diagonal entry), and positive semidefinite (no eigenvalue below
    /// -1e-9 of the largest).
    pub fn new(matrix: [[f64; 5]; 5]) -> Result<Self, InputError> {
        for (i, row) in matrix.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                if !v.is_finite() {
                    return Err(InputError::at(
                        COVARIANCE_FIELD,
                        5 * i + j,
                        format!("entry ({i}, {j}) must be a finite number, got {}", Shown(*v)),
                    ));
                }
            }
        }
        let scale = (0..5).map(|i| matrix[i][i].abs()).fold(0.0, f64::max);
        let pairs = (0..5).flat_map(|i| (0..i).map(move |j| (i, j)));
        for (i, j) in pairs {
            if (matrix[i][j] - matrix[j][i]).abs() > 1e-9 * scale {
                return Err(InputError::at(
                    COVARIANCE_FIELD,
                    5 * i + j,
                    format!(
                        "must be symmetric, got ({i}, {j}) = {} and ({j}, {i}) = {}",
                        matrix[i][j], matrix[j][i]
                    ),
                ));
            }
        }
        let m = nalgebra::Matrix5::from_fn(|i, j| matrix[i][j]);
        let smallest = m.symmetric_eigenvalues().min();
        if smallest < -1e-9 * scale {
            return Err(InputError::new(
                COVARIANCE_FIELD,
                format!(
                    "must be positive semidefinite (a covariance of [L, P, H, L_B, L_A] in m^2), got an \
                     eigenvalue of {smallest:e}"
                ),
            ));
        }
        Ok(LengthCovariance { matrix })
    }

    /// Uncorrelated lengths with these standard errors (m). The lengths of
    /// one identification are correlated (P and H strongly), so this
    /// misstates the geometry's share unless the errors come from
    /// independent measurements.
    pub fn from_standard_errors(std_errors_m: [f64; 5]) -> Result<Self, InputError> {
        LengthCovariance::new(std::array::from_fn(|i| {
            std::array::from_fn(|j| {
                if i == j {
                    std_errors_m[i] * std_errors_m[i]
                } else {
                    0.0
                }
            })
        }))
    }

    /// The covariance of `[L, P, H, L_B]` of an identification
    /// ([`crate::identify::uncertainty::length_covariance`]) with the front
    /// arm's standard error, taken as uncorrelated with them (it comes from
    /// the displacement's slope, not the beam-angle fit).
    pub fn from_four_bar(four_bar_m2: [[f64; 4]; 4], front_arm_std_m: f64) -> Result<Self, InputError> {
        LengthCovariance::new(std::array::from_fn(|i| {
            std::array::from_fn(|j| match (i, j) {
                (4, 4) => front_arm_std_m * front_arm_std_m,
                (4, _) | (_, 4) => 0.0,
                _ => four_bar_m2[i][j],
            })
        }))
    }

    /// The matrix.
    pub fn matrix(&self) -> &[[f64; 5]; 5] {
        &self.matrix
    }

    /// `g^T C g`.
    pub fn quadratic_form(&self, g: &[f64; 5]) -> f64 {
        let mut v = 0.0;
        for i in 0..5 {
            for j in 0..5 {
                v += g[i] * g[j] * self.matrix[i][j];
            }
        }
        v
    }
}

/// What the extremes' errors come from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueUncertainty<'a> {
    /// The covariance of the lengths; `None` for a unit whose lengths are
    /// known.
    pub geometry: Option<&'a LengthCovariance>,
    /// The load channel's noise (N).
    pub load_noise_n: f64,
    /// The crank-angle readings' noise, when the angles are readings rather
    /// than exact.
    pub crank_angle_noise: Option<CrankAngleNoise>,
    /// The covariance of `(M cos tau, M sin tau, SU)` (N m, N m, N) of a
    /// counterbalance estimated from motor power.
    pub counterbalance: Option<&'a [[f64; 3]; 3]>,
    /// A fitted rotary inertia's uncertainty, when its torque is in the
    /// net torque.
    pub rotary: Option<RotaryUncertainty<'a>>,
}

/// The uncertainty of a rotary inertia J fitted from motor power: the net
/// torque's term `J epsilon` moves with it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotaryUncertainty<'a> {
    /// The crank's acceleration per sample (rad/s^2).
    pub acceleration_rad_s2: &'a [f64],
    /// J's variance (kg^2 m^4).
    pub variance: f64,
    /// J's covariance with `(M cos tau, M sin tau, SU)`.
    pub covariance_with_counterbalance: [f64; 3],
}

/// The noise of the crank-angle readings a card's angles come from. The
/// card is read against the readings, and a sample's load was measured at
/// the true angle: a reading off by `e` puts the load of `theta` at
/// `theta + e`, off the curve by `-W'(theta) e`, so its torque is off by
/// `-TF W' e`, large where the load changes fast (the valves' corners).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CrankAngleNoise {
    /// The readings' standard deviation (deg).
    pub std_dev_deg: f64,
}

/// The parts of an extreme's standard error by the delta method (N m): to
/// tell which source dominates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorParts {
    /// From the geometry's covariance.
    pub geometry_n_m: f64,
    /// From the samples' own noise: the load channel's and, through the
    /// load's slope, the crank-angle readings'.
    pub load_noise_n_m: f64,
    /// From the counterbalance's estimate.
    pub counterbalance_n_m: f64,
}

/// Which extreme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ExtremeKind {
    /// The largest net torque.
    Peak,
    /// The smallest (most negative) net torque.
    Minimum,
}

impl ExtremeKind {
    /// +1 for the peak, -1 for the minimum: the extreme is the largest of
    /// `sign * T`.
    pub fn sign(self) -> f64 {
        match self {
            ExtremeKind::Peak => 1.0,
            ExtremeKind::Minimum => -1.0,
        }
    }
}

/// One local extreme of the smoothed net torque.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bump {
    /// Where (API crank angle, deg).
    pub crank_angle_deg: f64,
    /// The smoothed net torque there (N m).
    pub net_torque_n_m: f64,
    /// Its standard error (N m).
    pub std_error_n_m: f64,
}

/// The peak or the minimum of the net torque.
#[derive(Debug, Clone, PartialEq)]
pub struct Extreme {
    /// Which extreme.
    pub kind: ExtremeKind,
    /// The estimate: the smoothed curve's extreme (N m).
    pub net_torque_n_m: f64,
    /// Where (API crank angle, deg).
    pub crank_angle_deg: f64,
    /// Its standard error (N m).
    pub std_error_n_m: f64,
    /// The 95 % interval of the true extreme (N m): `estimate -+ 1.96 se`
    /// for a curve with one top, wider when competitors could be the true
    /// extreme (see the module's documentation).
    pub interval_95_n_m: (f64, f64),
    /// The standard error's parts.
    pub parts: ErrorParts,
    /// The extreme sample.
    pub sample_index: usize,
    /// Its net torque (N m): what a card's largest (or smallest) value is.
    pub sample_net_torque_n_m: f64,
    /// Samples the smoothed value is a combination of (1 on a card too
    /// sparse to smooth, where the extreme sample is the estimate).
    pub samples_fitted: usize,
    /// The other bumps of the curve that could be the true extreme: those
    /// whose 95 % intervals reach the extreme's.
    pub competitors: Vec<Bump>,
    /// When the window's quadratic does not fit the samples about the
    /// extreme within their noise (a top sharper than a parabola over the
    /// window, as where the valves act), how far they stray from it beyond
    /// their noise (N m, root mean square): the estimate rounds the top
    /// off, and the curve's own extreme lies beyond it.
    pub misfit_n_m: Option<f64>,
    /// When the quadratic over +-[`PEAK_HALF_WINDOW_DEG`] rounded the top
    /// off and a corner's kinked quadratic measured it instead, what the
    /// quadratic gave.
    pub corner: Option<Corner>,
}

/// What the quadratic over +-[`PEAK_HALF_WINDOW_DEG`] gave for an
/// extreme it rounded off (see the module's documentation, "A top sharper
/// than the window").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Corner {
    /// Its estimate (N m).
    pub quadratic_n_m: f64,
    /// Its standard error (N m).
    pub quadratic_std_error_n_m: f64,
    /// How far the samples strayed from it beyond their noise (N m, root
    /// mean square).
    pub quadratic_misfit_n_m: f64,
}

impl Extreme {
    /// The probability that the extreme lies beyond `threshold` in truth
    /// (above it for the peak, below it for the minimum), by the normal
    /// approximation: that this bump or a competitor does, taken as
    /// independent (their windows hardly overlap).
    pub fn probability_beyond(&self, threshold: f64) -> f64 {
        let s = self.kind.sign();
        let own = Bump {
            crank_angle_deg: self.crank_angle_deg,
            net_torque_n_m: self.net_torque_n_m,
            std_error_n_m: self.std_error_n_m,
        };
        let stay = std::iter::once(&own).chain(&self.competitors).fold(1.0, |p, b| {
            p * (1.0 - probability_above(s * b.net_torque_n_m, b.std_error_n_m, s * threshold))
        });
        1.0 - stay
    }
}

/// Grid step of the smoothed net torque (deg).
pub const GRID_STEP_DEG: f64 = 0.5;
/// Most competitors kept.
pub const MAX_COMPETITORS: usize = 8;

/// The local quadratic smoother of per-sample values against crank angle,
/// on the grid: the weights of every grid point's value, once.
struct Smoother {
    /// The samples in order of crank angle, and their angles (deg).
    order: Vec<usize>,
    sorted: Vec<f64>,
    /// Grid angles (deg).
    angles: Vec<f64>,
    /// Where each grid point's weights start in `index` and `weight`.
    starts: Vec<usize>,
    index: Vec<usize>,
    weight: Vec<f64>,
}

impl Smoother {
    /// The smoother of a card's samples, or `None` for a card too sparse
    /// for any window to hold [`MIN_WINDOW_SAMPLES`].
    fn new(by_angle: &ByCrankAngle, half_window_deg: f64) -> Option<Self> {
        let ByCrankAngle { order, sorted } = by_angle;
        let h = half_window_deg;
        let range =
            |lo: f64, hi: f64| sorted.partition_point(|v| *v < lo)..sorted.partition_point(|v| *v <= hi);
        let g = (360.0 / GRID_STEP_DEG).round() as usize;
        let mut s = Smoother {
            order: order.clone(),
            sorted: sorted.clone(),
            angles: Vec::with_capacity(g),
            starts: vec![0],
            index: Vec::new(),
            weight: Vec::new(),
        };
        for i in 0..g {
            let c = i as f64 * GRID_STEP_DEG;
            let mut ranges = vec![range((c - h).max(0.0), (c + h).min(360.0))];
            if c - h < 0.0 {
                ranges.push(range(c - h + 360.0, 360.0));
            }
            if c + h > 360.0 {
                ranges.push(range(0.0, c + h - 360.0));
            }
            let window: Vec<(usize, f64)> = ranges
                .into_iter()
                .flatten()
                .map(|k| (order[k], wrap_pi((sorted[k] - c).to_radians()) / h.to_radians()))
                .collect();
            if window.len() < MIN_WINDOW_SAMPLES {
                continue;
            }
            let mut xtx = Matrix3::zeros();
            for (_, z) in &window {
                let x = Vector3::new(1.0, *z, z * z);
                xtx += x * x.transpose();
            }
            let Some(inv) = xtx.try_inverse() else {
                continue;
            };
            let row = inv.column(0).into_owned();
            for (j, z) in &window {
                s.index.push(*j);
                s.weight.push(row.dot(&Vector3::new(1.0, *z, z * z)));
            }
            s.angles.push(c);
            s.starts.push(s.index.len());
        }
        (!s.angles.is_empty()).then_some(s)
    }

    /// The samples within +-h of `centre` (deg) with their scaled offsets
    /// `z = (theta - centre) / h`.
    fn window(&self, centre: f64, h: f64) -> Vec<(usize, f64)> {
        let c = centre.rem_euclid(360.0);
        let range = |lo: f64, hi: f64| {
            self.sorted.partition_point(|v| *v < lo)..self.sorted.partition_point(|v| *v <= hi)
        };
        let mut ranges = vec![range((c - h).max(0.0), (c + h).min(360.0))];
        if c - h < 0.0 {
            ranges.push(range(c - h + 360.0, 360.0));
        }
        if c + h > 360.0 {
            ranges.push(range(0.0, c + h - 360.0));
        }
        ranges
            .into_iter()
            .flatten()
            .map(|k| {
                (
                    self.order[k],
                    wrap_pi((self.sorted[k] - c).to_radians()) / h.to_radians(),
                )
            })
            .collect()
    }

    /// The vertex of the window's quadratic about `centre` (deg) through
    /// `values`, for the extreme of `sign * values`: its angle (deg) and
    /// the weights `c_j` of its value, the vertex kept within the window.
    /// A curve that does not bend the extreme's way there gives the value
    /// at the centre. With the vertex's angle treated as fixed the value
    /// is linear in the samples, and since the quadratic's slope is zero
    /// there, that is right to first order.
    fn vertex(&self, values: &[f64], centre: f64, sign: f64, h: f64) -> Option<Vertex> {
        let (window, inv, beta) = self.quadratic(values, centre, h)?;
        let z = if sign * beta[2] < 0.0 {
            (-beta[1] / (2.0 * beta[2])).clamp(-1.0, 1.0)
        } else {
            0.0
        };
        let at = inv * Vector3::new(1.0, z, z * z);
        let weights = window
            .iter()
            .map(|(j, zj)| (*j, at.dot(&Vector3::new(1.0, *zj, zj * zj))))
            .collect();
        // What the quadratic leaves unexplained: the residuals' sum of
        // squares, and what the samples' noise alone would leave,
        // `sum var_j (1 - h_jj)` with h_jj the fit's leverage.
        let residuals = window
            .iter()
            .map(|(j, zj)| {
                let x = Vector3::new(1.0, *zj, zj * zj);
                (values[*j] - beta.dot(&x)).powi(2)
            })
            .sum();
        Some(Vertex {
            angle_deg: (centre + z * h).rem_euclid(360.0),
            weights,
            fit: WindowFit {
                residuals,
                window,
                inverse: inv,
            },
        })
    }

    /// The top of a kinked quadratic through `values` in the window about
    /// `centre` (deg): `a + s_l min(u, 0) + s_r max(u, 0) + q u^2`, `u`
    /// the offset from the kink, which follows a corner as the quadratic
    /// cannot and a smooth top as well as the quadratic does. The kink is
    /// placed by least squares (the residuals' sum of squares least over
    /// kinks every [`KINK_STEP_DEG`] within [`KINK_REACH`] of the window);
    /// the top is the fitted curve's extreme of `sign * values` within the
    /// window, at the kink or at a piece's own vertex (a smooth top).
    /// `None` for a window too sparse or singular.
    fn kinked(&self, values: &[f64], centre: f64, sign: f64, h: f64) -> Option<Kink> {
        let window = self.window(centre, h);
        if window.len() < MIN_WINDOW_SAMPLES + 1 {
            return None;
        }
        let row = |z: f64, k: f64| {
            let u = z - k;
            Vector4::new(1.0, u.min(0.0), u.max(0.0), u * u)
        };
        let steps = (KINK_REACH * h / KINK_STEP_DEG).round() as i32;
        let mut best: Option<(f64, f64, Matrix4<f64>, Vector4<f64>)> = None;
        for i in -steps..=steps {
            let k = f64::from(i) * KINK_STEP_DEG / h;
            let mut xtx = Matrix4::zeros();
            let mut xty = Vector4::zeros();
            for (j, z) in &window {
                let x = row(*z, k);
                xtx += x * x.transpose();
                xty += x * values[*j];
            }
            let Some(inv) = xtx.try_inverse() else {
                continue;
            };
            let beta = inv * xty;
            let residuals: f64 = window
                .iter()
                .map(|(j, z)| (values[*j] - beta.dot(&row(*z, k))).powi(2))
                .sum();
            if best.as_ref().is_none_or(|b| residuals < b.0) {
                best = Some((residuals, k, inv, beta));
            }
        }
        let (residuals, k, inverse, beta) = best?;
        // The fitted curve's extreme within the window: at the kink, or
        // at a piece's own vertex.
        let top = std::iter::once(k)
            .chain((0..=200).map(|i| -1.0 + 0.01 * f64::from(i)))
            .max_by(|a, b| (sign * beta.dot(&row(*a, k))).total_cmp(&(sign * beta.dot(&row(*b, k)))))?;
        let at = inverse * row(top, k);
        let weights = window.iter().map(|(j, z)| (*j, at.dot(&row(*z, k)))).collect();
        let leverage = window
            .iter()
            .map(|(_, z)| {
                let x = row(*z, k);
                x.dot(&(inverse * x))
            })
            .collect();
        Some(Kink {
            angle_deg: (centre + top * h).rem_euclid(360.0),
            weights,
            residuals,
            window,
            leverage,
        })
    }

    /// The value at `centre` (deg) of the window's quadratic through
    /// `values`.
    fn value_at(&self, values: &[f64], centre: f64, h: f64) -> Option<f64> {
        self.quadratic(values, centre, h).map(|(_, _, beta)| beta[0])
    }

    /// The least-squares quadratic in `z` through `values` over the window
    /// about `centre` (deg): the window, `(X^T X)^-1` and the
    /// coefficients; `None` for a window of fewer than
    /// [`MIN_WINDOW_SAMPLES`] or a singular one.
    fn quadratic(&self, values: &[f64], centre: f64, h: f64) -> Option<QuadraticFit> {
        let window = self.window(centre, h);
        if window.len() < MIN_WINDOW_SAMPLES {
            return None;
        }
        let mut xtx = Matrix3::zeros();
        let mut xty = Vector3::zeros();
        for (j, z) in &window {
            let x = Vector3::new(1.0, *z, z * z);
            xtx += x * x.transpose();
            xty += x * values[*j];
        }
        let inv = xtx.try_inverse()?;
        let beta = inv * xty;
        Some((window, inv, beta))
    }

    /// The weights of grid point `i`.
    fn weights(&self, i: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let r = self.starts[i]..self.starts[i + 1];
        self.index[r.clone()]
            .iter()
            .copied()
            .zip(self.weight[r].iter().copied())
    }

    /// The smoothed values on the grid.
    fn smooth(&self, values: &[f64]) -> Vec<f64> {
        (0..self.angles.len())
            .map(|i| self.weights(i).map(|(j, c)| c * values[j]).sum())
            .collect()
    }
}

/// The vertex of a window's quadratic, and how well the quadratic fits.
struct Vertex {
    /// Where it lies (deg).
    angle_deg: f64,
    /// The weights `c_j` of its value `sum c_j T_j`.
    weights: Vec<(usize, f64)>,
    /// How well the quadratic fits.
    fit: WindowFit,
}

/// A window's samples with their scaled offsets, `(X^T X)^-1` and the
/// coefficients of its least-squares quadratic.
type QuadraticFit = (Vec<(usize, f64)>, Matrix3<f64>, Vector3<f64>);

/// The top of a window's kinked quadratic (see `Smoother::kinked`).
struct Kink {
    /// Where the kink lies (deg).
    angle_deg: f64,
    /// The weights `c_j` of its value `sum c_j T_j`, the kink held where
    /// it was placed.
    weights: Vec<(usize, f64)>,
    /// The residuals' sum of squares (N m)^2.
    residuals: f64,
    /// The window's samples and their scaled offsets.
    window: Vec<(usize, f64)>,
    /// The fit's leverage per window sample.
    leverage: Vec<f64>,
}

/// A window's quadratic against its samples.
struct WindowFit {
    /// The residuals' sum of squares (N m)^2.
    residuals: f64,
    /// The window's samples and their scaled offsets.
    window: Vec<(usize, f64)>,
    /// `(X^T X)^-1` of the window's quadratic.
    inverse: Matrix3<f64>,
}

impl WindowFit {
    /// The root-mean-square misfit (N m) of a quadratic that does not fit
    /// the window's samples as well as their noise allows: the residuals
    /// beyond three standard deviations of their chi-square expectation
    /// and beyond [`ROUNDING_TOLERANCE`] of `scale`. `None` when it fits.
    fn misfit(&self, variances: &[f64], scale: f64) -> Option<f64> {
        let leverage = self.window.iter().map(|(j, z)| {
            let x = Vector3::new(1.0, *z, z * z);
            (*j, x.dot(&(self.inverse * x)))
        });
        beyond_noise(self.residuals, leverage, 3, variances, scale)
    }
}

impl Kink {
    /// [`WindowFit::misfit`] of the kinked quadratic (four parameters).
    fn misfit(&self, variances: &[f64], scale: f64) -> Option<f64> {
        let leverage = self.window.iter().zip(&self.leverage).map(|((j, _), h)| (*j, *h));
        beyond_noise(self.residuals, leverage, 4, variances, scale)
    }
}

/// The root-mean-square misfit beyond the noise of a least-squares fit of
/// `parameters` whose residuals' sum of squares is `residuals`, its
/// samples `(j, h_jj)` with their leverage: what is beyond three standard
/// deviations of the chi-square's expectation `sum var_j (1 - h_jj)` and
/// beyond [`ROUNDING_TOLERANCE`] of `scale`; `None` within them.
fn beyond_noise(
    residuals: f64,
    leverage: impl Iterator<Item = (usize, f64)>,
    parameters: usize,
    variances: &[f64],
    scale: f64,
) -> Option<f64> {
    let (mut n, mut expected) = (0usize, 0.0);
    for (j, h) in leverage {
        n += 1;
        expected += variances[j] * (1.0 - h).max(0.0);
    }
    if n <= parameters {
        return None;
    }
    let dof = (n - parameters) as f64;
    let floor = n as f64 * (ROUNDING_TOLERANCE * scale).powi(2);
    (residuals > expected * (1.0 + 3.0 * (2.0 / dof).sqrt()) + floor)
        .then(|| ((residuals - expected).max(0.0) / n as f64).sqrt())
}

/// A card's samples in order of crank angle, sorted once for the
/// smoothing and the load's slope.
struct ByCrankAngle {
    /// The samples' indices in order.
    order: Vec<usize>,
    /// Their angles (deg, in [0, 360)).
    sorted: Vec<f64>,
}

impl ByCrankAngle {
    fn of(card: &Card) -> Self {
        let angles = card.crank_angle_deg();
        let mut order: Vec<usize> = (0..angles.len()).collect();
        order.sort_by(|a, b| angles[*a].total_cmp(&angles[*b]));
        let sorted = order.iter().map(|i| angles[*i]).collect();
        ByCrankAngle { order, sorted }
    }
}

/// Every sample's own torque variance (N m)^2: the load channel's noise
/// and the crank-angle reading's (see [`CrankAngleNoise`]), both through
/// the torque factor. The load's slope is the chord between the samples
/// [`SLOPE_SPAN`] of the card away in crank angle on either side, long
/// enough that the load's noise hardly adds to it.
fn sample_variances(
    card: &Card,
    by_angle: &ByCrankAngle,
    samples: &[TorqueSample],
    uncertainty: &TorqueUncertainty,
) -> Vec<f64> {
    let load = uncertainty.load_noise_n.powi(2);
    let slope = uncertainty
        .crank_angle_noise
        .filter(|n| n.std_dev_deg > 0.0 && samples.len() >= 3)
        .map(|n| {
            let loads = card.load_n();
            let ByCrankAngle { order, sorted } = by_angle;
            let count = order.len();
            let m = ((count as f64 * SLOPE_SPAN).round() as usize).clamp(1, (count - 1) / 2);
            let mut out = vec![0.0; count];
            for k in 0..count {
                let (a, b) = ((k + count - m) % count, (k + m) % count);
                let (lo, hi) = (order[a], order[b]);
                let span = (sorted[b] - sorted[a]).rem_euclid(360.0);
                let w = if span > 0.0 {
                    (loads[hi] - loads[lo]) / span
                } else {
                    0.0
                };
                out[order[k]] = (w * n.std_dev_deg).powi(2);
            }
            out
        });
    samples
        .iter()
        .enumerate()
        .map(|(j, s)| {
            let v = s.torque_factor_m.powi(2) * (load + slope.as_ref().map_or(0.0, |d| d[j]));
            if v.is_finite() {
                v
            } else {
                0.0
            }
        })
        .collect()
}

/// d TF / d[L, P, H, L_B, L_A] at the API crank angle, by central
/// differences (steps of 1e-6 of each length); NaN where a perturbed unit
/// does not work.
pub fn torque_factor_gradient(unit: &TorqueUnit, crank_angle_deg: f64) -> [f64; 5] {
    torque_factor_gradients(unit, &[crank_angle_deg])[0]
}

/// [`torque_factor_gradient`] at many angles, the perturbed units built
/// once.
fn torque_factor_gradients(unit: &TorqueUnit, angles_deg: &[f64]) -> Vec<[f64; 5]> {
    let x = unit.lengths();
    let pairs: Vec<(Option<TorqueUnit>, Option<TorqueUnit>, f64)> = (0..5)
        .map(|k| {
            let h = 1e-6 * x[k].abs().max(1e-3);
            let mut plus = x;
            let mut minus = x;
            plus[k] += h;
            minus[k] -= h;
            (unit.with_lengths(plus), unit.with_lengths(minus), h)
        })
        .collect();
    angles_deg
        .iter()
        .map(|a| {
            std::array::from_fn(|k| match &pairs[k] {
                (Some(p), Some(m), h) => (p.torque_factor(*a) - m.torque_factor(*a)) / (2.0 * h),
                _ => f64::NAN,
            })
        })
        .collect()
}

/// The `p` quantile of the standard normal distribution, by bisection of
/// [`normal_cdf`] (to 1e-12).
pub fn normal_quantile(p: f64) -> f64 {
    let (mut lo, mut hi) = (-40.0_f64, 40.0_f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if normal_cdf(mid) < p {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo < 1e-12 {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// The peak and the minimum of the net torque, with their errors and
/// intervals (see the module's documentation).
pub fn extremes(
    unit: &TorqueUnit,
    card: &Card,
    samples: &[TorqueSample],
    uncertainty: &TorqueUncertainty,
) -> (Extreme, Extreme) {
    let card_extremes = CardExtremes::new(unit, card, samples, uncertainty);
    (
        card_extremes.extreme(ExtremeKind::Peak),
        card_extremes.extreme(ExtremeKind::Minimum),
    )
}

/// What both extremes of a card are found from.
struct CardExtremes<'a> {
    unit: &'a TorqueUnit,
    card: &'a Card,
    samples: &'a [TorqueSample],
    uncertainty: &'a TorqueUncertainty<'a>,
    /// The net torque per sample (N m).
    torque: Vec<f64>,
    smoother: Option<Smoother>,
    /// The smoothed curve that locates the bumps.
    observed: Vec<f64>,
    gradients: Option<Vec<[f64; 5]>>,
    variances: Vec<f64>,
}

/// A bump measured: its estimate, the parts of its error, the samples its
/// quadratic was fitted to and their misfit beyond the noise (N m).
struct Measured {
    bump: Bump,
    parts: ErrorParts,
    fitted: usize,
    misfit: Option<f64>,
    /// The quadratic's measure, when it rounded a corner off and the
    /// corner's fit replaced it.
    corner: Option<Corner>,
}

impl<'a> CardExtremes<'a> {
    fn new(
        unit: &'a TorqueUnit,
        card: &'a Card,
        samples: &'a [TorqueSample],
        uncertainty: &'a TorqueUncertainty<'a>,
    ) -> Self {
        let torque: Vec<f64> = samples.iter().map(|s| s.net_torque_n_m).collect();
        // The curve that locates the bumps is smoothed over a wider window than
        // the quadratic that measures them, so that where a bump is measured
        // hardly depends on the noise it is measured in: a window placed where
        // the noise happens to be high would lift the estimate.
        let by_angle = ByCrankAngle::of(card);
        let smoother = Smoother::new(&by_angle, LOCATE_HALF_WINDOW_DEG);
        let observed = match &smoother {
            Some(s) => s.smooth(&torque),
            None => torque.clone(),
        };
        let gradients = uncertainty
            .geometry
            .map(|_| torque_factor_gradients(unit, card.crank_angle_deg()));
        let variances = sample_variances(card, &by_angle, samples, uncertainty);
        CardExtremes {
            unit,
            card,
            samples,
            uncertainty,
            torque,
            smoother,
            observed,
            gradients,
            variances,
        }
    }

    /// A bump's estimate: the vertex of the narrow window's quadratic about
    /// the smoothed curve's top at `at`.
    fn bump(&self, at: usize, sign: f64) -> Measured {
        let (angle, weights, fit) = match &self.smoother {
            Some(s) => match s.vertex(&self.torque, s.angles[at], sign, PEAK_HALF_WINDOW_DEG) {
                Some(Vertex {
                    angle_deg,
                    weights,
                    fit,
                }) => (angle_deg, weights, Some(fit)),
                None => (s.angles[at], s.weights(at).collect(), None),
            },
            None => (self.samples[at].crank_angle_deg, vec![(at, 1.0)], None),
        };
        let (se, parts) = delta_method(
            self.unit,
            self.samples,
            &weights,
            &self.variances,
            self.gradients.as_deref(),
            self.uncertainty,
        );
        let value: f64 = weights.iter().map(|(j, c)| c * self.torque[*j]).sum();
        let misfit = fit.and_then(|f| f.misfit(&self.variances, value.abs()));
        if let Some(s) = &self.smoother {
            // Only where the quadratic demonstrably fails: a switch on a
            // weaker sign would be taken on smooth tops by their noise.
            if let Some(corner) = misfit.and_then(|_| self.corner(s, s.angles[at], sign)) {
                return Measured {
                    corner: Some(Corner {
                        quadratic_n_m: value,
                        quadratic_std_error_n_m: se,
                        quadratic_misfit_n_m: misfit.unwrap_or(0.0),
                    }),
                    ..corner
                };
            }
        }
        Measured {
            bump: Bump {
                crank_angle_deg: angle,
                net_torque_n_m: value,
                std_error_n_m: se,
            },
            parts,
            fitted: weights.len(),
            misfit,
            corner: None,
        }
    }

    /// A corner's estimate: the top of the kinked quadratic over
    /// +-[`CORNER_HALF_WINDOW_DEG`] about the highest point, within
    /// +-[`CORNER_SEARCH_DEG`] of `centre`, of the quadratic smoothing over
    /// +-[`CORNER_LOCATE_HALF_WINDOW_DEG`]. The narrow smoothing finds a
    /// corner a few degrees wide that the wide one placed up to a window
    /// away; the kinked quadratic then measures it.
    fn corner(&self, s: &Smoother, centre: f64, sign: f64) -> Option<Measured> {
        let steps = (CORNER_SEARCH_DEG / GRID_STEP_DEG).round() as i32;
        let located = (-steps..=steps)
            .map(|i| centre + f64::from(i) * GRID_STEP_DEG)
            .filter_map(|c| {
                Some((
                    c,
                    sign * s.value_at(&self.torque, c, CORNER_LOCATE_HALF_WINDOW_DEG)?,
                ))
            })
            .max_by(|a, b| a.1.total_cmp(&b.1))?
            .0;
        let kink = s.kinked(&self.torque, located, sign, CORNER_HALF_WINDOW_DEG)?;
        let (se, parts) = delta_method(
            self.unit,
            self.samples,
            &kink.weights,
            &self.variances,
            self.gradients.as_deref(),
            self.uncertainty,
        );
        let value: f64 = kink.weights.iter().map(|(j, c)| c * self.torque[*j]).sum();
        Some(Measured {
            bump: Bump {
                crank_angle_deg: kink.angle_deg,
                net_torque_n_m: value,
                std_error_n_m: se,
            },
            parts,
            fitted: kink.weights.len(),
            misfit: kink.misfit(&self.variances, value.abs()),
            corner: None,
        })
    }

    /// The last of the samples largest in `sign * T` (a card has at least
    /// MIN_CARD_SAMPLES, so there is one).
    fn extreme_sample(&self, sign: f64) -> usize {
        let torque = &self.torque;
        (0..torque.len()).fold(0, |best, i| {
            if (sign * torque[i]).total_cmp(&(sign * torque[best])).is_ge() {
                i
            } else {
                best
            }
        })
    }

    /// The bumps of `sign * T`, highest first: local extremes of the
    /// smoothed curve around the circle, each a whole window (2 h) from
    /// every higher one; on a card too sparse to smooth, the extreme sample
    /// `index` alone.
    fn tops(&self, sign: f64, index: usize) -> Vec<usize> {
        let observed = &self.observed;
        let g = observed.len();
        let value = |i: usize| sign * observed[i % g];
        let mut tops: Vec<usize> = match &self.smoother {
            Some(_) => (0..g)
                .filter(|&i| value(i) >= value(i + g - 1) && value(i) > value(i + 1))
                .collect(),
            None => vec![index],
        };
        if tops.is_empty() {
            // A flat curve: any point is its top.
            tops.push(0);
        }
        tops.sort_by(|a, b| value(*b).total_cmp(&value(*a)));
        // Wiggles of the noise within a window of a higher top are that
        // top.
        let angle_of = |i: usize| match &self.smoother {
            Some(s) => s.angles[i],
            None => self.card.crank_angle_deg()[i],
        };
        let mut kept: Vec<usize> = Vec::new();
        for t in tops {
            let apart = kept.iter().all(|k| {
                wrap_pi((angle_of(t) - angle_of(*k)).to_radians())
                    .abs()
                    .to_degrees()
                    >= 2.0 * PEAK_HALF_WINDOW_DEG
            });
            if apart {
                kept.push(t);
            }
        }
        kept
    }

    /// The extreme of `kind`: the highest bump, the others that may be
    /// higher, and the simultaneous interval over them.
    fn extreme(&self, kind: ExtremeKind) -> Extreme {
        let sign = kind.sign();
        let index = self.extreme_sample(sign);
        let tops = self.tops(sign, index);
        let first = self.bump(tops[0], sign);
        let reach = sign * first.bump.net_torque_n_m - Z_95 * first.bump.std_error_n_m;
        let candidates: Vec<Measured> = std::iter::once(first)
            .chain(
                tops[1..]
                    .iter()
                    .map(|i| self.bump(*i, sign))
                    .filter(|m| sign * m.bump.net_torque_n_m + Z_95 * m.bump.std_error_n_m >= reach)
                    .take(MAX_COMPETITORS),
            )
            .collect();
        // What the quadratic alone gives, for comparison with an analysis
        // whose noise hid the corner that this one's fit measured.
        let quadratic = candidates
            .iter()
            .map(|m| match &m.corner {
                Some(c) => (c.quadratic_n_m, c.quadratic_std_error_n_m),
                None => (m.bump.net_torque_n_m, m.bump.std_error_n_m),
            })
            .max_by(|a, b| (sign * a.0).total_cmp(&(sign * b.0)));
        // A competitor's corner search can land on a corner another
        // candidate measures: one top, counted once (the higher).
        let mut kept: Vec<Measured> = Vec::with_capacity(candidates.len());
        for m in candidates {
            let near = kept.iter().position(|k| {
                wrap_pi((k.bump.crank_angle_deg - m.bump.crank_angle_deg).to_radians())
                    .abs()
                    .to_degrees()
                    < 2.0 * CORNER_HALF_WINDOW_DEG
            });
            match near {
                Some(i) if sign * m.bump.net_torque_n_m > sign * kept[i].bump.net_torque_n_m => kept[i] = m,
                Some(_) => {}
                None => kept.push(m),
            }
        }
        let mut candidates = kept;
        // The bumps are ranked by the smoothed curve, the estimate is each
        // one's quadratic: where the curve's highest bump is a corner that
        // its quadratic rounds off, another bump's estimate can be higher,
        // and the extreme is that one (the first of the highest), so that
        // the estimate lies within the interval of the largest.
        let lead = (1..candidates.len()).fold(0, |best, i| {
            let v = |k: usize| sign * candidates[k].bump.net_torque_n_m;
            if v(i) > v(best) {
                i
            } else {
                best
            }
        });
        let Measured {
            bump: top,
            parts,
            fitted,
            misfit,
            corner,
        } = candidates.remove(lead);
        let corner = corner.zip(quadratic).map(|(c, (q, se))| Corner {
            quadratic_n_m: q,
            quadratic_std_error_n_m: se,
            ..c
        });
        let competitors: Vec<Bump> = candidates.into_iter().map(|m| m.bump).collect();
        // Simultaneous intervals over the K candidates: each holds with
        // probability (0.975)^(1/K) on either side, so all hold on both
        // sides with at least 95 %, and then the true extreme lies between
        // the largest lower and the largest upper bound (of sign * T).
        let k = 1 + competitors.len() as i32;
        let z = normal_quantile(0.975_f64.powf(1.0 / f64::from(k)));
        let (lower, upper) = std::iter::once(&top).chain(&competitors).fold(
            (f64::NEG_INFINITY, f64::NEG_INFINITY),
            |(lo, hi), b| {
                let v = sign * b.net_torque_n_m;
                (lo.max(v - z * b.std_error_n_m), hi.max(v + z * b.std_error_n_m))
            },
        );
        let interval = match kind {
            ExtremeKind::Peak => (lower, upper),
            ExtremeKind::Minimum => (-upper, -lower),
        };
        Extreme {
            kind,
            net_torque_n_m: top.net_torque_n_m,
            crank_angle_deg: top.crank_angle_deg,
            std_error_n_m: top.std_error_n_m,
            interval_95_n_m: interval,
            parts,
            sample_index: index,
            sample_net_torque_n_m: self.torque[index],
            samples_fitted: fitted,
            misfit_n_m: misfit,
            corner,
            competitors,
        }
    }
}

/// The standard error of `sum c_j T_j` by the delta method, and its parts.
fn delta_method(
    unit: &TorqueUnit,
    samples: &[TorqueSample],
    weights: &[(usize, f64)],
    variances: &[f64],
    gradients: Option<&[[f64; 5]]>,
    uncertainty: &TorqueUncertainty,
) -> (f64, ErrorParts) {
    let noise: f64 = weights.iter().map(|(j, c)| c * c * variances[*j]).sum();
    let su = unit.structural_unbalance_n();
    let geometry = match (uncertainty.geometry, gradients) {
        (Some(cov), Some(grad)) => {
            let mut g = [0.0; 5];
            for (j, c) in weights {
                for (k, gk) in g.iter_mut().enumerate() {
                    *gk += c * (samples[*j].polished_rod_load_n - su) * grad[*j][k];
                }
            }
            cov.quadratic_form(&g)
        }
        _ => 0.0,
    };
    let counterbalance = uncertainty.counterbalance.map_or(0.0, |cov| {
        let mut g = [0.0; 3];
        for (j, c) in weights {
            let s = &samples[*j];
            let r = s.crank_angle_deg.to_radians();
            g[0] -= c * r.sin();
            g[1] -= c * r.cos();
            g[2] -= c * s.torque_factor_m;
        }
        let mut v: f64 = (0..3)
            .map(|a| (0..3).map(|b| g[a] * g[b] * cov[a][b]).sum::<f64>())
            .sum();
        if let Some(r) = &uncertainty.rotary {
            let gj: f64 = weights.iter().map(|(j, c)| c * r.acceleration_rad_s2[*j]).sum();
            v += gj * gj * r.variance
                + 2.0
                    * gj
                    * (0..3)
                        .map(|a| g[a] * r.covariance_with_counterbalance[a])
                        .sum::<f64>();
        }
        v
    });
    let se = |v: f64| {
        if v.is_nan() {
            f64::INFINITY
        } else {
            v.max(0.0).sqrt()
        }
    };
    (
        se(noise + geometry + counterbalance),
        ErrorParts {
            geometry_n_m: se(geometry),
            load_noise_n_m: se(noise),
            counterbalance_n_m: se(counterbalance),
        },
    )
}

/// The probability that a normal estimate `value` with standard error `se`
/// lies above `threshold` in truth: `1 - Phi((threshold - value) / se)`; a
/// step where `se` is 0.
pub fn probability_above(value: f64, se: f64, threshold: f64) -> f64 {
    if se > 0.0 {
        1.0 - normal_cdf((threshold - value) / se)
    } else if value > threshold {
        1.0
    } else {
        0.0
    }
}

/// The standard normal distribution function.
pub fn normal_cdf(x: f64) -> f64 {
    0.5 * libm::erfc(-x / std::f64::consts::SQRT_2)
}

/// The gear reducer's loading against its rating.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GearboxLoading {
    /// The rating (N m).
    pub rating_n_m: f64,
    /// The larger of the peak and minus the minimum, in % of the rating.
    pub loading_percent: f64,
    /// The probability that the peak exceeds the rating.
    pub probability_peak_exceeds: f64,
    /// The probability that the minimum lies below minus the rating (the
    /// teeth loaded the other way).
    pub probability_minimum_exceeds: f64,
    /// The probability that either does, the two taken as independent.
    pub probability_exceeds: f64,
}

/// The loading of a gear reducer rated `rating_n_m` by these extremes.
pub fn gearbox_loading(peak: &Extreme, minimum: &Extreme, rating_n_m: f64) -> GearboxLoading {
    let high = peak.probability_beyond(rating_n_m);
    let low = minimum.probability_beyond(-rating_n_m);
    GearboxLoading {
        rating_n_m,
        loading_percent: 100.0 * peak.net_torque_n_m.max(-minimum.net_torque_n_m) / rating_n_m,
        probability_peak_exceeds: high,
        probability_minimum_exceeds: low,
        probability_exceeds: 1.0 - (1.0 - high) * (1.0 - low),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{LeverClass, PumpingUnit, Rotation};
    use crate::torque::net::{net_torque, Counterbalance};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    /// A smooth card (rods, fluid and harmonics) of crank angle (deg).
    fn smooth_load(theta_deg: f64) -> f64 {
        let r = theta_deg.to_radians();
        45_000.0 + 9_000.0 * (r - 0.3).sin() + 2_500.0 * (2.0 * r + 0.5).sin() + 900.0 * (3.0 * r).cos()
    }

    /// The covariance of the uncertainty tests of `identify::uncertainty`
    /// (8, 6, 8 and 1 mm, P and H correlated by 0.95) with 5 mm on L_A.
    fn covariance() -> LengthCovariance {
        let sd = [0.008, 0.006, 0.008, 0.001, 0.005];
        LengthCovariance::new(std::array::from_fn(|i| {
            std::array::from_fn(|j| {
                let r = if i == j {
                    1.0
                } else if (i, j) == (1, 2) || (i, j) == (2, 1) {
                    0.95
                } else {
                    0.0
                };
                r * sd[i] * sd[j]
            })
        }))
        .unwrap()
    }

    fn angles(n: usize) -> Vec<f64> {
        (0..n).map(|i| 360.0 * i as f64 / n as f64).collect()
    }

    fn unit() -> TorqueUnit {
        TorqueUnit::new(PumpingUnit::TABLE1, LeverClass::I, Rotation::Clockwise, 800.0).unwrap()
    }

    /// The true extremes on a grid of 0.01 deg.
    fn true_extremes(unit: &TorqueUnit, cb: &Counterbalance) -> (f64, f64) {
        let su = unit.structural_unbalance_n();
        (0..36_000).fold((f64::NEG_INFINITY, f64::INFINITY), |(hi, lo), i| {
            let a = 0.01 * i as f64;
            let t = unit.torque_factor(a) * (smooth_load(a) - su) + cb.torque_n_m(a);
            (hi.max(t), lo.min(t))
        })
    }

    #[test]
    fn the_smoothed_curve_finds_the_extremes_of_a_clean_card_between_its_samples_within_five_newton_metres() {
        for class in LeverClass::BOTH {
            let u = TorqueUnit::new(PumpingUnit::TABLE1, class, Rotation::Clockwise, 800.0).unwrap();
            let cb = Counterbalance::new(70_000.0, 5.0).unwrap();
            let a = angles(400);
            let card = Card::new(a.iter().map(|x| smooth_load(*x)).collect(), a, None).unwrap();
            let samples = net_torque(&u, &card, &cb, None);
            let none = TorqueUncertainty {
                geometry: None,
                load_noise_n: 0.0,
                crank_angle_noise: None,
                counterbalance: None,
                rotary: None,
            };
            let (peak, minimum) = extremes(&u, &card, &samples, &none);
            let (hi, lo) = true_extremes(&u, &cb);
            println!(
                "{class:?}: peak {:.1} N m (true {hi:.1}), minimum {:.1} N m (true {lo:.1}), from {} samples",
                peak.net_torque_n_m, minimum.net_torque_n_m, peak.samples_fitted
            );
            assert!((peak.net_torque_n_m - hi).abs() < 5.0);
            assert!((minimum.net_torque_n_m - lo).abs() < 5.0);
            assert!(peak.std_error_n_m.abs() < 1e-9);
            assert!(peak.samples_fitted > 20);
            assert_eq!((peak.misfit_n_m, minimum.misfit_n_m), (None, None));
            let loading = gearbox_loading(&peak, &minimum, 1.25 * hi.max(-lo));
            assert!((loading.loading_percent - 80.0).abs() < 0.05, "{loading:?}");
            assert_eq!(loading.probability_exceeds, 0.0);
        }
    }

    /// One seeded record of the unit: the geometry drawn from the
    /// covariance about the truth (as an identification would give it),
    /// the load with noise of `sigma` N, the noise then estimated from the
    /// card. Returns the extremes it gives.
    fn seeded_record(
        truth: &TorqueUnit,
        cb: &Counterbalance,
        cov: &LengthCovariance,
        sigma: f64,
        seed: u64,
    ) -> (Extreme, Extreme) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let chol = nalgebra::Matrix5::from_fn(|i, j| cov.matrix()[i][j])
            .cholesky()
            .unwrap()
            .l();
        let z = nalgebra::Vector5::from_fn(|_, _| StandardNormal.sample(&mut rng));
        let dx = chol * z;
        let x = truth.lengths();
        let found = truth.with_lengths(std::array::from_fn(|k| x[k] + dx[k])).unwrap();
        let a = angles(600);
        let loads = a
            .iter()
            .map(|x| {
                let e: f64 = StandardNormal.sample(&mut rng);
                smooth_load(*x) + sigma * e
            })
            .collect();
        let card = Card::new(loads, a, None).unwrap();
        let samples = net_torque(&found, &card, cb, None);
        let unc = TorqueUncertainty {
            geometry: Some(cov),
            load_noise_n: card.load_noise_n(),
            crank_angle_noise: None,
            counterbalance: None,
            rotary: None,
        };
        extremes(&found, &card, &samples, &unc)
    }

    /// Over 200 seeded records: the coverage of the peak's and the
    /// minimum's intervals, the spread of the peak's estimates against its
    /// standard error, the bias, and the Kolmogorov-Smirnov distance from
    /// uniform of the probability that the peak exceeds a rating set at
    /// the true peak (uniform when calibrated).
    fn sweep(cb: &Counterbalance) -> (f64, f64, f64, f64, f64, usize, usize) {
        let truth = unit();
        let cov = covariance();
        let (hi, lo) = true_extremes(&truth, cb);
        let records = 200;
        let (mut covered, mut covered_min, mut with_competitors, mut rounded) = (0, 0, 0, 0);
        let (mut probabilities, mut estimates, mut errors) = (Vec::new(), Vec::new(), Vec::new());
        for seed in 0..records {
            let (p, m) = seeded_record(&truth, cb, &cov, 600.0, 9_000 + seed);
            covered += usize::from(p.interval_95_n_m.0 <= hi && hi <= p.interval_95_n_m.1);
            covered_min += usize::from(m.interval_95_n_m.0 <= lo && lo <= m.interval_95_n_m.1);
            with_competitors += usize::from(!p.competitors.is_empty());
            rounded += usize::from(p.misfit_n_m.is_some() || m.misfit_n_m.is_some());
            probabilities.push(p.probability_beyond(hi));
            estimates.push(p.net_torque_n_m);
            errors.push(p.std_error_n_m);
        }
        let n = records as f64;
        probabilities.sort_by(f64::total_cmp);
        let ks = probabilities
            .iter()
            .enumerate()
            .map(|(i, p)| ((i + 1) as f64 / n - p).abs().max((i as f64 / n - p).abs()))
            .fold(0.0, f64::max);
        let mean = estimates.iter().sum::<f64>() / n;
        let spread = (estimates.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let predicted = (errors.iter().map(|e| e * e).sum::<f64>() / n).sqrt();
        println!(
            "M {:.0} N m: peak {hi:.0} N m, coverage {:.3}, minimum's {:.3}; spread {spread:.0} N m \
             against a standard error of {predicted:.0} N m; bias {:.0} N m; competitors in {with_competitors} \
             records; KS distance of the probabilities from uniform {ks:.3}; an extreme said rounded off in \
             {rounded}",
            cb.max_moment_n_m(),
            covered as f64 / n,
            covered_min as f64 / n,
            mean - hi
        );
        (
            covered as f64 / n,
            covered_min as f64 / n,
            spread / predicted,
            (mean - hi) / predicted,
            ks,
            with_competitors,
            rounded,
        )
    }

    #[test]
    fn with_one_top_the_intervals_hold_and_the_exceedance_probability_is_calibrated_over_200_seeded_records()
    {
        // Under-balanced: the upstroke's peak stands well above the rest.
        let (coverage, coverage_min, spread, bias, ks, _, rounded) =
            sweep(&Counterbalance::new(55_000.0, 5.0).unwrap());
        assert!((0.90..=0.99).contains(&coverage), "{coverage}");
        assert!((0.90..=0.99).contains(&coverage_min), "{coverage_min}");
        assert!((spread - 1.0).abs() < 0.15, "{spread}");
        assert!(bias.abs() < 0.25, "{bias}");
        // The 1 % critical value of the Kolmogorov-Smirnov distance for 200
        // draws: 1.63 / sqrt(200).
        assert!(ks < 1.63 / 200f64.sqrt(), "{ks}");
        // A smooth card's tops are parabolas within the window: the misfit
        // test, at three standard deviations, seldom calls them corners.
        assert!(rounded <= 6, "{rounded} of 200 records");
    }

    #[test]
    fn with_three_tops_within_two_standard_errors_the_simultaneous_interval_still_holds() {
        // Balanced: three tops of the net torque within 310 N m of each
        // other (at 54, 205 and 272 deg), less than two standard errors.
        let (coverage, coverage_min, _, _, _, competing, _) =
            sweep(&Counterbalance::new(70_000.0, 5.0).unwrap());
        assert!((0.90..=0.99).contains(&coverage), "{coverage}");
        assert!((0.90..=0.99).contains(&coverage_min), "{coverage_min}");
        assert!(competing > 100, "{competing}");
    }

    #[test]
    fn a_top_sharper_than_the_windows_quadratic_is_measured_by_the_kinked_fit_within_a_percent_of_the_curves_own_top(
    ) {
        let u = unit();
        let cb = Counterbalance::new(55_000.0, 5.0).unwrap();
        let a = angles(720);
        let smooth = Card::new(a.iter().map(|x| smooth_load(*x)).collect(), a.clone(), None).unwrap();
        let top = extremes(&u, &smooth, &net_torque(&u, &smooth, &cb, None), &quiet()).0;
        assert_eq!(top.corner, None, "a smooth top is the quadratic's");
        // A valve's corner: 3 kN more load over 2 deg either side of the
        // smooth top, a tent no parabola over +-10 deg follows.
        let tent = |x: f64| 3_000.0 * (1.0 - (x - top.crank_angle_deg).abs() / 2.0).max(0.0);
        let card = Card::new(a.iter().map(|x| smooth_load(*x) + tent(*x)).collect(), a, None).unwrap();
        let samples = net_torque(&u, &card, &cb, None);
        let (peak, _) = extremes(&u, &card, &samples, &quiet());
        let corner = peak.corner.expect("the corner is found");
        println!(
            "corner: estimate {:.0} N m, the quadratic's {:.0} N m, the curve's top {:.0} N m",
            peak.net_torque_n_m, corner.quadratic_n_m, peak.sample_net_torque_n_m
        );
        assert!(corner.quadratic_misfit_n_m > 100.0, "{corner:?}");
        assert!(
            peak.sample_net_torque_n_m - corner.quadratic_n_m > 1_000.0,
            "the quadratic rounds it off: {peak:?}"
        );
        assert!(
            (peak.net_torque_n_m / peak.sample_net_torque_n_m - 1.0).abs() < 0.01,
            "{peak:?}"
        );
    }

    #[test]
    fn a_crank_readings_noise_adds_the_loads_slope_times_it_to_each_samples_variance() {
        let u = unit();
        let cb = Counterbalance::new(55_000.0, 5.0).unwrap();
        let a = angles(720);
        let card = Card::new(a.iter().map(|x| smooth_load(*x)).collect(), a, None).unwrap();
        let samples = net_torque(&u, &card, &cb, None);
        let (sigma_w, sigma_theta) = (300.0, 0.2);
        let with = TorqueUncertainty {
            load_noise_n: sigma_w,
            crank_angle_noise: Some(CrankAngleNoise {
                std_dev_deg: sigma_theta,
            }),
            ..quiet()
        };
        let variances = sample_variances(&card, &ByCrankAngle::of(&card), &samples, &with);
        for (v, s) in variances.iter().zip(&samples) {
            // dW/dtheta of the smooth card, per degree.
            let h = 1e-4;
            let slope = (smooth_load(s.crank_angle_deg + h) - smooth_load(s.crank_angle_deg - h)) / (2.0 * h);
            let expected = s.torque_factor_m.powi(2) * (sigma_w.powi(2) + (slope * sigma_theta).powi(2));
            assert!(
                (v - expected).abs() < 1e-3 * expected,
                "{v} against {expected} at {}",
                s.crank_angle_deg
            );
        }
        let (peak, _) = extremes(&u, &card, &samples, &with);
        let (without, _) = extremes(
            &u,
            &card,
            &samples,
            &TorqueUncertainty {
                crank_angle_noise: None,
                ..with
            },
        );
        assert!(peak.parts.load_noise_n_m > without.parts.load_noise_n_m);
    }

    /// No uncertainty at all.
    fn quiet() -> TorqueUncertainty<'static> {
        TorqueUncertainty {
            geometry: None,
            load_noise_n: 0.0,
            crank_angle_noise: None,
            counterbalance: None,
            rotary: None,
        }
    }

    #[test]
    fn the_normal_quantile_inverts_the_distribution_function() {
        assert!((normal_quantile(0.975) - Z_95).abs() < 1e-9);
        for p in [1e-6, 0.1, 0.5, 0.9, 0.999] {
            assert!((normal_cdf(normal_quantile(p)) - p).abs() < 1e-10, "{p}");
        }
    }

    #[test]
    fn the_covariance_must_be_symmetric_positive_semidefinite_and_finite() {
        let mut m = *covariance().matrix();
        m[1][2] *= 1.5;
        let e = LengthCovariance::new(m).unwrap_err();
        assert_eq!(e.field, COVARIANCE_FIELD);
        assert!(e.rule.contains("symmetric"), "{e}");
        let mut m = *covariance().matrix();
        m[1][2] = 2.0 * m[1][1];
        m[2][1] = m[1][2];
        let e = LengthCovariance::new(m).unwrap_err();
        assert!(e.rule.contains("positive semidefinite"), "{e}");
        let mut m = *covariance().matrix();
        m[3][3] = f64::NAN;
        assert_eq!(LengthCovariance::new(m).unwrap_err().index, Some(18));
        assert!(LengthCovariance::from_standard_errors([0.01; 5]).is_ok());
    }
}
