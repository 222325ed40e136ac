//! The counterbalance: its effect at the polished rod, its estimate from
//! motor power, the ideal one, and where the counterweights go.
//!
//! # Counterbalance effect
//!
//! The polished-rod load the counterweights balance with the crank at 90
//! deg (the load a counterbalance-effect test reads, brake set and cranks
//! level): the W for which the net torque vanishes there,
//!
//! ```text
//! CBE = SU + M sin(90 deg + tau) / TF(90 deg) = SU + M cos(tau) / TF(90 deg).
//! ```
//!
//! For a crank in line with its weights (tau = 0) this is Lone Star's
//! "CBE = CBT / TF@90 + SU" (the "Counterweight Position & Counterbalance
//! Effect" sheet, with CBT the counterbalance torque, our M).
//!
//! # Counterbalance from motor power
//!
//! Rowlan, McCoy and Podio (CIPC 2004-132) give the net torque from the
//! motor's power, its method 2: `T = P eta / omega` while the motor drives
//! the unit (P > 0) and `T = P / (eta omega)` while the unit drives it
//! (P < 0, generating), eta the motor's and drive's efficiency and omega
//! the crank's speed. With the card's rod torque, the counterbalance is
//! then linear in `a = M cos tau` and `b = M sin tau`:
//!
//! ```text
//! TF (W - SU) [+ T_inertia] - T_motor = a sin(theta) + b cos(theta)  [+ SU' TF]
//! ```
//!
//! (SU moved to the right-hand side as a third unknown when it is to be
//! fitted too). Linear least squares gives `(a, b [, SU])` with the
//! covariance `s^2 (X^T X)^-1`, and M, tau with their standard errors by
//! the delta method. The torque factor and the card are taken as exact:
//! the motor power's scatter is the only error, so the intervals leave out
//! the geometry's and the load cell's shares. With SU fitted the columns TF
//! and sin(theta) are nearly proportional on most units (the torque factor
//! is nearly a sinusoid), so SU is poorly determined: its standard error
//! says how poorly.
//!
//! # Ideal counterbalance
//!
//! The M (tau kept) that minimises the peak |net torque|. Each sample's
//! |T_i(M)| = |r_i - M s_i|, with r_i the torque without counterbalance and
//! s_i = sin(theta_i + tau), is the larger of two functions affine in M,
//! so the peak is the maximum of 2n affine functions: convex and piecewise
//! linear. Its minimum is found exactly, by bisection on the sign of its
//! right derivative (the largest slope among the lines that attain the
//! maximum) and then the intersection of the two lines active either side.

use crate::identify::input::InputError;
use crate::identify::uncertainty::Z_95;
use crate::shown::Shown;

use super::card::{Card, PathPoint};
use super::net::{Counterbalance, TorqueSample, TorqueUnit, MAX_MOMENT_N_M};
use super::work::SmootherNoise;

/// The polished-rod load the counterweights balance at 90 deg (N), or
/// `None` where the torque factor at 90 deg is (nearly) zero.
pub fn counterbalance_effect_n(unit: &TorqueUnit, counterbalance: &Counterbalance) -> Option<f64> {
    let tf = unit.torque_factor(90.0);
    (tf.abs() > 1e-9).then(|| {
        unit.structural_unbalance_n()
            + counterbalance.max_moment_n_m() * (90.0 + counterbalance.offset_deg()).to_radians().sin() / tf
    })
}

/// The counterbalance of offset `offset_deg` whose effect is `effect_n`
/// (a counterbalance-effect test's reading, Rowlan, McCoy and Podio's
/// method 3): `M = (CBE - SU) TF(90 deg) / sin(90 deg + tau)`.
pub fn counterbalance_from_effect(
    unit: &TorqueUnit,
    effect_n: f64,
    offset_deg: f64,
) -> Result<Counterbalance, InputError> {
    let s = (90.0 + offset_deg).to_radians().sin();
    if s.abs() < 1e-6 {
        return Err(InputError::new(
            "counterbalance.offset_deg",
            format!(
                "an offset of {offset_deg} deg puts the counterweights' moment out of play at 90 deg: a \
                 counterbalance-effect test cannot measure it"
            ),
        ));
    }
    let moment = (effect_n - unit.structural_unbalance_n()) * unit.torque_factor(90.0) / s;
    if !(effect_n.is_finite() && moment >= 0.0) {
        return Err(InputError::new(
            "counterbalance.effect_n",
            format!(
                "gives no counterbalance: a counterbalance effect of {effect_n} N with SU {} N and an offset of \
                 {offset_deg} deg needs a negative moment ({moment:.0} N m)",
                unit.structural_unbalance_n()
            ),
        ));
    }
    Counterbalance::new(moment, offset_deg)
}

/// The field of the API that holds the motor's power.
pub const POWER_FIELD: &str = "cycle.motor_power_w";
/// Largest |motor power| accepted (W): 5 MW, far beyond any beam unit's
/// motor.
pub const MAX_POWER_W: f64 = 5.0e6;

/// The efficiency of motor and drive taken when motor power comes without
/// one: a standard-efficiency motor at part load behind V-belts. Without
/// time stamps it is said in the warnings, as a counterbalance estimated
/// from the power scales with it; with them it is the prior's mean of the
/// efficiency fitted from the record's energy ([`super::rotary`]).
pub const DEFAULT_MOTOR_EFFICIENCY: f64 = 0.85;

/// Lowest efficiency of motor and drive accepted: below any motor's, so
/// that a smaller one is a unit error (a percentage sent as a fraction of
/// 100, say) and motor power divided by it stays finite.
pub const MIN_MOTOR_EFFICIENCY: f64 = 0.05;

/// Checks an efficiency of motor and drive: at least
/// [`MIN_MOTOR_EFFICIENCY`] and at most 1.
pub fn check_efficiency(field: &'static str, efficiency: f64) -> Result<(), InputError> {
    if (MIN_MOTOR_EFFICIENCY..=1.0).contains(&efficiency) {
        Ok(())
    } else {
        Err(InputError::new(
            field,
            format!(
                "must be at least {MIN_MOTOR_EFFICIENCY} and at most 1, got {}",
                Shown(efficiency)
            ),
        ))
    }
}

/// The motor's power per sample and the efficiency of motor and drive.
#[derive(Debug, Clone, PartialEq)]
pub struct MotorPower {
    power_w: Vec<f64>,
    efficiency: f64,
}

impl MotorPower {
    /// Checks every power finite and within +-[`MAX_POWER_W`] (positive
    /// while the motor drives the unit, negative while it generates) and
    /// the efficiency in (0, 1].
    pub fn new(power_w: Vec<f64>, efficiency: f64) -> Result<Self, InputError> {
        for (i, p) in power_w.iter().enumerate() {
            if !(p.is_finite() && p.abs() <= MAX_POWER_W) {
                return Err(InputError::at(
                    POWER_FIELD,
                    i,
                    format!(
                        "must be a finite number between -{MAX_POWER_W} and {MAX_POWER_W} W, got {}",
                        Shown(*p)
                    ),
                ));
            }
        }
        check_efficiency("motor_efficiency", efficiency)?;
        Ok(MotorPower { power_w, efficiency })
    }

    /// The power per sample (W).
    pub fn power_w(&self) -> &[f64] {
        &self.power_w
    }

    /// The efficiency of motor and drive.
    pub fn efficiency(&self) -> f64 {
        self.efficiency
    }

