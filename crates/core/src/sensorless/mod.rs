//! The crank angle, and the lengths, of records that carry no crank-angle
//! channel: only time stamps, the beam angle, perhaps the polished-rod load
//! and displacement, and perhaps a once-per-turn switch.
//!
//! The beam angle against time alone cannot pin the lengths once the
//! crank's speed is free within the turn: a second harmonic of speed is
//! nearly the linkage's own second harmonic (the project's crank-angle
//! notes: one free harmonic gives 0.3 % sd of L, two 5 %, three 16 %). Two
//! methods, on one joint measurement model ([`fit`]):
//!
//! - [`load`]: the speed tied to the net torque through the motor's slip
//!   line and the rotating inertia, its coefficients estimated jointly with
//!   the lengths. The load makes such records identifiable.
//! - [`time`]: the speed as free harmonics of the crank angle, their number
//!   chosen by the data (an information criterion), with the lengths the
//!   data then cannot pin named as such.
//!
//! [`crb`] gives the Cramer-Rao bound of every length for each set of
//! channels a controller may record.
//!
//! Both methods start the same way ([`start`]): the crank angle at constant
//! speed (between switch marks, or at the beam angle's period), one field
//! identification on it for the lever class, the tilt sign, the rotation
//! and the crank's zero, then the joint Levenberg-Marquardt fit.

pub mod crb;
pub mod fit;
pub mod load;
pub mod time;

use crate::shown::Shown;
use std::f64::consts::TAU;

use crate::crank_angle::{from_switch, period_from_beam_angle, CrankAngleError};
use crate::identify::{
    identify_quietly, Identification, IdentifyConfig, IdentifyError, InputError, LeverFinding, Measurements,
};
use crate::model::{Linkage, Rotation};

pub use fit::SpeedModel;

/// The default timing jitter of a once-per-turn switch (s): a proximity
/// switch read by a controller scanning every few milliseconds.
pub const DEFAULT_SWITCH_JITTER_S: f64 = 0.002;

/// The default slope of the slip line while the motor generates over its
/// slope while it drives: eta^2 with eta = 0.95, the middle of the 0.93 to
/// 0.97 of belts and gear reducers (the drive gives `eta N T_m` driving and
/// `N T_m / eta` generating, [`crate::drive`]).
pub const DEFAULT_GENERATING_SLOPE: f64 = 0.9025;

/// Why a record without a crank angle could not be analysed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SensorlessError {
    /// The time stamps, beam angle or switch times were rejected, or the
    /// beam angle shows no period.
    #[error(transparent)]
    CrankAngle(#[from] CrankAngleError),
    /// The measurements built from the constant-speed reading were
    /// rejected.
    #[error(transparent)]
    Input(#[from] InputError),
    /// The first identification failed.
    #[error(transparent)]
    Identify(#[from] IdentifyError),
    /// A channel is missing or has the wrong length.
    #[error("{channel}: {rule}")]
    Channel {
        /// The channel.
        channel: &'static str,
        /// The rule it broke.
        rule: String,
    },
    /// The joint fit could not be evaluated at its start (a linkage that
    /// does not assemble, or a speed model that stops the crank).
    #[error("the joint fit of lengths and crank speed could not start from the first identification")]
    NoStart,
    /// The Fisher information at the result is singular: the record does
    /// not determine the parameters.
    #[error("the record does not determine the lengths and the speed model (singular information)")]
    Singular,
}

/// The channels of a record without a crank angle.
#[derive(Debug, Clone, Copy)]
pub struct Record<'a> {
    /// Time per sample (s), increasing.
    pub time_s: &'a [f64],
    /// The beam angle per sample (deg, either sign convention).
    pub beam_angle_deg: &'a [f64],
    /// The polished rod's displacement per sample (m), if recorded: gives
    /// L_A.
    pub displacement_m: Option<&'a [f64]>,
    /// The polished-rod load per sample (N), if recorded: needed by
    /// [`load`].
    pub polished_rod_load_n: Option<&'a [f64]>,
    /// The switch's firing times (s), if it has one.
    pub switch_times_s: Option<&'a [f64]>,
    /// The measured crank radius R_m (m).
    pub crank_radius_m: f64,
}

impl Record<'_> {
    fn check_channel(&self, channel: &'static str, values: Option<&[f64]>) -> Result<(), SensorlessError> {
        let Some(v) = values else { return Ok(()) };
        if v.len() != self.time_s.len() {
            return Err(SensorlessError::Channel {
                channel,
                rule: format!(
                    "must have as many samples as time_s ({}), got {}",
                    self.time_s.len(),
                    v.len()
                ),
            });
        }
        match v.iter().position(|x| !x.is_finite()) {
            Some(i) => Err(SensorlessError::Channel {
                channel,
                rule: format!("[{i}] must be a finite number"),
            }),
            None => Ok(()),
        }
    }

    /// The switch firings within the record's time span.
    pub fn marks(&self) -> Vec<f64> {
        let (first, last) = (self.time_s[0], self.time_s[self.time_s.len() - 1]);
        self.switch_times_s
            .unwrap_or(&[])
            .iter()
            .copied()
            .filter(|t| (first..=last).contains(t))
            .collect()
    }
}

