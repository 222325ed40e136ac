//! The rotary inertia in the counterbalance from motor power: the torque
//! `J epsilon` the motor spends speeding up the cranks, counterweights,
//! sheaves and rotor (J reduced to the crank, epsilon the crank's angular
//! acceleration), the rotary inertia term of Gibbs's torque analysis
//! (Takacs, Kis and Koncz, JPEPT 2015, list it with the articulating
//! term). The crank obeys `J dw/dt = T_d - T_net` (the drive's equation of
//! motion of the core's drive simulator), so the motor's torque at the crank is `T_net
//! + J epsilon`, and the motor's power carries it:
//!
//! ```text
//! P eta / omega - J epsilon = TF (W - SU) [+ T_ai] - M sin(theta + tau)   (P < 0: P / eta)
//! ```
//!
//! [`fit_with_rotary_inertia`] reads the crank's speed and acceleration
//! from the time stamps ([`crate::torque::work::crank_motion`]) and fits
//! M, tau, J (unless declared) and the efficiency (unless declared) with
//! [`fit_motor_power`].
//!
//! Choices, stated:
//!
//! - **The acceleration J is fitted on** is the periodic smoother's with at
//!   most [`REGRESSOR_HARMONICS`] harmonics, where the crank angle's noise
//!   leaves it almost exact; the rest of the acceleration enters with the
//!   J fitted (a fixed point), and the net torque takes all the harmonics
//!   the smoother keeps. J fitted on the noisier acceleration is biased
//!   low by its noise (errors in the regressor: on the drive's records J
//!   came out 20 % to 60 % low and M up to 1.2 % off). Over 60 drive
//!   records (`examples/rotary_sweep.rs`), at most 2, 3, 4, 6 and 10
//!   harmonics held M's 95 % interval in 57, 58, 58, 54 and 52 of 60
//!   (the 6's: 109 of 120), the error over its standard error at an rms of
//!   0.97, 0.98, 1.00, 1.06 and 1.35.
//! - **The covariance** is the power meter's and load cell's white noise
//!   (half the mean square of successive residuals) plus the smoother's
//!   noise carried through the speed and the acceleration by the delta
//!   method: the residuals' whole scatter holds what the smoother leaves of
//!   `J epsilon`, which lies mostly off the first harmonic, and gave
//!   intervals that held M in 132 of 132 records.
//! - **Below 1 % of speed variation** ([`MIN_SPEED_VARIATION`]) J's column
//!   holds little but the smoother's noise, so an undeclared J is not
//!   fitted: it is the middle of [`ROTARY_INERTIA_PRIOR_KG_M2`], taken as
//!   uniform, and M, tau and SU are fitted again at J one standard
//!   deviation either side; half the shift is J's share of their
//!   covariance, and J's standard error and covariance with them go to the
//!   net torque's extremes. Left out instead, the stiff motors' records of
//!   `examples/rotary_sweep.rs --stiff` (0.2 % to 1.0 %) held M's interval
//!   in 72 of 120; with the prior, in 117.
//! - **The efficiency**, when not declared, comes from the energy over the
//!   card's whole turns (`eta A + G / eta = W + dKE`, A and G the motor's
//!   driving and generating energy, W the rod's work; the counterbalance
//!   does none over whole turns), combined with a prior of
//!   [`DEFAULT_MOTOR_EFFICIENCY`] +- [`EFFICIENCY_PRIOR_STD`] by their
//!   precisions, and its uncertainty joins the counterbalance's by its
//!   sensitivity. Fitted by least squares instead, with the shape of the
//!   motor's torque, it came out up to 3 % off on the drive's records.

use crate::identify::input::InputError;

use super::card::Card;
use super::counterbalance::{
    fit_motor_power, CounterbalanceFit, EfficiencyTerm, FitTerms, MotorPower, RotaryFit, RotaryTerm,
    DEFAULT_MOTOR_EFFICIENCY,
};
use super::net::TorqueUnit;
use super::work::{articulating_inertia_torque, motion_of, CrankMotion, MAX_SPEED_HARMONICS};
use crate::identify::uncertainty::Z_95;