    /// The net torque at the gear reducer (N m) from the power `p` at the
    /// crank speed `omega` (rad/s): `p eta / omega` motoring, `p / (eta
    /// omega)` generating.
    pub fn net_torque_n_m(&self, p: f64, omega: f64) -> f64 {
        if p >= 0.0 {
            p * self.efficiency / omega
        } else {
            p / (self.efficiency * omega)
        }
    }
}

/// The motor's power (W) that drives a net torque `torque_n_m` at the crank
/// speed `omega` (rad/s) through a motor and drive of efficiency
/// `efficiency`: `T omega / eta` motoring, `T omega eta` generating (the
/// inverse of [`MotorPower::net_torque_n_m`]).
pub fn motor_power_w(torque_n_m: f64, omega: f64, efficiency: f64) -> f64 {
    let shaft = torque_n_m * omega;
    if shaft >= 0.0 {
        shaft / efficiency
    } else {
        shaft * efficiency
    }
}

/// The rotary inertia's term in a fit from motor power: the torque `J
/// epsilon` the motor spends turning the cranks, counterweights, sheaves
/// and rotor faster (J reduced to the crank, epsilon the crank's
/// acceleration), which the motor's power carries and the net torque of
/// API Spec 11E's static balance does not.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RotaryTerm<'a> {
    /// Left out (a card without time stamps).
    Omitted,
    /// A declared J (kg m^2), with the crank's acceleration per sample
    /// (rad/s^2).
    Declared {
        /// J (kg m^2).
        inertia_kg_m2: f64,
        /// epsilon per sample (rad/s^2).
        acceleration_rad_s2: &'a [f64],
    },
    /// J fitted jointly with the counterbalance, its column the crank's
    /// acceleration per sample (rad/s^2) of few harmonics, where the crank
    /// angle's noise leaves it almost exact; the rest of the acceleration,
    /// `full - regressor`, enters with the J fitted (a fixed point), so
    /// that the whole `J epsilon` is in the fit (and its energy over the
    /// record) while J is fitted only where the regressor is free of noise.
    Estimated {
        /// epsilon per sample (rad/s^2), of few harmonics: J's column.
        acceleration_rad_s2: &'a [f64],
        /// epsilon per sample (rad/s^2), all the harmonics the smoother
        /// keeps.
        full_acceleration_rad_s2: &'a [f64],
    },
}

/// How a fit from motor power takes the efficiency of motor and drive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EfficiencyTerm {
    /// The [`MotorPower`]'s efficiency, as exact.
    Declared,
    /// Fitted jointly, with a prior: the default and its standard
    /// deviation. The record tells the efficiency by the balance of the
    /// motor's energy against the rod's over the turn and by the asymmetry
    /// of driving (`P eta`) against generating (`P / eta`); where it tells
    /// little, the prior keeps the estimate and its uncertainty, which the
    /// counterbalance's interval carries.
    Estimated {
        /// The default (the prior's mean).
        prior: f64,
        /// The prior's standard deviation.
        prior_std: f64,
    },
}

/// What a fit from motor power takes besides the power.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitTerms<'a> {
    /// The crank's speed per sample (rad/s).
    pub speed_rad_s: &'a [f64],
    /// The articulating-inertia torque per sample (N m), if known.
    pub articulating: Option<&'a [f64]>,
    /// Whether SU is fitted too.
    pub fit_unbalance: bool,
    /// The rotary inertia's term.
    pub rotary: RotaryTerm<'a>,
    /// The efficiency's.
    pub efficiency: EfficiencyTerm,
    /// The noise of the smoother that gave the speed and the acceleration,
    /// if it is known: then the covariance is the power's white noise (half
    /// the mean square of successive residuals) plus the smoother's,
    /// carried through the speed and the acceleration by the delta method;
    /// else the residuals' scatter.
    pub smoother: Option<&'a SmootherNoise>,
}

/// The rotary inertia a fit used.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotaryFit {
    /// J reduced to the crank (kg m^2): declared, or fitted.
    pub inertia_kg_m2: f64,
    /// Its standard error (kg m^2), when fitted.
    pub std_error_kg_m2: Option<f64>,
    /// Its covariance with `(M cos tau, M sin tau, SU)`, when fitted (zero
    /// when declared).
    pub covariance_with_counterbalance: [f64; 3],
}

/// The efficiency of motor and drive a fit used.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EfficiencyFit {
    /// The efficiency used.
    pub efficiency: f64,
    /// Its standard error, when fitted (the prior's share in it).
    pub std_error: Option<f64>,
    /// What the record alone would give for the standard error, without
    /// the prior (infinite where it cannot tell the efficiency at all),
    /// when fitted.
    pub data_std_error: Option<f64>,
}

/// A counterbalance implied by another fit of the record with its
/// uncertainty: the one the `load` method's fit of the crank's speed
/// implies (`sensorless::load::Counterbalance`), for a record whose torque
/// analysis has neither a declared counterbalance nor the motor's power.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImpliedCounterbalance {
    /// M and tau.
    pub counterbalance: Counterbalance,
    /// M's standard error (N m).
    pub std_error_moment_n_m: f64,
    /// tau's standard error (deg) when tau was estimated with M; `None`
    /// when it was declared.
    pub std_error_offset_deg: Option<f64>,
}

impl ImpliedCounterbalance {
    /// The counterbalance of moment `moment_n_m` (N m) at `offset_deg`,
    /// with their standard errors. A negative moment is the same term half
    /// a turn on (a declared offset half a turn off): M's magnitude at the
    /// offset turned by 180 deg.
    pub fn new(
        moment_n_m: f64,
        std_error_moment_n_m: f64,
        offset_deg: f64,
        std_error_offset_deg: Option<f64>,
    ) -> Result<Self, InputError> {
        let (m, tau) = if moment_n_m < 0.0 {
            (-moment_n_m, offset_deg + 180.0)
        } else {
            (moment_n_m, offset_deg)
        };
        let tau = (tau + 180.0).rem_euclid(360.0) - 180.0;
        Ok(ImpliedCounterbalance {
            counterbalance: Counterbalance::new(m, tau)?,
            std_error_moment_n_m,
            std_error_offset_deg,
        })
    }

    /// M's 95 % interval (N m).
    pub fn interval_moment_n_m(&self) -> (f64, f64) {
        let (m, se) = (self.counterbalance.max_moment_n_m(), self.std_error_moment_n_m);
        (m - Z_95 * se, m + Z_95 * se)
    }

    /// The covariance of `(M cos tau, M sin tau, SU)` by the delta method,
    /// M and tau taken as uncorrelated (their gradients in the fit's two
    /// counterbalance coefficients are orthogonal), SU's row and column
    /// zero: SU is the unit's, not estimated.
    pub fn covariance(&self) -> [[f64; 3]; 3] {
        let (m, tau) = (
            self.counterbalance.max_moment_n_m(),
            self.counterbalance.offset_deg().to_radians(),
        );
        let var_m = self.std_error_moment_n_m.powi(2);
        let var_tau = self.std_error_offset_deg.map_or(0.0, |s| s.to_radians().powi(2));
        let (c, s) = (tau.cos(), tau.sin());
        // d(M cos tau) = cos dM - M sin dtau; d(M sin tau) = sin dM + M cos dtau.
        let g = [[c, -m * s], [s, m * c]];
        let mut cov = [[0.0; 3]; 3];
        for i in 0..2 {
            for j in 0..2 {
                cov[i][j] = g[i][0] * g[j][0] * var_m + g[i][1] * g[j][1] * var_tau;
            }
        }
        cov
    }
}