/// The lengths, the crank's zero and the speed model's parameters, with
/// their covariance, of one joint fit.
#[derive(Debug, Clone, PartialEq)]
pub struct JointEstimate {
    /// The speed model fitted.
    pub speed_model: SpeedModel,
    /// R (= R_m), L, P, H, L_B (m).
    pub linkage: Linkage,
    /// Standard errors of `[L, P, H, L_B]` (m).
    pub length_std_errors: [f64; 4],
    /// The parameter vector (see [`fit`]): lengths, the phase at the first
    /// sample (rad), w0 (rad/s), the speed model's, the switch's phase.
    pub parameters: Vec<f64>,
    /// Their covariance, the inverse Fisher information scaled by the
    /// residuals' variance.
    pub covariance: Vec<Vec<f64>>,
    /// The beam angle's noise estimated from the residuals (deg).
    pub beam_noise_deg: f64,
    /// RMS of the beam-angle residuals (deg).
    pub beam_rms_deg: f64,
    /// RMS of the switch's residuals in time (s), if it fired.
    pub switch_rms_s: Option<f64>,
    /// The crank reading per sample in [0, 360) deg, increasing with time:
    /// 0 where the switch fires if it fired, else at the first sample.
    pub crank_reading_deg: Vec<f64>,
    /// The paper's crank angle phi per sample (deg, in [0, 360)).
    pub paper_crank_angle_deg: Vec<f64>,
    /// The crank's speed per sample (rad/s).
    pub crank_speed_rad_s: Vec<f64>,
    /// (largest - smallest) / (2 mean) of the modelled speed.
    pub speed_variation: f64,
    /// The front arm L_A (m) and its standard error, from the displacement
    /// against the modelled beam angle, if displacement was recorded.
    pub front_arm: Option<(f64, f64)>,
    /// Turns the record covers.
    pub turns: f64,
}

/// What both methods start from: the constant-speed identification and the
/// joint model's fixed parts.
#[derive(Debug, Clone)]
pub struct Start {
    /// The field identification on the constant-speed reading.
    pub identification: Identification,
    /// The lever class and the tilt sign found.
    pub lever: LeverFinding,
    /// The paper's rotation found.
    pub rotation: Rotation,
    /// The joint model with the speed model `Harmonics(0)`.
    pub joint: fit::Joint,
    /// `[L, P, H, L_B, phase, w0]` and, with switch marks, psi.
    pub x0: Vec<f64>,
    /// The constant-speed period (s).
    pub period_s: f64,
}

/// Checks the record and identifies the unit on the crank angle at
/// constant speed: between switch marks when the switch fired twice within
/// the record, else at the beam angle's period in time.
pub fn start(
    record: &Record,
    config: &IdentifyConfig,
    switch_jitter_s: f64,
) -> Result<Start, SensorlessError> {
    start_with_humps(
        record,
        &baseline(record, switch_jitter_s)?,
        config,
        switch_jitter_s,
        0.0,
    )
}

/// Harmonics of the displacement's Fourier series in the turn for the
/// rod's velocity of [`start_with_humps`].
const DISPLACEMENT_HARMONICS: usize = 10;

/// The constant-speed reading every start builds on, computed once.
#[derive(Debug, Clone, PartialEq)]
pub struct Baseline {
    /// The crank reading at constant speed per sample (deg, in [0, 360)).
    pub reading_deg: Vec<f64>,
    /// Its period (s).
    pub period_s: f64,
    /// The beam angle's noise (rad), from the residuals of a Fourier
    /// series in that reading.
    pub beam_noise_rad: f64,
}

