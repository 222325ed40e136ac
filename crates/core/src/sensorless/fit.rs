//! The joint measurement model of a record without a crank-angle channel:
//! the beam angle (and the switch's firing times) predicted from the
//! lengths and a model of the crank's speed, integrated in time.
//!
//! ```text
//! phi(t_0) = phase,   dphi/dt = s w(phi, t),   theta_i = g(phi(t_i); L, P, H, L_B)
//! ```
//!
//! with s the paper's rotation sign and g the forward kinematics (paper eqs
//! 1-7). The speed w is one of [`SpeedModel`]: harmonics of the crank
//! angle, or the slip line of the motor under the net torque (API Spec
//! 11E's `TF (W - SU) - M sin(theta + tau)`, [`crate::torque::net`]) with
//! the rotating inertia's lag. The crank angle is integrated on the samples'
//! clock by the two-step Adams-Bashforth rule (one kinematic evaluation a
//! sample, whose rate dtheta/dphi the torque factor needs anyway; its
//! h^2 error is about 1e-5 rad at 500 samples a turn).
//!
//! Parameters, in this order: `[L, P, H, L_B, phase, w0, speed..., psi]`,
//! psi (the switch's travelled angle at its first firing) only when the
//! switch fired within the record. The problem is solved by
//! Levenberg-Marquardt ([`crate::optimize::lm`]) with a forward-difference
//! Jacobian; the same Jacobian gives the Fisher information.

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use std::f64::consts::TAU;

use crate::model::{ForwardModel, Linkage};
use crate::optimize::lm::{LeastSquares, LevenbergMarquardt, NormalEquations};

/// The largest inertia time constant the torque model takes (s): far above
/// the 0.01 to 0.3 s of the drives simulated, and short of the turn, where a
/// lag would leave the speed constant (the constant-speed solution's
/// basin).
pub const MAX_TIME_CONSTANT_S: f64 = 1.0;

/// The relative fall of the cost below which the joint fit stops: the cost
/// is half the chi-square (hundreds), so about 1e-7 of a unit of
/// chi-square, where the fit's last steps move the lengths by far less than
/// a thousandth of their standard errors.
pub const JOINT_COST_TOLERANCE: f64 = 1e-10;

/// How the crank's speed is modelled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SpeedModel {
    /// `w = w0 (1 + sum_k a_k cos k phi + b_k sin k phi)`, k = 1..=K: the
    /// speed free within the turn, `2 K` parameters.
    Harmonics(usize),
    /// The motor's slip line under the net torque (see
    /// [`crate::sensorless::load`]): quasi-statically `w = w0 (1 + d)`,
    /// `d = c1 rate(phi) (W - SU) / W_ref + c2 sin phi + c3 cos phi`, `d`
    /// times `generating_slope` where it is positive (the motor
    /// generating), then lagged by the inertia's time constant tau when
    /// `inertia` holds, the first sample's speed off the slip line by a
    /// parameter of its own: 2 or 3 parameters, and 2 more with the
    /// inertia.
    Torque {
        /// Whether the time constant and the first sample's lag are
        /// parameters (else the speed is on the slip line).
        inertia: bool,
        /// The slip line's slope while generating over its slope while
        /// driving: eta^2, eta the drive's efficiency.
        generating_slope: f64,
        /// The counterbalance's offset tau (rad, API Spec 11E's) when
        /// declared: the counterbalance's term is then
        /// `c2 sin(theta_api + tau)` with one coefficient, theta_api the
        /// API crank angle (from 12 o'clock in the direction of rotation),
        /// instead of `c2 sin phi + c3 cos phi`.
        counterbalance_offset_rad: Option<f64>,
    },
}

impl SpeedModel {
    /// Parameters of the speed model besides w0.
    pub fn len(&self) -> usize {
        match self {
            SpeedModel::Harmonics(k) => 2 * k,
            SpeedModel::Torque {
                inertia,
                counterbalance_offset_rad,
                ..
            } => 1 + Self::counterbalance_len(*counterbalance_offset_rad) + 2 * usize::from(*inertia),
        }
    }