/// A counterbalance estimated from motor power.
#[derive(Debug, Clone, PartialEq)]
pub struct CounterbalanceFit {
    /// M and tau.
    pub counterbalance: Counterbalance,
    /// M's standard error (N m).
    pub std_error_moment_n_m: f64,
    /// tau's standard error (deg).
    pub std_error_offset_deg: f64,
    /// M's 95 % interval (N m).
    pub interval_moment_n_m: (f64, f64),
    /// tau's 95 % interval (deg).
    pub interval_offset_deg: (f64, f64),
    /// SU (N): fitted, or the unit's when not.
    pub structural_unbalance_n: f64,
    /// SU's standard error (N), when fitted.
    pub std_error_unbalance_n: Option<f64>,
    /// The covariance of `(M cos tau, M sin tau, SU)` (SU's row and column
    /// zero when it was not fitted), with the fitted J's and efficiency's
    /// uncertainty in it.
    pub covariance: [[f64; 3]; 3],
    /// The residuals' standard deviation (N m): the scatter of the motor's
    /// torque about the fit.
    pub residual_std_n_m: f64,
    /// Samples used (those at a crank speed above 1 % of the mean).
    pub samples_used: usize,
    /// The rotary inertia, when its term is in the fit.
    pub rotary: Option<RotaryFit>,
    /// The efficiency of motor and drive used.
    pub efficiency: EfficiencyFit,
}

/// Fits the counterbalance (and SU, if `fit_unbalance`) to the net torque
/// the motor's power gives, at the crank speed `speed_rad_s` per sample;
/// `inertia` is the articulating-inertia torque per sample, if known. The
/// efficiency is the power's and the rotary inertia is left out: see
/// [`fit_motor_power`] for both.
pub fn fit_from_motor_power(
    unit: &TorqueUnit,
    card: &Card,
    power: &MotorPower,
    speed_rad_s: &[f64],
    inertia: Option<&[f64]>,
    fit_unbalance: bool,
) -> Result<CounterbalanceFit, InputError> {
    fit_motor_power(
        unit,
        card,
        power,
        &FitTerms {
            speed_rad_s,
            articulating: inertia,
            fit_unbalance,
            rotary: RotaryTerm::Omitted,
            efficiency: EfficiencyTerm::Declared,
            smoother: None,
        },
    )
}

/// One sample of the fit: its regressors and the parts of its response.
struct Row {
    /// sin theta, cos theta, TF (SU's), -epsilon (J's).
    x: [f64; 4],
    /// The response without the motor's torque: `TF (W - SU) + T_ai + J
    /// epsilon` (SU and J where declared).
    base: f64,
    /// `max(P, 0) / omega` and `min(P, 0) / omega`: the motor's torque is
    /// `eta` times the first plus the second over `eta`.
    driving: f64,
    generating: f64,
    /// The sample's index in the card.
    index: usize,
    /// The acceleration beyond J's column (rad/s^2), which enters with the
    /// fitted J.
    high: f64,
    /// The crank's speed (rad/s) and its whole acceleration (rad/s^2).
    omega: f64,
    epsilon: f64,
}

impl Row {
    fn motor(&self, eta: f64) -> f64 {
        eta * self.driving + self.generating / eta
    }
}

/// The linear least squares of the rows at the efficiency `eta` over the
/// columns `cols`: the coefficients (zero outside `cols`) and the residual
/// sum of squares.
fn linear_fit(rows: &[Row], cols: &[usize], eta: f64) -> Option<([f64; 4], f64)> {
    let p = cols.len();
    let mut xtx = nalgebra::DMatrix::<f64>::zeros(p, p);
    let mut xty = nalgebra::DVector::<f64>::zeros(p);
    for r in rows {
        let y = r.base - r.motor(eta);
        for (a, ca) in cols.iter().enumerate() {
            for (b, cb) in cols.iter().enumerate() {
                xtx[(a, b)] += r.x[*ca] * r.x[*cb];
            }
            xty[a] += r.x[*ca] * y;
        }
    }
    let beta = xtx.cholesky()?.solve(&xty);
    let mut out = [0.0; 4];
    for (a, c) in cols.iter().enumerate() {
        out[*c] = beta[a];
    }
    let rss = rows
        .iter()
        .map(|r| {
            let fit: f64 = (0..4).map(|c| r.x[c] * out[c]).sum();
            (r.base - r.motor(eta) - fit).powi(2)
        })
        .sum();
    Some((out, rss))
}