/// Checks the record and builds the constant-speed reading: between switch
/// marks when the switch fired twice within the record, else at the beam
/// angle's period in time.
pub fn baseline(record: &Record, switch_jitter_s: f64) -> Result<Baseline, SensorlessError> {
    let n = record.time_s.len();
    if n < crate::identify::input::MIN_SAMPLES {
        return Err(CrankAngleError::TooFewSamples(n).into());
    }
    record.check_channel("beam_angle_deg", Some(record.beam_angle_deg))?;
    record.check_channel("displacement_m", record.displacement_m)?;
    record.check_channel("polished_rod_load_n", record.polished_rod_load_n)?;
    if !(switch_jitter_s.is_finite() && switch_jitter_s > 0.0) {
        return Err(SensorlessError::Channel {
            channel: "switch_jitter_s",
            rule: format!("must be above 0 s, got {}", Shown(switch_jitter_s)),
        });
    }
    let t0 = record.time_s[0];
    let marks = record.marks();
    let (reading, period_s) = match record.switch_times_s {
        Some(s) if marks.len() >= 2 => {
            let reading = from_switch(record.time_s, s)?;
            let period = (marks[marks.len() - 1] - marks[0]) / (marks.len() - 1) as f64;
            (reading, period)
        }
        _ => {
            let p = period_from_beam_angle(record.time_s, record.beam_angle_deg)?.ratio;
            let reading = record
                .time_s
                .iter()
                .map(|t| (360.0 * (t - t0) / p).rem_euclid(360.0))
                .collect();
            (reading, p)
        }
    };
    Ok(Baseline {
        beam_noise_rad: beam_noise_rad(&reading, record.beam_angle_deg),
        reading_deg: reading,
        period_s,
    })
}

/// [`start`] on a reading whose speed carries the rod's torque humps:
/// `w = w_bar (1 - a T)`, with T the polished rod's power `W dS/dt` (the
/// rod's torque times the crank's speed, so no length is needed) less its
/// mean and first harmonic in the turn (what a counterbalance takes out),
/// scaled to a largest |T| of 1. A reading at constant speed (`a = 0`)
/// lets the linkage's second harmonic absorb the speed's, which on units
/// whose speed varies by 10 % or more puts the identification far along
/// that valley; a reading with humps of about the right size starts the
/// joint fit elsewhere on it. Needs the displacement and the load; without
/// them it is [`start`].
pub fn start_with_humps(
    record: &Record,
    base: &Baseline,
    config: &IdentifyConfig,
    switch_jitter_s: f64,
    humps: f64,
) -> Result<Start, SensorlessError> {
    let t0 = record.time_s[0];
    let marks = record.marks();
    let (period_s, sigma_theta) = (base.period_s, base.beam_noise_rad);
    let reading = base.reading_deg.clone();
    let reading = match (record.displacement_m, record.polished_rod_load_n) {
        (Some(s), Some(w)) if humps != 0.0 => humped_reading(record.time_s, &reading, s, w, period_s, humps),
        _ => reading,
    };
    let m = Measurements::new(
        record.beam_angle_deg.to_vec(),
        reading.clone(),
        record.displacement_m.map(<[f64]>::to_vec),
        None,
        record.crank_radius_m,
    )?;
    let id = identify_quietly(&m, config)?;
    let sign = id.frame.rotation.sign();
    let w0 = TAU / period_s;
    let phase = sign * (reading[0] - id.frame.bdc_reading_deg).to_radians();
    let l = id.linkage;
    let mut x0 = vec![l.link_length, l.base_length, l.height, l.rear_arm, phase, w0];
    if let Some(first) = marks.first() {
        x0.push(w0 * (first - t0));
    }
    let joint = fit::Joint {
        time_s: record.time_s.iter().map(|t| t - t0).collect(),
        theta: record
            .beam_angle_deg
            .iter()
            .map(|b| (id.lever.beam_sign * b).to_radians())
            .collect(),
        load: None,
        marks: marks.iter().map(|t| t - t0).collect(),
        crank_radius: record.crank_radius_m,
        sign,
        speed: SpeedModel::Harmonics(0),
        sigma_theta,
        sigma_switch_s: switch_jitter_s,
    };
    Ok(Start {
        lever: id.lever,
        rotation: id.frame.rotation,
        identification: id,
        joint,
        x0,
        period_s,
    })
}

/// Harmonics of the Fourier series of the beam angle in the constant-speed
/// turn whose residuals give its noise: enough for the speed's own
/// harmonics, which make the beam angle in that turn no longer the
/// linkage's few.
const NOISE_HARMONICS: usize = 30;