/// Most harmonics of the acceleration J is fitted on.
pub const REGRESSOR_HARMONICS: usize = 4;
/// The prior's standard deviation of the efficiency of motor and drive
/// about [`DEFAULT_MOTOR_EFFICIENCY`]: 0.75 to 0.95 at two of them, the
/// span of standard and premium motors behind V-belts and a gear reducer.
pub const EFFICIENCY_PRIOR_STD: f64 = 0.05;
/// The crank's speed variation below which the record cannot tell J:
/// unless J is declared, its term takes the middle of
/// [`ROTARY_INERTIA_PRIOR_KG_M2`] and its uncertainty the range's (and it
/// is said so).
pub const MIN_SPEED_VARIATION: f64 = 0.01;
/// The range of J reduced to the crank (kg m^2) taken where the record
/// cannot tell it, as a uniform prior: the rotor's 0.3 to 3 kg m^2 of a
/// NEMA D motor of 10 to 100 hp times the drive ratio squared (about
/// 120^2 to 200^2), with the sheaves, cranks and counterweights. The drive
/// simulator's records span 2.5e4 to 8e4 (`tests/common/drive.rs`).
pub const ROTARY_INERTIA_PRIOR_KG_M2: (f64, f64) = (0.0, 1.5e5);
/// Largest declared rotary inertia (kg m^2).
pub const MAX_ROTARY_INERTIA_KG_M2: f64 = 1.0e8;
/// J's relative standard error above which the record is said not to tell
/// it.
pub const UNTOLD_INERTIA_RELATIVE_ERROR: f64 = 0.25;

/// How to fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotaryOptions {
    /// J (kg m^2), if declared; else fitted.
    pub inertia_kg_m2: Option<f64>,
    /// Whether the power's efficiency is declared (else fitted with the
    /// prior).
    pub efficiency_declared: bool,
    /// Whether SU is fitted too.
    pub fit_unbalance: bool,
    /// The articulating inertia (kg m^2), if declared.
    pub articulating_inertia_kg_m2: Option<f64>,
}

/// The fit and what the net torque needs of it.
#[derive(Debug, Clone, PartialEq)]
pub struct RotaryAnalysis {
    /// The counterbalance, J and the efficiency.
    pub fit: CounterbalanceFit,
    /// The crank's speed and acceleration from the time stamps.
    pub motion: CrankMotion,
    /// The articulating-inertia torque per sample (N m), if declared.
    pub articulating: Option<Vec<f64>>,
}

fn terms_of(opts: &RotaryOptions) -> EfficiencyTerm {
    if opts.efficiency_declared {
        EfficiencyTerm::Declared
    } else {
        EfficiencyTerm::Estimated {
            prior: DEFAULT_MOTOR_EFFICIENCY,
            prior_std: EFFICIENCY_PRIOR_STD,
        }
    }
}

/// One fit on the motion `motion` (all harmonics) and `regressor` (J's).
fn one_fit(
    unit: &TorqueUnit,
    card: &Card,
    power: &MotorPower,
    opts: &RotaryOptions,
    motion: &CrankMotion,
    regressor: &CrankMotion,
    efficiency: EfficiencyTerm,
) -> Result<(CounterbalanceFit, Option<Vec<f64>>), InputError> {
    let articulating = opts
        .articulating_inertia_kg_m2
        .map(|i| articulating_inertia_torque(unit, card, motion, i));
    let rotary = match opts.inertia_kg_m2 {
        Some(j) => RotaryTerm::Declared {
            inertia_kg_m2: j,
            acceleration_rad_s2: &motion.acceleration_rad_s2,
        },
        None => RotaryTerm::Estimated {
            acceleration_rad_s2: &regressor.acceleration_rad_s2,
            full_acceleration_rad_s2: &motion.acceleration_rad_s2,
        },
    };
    let fit = fit_motor_power(
        unit,
        card,
        power,
        &FitTerms {
            speed_rad_s: &motion.speed_rad_s,
            articulating: articulating.as_deref(),
            fit_unbalance: opts.fit_unbalance,
            rotary,
            efficiency,
            smoother: motion.noise.as_ref(),
        },
    )?;
    Ok((fit, articulating))
}