/// Fits the counterbalance to the net torque the motor's power gives,
/// with the terms `terms` (Rowlan, McCoy and Podio's method 2 with the
/// rotary inertia of Gibbs's torque analysis):
///
/// ```text
/// P eta / omega - J epsilon = TF (W - SU) + T_ai - M sin(theta + tau)    (driving)
/// P / (eta omega) - J epsilon = ...                                      (generating)
/// ```
///
/// The motor's torque at the crank, `T_net + J epsilon`, is what the drive
/// gives the crank (`J dw/dt = T_d - T_net`, the crank's equation of
/// motion). Linear least squares in `(M cos tau, M sin tau [, SU] [, J])`;
/// a fitted efficiency enters by variable projection (the linear fit at
/// each efficiency, the best efficiency by golden section with the prior
/// as a penalty), and the covariance of all of them is `s^2 (Z^T Z)^-1`
/// with Z the Jacobian of the residuals, the prior's row in it; the
/// counterbalance's covariance is its block, so the intervals carry J's
/// and the efficiency's uncertainty.
pub fn fit_motor_power(
    unit: &TorqueUnit,
    card: &Card,
    power: &MotorPower,
    terms: &FitTerms<'_>,
) -> Result<CounterbalanceFit, InputError> {
    let n = card.len();
    if power.power_w.len() != n {
        return Err(InputError::new(
            POWER_FIELD,
            format!(
                "must have as many samples as cycle.crank_angle_deg ({n}), got {}",
                power.power_w.len()
            ),
        ));
    }
    let speed_rad_s = terms.speed_rad_s;
    let fit_unbalance = terms.fit_unbalance;
    let mean_speed = speed_rad_s.iter().sum::<f64>() / n as f64;
    let su = unit.structural_unbalance_n();
    let mut cols = vec![0, 1];
    if fit_unbalance {
        cols.push(2);
    }
    if matches!(terms.rotary, RotaryTerm::Estimated { .. }) {
        cols.push(3);
    }
    let p = cols.len();
    let mut rows = Vec::with_capacity(n);
    for i in 0..n {
        let omega = speed_rad_s[i];
        // NaN speeds fail the test too.
        if omega.is_nan() || omega <= 0.01 * mean_speed {
            continue;
        }
        let theta = card.crank_angle_deg()[i];
        let tf = unit.torque_factor(theta);
        let r = theta.to_radians();
        let extra = terms.articulating.map_or(0.0, |v| v[i]);
        let (rotary, epsilon, high, whole) = match terms.rotary {
            RotaryTerm::Omitted => (0.0, 0.0, 0.0, 0.0),
            RotaryTerm::Declared {
                inertia_kg_m2,
                acceleration_rad_s2,
            } => (
                inertia_kg_m2 * acceleration_rad_s2[i],
                0.0,
                0.0,
                acceleration_rad_s2[i],
            ),
            RotaryTerm::Estimated {
                acceleration_rad_s2,
                full_acceleration_rad_s2,
            } => (
                0.0,
                acceleration_rad_s2[i],
                full_acceleration_rad_s2[i] - acceleration_rad_s2[i],
                full_acceleration_rad_s2[i],
            ),
        };
        let p_w = power.power_w[i];
        rows.push(Row {
            x: [r.sin(), r.cos(), tf, -epsilon],
            base: if fit_unbalance {
                tf * card.load_n()[i]
            } else {
                tf * (card.load_n()[i] - su)
            } + extra
                + rotary,
            driving: p_w.max(0.0) / omega,
            generating: p_w.min(0.0) / omega,
            index: i,
            high,
            omega,
            epsilon: whole,
        });
    }
    let free_eta = matches!(terms.efficiency, EfficiencyTerm::Estimated { .. });
    if rows.len() < p + usize::from(free_eta) + 8 {
        return Err(InputError::new(
            POWER_FIELD,
            format!(
                "leaves {} samples at a crank speed above 1 % of the mean, too few to fit the counterbalance",
                rows.len()
            ),
        ));
    }
    let singular = || {
        InputError::new(
            POWER_FIELD,
            "does not determine the counterbalance: the samples do not span the turn".to_string(),
        )
    };
    let dof = (rows.len() - p - usize::from(free_eta)) as f64;
    // With the smoother's speed, the efficiency comes from the energy over
    // the card's whole turns (below); else from the least squares.
    let energy = match (terms.efficiency, terms.smoother, card.time_s()) {
        (EfficiencyTerm::Estimated { .. }, Some(_), Some(t)) => {
            EnergyBalance::of(unit, card, power, terms, t, fit_unbalance)
        }
        _ => None,
    };
    let declared_j = match terms.rotary {
        RotaryTerm::Declared { inertia_kg_m2, .. } => inertia_kg_m2,
        _ => 0.0,
    };
    let fit_at = |rows: &[Row], j: f64| -> Result<(f64, [f64; 4], f64), InputError> {
        let eta = match terms.efficiency {
            EfficiencyTerm::Declared => power.efficiency,
            EfficiencyTerm::Estimated { .. } if energy.is_some() => {
                energy.as_ref().map_or(power.efficiency, |e| e.efficiency(j))
            }
            EfficiencyTerm::Estimated { prior, prior_std } => {
                let (_, rss0) = linear_fit(rows, &cols, prior).ok_or_else(singular)?;
                let s2 = rss0 / dof;
                let objective = |e: f64| {
                    linear_fit(rows, &cols, e).map_or(f64::INFINITY, |(_, rss)| {
                        rss + s2 * ((e - prior) / prior_std).powi(2)
                    })
                };
                golden_section(objective, MIN_MOTOR_EFFICIENCY, 1.0)
            }
        };
        let (beta, rss) = linear_fit(rows, &cols, eta).ok_or_else(singular)?;
        Ok((eta, beta, rss))
    };
    let (mut eta, mut beta, mut rss) = fit_at(&rows, declared_j)?;
    if matches!(terms.rotary, RotaryTerm::Estimated { .. }) {
        // The fixed point of J: the acceleration beyond J's column enters
        // with the J fitted last, which is nearly orthogonal to the column,
        // so that the iteration contracts fast.
        let mut offset = 0.0;
        for _ in 0..20 {
            let j = beta[3];
            for r in rows.iter_mut() {
                r.base += (j - offset) * r.high;
            }
            offset = j;
            (eta, beta, rss) = fit_at(&rows, j)?;
            if (beta[3] - j).abs() <= 1e-6 * j.abs().max(1.0) {
                break;
            }
        }
    }
    let white = terms.smoother.map(|_| white_variance(&rows, &beta, eta));
    let s2 = white.unwrap_or(rss / dof);
    // The efficiency from the energy: its error, from the white noise over
    // the whole turns, combined with the prior by their precisions; the
    // counterbalance then moves with it by its sensitivity.
    let mut energy_eta: Option<(f64, f64, f64)> = None;
    if let (Some(e), EfficiencyTerm::Estimated { prior, prior_std }) = (&energy, terms.efficiency) {
        let data_se = e.std_error(eta, s2);
        let (wd, wp) = (1.0 / (data_se * data_se), 1.0 / (prior_std * prior_std));
        let posterior = ((eta * wd + prior * wp) / (wd + wp)).clamp(MIN_MOTOR_EFFICIENCY, 1.0);
        let se = (1.0 / (wd + wp)).sqrt();
        let (b, r) = linear_fit(&rows, &cols, posterior).ok_or_else(singular)?;
        (eta, beta, rss) = (posterior, b, r);
        energy_eta = Some((posterior, se, data_se));
    }
    let _ = rss;
    // The Jacobian's normal matrix over the free parameters: the linear
    // columns and, if fitted, the efficiency's, `dT_motor / deta`.
    let ls_eta = free_eta && energy_eta.is_none();
    let q = p + usize::from(ls_eta);
    let mut ztz = nalgebra::DMatrix::<f64>::zeros(q, q);
    let column = |r: &Row, a: usize| {
        if a < p {
            r.x[cols[a]]
        } else {
            r.driving - r.generating / (eta * eta)
        }
    };
    for r in &rows {
        for a in 0..q {
            for b in 0..q {
                ztz[(a, b)] += column(r, a) * column(r, b);
            }
        }
    }
    let data_only = ztz.clone();
    if let (true, EfficiencyTerm::Estimated { prior_std, .. }) = (ls_eta, terms.efficiency) {
        ztz[(p, p)] += s2 / (prior_std * prior_std);
    }
    let inv = ztz.clone().try_inverse().ok_or_else(singular)?;
    // The covariance s^2 (Z^T Z)^-1, and with the smoother's noise the
    // sandwich s^2 H^-1 (H + S S^T sigma_t^2 / s^2) H^-1: a change dz of
    // the smoother's residuals moves each sample's response by `-T_motor
    // omega dt' + J (-omega^3 dt'' - 3 epsilon omega dt')` (the motor's
    // torque is P eta t', and epsilon = -t'' / t'^3), the regressor's own
    // change cancelling the offset's.
    let mut total = inv.map(|v| s2 * v);
    if let Some(noise) = terms.smoother {
        let j = match terms.rotary {
            RotaryTerm::Omitted => 0.0,
            RotaryTerm::Declared { inertia_kg_m2, .. } => inertia_kg_m2,
            RotaryTerm::Estimated { .. } => beta[3],
        };
        let pt = noise.slope.nrows();
        let mut sm = nalgebra::DMatrix::<f64>::zeros(q, pt);
        for r in &rows {
            let (w, e) = (r.omega, r.epsilon);
            let g1 = -r.motor(eta) * w - 3.0 * j * e * w;
            let g2 = -j * w * w * w;
            let d = noise.slope.column(r.index) * g1 + noise.curvature.column(r.index) * g2;
            for a in 0..q {
                let z = column(r, a);
                for c in 0..pt {
                    sm[(a, c)] += z * d[c];
                }
            }
        }
        let b = &inv * sm;
        total += (&b * b.transpose()) * noise.variance_s2;
    }
    if let Some((_, se, _)) = energy_eta {
        // d beta / d eta = -(X^T X)^-1 X^T dT_motor/deta.
        let mut xg = nalgebra::DVector::<f64>::zeros(q);
        for r in &rows {
            let g = r.driving - r.generating / (eta * eta);
            for a in 0..q {
                xg[a] += column(r, a) * g;
            }
        }
        let g = -(&inv * xg);
        total += (&g * g.transpose()) * (se * se);
    }
    let at = |c: usize| cols.iter().position(|x| *x == c);
    let cov_of = |i: usize, j: usize| match (at(i), at(j)) {
        (Some(a), Some(b)) => total[(a, b)],
        _ => 0.0,
    };
    let cov: [[f64; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| cov_of(i, j)));
    let (a, b) = (beta[0], beta[1]);
    let m = a.hypot(b);
    if !(m.is_finite() && m <= MAX_MOMENT_N_M) {
        return Err(InputError::new(
            POWER_FIELD,
            format!("gives a counterbalance moment of {m} N m, which no unit has: check the power's sign and units (W) and the efficiency"),
        ));
    }
    let counterbalance = Counterbalance::from_components(a, b)?;
    // The delta method: dM = (a da + b db) / M, dtau = (a db - b da) / M^2.
    let gm = [a / m, b / m];
    let gt = [-b / (m * m), a / (m * m)];
    let quad = |g: [f64; 2]| {
        (0..2)
            .map(|i| (0..2).map(|j| g[i] * g[j] * cov[i][j]).sum::<f64>())
            .sum::<f64>()
    };
    let se_m = quad(gm).max(0.0).sqrt();
    let se_t = quad(gt).max(0.0).sqrt().to_degrees();
    let (mm, tt) = (counterbalance.max_moment_n_m(), counterbalance.offset_deg());
    let rotary = match terms.rotary {
        RotaryTerm::Omitted => None,
        RotaryTerm::Declared { inertia_kg_m2, .. } => Some(RotaryFit {
            inertia_kg_m2,
            std_error_kg_m2: None,
            covariance_with_counterbalance: [0.0; 3],
        }),
        RotaryTerm::Estimated { .. } => Some(RotaryFit {
            inertia_kg_m2: beta[3],
            std_error_kg_m2: Some(cov_of(3, 3).max(0.0).sqrt()),
            covariance_with_counterbalance: std::array::from_fn(|i| cov_of(3, i)),
        }),
    };
    let efficiency = if let Some((e, se, data_se)) = energy_eta {
        EfficiencyFit {
            efficiency: e,
            std_error: Some(se),
            data_std_error: Some(data_se),
        }
    } else if free_eta {
        let data_se = data_only
            .try_inverse()
            .map_or(f64::INFINITY, |d| (s2 * d[(p, p)]).max(0.0).sqrt());
        EfficiencyFit {
            efficiency: eta,
            std_error: Some(total[(p, p)].max(0.0).sqrt()),
            data_std_error: Some(if data_se.is_finite() {
                data_se
            } else {
                f64::INFINITY
            }),
        }
    } else {
        EfficiencyFit {
            efficiency: eta,
            std_error: None,
            data_std_error: None,
        }
    };
    Ok(CounterbalanceFit {
        counterbalance,
        std_error_moment_n_m: se_m,
        std_error_offset_deg: se_t,
        interval_moment_n_m: (mm - Z_95 * se_m, mm + Z_95 * se_m),
        interval_offset_deg: (tt - Z_95 * se_t, tt + Z_95 * se_t),
        structural_unbalance_n: if fit_unbalance { beta[2] } else { su },
        std_error_unbalance_n: fit_unbalance.then(|| cov[2][2].max(0.0).sqrt()),
        covariance: cov,
        residual_std_n_m: s2.sqrt(),
        samples_used: rows.len(),
        rotary,
        efficiency,
    })
}