/// The beam angle's noise (rad) from the residuals of a Fourier series in
/// the constant-speed `reading` (deg): the beam angle is periodic in the
/// turn whatever the speed within it, so the residuals are its noise. It
/// weighs the beam angles against the switch's times, and is common to
/// every start so that their fits' costs compare.
fn beam_noise_rad(reading: &[f64], beam_angle_deg: &[f64]) -> f64 {
    let n = reading.len();
    let u = unwrapped_turns(reading);
    let k = NOISE_HARMONICS.min((n.saturating_sub(2)) / 4).max(1);
    let a = nalgebra::DMatrix::from_fn(n, 2 * k + 1, |i, c| fourier_basis(u[i], c));
    let b = nalgebra::DVector::from_column_slice(beam_angle_deg);
    let Some(ch) = (a.transpose() * &a).cholesky() else {
        return 0.05f64.to_radians();
    };
    let coef = ch.solve(&(a.transpose() * &b));
    let rss = (&b - &a * coef).norm_squared();
    (rss / (n as f64 - (2 * k + 1) as f64).max(1.0))
        .sqrt()
        .max(1e-4)
        .to_radians()
}

/// The turns travelled (unwrapped) of a reading in [0, 360) deg that
/// increases with time.
fn unwrapped_turns(reading: &[f64]) -> Vec<f64> {
    let mut u = Vec::with_capacity(reading.len());
    let mut prev = reading[0] / 360.0;
    let mut turns = 0.0;
    for r in reading {
        let v = r / 360.0;
        if v < prev - 0.5 {
            turns += 1.0;
        }
        prev = v;
        u.push(v + turns);
    }
    u
}

/// Column `c` of a Fourier series in turns `x`: 1, cos, sin, cos 2, ...
fn fourier_basis(x: f64, c: usize) -> f64 {
    if c == 0 {
        1.0
    } else {
        let h = c.div_ceil(2) as f64;
        if c % 2 == 1 {
            (TAU * h * x).cos()
        } else {
            (TAU * h * x).sin()
        }
    }
}

/// The reading (deg) of [`start_with_humps`], from the constant-speed
/// `reading` (deg) of period `period_s`.
fn humped_reading(
    time_s: &[f64],
    reading: &[f64],
    s: &[f64],
    w: &[f64],
    period_s: f64,
    humps: f64,
) -> Vec<f64> {
    let n = time_s.len();
    // The turns travelled at constant speed, unwrapped.
    let u = unwrapped_turns(reading);
    let k = DISPLACEMENT_HARMONICS;
    let basis = fourier_basis;
    let fit = |y: &[f64], k: usize| -> Option<nalgebra::DVector<f64>> {
        let a = nalgebra::DMatrix::from_fn(n, 2 * k + 1, |i, c| basis(u[i], c));
        let b = nalgebra::DVector::from_column_slice(y);
        (a.transpose() * &a)
            .cholesky()
            .map(|ch| ch.solve(&(a.transpose() * b)))
    };
    let Some(cs) = fit(s, k) else {
        return reading.to_vec();
    };
    // dS/dt = dS/du / period.
    let power: Vec<f64> = (0..n)
        .map(|i| {
            let mut ds = 0.0;
            for h in 1..=k {
                let (sn, co) = (TAU * h as f64 * u[i]).sin_cos();
                ds += TAU * h as f64 * (-cs[2 * h - 1] * sn + cs[2 * h] * co);
            }
            w[i] * ds / period_s
        })
        .collect();
    let Some(first) = fit(&power, 1) else {
        return reading.to_vec();
    };
    let humped: Vec<f64> = (0..n)
        .map(|i| power[i] - (0..3).map(|c| first[c] * basis(u[i], c)).sum::<f64>())
        .collect();
    let largest = humped.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if largest <= 0.0 {
        return reading.to_vec();
    }
    let w_bar = 360.0 / period_s;
    let mut out = Vec::with_capacity(n);
    let mut travelled = reading[0];
    out.push(travelled.rem_euclid(360.0));
    for i in 1..n {
        let a = w_bar * (1.0 - humps * humped[i - 1] / largest);
        let b = w_bar * (1.0 - humps * humped[i] / largest);
        travelled += 0.5 * (a + b) * (time_s[i] - time_s[i - 1]);
        out.push(travelled.rem_euclid(360.0));
    }
    out
}