    /// The counterbalance's coefficients: 2 with its offset free, else 1.
    pub fn counterbalance_len(offset: Option<f64>) -> usize {
        if offset.is_some() {
            1
        } else {
            2
        }
    }

    /// Whether it has no parameters besides w0.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The record as the joint model sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// Time from the first sample (s).
    pub time_s: Vec<f64>,
    /// The paper's beam angle per sample (rad).
    pub theta: Vec<f64>,
    /// `(W - SU) / W_ref` per sample, for the torque model.
    pub load: Option<Vec<f64>>,
    /// Switch firings within the record, from the first sample (s).
    pub marks: Vec<f64>,
    /// R_m (m), fixed.
    pub crank_radius: f64,
    /// The paper's rotation sign: phi = phase + s * travelled.
    pub sign: f64,
    /// The speed model.
    pub speed: SpeedModel,
    /// The beam angle's noise (rad).
    pub sigma_theta: f64,
    /// The switch's timing jitter (s).
    pub sigma_switch_s: f64,
}

/// The model at one parameter vector.
#[derive(Debug, Clone)]
pub struct Trajectory {
    /// The paper's phi per sample (rad), unwrapped.
    pub phi: Vec<f64>,
    /// The crank's speed per sample (rad/s, positive).
    pub speed: Vec<f64>,
    /// The modelled beam angle per sample (rad).
    pub theta: Vec<f64>,
    /// The travelled angle at each firing (rad).
    pub at_marks: Vec<f64>,
    /// The speed at each firing (rad/s).
    pub speed_at_marks: Vec<f64>,
}

impl Joint {
    /// Number of parameters.
    pub fn dim(&self) -> usize {
        6 + self.speed.len() + usize::from(!self.marks.is_empty())
    }

    /// Index of the first speed parameter (after w0).
    pub const SPEED: usize = 6;

    /// Index of the lag's time constant tau, for a torque speed model with
    /// the inertia: after c1, c2 and, with the offset free, c3.
    pub fn time_constant_index(&self) -> Option<usize> {
        match self.speed {
            SpeedModel::Torque {
                inertia: true,
                counterbalance_offset_rad,
                ..
            } => Some(Self::SPEED + 2 + usize::from(counterbalance_offset_rad.is_none())),
            _ => None,
        }
    }

    pub(crate) fn linkage(&self, x: &[f64]) -> Linkage {
        Linkage {
            crank_radius: self.crank_radius,
            link_length: x[0],
            base_length: x[1],
            height: x[2],
            rear_arm: x[3],
        }
    }