/// The energy over the card's whole turns: the rod's and articulating
/// torque's work `W` (the counterbalance does none over whole turns, nor
/// does SU's share, `integral TF dtheta` being the stroke's closure), the
/// motor's driving and generating energies `A` and `G` (`integral P dt`
/// where P > 0 and where P < 0), and the change of the rotating masses'
/// kinetic energy, `J (w_end^2 - w_start^2) / 2`, none in the unit's
/// steady state. The efficiency is the root of `eta A + G / eta = W +
/// dKE`: the mechanical efficiency of Takacs' example (polished-rod power
/// over motor power) when the motor never generates.
struct EnergyBalance {
    work: f64,
    driving: f64,
    generating: f64,
    /// `(w_end^2 - w_start^2) / 2` over the whole turns.
    half_speed_change: f64,
    /// `sum dtheta^2` over the whole turns (for the white noise's share).
    steps2: f64,
}

impl EnergyBalance {
    fn of(
        unit: &TorqueUnit,
        card: &Card,
        power: &MotorPower,
        terms: &FitTerms<'_>,
        t: &[f64],
        fit_unbalance: bool,
    ) -> Option<Self> {
        let su = if fit_unbalance {
            0.0
        } else {
            unit.structural_unbalance_n()
        };
        let rod: Vec<f64> = (0..card.len())
            .map(|i| {
                unit.torque_factor(card.crank_angle_deg()[i]) * (card.load_n()[i] - su)
                    + terms.articulating.map_or(0.0, |v| v[i])
            })
            .collect();
        let plus: Vec<f64> = power.power_w.iter().map(|p| p.max(0.0)).collect();
        let minus: Vec<f64> = power.power_w.iter().map(|p| p.min(0.0)).collect();
        let angle = |q: &PathPoint| q.angle_deg.to_radians();
        let path = card.path();
        let (first, last) = (path.first()?, path.last()?);
        // A path closed by the first sample ends on it one or more turns
        // on, where the clock has run on to the path's end, not back to
        // the first time stamp: read there, the closing step would take
        // the whole record's time off the motor's energy.
        let end_time = card.path_end_time_s()?;
        let time = |q: &PathPoint| {
            if card.closed_by_first_sample() && std::ptr::eq(q, last) {
                end_time
            } else {
                card.at(q, t)
            }
        };
        let w = terms.speed_rad_s;
        let (w0, w1) = (card.at(first, w), card.at(last, w));
        let e = EnergyBalance {
            work: card.integrate(&rod, angle),
            driving: card.integrate(&plus, time),
            generating: card.integrate(&minus, time),
            half_speed_change: 0.5 * (w1 * w1 - w0 * w0),
            steps2: path
                .windows(2)
                .map(|p| (angle(&p[1]) - angle(&p[0])).powi(2))
                .sum(),
        };
        (e.driving > 0.0 && e.work.is_finite() && e.half_speed_change.is_finite()).then_some(e)
    }

    /// The efficiency with the rotary inertia `j`.
    fn efficiency(&self, j: f64) -> f64 {
        let e = self.work + j * self.half_speed_change;
        let (a, g) = (self.driving, self.generating);
        ((e + (e * e - 4.0 * a * g).max(0.0).sqrt()) / (2.0 * a)).clamp(MIN_MOTOR_EFFICIENCY, 1.0)
    }

    /// The efficiency's standard error from a white torque noise of
    /// variance `s2` (N^2 m^2).
    fn std_error(&self, eta: f64, s2: f64) -> f64 {
        (s2 * self.steps2).sqrt() / (self.driving - self.generating / (eta * eta))
    }
}

/// The variance of the residuals' white part, half the mean square of the
/// differences of successive residuals: the power meter's and the load
/// cell's noise are independent from sample to sample, while what the
/// smoother's noise puts on the speed and the acceleration, and the
/// acceleration's harmonics beyond it, change little between neighbours
/// (the first are carried apart, by the delta method).
fn white_variance(rows: &[Row], beta: &[f64; 4], eta: f64) -> f64 {
    let residual = |r: &Row| r.base - r.motor(eta) - (0..4).map(|c| r.x[c] * beta[c]).sum::<f64>();
    let r: Vec<f64> = rows.iter().map(residual).collect();
    let d2: f64 = r.windows(2).map(|w| (w[1] - w[0]).powi(2)).sum();
    0.5 * d2 / (r.len() - 1) as f64
}