/// Inserts `extra` speed parameters (zeros) after w0 in a vector laid out
/// for `from` (the switch's phase, if any, stays last).
pub fn with_speed_parameters(x: &[f64], from: usize, extra: &[f64]) -> Vec<f64> {
    let mut v = x[..fit::Joint::SPEED + from].to_vec();
    v.extend_from_slice(extra);
    v.extend_from_slice(&x[fit::Joint::SPEED + from..]);
    v
}

/// Summarises a converged joint fit: the residuals' noise, the covariance,
/// the reading, L_A.
pub(crate) fn estimate(
    joint: &fit::Joint,
    x: &[f64],
    record: &Record,
) -> Result<JointEstimate, SensorlessError> {
    let (r, j) = joint.jacobian(x).ok_or(SensorlessError::NoStart)?;
    let tr = joint.trajectory(x).ok_or(SensorlessError::NoStart)?;
    let n = joint.theta.len();
    let p = x.len();
    let beam_ss: f64 = r[..n].iter().map(|v| v * v).sum::<f64>() * joint.sigma_theta.powi(2);
    let beam_rms = (beam_ss / n as f64).sqrt();
    let sigma = (beam_ss / (n as f64 - p as f64).max(1.0)).sqrt();
    // The information of the beam angles scales with 1 / sigma^2; the
    // switch's keeps its declared jitter.
    let k = (joint.sigma_theta / sigma).powi(2);
    let mut jw = j.clone();
    for i in 0..n {
        for c in 0..p {
            jw[(i, c)] *= k.sqrt();
        }
    }
    let info = jw.transpose() * &jw;
    let cov = fit::inverse_spd(&info).ok_or(SensorlessError::Singular)?;
    let switch_rms_s = (!joint.marks.is_empty()).then(|| {
        let m = r.len() - n;
        (r[n..].iter().map(|v| v * v).sum::<f64>() / m as f64).sqrt() * joint.sigma_switch_s
    });
    let travelled: Vec<f64> = tr.phi.iter().map(|v| joint.sign * (v - x[4])).collect();
    let zero = if joint.marks.is_empty() { 0.0 } else { x[p - 1] };
    let crank_reading_deg = travelled
        .iter()
        .map(|v| (v - zero).to_degrees().rem_euclid(360.0))
        .collect();
    let front_arm = record.displacement_m.and_then(|s| front_arm(&tr.theta, s));
    let linkage = joint_linkage(joint, x);
    Ok(JointEstimate {
        speed_model: joint.speed,
        linkage,
        length_std_errors: std::array::from_fn(|i| cov[(i, i)].sqrt()),
        parameters: x.to_vec(),
        covariance: (0..p).map(|i| (0..p).map(|c| cov[(i, c)]).collect()).collect(),
        beam_noise_deg: sigma.to_degrees(),
        beam_rms_deg: beam_rms.to_degrees(),
        switch_rms_s,
        crank_reading_deg,
        paper_crank_angle_deg: tr.phi.iter().map(|v| v.to_degrees().rem_euclid(360.0)).collect(),
        speed_variation: crate::drive::speed_variation(&tr.speed),
        crank_speed_rad_s: tr.speed,
        front_arm,
        turns: travelled[n - 1] / TAU,
    })
}

fn joint_linkage(joint: &fit::Joint, x: &[f64]) -> Linkage {
    Linkage {
        crank_radius: joint.crank_radius,
        link_length: x[0],
        base_length: x[1],
        height: x[2],
        rear_arm: x[3],
    }
}

/// L_A and its standard error from the displacement `s` (m) against the
/// modelled beam angle `theta` (rad): the slope of eq 14 by least squares,
/// `|slope|`.
fn front_arm(theta: &[f64], s: &[f64]) -> Option<(f64, f64)> {
    let n = theta.len() as f64;
    let (mt, ms) = (theta.iter().sum::<f64>() / n, s.iter().sum::<f64>() / n);
    let sxx: f64 = theta.iter().map(|t| (t - mt).powi(2)).sum();
    let sxy: f64 = theta.iter().zip(s).map(|(t, v)| (t - mt) * (v - ms)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let slope = sxy / sxx;
    let rss: f64 = theta
        .iter()
        .zip(s)
        .map(|(t, v)| (v - ms - slope * (t - mt)).powi(2))
        .sum();
    let var = rss / (n - 2.0).max(1.0) / sxx;
    Some((slope.abs(), var.sqrt()))
}