    /// The modelled record at `x`, `None` where the linkage does not
    /// assemble or the speed model stops the crank.
    pub fn trajectory(&self, x: &[f64]) -> Option<Trajectory> {
        if x.len() != self.dim() {
            return None;
        }
        let linkage = self.linkage(x);
        linkage.check().ok()?;
        let fm = ForwardModel::new(&linkage);
        let twelve = twelve_oclock(&fm);
        let n = self.time_s.len();
        let (phase, w0) = (x[4], x[5]);
        if !(w0 > 0.0 && w0.is_finite()) {
            return None;
        }
        let c = &x[Self::SPEED..Self::SPEED + self.speed.len()];
        let mut phi = Vec::with_capacity(n);
        let mut speed = Vec::with_capacity(n);
        let mut theta = Vec::with_capacity(n);
        let mut p = phase;
        // The drive's linear target (the slip line's relative speed
        // change while driving) at the previous sample.
        let mut d_prev = 0.0;
        let declared = match self.speed {
            SpeedModel::Torque {
                counterbalance_offset_rad: Some(tau),
                ..
            } => Some(DeclaredOffsetTerm::new(twelve, self.sign, tau)),
            _ => None,
        };
        for i in 0..n {
            let (b, (sp, cp)) = fm.beam_angle_with_gradient_and_crank(p);
            let w = match self.speed {
                SpeedModel::Harmonics(k) => {
                    let mut f = 1.0;
                    for h in 1..=k {
                        let (s, co) = (h as f64 * p).sin_cos();
                        f += c[2 * h - 2] * co + c[2 * h - 1] * s;
                    }
                    w0 * f
                }
                SpeedModel::Torque {
                    inertia,
                    generating_slope,
                    ..
                } => {
                    let load = self.load.as_ref().map_or(0.0, |l| l[i]);
                    let (cb, next) = match declared {
                        None => (c[1] * sp + c[2] * cp, 3),
                        Some(term) => (c[1] * term.at(sp, cp), 2),
                    };
                    let d = c[0] * b.rate * load + cb;
                    let tau = if inertia { c[next] } else { 0.0 };
                    if !(0.0..=MAX_TIME_CONSTANT_S).contains(&tau) {
                        return None;
                    }
                    // On the slip line: slope eta^2 while generating.
                    let on_line = if d > 0.0 { d * generating_slope } else { d };
                    let e = if i == 0 {
                        // The first sample's speed lags the slip line by
                        // a parameter of its own: a unit whose time
                        // constant is a few percent of the stroke is up
                        // to 4 % off it there, and starting on the line
                        // shifts the whole record's phase by that
                        // transient (0.5 deg on the drive-simulated
                        // record 40,084, biasing its lengths by 5 %).
                        on_line + if inertia { c[next + 1] } else { 0.0 }
                    } else if tau == 0.0 {
                        on_line
                    } else {
                        let dt = self.time_s[i] - self.time_s[i - 1];
                        lagged_step(speed[i - 1] / w0 - 1.0, d_prev, d, dt, tau, generating_slope)
                    };
                    d_prev = d;
                    w0 * (1.0 + e)
                }
            };
            if !(w > 0.0 && w.is_finite()) {
                return None;
            }
            phi.push(p);
            speed.push(w);
            theta.push(b.theta);
            if i + 1 < n {
                let dt = self.time_s[i + 1] - self.time_s[i];
                let step = if i == 0 {
                    w * dt
                } else {
                    let back = self.time_s[i] - self.time_s[i - 1];
                    dt * (w + 0.5 * dt / back * (w - speed[i - 1]))
                };
                p += self.sign * step;
            }
        }
        let mut at_marks = Vec::with_capacity(self.marks.len());
        let mut speed_at_marks = Vec::with_capacity(self.marks.len());
        for t in &self.marks {
            let k = self.time_s.partition_point(|v| v <= t).clamp(1, n - 1) - 1;
            let h = self.time_s[k + 1] - self.time_s[k];
            let u = (t - self.time_s[k]) / h;
            let (a, b) = (self.sign * (phi[k] - phase), self.sign * (phi[k + 1] - phase));
            let (da, db) = (speed[k] * h, speed[k + 1] * h);
            let (u2, u3) = (u * u, u * u * u);
            at_marks.push(
                (2.0 * u3 - 3.0 * u2 + 1.0) * a
                    + (u3 - 2.0 * u2 + u) * da
                    + (-2.0 * u3 + 3.0 * u2) * b
                    + (u3 - u2) * db,
            );
            speed_at_marks.push(speed[k] + u * (speed[k + 1] - speed[k]));
        }
        Some(Trajectory {
            phi,
            speed,
            theta,
            at_marks,
            speed_at_marks,
        })
    }

    /// The weighted residuals at `x`: the beam angles', then the switch's.
    pub fn residuals(&self, x: &[f64]) -> Option<Vec<f64>> {
        let tr = self.trajectory(x)?;
        Some(self.residuals_of(x, &tr))
    }

    fn residuals_of(&self, x: &[f64], tr: &Trajectory) -> Vec<f64> {
        let mut r: Vec<f64> = self
            .theta
            .iter()
            .zip(&tr.theta)
            .map(|(m, g)| (m - g) / self.sigma_theta)
            .collect();
        if !self.marks.is_empty() {
            let psi = x[self.dim() - 1];
            for (j, (a, w)) in tr.at_marks.iter().zip(&tr.speed_at_marks).enumerate() {
                r.push((a - psi - TAU * j as f64) / (w * self.sigma_switch_s));
            }
        }
        r
    }