/// The minimum of a unimodal `f` on `[lo, hi]` by golden section, to a
/// millionth of the interval.
fn golden_section(f: impl Fn(f64) -> f64, lo: f64, hi: f64) -> f64 {
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut a, mut b) = (lo, hi);
    let (mut c, mut d) = (b - g * (b - a), a + g * (b - a));
    let (mut fc, mut fd) = (f(c), f(d));
    while b - a > 1e-6 * (hi - lo) {
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - g * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + g * (b - a);
            fd = f(d);
        }
    }
    0.5 * (a + b)
}

/// The standard error (N) of the counterbalance effect of an estimated
/// counterbalance whose `(a, b, SU) = (M cos tau, M sin tau, SU)` have
/// `covariance`: `CBE = SU + a / TF(90 deg)`, so its gradient is `(1 /
/// TF(90 deg), 0, 1)`.
pub fn counterbalance_effect_std_error_n(unit: &TorqueUnit, covariance: &[[f64; 3]; 3]) -> Option<f64> {
    let tf = unit.torque_factor(90.0);
    (tf.abs() > 1e-9).then(|| {
        let g = [1.0 / tf, 0.0, 1.0];
        let v: f64 = (0..3)
            .map(|i| (0..3).map(|j| g[i] * g[j] * covariance[i][j]).sum::<f64>())
            .sum();
        v.max(0.0).sqrt()
    })
}

/// The peak |net torque| (N m) of these samples with the counterbalance's
/// moment replaced by `moment_n_m` (its offset kept).
pub fn peak_with_moment(samples: &[TorqueSample], counterbalance: &Counterbalance, moment_n_m: f64) -> f64 {
    lines(samples, counterbalance)
        .map(|(c, d)| c + d * moment_n_m)
        .fold(f64::NEG_INFINITY, f64::max)
}

/// The 2n lines `c + d M` whose maximum is the peak |net torque|.
fn lines<'a>(
    samples: &'a [TorqueSample],
    counterbalance: &'a Counterbalance,
) -> impl Iterator<Item = (f64, f64)> + 'a {
    samples.iter().flat_map(move |s| {
        let r = s.net_torque_n_m - s.counterbalance_torque_n_m;
        let sin = (s.crank_angle_deg + counterbalance.offset_deg())
            .to_radians()
            .sin();
        [(r, -sin), (-r, sin)]
    })
}

/// The line attaining the maximum at `m`, ties broken toward the larger
/// slope (`right`: the right derivative's line) or the smaller.
fn active(samples: &[TorqueSample], counterbalance: &Counterbalance, m: f64, right: bool) -> (f64, f64) {
    lines(samples, counterbalance)
        .fold(None, |best: Option<(f64, f64)>, (c, d)| {
            let v = c + d * m;
            match best {
                None => Some((c, d)),
                Some((bc, bd)) => {
                    let bv = bc + bd * m;
                    let better = v > bv || (v == bv && if right { d > bd } else { d < bd });
                    Some(if better { (c, d) } else { (bc, bd) })
                }
            }
        })
        // A card has samples; an empty one would have no line, and the
        // flat zero line is its maximum.
        .unwrap_or((0.0, 0.0))
}

/// The ideal counterbalance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdealCounterbalance {
    /// The M (tau kept) that minimises the peak |net torque| (N m).
    pub max_moment_n_m: f64,
    /// The peak |net torque| it gives (N m).
    pub peak_net_torque_n_m: f64,
    /// The peak |net torque| with the present M (N m).
    pub present_peak_net_torque_n_m: f64,
    /// Ideal less present M (N m).
    pub change_n_m: f64,
}

/// The M >= 0 (tau kept) that minimises the peak |net torque| of these
/// samples (see the module's documentation), with the peak it gives.
pub fn ideal_counterbalance(
    samples: &[TorqueSample],
    counterbalance: &Counterbalance,
) -> IdealCounterbalance {
    let g = |m: f64| peak_with_moment(samples, counterbalance, m);
    let right_slope = |m: f64| active(samples, counterbalance, m, true).1;
    let present = counterbalance.max_moment_n_m();
    let best = if right_slope(0.0) >= 0.0 {
        0.0
    } else {
        // The peak grows without bound in M (s_i takes both signs over a
        // turn), so some M has a rising right derivative.
        let scale = samples
            .iter()
            .map(|s| (s.net_torque_n_m - s.counterbalance_torque_n_m).abs())
            .fold(1.0, f64::max);
        let mut hi = scale.max(present);
        while right_slope(hi) < 0.0 && hi < 1e3 * MAX_MOMENT_N_M {
            hi *= 2.0;
        }
        let mut lo = 0.0;
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            if right_slope(mid) < 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        // The two lines active either side of the minimum meet at it.
        let (cp, dp) = active(samples, counterbalance, lo, true);
        let (cq, dq) = active(samples, counterbalance, hi, false);
        let meet = if dp != dq { (cq - cp) / (dp - dq) } else { f64::NAN };
        [meet, lo, hi]
            .into_iter()
            .filter(|m| m.is_finite() && *m >= 0.0)
            .min_by(|a, b| g(*a).total_cmp(&g(*b)))
            .unwrap_or(lo)
    };
    IdealCounterbalance {
        max_moment_n_m: best,
        peak_net_torque_n_m: g(best),
        present_peak_net_torque_n_m: g(present),
        change_n_m: best - present,
    }
}

/// Most sizes of counterweight a layout lists.
pub const MAX_COUNTERWEIGHT_SIZES: usize = 64;

/// Counterweights of one size on the cranks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Counterweight {
    /// How many, on all cranks together (Lone Star's N).
    pub count: u32,
    /// The weight of one (N) (W).
    pub weight_n: f64,
    /// Its position: its centre of gravity's distance from the crankshaft
    /// along the crank (m) (X).
    pub position_m: f64,
}

/// The cranks' own contribution to the counterbalance moment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cranks {
    /// How many crank arms (2 on a beam unit).
    pub count: u32,
    /// The weight of one crank (N) (CW).
    pub crank_weight_n: f64,
    /// The distance of its centre of gravity from the crankshaft (m) (Rcg).
    pub crank_cg_radius_m: f64,
    /// The weight of one crank pin (N) (CPW).
    pub pin_weight_n: f64,
    /// The crank pin's radius, API 11E's R (m).
    pub pin_radius_m: f64,
}

impl Cranks {
    /// No share: the moment is the weights' alone.
    pub const NONE: Cranks = Cranks {
        count: 0,
        crank_weight_n: 0.0,
        crank_cg_radius_m: 0.0,
        pin_weight_n: 0.0,
        pin_radius_m: 0.0,
    };
}

/// Where the counterweights sit, after Lone Star's "Counterweight Position
/// & Counterbalance Effect" sheet: the counterbalance torque of the cranks
/// `CBTC = count (CW Rcg + R CPW)` and of the whole `CBT = sum N W X +
/// CBTC`, which is M.
///
/// Assumption: the counterweights, the cranks' centres of gravity and the
/// pins lie on one line through the crankshaft, so their moments add (the
/// crank's offset tau is theirs), and moving the weights along the crank
/// changes M by `sum N W` per metre.
#[derive(Debug, Clone, PartialEq)]
pub struct CounterweightLayout {
    weights: Vec<Counterweight>,
    cranks: Cranks,
    max_position_m: Option<f64>,
}