/// The crank's motion on a card with time stamps, as the fit uses it: all
/// the harmonics the smoother keeps, and J's regressor's.
///
/// It depends on the crank angle's steps and the time stamps, not on the
/// unit's lengths: lengths moved shift the API crank angles by a constant
/// (the 12 o'clock's place), and the smoother's columns (a quadratic
/// drift in the angle and its harmonics) span the same functions of a
/// shifted angle. So one `Motions` serves the fits of every geometry of
/// one record, which is where the torque stage's time went: two QR
/// smoothers per fit.
#[derive(Debug, Clone)]
pub struct Motions {
    motion: CrankMotion,
    regressor: CrankMotion,
}

impl Motions {
    /// The motions of `card`; `None` without its time stamps.
    pub fn of(card: &Card) -> Option<Self> {
        let (deg, t) = (card.unwrapped_deg(), card.time_s()?);
        Some(Self {
            motion: motion_of(deg, t, MAX_SPEED_HARMONICS),
            regressor: motion_of(deg, t, REGRESSOR_HARMONICS),
        })
    }

    /// The motion with all the harmonics the smoother keeps: the card's
    /// [`super::crank_motion`].
    pub fn motion(&self) -> &CrankMotion {
        &self.motion
    }
}

/// Fits the counterbalance from motor power with the rotary inertia's term
/// on a card with time stamps (see the module's documentation).
pub fn fit_with_rotary_inertia(
    unit: &TorqueUnit,
    card: &Card,
    power: &MotorPower,
    opts: &RotaryOptions,
) -> Result<RotaryAnalysis, InputError> {
    let motions = Motions::of(card)
        .ok_or_else(|| InputError::new(super::card::TIME_FIELD, "is needed for the crank's acceleration"))?;
    fit_with_motions(unit, card, power, opts, &motions)
}

/// [`fit_with_rotary_inertia`] on the card's [`Motions`], computed once
/// for several geometries of one record.
pub fn fit_with_motions(
    unit: &TorqueUnit,
    card: &Card,
    power: &MotorPower,
    opts: &RotaryOptions,
    motions: &Motions,
) -> Result<RotaryAnalysis, InputError> {
    let Motions { motion, regressor } = motions;
    let eff = terms_of(opts);
    let (fit, articulating) = match opts.inertia_kg_m2 {
        // A crank at nearly constant speed gives J's column nothing but the
        // smoother's noise: J is taken from its prior range rather than
        // fitted to it, and the range's uncertainty carried.
        None if speed_variation(&motion.speed_rad_s) < MIN_SPEED_VARIATION => {
            let (lo, hi) = ROTARY_INERTIA_PRIOR_KG_M2;
            let (mid, sd) = (0.5 * (lo + hi), (hi - lo) / 12f64.sqrt());
            let at = |j: f64| {
                let declared = RotaryOptions {
                    inertia_kg_m2: Some(j),
                    ..*opts
                };
                one_fit(unit, card, power, &declared, motion, regressor, eff)
            };
            let (fit, articulating) = at(mid)?;
            let (up, _) = at(mid + sd)?;
            let (down, _) = at(mid - sd)?;
            (with_prior_inertia(fit, &up, &down, mid, sd), articulating)
        }
        _ => one_fit(unit, card, power, opts, motion, regressor, eff)?,
    };
    Ok(RotaryAnalysis {
        fit,
        motion: motion.clone(),
        articulating,
    })
}