    /// Forward-difference steps per parameter.
    fn steps(&self, x: &[f64]) -> Vec<f64> {
        (0..x.len())
            .map(|j| {
                let typical = match j {
                    0..=3 => 1.0,
                    4 => 1.0,
                    5 => x[5].abs(),
                    _ if j == x.len() - 1 && !self.marks.is_empty() => 1.0,
                    _ => 0.01,
                };
                1e-7 * (x[j].abs() + typical)
            })
            .collect()
    }

    /// The residuals and their Jacobian (rows: residuals) at `x`.
    pub fn jacobian(&self, x: &[f64]) -> Option<(Vec<f64>, DMatrix<f64>)> {
        let tr = self.trajectory(x)?;
        let r0 = self.residuals_of(x, &tr);
        let h = self.steps(x);
        let mut j = DMatrix::zeros(r0.len(), x.len());
        // The switch's phase psi enters its residuals alone, as
        // `-psi / (w sigma)`: its column needs no trajectory.
        let numeric = if self.marks.is_empty() {
            x.len()
        } else {
            let n = self.theta.len();
            for (m, w) in tr.speed_at_marks.iter().enumerate() {
                j[(n + m, x.len() - 1)] = -1.0 / (w * self.sigma_switch_s);
            }
            x.len() - 1
        };
        // Each column is a trajectory of its own, so the columns run on
        // the rayon pool (a pure function of x and k: the same whatever the
        // number of threads).
        let columns: Vec<Option<(Vec<f64>, f64)>> = (0..numeric)
            .into_par_iter()
            .map(|k| {
                let mut xp = x.to_vec();
                xp[k] = x[k] + h[k];
                match self.residuals(&xp) {
                    Some(r) => Some((r, h[k])),
                    None => {
                        xp[k] = x[k] - h[k];
                        Some((self.residuals(&xp)?, -h[k]))
                    }
                }
            })
            .collect();
        for (k, column) in columns.into_iter().enumerate() {
            let (rp, step) = column?;
            for (i, (a, b)) in rp.iter().zip(&r0).enumerate() {
                j[(i, k)] = (a - b) / step;
            }
        }
        Some((r0, j))
    }

    /// Minimises from `x0` by Levenberg-Marquardt.
    pub fn solve(&self, x0: &[f64], max_iterations: usize) -> Option<Vec<f64>> {
        let lm = LevenbergMarquardt::new()
            .with_max_iterations(max_iterations)
            .ok()?
            .with_step_tolerance(1e-9)
            .ok()?
            .with_cost_tolerance(JOINT_COST_TOLERANCE)
            .ok()?;
        lm.minimize(self, x0).map(|r| r.x)
    }
}

impl LeastSquares for Joint {
    fn dim(&self) -> usize {
        Joint::dim(self)
    }

    fn cost(&self, x: &[f64]) -> Option<f64> {
        let r = self.residuals(x)?;
        Some(0.5 * r.iter().map(|v| v * v).sum::<f64>())
    }

    fn normal_equations(&self, x: &[f64]) -> Option<NormalEquations> {
        let (r, j) = self.jacobian(x)?;
        let rv = DVector::from_column_slice(&r);
        Some(NormalEquations {
            cost: 0.5 * rv.norm_squared(),
            jtj: j.transpose() * &j,
            jtr: j.transpose() * rv,
        })
    }
}