impl CounterweightLayout {
    /// Checks the weights (at least one size, counts above 0, weights and
    /// positions finite and at least 0, positions within `max_position_m`,
    /// the end of the crank's scale, if given) and the cranks' figures.
    pub fn new(
        weights: Vec<Counterweight>,
        cranks: Cranks,
        max_position_m: Option<f64>,
    ) -> Result<Self, InputError> {
        if weights.is_empty() || weights.len() > MAX_COUNTERWEIGHT_SIZES {
            return Err(InputError::new(
                "counterweights.weights",
                format!(
                    "must list 1 to {MAX_COUNTERWEIGHT_SIZES} sizes of counterweight, got {}",
                    weights.len()
                ),
            ));
        }
        for (i, w) in weights.iter().enumerate() {
            if w.count == 0 || !(w.weight_n.is_finite() && w.weight_n > 0.0) {
                return Err(InputError::at(
                    "counterweights.weights",
                    i,
                    format!(
                        "must have a count above 0 and a weight above 0 N, got {} of {} N",
                        w.count,
                        Shown(w.weight_n)
                    ),
                ));
            }
            let max = max_position_m.unwrap_or(f64::INFINITY);
            if !(w.position_m.is_finite() && w.position_m >= 0.0 && w.position_m <= max) {
                return Err(InputError::at(
                    "counterweights.weights",
                    i,
                    format!(
                        "must sit between 0 and {max} m along the crank, got {} m",
                        Shown(w.position_m)
                    ),
                ));
            }
        }
        for (field, v) in [
            ("counterweights.cranks.crank_weight_n", cranks.crank_weight_n),
            (
                "counterweights.cranks.crank_cg_radius_m",
                cranks.crank_cg_radius_m,
            ),
            ("counterweights.cranks.pin_weight_n", cranks.pin_weight_n),
            ("counterweights.cranks.pin_radius_m", cranks.pin_radius_m),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(InputError::new(
                    field,
                    format!("must be a finite number of at least 0, got {}", Shown(v)),
                ));
            }
        }
        Ok(CounterweightLayout {
            weights,
            cranks,
            max_position_m,
        })
    }

    /// The weights.
    pub fn weights(&self) -> &[Counterweight] {
        &self.weights
    }

    /// The cranks.
    pub fn cranks(&self) -> Cranks {
        self.cranks
    }

    /// The end of the crank's scale (m), if given.
    pub fn max_position_m(&self) -> Option<f64> {
        self.max_position_m
    }

    /// The cranks' own counterbalance torque, Lone Star's CBTC (N m).
    pub fn crank_moment_n_m(&self) -> f64 {
        let c = &self.cranks;
        f64::from(c.count) * (c.crank_weight_n * c.crank_cg_radius_m + c.pin_radius_m * c.pin_weight_n)
    }

    /// The counterbalance torque of weights and cranks, Lone Star's CBT,
    /// which is M (N m).
    pub fn moment_n_m(&self) -> f64 {
        self.weights
            .iter()
            .map(|w| f64::from(w.count) * w.weight_n * w.position_m)
            .sum::<f64>()
            + self.crank_moment_n_m()
    }

    /// How far to move every weight along the crank (m, outward positive)
    /// to reach the moment `target_n_m`.
    pub fn shift_for(&self, target_n_m: f64) -> f64 {
        let per_metre: f64 = self.weights.iter().map(|w| f64::from(w.count) * w.weight_n).sum();
        (target_n_m - self.moment_n_m()) / per_metre
    }

    /// The layout with every weight moved `shift_m` along the crank, or the
    /// rule it breaks (a weight off the crank's scale).
    pub fn moved(&self, shift_m: f64) -> Result<Self, InputError> {
        let weights = self
            .weights
            .iter()
            .map(|w| Counterweight {
                position_m: w.position_m + shift_m,
                ..*w
            })
            .collect();
        CounterweightLayout::new(weights, self.cranks, self.max_position_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{LeverClass, PumpingUnit, Rotation};
    use crate::torque::net::net_torque;
    use crate::torque::units::{inch_pounds, newton_metres, newtons, METRES_PER_INCH};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};
    use std::f64::consts::TAU;

    /// Motor power with Gaussian noise of 2 % of its largest magnitude,
    /// the scatter a field power meter shows.
    fn with_two_percent_noise(clean: &[f64], rng: &mut ChaCha8Rng) -> Vec<f64> {
        let sd = 0.02 * clean.iter().fold(0.0_f64, |m, p| m.max(p.abs()));
        clean
            .iter()
            .map(|p| {
                let e: f64 = StandardNormal.sample(rng);
                p + sd * e
            })
            .collect()
    }

    fn unit(class: LeverClass) -> TorqueUnit {
        TorqueUnit::new(PumpingUnit::TABLE1, class, Rotation::Clockwise, -2_300.0).unwrap()
    }

    fn load(theta_deg: f64, rising: bool) -> f64 {
        let r = theta_deg.to_radians();
        42_000.0
            + if rising { 18_000.0 } else { 0.0 }
            + 3_000.0 * (2.0 * r).sin()
            + 1_500.0 * (5.0 * r + 0.4).cos()
    }

    /// A card of one turn of `n` samples at 8 strokes per minute.
    fn card(u: &TorqueUnit, n: usize) -> Card {
        let angles: Vec<f64> = (0..n).map(|i| 360.0 * i as f64 / n as f64).collect();
        let loads = angles
            .iter()
            .map(|a| load(*a, u.torque_factor(*a) > 0.0))
            .collect();
        let times = (0..n).map(|i| 7.5 * i as f64 / n as f64).collect();
        Card::new(loads, angles, Some(times)).unwrap()
    }

    #[test]
    fn the_counterbalance_effect_is_the_load_that_zeroes_the_net_torque_at_90_deg() {
        for class in LeverClass::BOTH {
            let u = unit(class);
            for tau in [0.0, -24.0, 12.0] {
                let cb = Counterbalance::new(80_000.0, tau).unwrap();
                let cbe = counterbalance_effect_n(&u, &cb).unwrap();
                let t = crate::torque::net::torque_at(&u, &cb, 90.0, cbe, None);
                assert!(t.net_torque_n_m.abs() < 1e-6, "{class:?} {tau}: {t:?}");
                let back = counterbalance_from_effect(&u, cbe, tau).unwrap();
                assert!((back.max_moment_n_m() - 80_000.0).abs() < 1e-6);
                // As far on the other side of SU, no weights balance it.
                let su = u.structural_unbalance_n();
                let e = counterbalance_from_effect(&u, 2.0 * su - cbe, tau).unwrap_err();
                assert_eq!(e.field, "counterbalance.effect_n", "{e}");
            }
        }
    }

    /// Lone Star, "Counterweight Position & Counterbalance Effect", sample
    /// calculation 1, for "the 912-365-168 unit w/ (2) #1 cwts at position
    /// 70 & (2) #2 cwts at position 80 as measured w/ scale on crank arm.
    /// Stroke position is in the long stroke":
    ///
    /// "CBTC = (2 * 4354* 49.5) + (2 * 53.54 * 403) = 474,199 inch lbs"
    /// "CBT = (70 * 2 * 5280) + (80 * 2 * 4211) + 474,199 = 1,887,159 inch lbs"
    ///
    /// (CW 4354 lb, Rcg 49.5 in, R 53.54 in, CPW 403 lb; #1 weights 5280
    /// lb, #2 weights 4211 lb.) The sheet rounds to the in-lb; the layout,
    /// built in SI, gives both back within 1 in-lb.
    #[test]
    fn the_lone_star_worked_example_gives_its_counterbalance_torques_to_the_inch_pound() {
        let inch = METRES_PER_INCH;
        let layout = CounterweightLayout::new(
            vec![
                Counterweight {
                    count: 2,
                    weight_n: newtons(5280.0),
                    position_m: 70.0 * inch,
                },
                Counterweight {
                    count: 2,
                    weight_n: newtons(4211.0),
                    position_m: 80.0 * inch,
                },
            ],
            Cranks {
                count: 2,
                crank_weight_n: newtons(4354.0),
                crank_cg_radius_m: 49.5 * inch,
                pin_weight_n: newtons(403.0),
                pin_radius_m: 53.54 * inch,
            },
            None,
        )
        .unwrap();
        let cbtc = inch_pounds(layout.crank_moment_n_m());
        let cbt = inch_pounds(layout.moment_n_m());
        println!("Lone Star 912-365-168: CBTC {cbtc:.2} in-lb (sheet 474,199), CBT {cbt:.2} in-lb (sheet 1,887,159)");
        assert!((cbtc - 474_199.0).abs() < 1.0, "{cbtc}");
        assert!((cbt - 1_887_159.0).abs() < 1.0, "{cbt}");
        // Moving every weight by the shift for a target reaches it exactly.
        let target = newton_metres(2_000_000.0);
        let shift = layout.shift_for(target);
        let moved = layout.moved(shift).unwrap();
        assert!((moved.moment_n_m() - target).abs() < 1e-6 * target);
        // 112,841 in-lb over 2 x 5280 + 2 x 4211 lb = 18,982 lb: 5.94 in.
        assert!(
            (shift / inch - 112_841.0 / 18_982.0).abs() < 1e-3,
            "{}",
            shift / inch
        );
        assert!(layout.moved(-75.0 * inch).is_err());
    }

    #[test]
    fn no_moment_on_a_fine_grid_gives_a_lower_peak_than_the_ideal_counterbalance() {
        for class in LeverClass::BOTH {
            // A Class III crank carries its weights opposite the pin.
            let offsets = match class {
                LeverClass::I => [0.0, -20.0],
                LeverClass::III => [180.0, 160.0],
            };
            for tau in offsets {
                let u = unit(class);
                let c = card(&u, 720);
                let cb = Counterbalance::new(60_000.0, tau).unwrap();
                let samples = net_torque(&u, &c, &cb, None);
                let ideal = ideal_counterbalance(&samples, &cb);
                let mut lowest = f64::INFINITY;
                for k in 0..=40_000 {
                    let m = ideal.max_moment_n_m * 2.0 * k as f64 / 40_000.0;
                    let peak = peak_with_moment(&samples, &cb, m);
                    lowest = lowest.min(peak);
                    assert!(
                        peak >= ideal.peak_net_torque_n_m * (1.0 - 1e-12),
                        "{class:?} {tau}: {m} gives {peak} below {ideal:?}"
                    );
                }
                println!(
                    "{class:?}, tau {tau}: ideal M {:.1} N m gives a peak of {:.1} N m (grid's lowest {lowest:.1}), \
                     against {:.1} N m with M = 60,000",
                    ideal.max_moment_n_m, ideal.peak_net_torque_n_m, ideal.present_peak_net_torque_n_m
                );
                assert!(lowest - ideal.peak_net_torque_n_m < 1e-3 * ideal.peak_net_torque_n_m);
                assert!((ideal.change_n_m - (ideal.max_moment_n_m - 60_000.0)).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn motor_power_with_two_percent_noise_gives_back_the_counterbalance_with_intervals_that_hold() {
        let eta = 0.85;
        let records = 200;
        let (mut covered_m, mut covered_t, mut worst_m, mut worst_t) = (0, 0, 0.0_f64, 0.0_f64);
        for class in LeverClass::BOTH {
            let tau = match class {
                LeverClass::I => -15.0,
                LeverClass::III => 165.0,
            };
            let truth = Counterbalance::new(85_000.0, tau).unwrap();
            let u = unit(class);
            let c = card(&u, 600);
            let omega = TAU / 7.5;
            let speed = vec![omega; c.len()];
            let torque = net_torque(&u, &c, &truth, None);
            let clean: Vec<f64> = torque
                .iter()
                .map(|t| motor_power_w(t.net_torque_n_m, omega, eta))
                .collect();
            for seed in 0..records / 2 {
                let mut rng = ChaCha8Rng::seed_from_u64(4_000 + seed as u64);
                let noisy = with_two_percent_noise(&clean, &mut rng);
                let power = MotorPower::new(noisy, eta).unwrap();
                let fit = fit_from_motor_power(&u, &c, &power, &speed, None, false).unwrap();
                let m = fit.counterbalance.max_moment_n_m();
                let t = fit.counterbalance.offset_deg();
                worst_m = worst_m.max((m / 85_000.0 - 1.0).abs());
                worst_t = worst_t.max((t - tau).abs());
                covered_m += usize::from(
                    fit.interval_moment_n_m.0 <= 85_000.0 && 85_000.0 <= fit.interval_moment_n_m.1,
                );
                covered_t +=
                    usize::from(fit.interval_offset_deg.0 <= tau && tau <= fit.interval_offset_deg.1);
            }
        }
        let (cm, ct) = (
            covered_m as f64 / records as f64,
            covered_t as f64 / records as f64,
        );
        println!(
            "motor power, 2 % noise, {records} records: worst M error {:.3} %, worst tau error {worst_t:.3} deg; \
             coverage M {cm:.3}, tau {ct:.3}",
            100.0 * worst_m
        );
        assert!(worst_m < 0.02 && worst_t < 1.0);
        assert!((0.90..=0.99).contains(&cm), "{cm}");
        assert!((0.90..=0.99).contains(&ct), "{ct}");
    }

    #[test]
    fn motor_power_gives_back_the_structural_unbalance_too_when_asked_with_an_honest_error() {
        let u = unit(LeverClass::I);
        let c = card(&u, 600);
        let truth = Counterbalance::new(85_000.0, -15.0).unwrap();
        let omega = TAU / 7.5;
        let torque = net_torque(&u, &c, &truth, None);
        let mut rng = ChaCha8Rng::seed_from_u64(77);
        let clean: Vec<f64> = torque
            .iter()
            .map(|t| motor_power_w(t.net_torque_n_m, omega, 0.9))
            .collect();
        let noisy = with_two_percent_noise(&clean, &mut rng);
        let power = MotorPower::new(noisy, 0.9).unwrap();
        let fit = fit_from_motor_power(&u, &c, &power, &vec![omega; 600], None, true).unwrap();
        let se = fit.std_error_unbalance_n.unwrap();
        println!(
            "SU {:.0} N (true -2,300) +- {se:.0} N",
            fit.structural_unbalance_n
        );
        assert!((fit.structural_unbalance_n + 2_300.0).abs() < 4.0 * se, "{fit:?}");
        assert!((fit.counterbalance.max_moment_n_m() / 85_000.0 - 1.0).abs() < 0.02);
        let effect_se = counterbalance_effect_std_error_n(&u, &fit.covariance).unwrap();
        assert!(effect_se > 0.0 && effect_se.is_finite());
    }

    #[test]
    fn bad_motor_power_is_refused_naming_its_field() {
        let e = MotorPower::new(vec![1.0, f64::NAN], 0.9).unwrap_err();
        assert_eq!((e.field, e.index), (POWER_FIELD, Some(1)));
        assert_eq!(
            MotorPower::new(vec![1.0], 1.5).unwrap_err().field,
            "motor_efficiency"
        );
        let u = unit(LeverClass::I);
        let c = card(&u, 100);
        let power = MotorPower::new(vec![1.0; 99], 0.9).unwrap();
        let e = fit_from_motor_power(&u, &c, &power, &[1.0; 100], None, false).unwrap_err();
        assert!(e.rule.contains("as many samples"), "{e}");
    }
}