/// `(M cos tau, M sin tau, SU)` of a fit.
fn components(fit: &CounterbalanceFit) -> [f64; 3] {
    let (m, tau) = (
        fit.counterbalance.max_moment_n_m(),
        fit.counterbalance.offset_deg().to_radians(),
    );
    [m * tau.cos(), m * tau.sin(), fit.structural_unbalance_n]
}

/// The fit at J = `mid` with J's prior uncertainty `sd` carried into the
/// counterbalance: the shift of `(M cos tau, M sin tau, SU)` between the
/// fits at `mid + sd` (`up`) and `mid - sd` (`down`), halved, is one
/// standard deviation's; its outer product joins the covariance, M's and
/// tau's standard errors and intervals follow by the delta method, and J
/// is reported with `sd` and that covariance, so that the net torque's
/// extremes carry it too.
fn with_prior_inertia(
    mut fit: CounterbalanceFit,
    up: &CounterbalanceFit,
    down: &CounterbalanceFit,
    mid: f64,
    sd: f64,
) -> CounterbalanceFit {
    let (u, d) = (components(up), components(down));
    let shift: [f64; 3] = std::array::from_fn(|i| 0.5 * (u[i] - d[i]));
    for (row, si) in fit.covariance.iter_mut().zip(&shift) {
        for (c, sj) in row.iter_mut().zip(&shift) {
            *c += si * sj;
        }
    }
    let [a, b, _] = components(&fit);
    let m = a.hypot(b);
    let cov = &fit.covariance;
    let quad = |g: [f64; 2]| {
        (0..2)
            .map(|i| (0..2).map(|j| g[i] * g[j] * cov[i][j]).sum::<f64>())
            .sum::<f64>()
    };
    let se_m = quad([a / m, b / m]).max(0.0).sqrt();
    let se_t = quad([-b / (m * m), a / (m * m)]).max(0.0).sqrt().to_degrees();
    let (mm, tt) = (
        fit.counterbalance.max_moment_n_m(),
        fit.counterbalance.offset_deg(),
    );
    fit.std_error_moment_n_m = se_m;
    fit.std_error_offset_deg = se_t;
    fit.interval_moment_n_m = (mm - Z_95 * se_m, mm + Z_95 * se_m);
    fit.interval_offset_deg = (tt - Z_95 * se_t, tt + Z_95 * se_t);
    if fit.std_error_unbalance_n.is_some() {
        fit.std_error_unbalance_n = Some(cov[2][2].max(0.0).sqrt());
    }
    fit.rotary = Some(RotaryFit {
        inertia_kg_m2: mid,
        std_error_kg_m2: Some(sd),
        covariance_with_counterbalance: shift.map(|s| s * sd),
    });
    fit
}

/// The rotary inertia's torque `J epsilon` per sample (N m).
pub fn rotary_torque(inertia_kg_m2: f64, motion: &CrankMotion) -> Vec<f64> {
    motion
        .acceleration_rad_s2
        .iter()
        .map(|a| inertia_kg_m2 * a)
        .collect()
}

/// The crank's speed variation over the card: (largest - smallest) / (2
/// mean) of the smoothed speed, as the drive simulator counts it.
pub fn crank_speed_variation(motion: &CrankMotion) -> f64 {
    speed_variation(&motion.speed_rad_s)
}

/// (largest - smallest) / (2 mean) of the finite speeds.
fn speed_variation(speed: &[f64]) -> f64 {
    let finite = speed.iter().filter(|v| v.is_finite());
    let (lo, hi, sum, n) = finite.fold(
        (f64::INFINITY, f64::NEG_INFINITY, 0.0, 0usize),
        |(lo, hi, s, n), v| (lo.min(*v), hi.max(*v), s + v, n + 1),
    );
    if n == 0 {
        return 0.0;
    }
    0.5 * (hi - lo) / (sum / n as f64)
}