/// One sample's step of the crank's relative speed `e` (`w = w0 (1 + e)`)
/// under `J dw/dt = T_d(w) - T_net`: with the drive's torque linear in the
/// slip, `de/dt = -(k / tau) (e - d / k)`, d the slip line's relative speed
/// change while driving (linear in time between the samples, `d0` to
/// `d1` over `dt`), tau the time constant while driving, and `k` 1 while
/// the motor drives (`e < 0`) but `1 / eta^2` while it generates: the
/// drive's torque is `eta N T_m` driving and `N T_m / eta` generating
/// ([`crate::drive::Drive::crank_torque_n_m`]), so both the target and the
/// time constant change where the speed crosses w0. Each regime's step is
/// exact; a step that crosses w0 is split there (Newton on the first
/// regime's solution), so the speed is continuous in the parameters.
fn lagged_step(e0: f64, d0: f64, d1: f64, dt: f64, tau: f64, generating_slope: f64) -> f64 {
    // Regime by the sign of e, or of its rate at e = 0.
    let generating = |e: f64, d: f64| e > 0.0 || (e == 0.0 && d > 0.0);
    let regime = |gen: bool| {
        if gen {
            (generating_slope, tau * generating_slope)
        } else {
            (1.0, tau)
        }
    };
    // e(t) from e(0) = a, the target y = g d linear from y0 with slope
    // sy, time constant T: y(t) - sy T + (a - y0 + sy T) exp(-t / T).
    let solve = |a: f64, y0: f64, sy: f64, big_t: f64, t: f64| {
        y0 + sy * t - sy * big_t + (a - y0 + sy * big_t) * (-t / big_t).exp()
    };
    let slope = (d1 - d0) / dt;
    let gen0 = generating(e0, d0);
    let (g, big_t) = regime(gen0);
    let e1 = solve(e0, g * d0, g * slope, big_t, dt);
    if generating(e1, d1) == gen0 || e0 == 0.0 && e1 == 0.0 {
        return e1;
    }
    // The crossing: e's sign changed within the step.
    let mut t = dt * e0 / (e0 - e1);
    for _ in 0..4 {
        let f = solve(e0, g * d0, g * slope, big_t, t);
        let rate = g * slope - (e0 - g * d0 + g * slope * big_t) / big_t * (-t / big_t).exp();
        if rate == 0.0 {
            break;
        }
        t = (t - f / rate).clamp(0.0, dt);
    }
    let (g2, big_t2) = regime(!gen0);
    let dc = d0 + slope * t;
    solve(0.0, g2 * dc, g2 * slope, big_t2, dt - t)
}

/// The paper's phi (rad) at which the crank points straight up, `pi / 2 -
/// theta1 - phi0` ([`crate::model::Kinematics::twelve_oclock_crank_angle`]):
/// the API crank angle is `s (phi - this)`, s the paper's rotation sign.
pub fn twelve_oclock(fm: &ForwardModel) -> f64 {
    std::f64::consts::FRAC_PI_2 - fm.theta1() - fm.phi0()
}

/// A declared counterbalance offset's torque term,
/// `sin(sign (phi - twelve) + tau)`, from the crank angle's sine and cosine
/// by angle addition: `sign sin phi cos d + cos phi sin d` with
/// `d = tau - sign twelve`. A
/// trajectory has them from the beam angle's one `sin_cos` a sample
/// ([`ForwardModel::beam_angle_with_gradient_and_crank`]), so the term
/// costs it no `sin` of its own.
#[derive(Debug, Clone, Copy)]
pub(crate) struct DeclaredOffsetTerm {
    sign: f64,
    sin_d: f64,
    cos_d: f64,
}

impl DeclaredOffsetTerm {
    /// For the twelve o'clock crank angle `twelve` ([`twelve_oclock`]),
    /// the rotation's `sign` and the declared offset `tau` (rad).
    pub(crate) fn new(twelve: f64, sign: f64, tau: f64) -> Self {
        let (sin_d, cos_d) = (tau - sign * twelve).sin_cos();
        DeclaredOffsetTerm { sign, sin_d, cos_d }
    }

    /// The term at a crank angle of sine `sin_phi` and cosine `cos_phi`.
    #[inline]
    pub(crate) fn at(&self, sin_phi: f64, cos_phi: f64) -> f64 {
        self.sign * sin_phi * self.cos_d + cos_phi * self.sin_d
    }
}

/// The inverse of a symmetric positive definite matrix, `None` when it is
/// singular to working precision. The matrix is equilibrated by its
/// diagonal first, since the parameters' scales differ by orders of
/// magnitude.
pub fn inverse_spd(a: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let d = a.nrows();
    let s: Vec<f64> = (0..d).map(|i| a[(i, i)].max(1e-300).sqrt()).collect();
    let scaled = DMatrix::from_fn(d, d, |i, j| a[(i, j)] / (s[i] * s[j]));
    let inv = scaled.cholesky()?.inverse();
    let out = DMatrix::from_fn(d, d, |i, j| inv[(i, j)] / (s[i] * s[j]));
    out.iter().all(|v| v.is_finite()).then_some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn joint(speed: SpeedModel) -> Joint {
        let n = 200;
        Joint {
            time_s: (0..n).map(|i| 0.02 * i as f64).collect(),
            theta: vec![0.0; n],
            load: Some(vec![1.0; n]),
            marks: vec![],
            crank_radius: Linkage::TABLE1.crank_radius,
            sign: -1.0,
            speed,
            sigma_theta: 1e-3,
            sigma_switch_s: 2e-3,
        }
    }

    fn table1(rest: &[f64]) -> Vec<f64> {
        let l = Linkage::TABLE1;
        let mut x = vec![l.link_length, l.base_length, l.height, l.rear_arm, 0.3, 0.7];
        x.extend_from_slice(rest);
        x
    }

    #[test]
    fn a_constant_speed_integrates_to_an_angle_linear_in_time() {
        let j = joint(SpeedModel::Harmonics(0));
        let tr = j.trajectory(&table1(&[])).unwrap();
        for (p, t) in tr.phi.iter().zip(&j.time_s) {
            assert!((p - (0.3 - 0.7 * t)).abs() < 1e-12, "{p} at {t}");
        }
        // A torque model with no coefficients and no lag is the same.
        let k = joint(SpeedModel::Torque {
            inertia: true,
            generating_slope: 0.9,
            counterbalance_offset_rad: None,
        });
        let same = k.trajectory(&table1(&[0.0, 0.0, 0.0, 0.05, 0.0])).unwrap();
        assert_eq!(same.phi, tr.phi);
        // The wrong number of parameters is not evaluated.
        assert!(k.trajectory(&table1(&[0.0])).is_none());
    }

    #[test]
    fn a_lagged_step_across_the_synchronous_speed_matches_a_fine_integration_of_the_drive() {
        // de/dt = -(k / tau) (e - d / k), k = 1 driving, 1 / g generating,
        // d linear in time: integrated by RK4 in 20,000 steps, apart from
        // the closed forms and the split at the crossing.
        let (tau, g, dt) = (0.3, 0.9, 0.05);
        for (e0, d0, d1) in [
            (-0.02, 0.04, 0.06),
            (0.03, -0.05, -0.02),
            (-0.01, -0.02, -0.03),
            (0.0, 0.01, 0.02),
        ] {
            let rate = |t: f64, e: f64| {
                let d = d0 + (d1 - d0) * t / dt;
                let k = if e > 0.0 { 1.0 / g } else { 1.0 };
                -(k / tau) * (e - d / k)
            };
            let n = 20_000;
            let h = dt / n as f64;
            let mut e = e0;
            for i in 0..n {
                let t = i as f64 * h;
                let k1 = rate(t, e);
                let k2 = rate(t + 0.5 * h, e + 0.5 * h * k1);
                let k3 = rate(t + 0.5 * h, e + 0.5 * h * k2);
                let k4 = rate(t + h, e + h * k3);
                e += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
            }
            let step = lagged_step(e0, d0, d1, dt, tau, g);
            assert!((step - e).abs() < 1e-9, "from {e0}: {step} against {e}");
        }
    }

    #[test]
    fn a_speed_harmonic_integrates_to_its_closed_form() {
        // dphi/dt = -w0 (1 + a cos phi) has the closed form
        // tan(phi / 2) = sqrt((1 + a) / (1 - a)) tan(-w0 sqrt(1 - a^2) t / 2 + c).
        let a = 0.1;
        let j = joint(SpeedModel::Harmonics(1));
        let tr = j.trajectory(&table1(&[a, 0.0])).unwrap();
        let r = ((1.0 + a) / (1.0 - a)).sqrt();
        let c = ((0.3f64 / 2.0).tan() / r).atan();
        for (p, t) in tr.phi.iter().zip(&j.time_s).take(60) {
            let exact = 2.0 * (r * (c - 0.7 * (1.0 - a * a).sqrt() * t / 2.0).tan()).atan();
            assert!((p - exact).abs() < 1e-5, "{p} vs {exact} at {t}");
        }
    }
}
