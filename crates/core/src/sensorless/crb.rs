//! The Cramer-Rao bound of the lengths for each set of channels a
//! controller may record, at one point of the unit's motion: the inverse
//! Fisher information of that set's measurement model with respect to all
//! its parameters (lengths, the crank's zero, the speed model's or the
//! drive's coefficients, the switch's phase), by the forward-difference
//! Jacobian of [`super::fit`] or analytically.
//!
//! The point is a torque-model parameter vector of [`super::fit::Joint`]
//! (the `load` method's estimate, or a simulated record's truth): it fixes
//! the crank's path phi(t), which every set then observes its own way.
//!
//! | set | measurement model | parameters |
//! |---|---|---|
//! | crank encoder | beam angle and crank reading, the errors-in-variables weight `sigma_theta^2 + rate^2 sigma_phi^2` | lengths, zero |
//! | motor speed, motor power + nameplate | beam angle, phi known up to N and the zero | lengths, zero, N |
//! | load + switch | [`super::load`]'s model, beam angle and firing times | lengths, phase, w0, c1-c3, tau, e1, psi |
//! | load + time | the same without the switch | lengths, phase, w0, c1-c3, tau, e1 |
//! | switch only | K free harmonics of speed, beam angle and firing times | lengths, phase, w0, 2K, psi |
//! | time only | the same without the switch | lengths, phase, w0, 2K |
//!
//! The motor-speed and motor-power rows leave out the random walk that the
//! speed channel's noise adds to the integrated angle: they are lower
//! bounds, tight when that walk is well under the beam angle's noise over
//! the record ([`crate::crank_angle`]'s module documentation gives the
//! walk's variance).

use nalgebra::DMatrix;

use super::fit::{inverse_spd, Joint, SpeedModel};
use super::time::PIN_FRACTION;
use crate::identify::uncertainty::Z_95;
use crate::model::{ForwardModel, Linkage};

/// A set of channels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InformationSet {
    /// A crank encoder beside the beam angle.
    CrankEncoder,
    /// The motor's speed, integrated (the drive ratio estimated).
    MotorSpeed,
    /// The motor's input power through a known nameplate: the same bound
    /// as the speed (see the module's documentation).
    MotorPowerNameplate,
    /// The load and the switch ([`super::load`]).
    LoadSwitch,
    /// The load and time ([`super::load`] without a switch).
    LoadTime,
    /// The switch and K free harmonics of speed ([`super::time`]).
    SwitchOnly,
    /// Time alone, K free harmonics ([`super::time`] without a switch).
    TimeOnly,
}

impl InformationSet {
    /// Every set, the best informed first.
    pub const ALL: [InformationSet; 7] = [
        InformationSet::CrankEncoder,
        InformationSet::MotorSpeed,
        InformationSet::MotorPowerNameplate,
        InformationSet::LoadSwitch,
        InformationSet::LoadTime,
        InformationSet::SwitchOnly,
        InformationSet::TimeOnly,
    ];

    /// The name the docs and the API use.
    pub fn as_str(self) -> &'static str {
        match self {
            InformationSet::CrankEncoder => "crank_encoder",
            InformationSet::MotorSpeed => "motor_speed",
            InformationSet::MotorPowerNameplate => "motor_power_nameplate",
            InformationSet::LoadSwitch => "load_switch",
            InformationSet::LoadTime => "load_time",
            InformationSet::SwitchOnly => "switch_only",
            InformationSet::TimeOnly => "time_only",
        }
    }
}

/// The sensors' noise the bounds assume.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorNoise {
    /// The beam angle's (deg).
    pub beam_angle_deg: f64,
    /// The crank encoder's (deg).
    pub crank_encoder_deg: f64,
    /// The switch's timing jitter (s).
    pub switch_jitter_s: f64,
    /// Harmonics of speed of the switch-only and time-only models.
    pub harmonics: usize,
}

impl Default for SensorNoise {
    /// A field record's: beam 0.05 deg, encoder 0.2 deg, switch 2 ms, K = 2
    /// (the net torque's two humps a turn).
    fn default() -> Self {
        SensorNoise {
            beam_angle_deg: 0.05,
            crank_encoder_deg: 0.2,
            switch_jitter_s: super::DEFAULT_SWITCH_JITTER_S,
            harmonics: 2,
        }
    }
}

/// One set's bound.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bound {
    /// The set.
    pub set: InformationSet,
    /// One standard deviation of `[L, P, H, L_B]` (m); infinite when the
    /// information is singular.
    pub std_dev_m: [f64; 4],
    /// The same relative to each length.
    pub relative: [f64; 4],
    /// Whether the 95 % half-width `1.96 sd` is within
    /// [`PIN_FRACTION`] of the length.
    pub pinned: [bool; 4],
}

impl Bound {
    fn from_std_dev(set: InformationSet, linkage: &Linkage, sd: [f64; 4]) -> Self {
        let v = [
            linkage.link_length,
            linkage.base_length,
            linkage.height,
            linkage.rear_arm,
        ];
        let relative = std::array::from_fn(|j| sd[j] / v[j]);
        Bound {
            set,
            std_dev_m: sd,
            relative,
            pinned: std::array::from_fn(|j| Z_95 * relative[j] <= PIN_FRACTION),
        }
    }
}

fn length_sd(info: &DMatrix<f64>) -> [f64; 4] {
    match inverse_spd(info) {
        Some(c) => std::array::from_fn(|j| c[(j, j)].max(0.0).sqrt()),
        None => [f64::INFINITY; 4],
    }
}

/// The bounds of every set in [`InformationSet::ALL`] at the point `x` of
/// `joint`, whose speed model must be [`SpeedModel::Torque`] and whose
/// marks (if any) are the switch's firings. `None` when the point cannot
/// be evaluated.
pub fn bounds(joint: &Joint, x: &[f64], noise: &SensorNoise) -> Option<Vec<Bound>> {
    if !matches!(joint.speed, SpeedModel::Torque { .. }) {
        return None;
    }
    let mut j = joint.clone();
    j.sigma_theta = noise.beam_angle_deg.to_radians();
    j.sigma_switch_s = noise.switch_jitter_s;
    let tr = j.trajectory(x)?;
    let linkage = Linkage {
        crank_radius: j.crank_radius,
        link_length: x[0],
        base_length: x[1],
        height: x[2],
        rear_arm: x[3],
    };
    let fm = ForwardModel::new(&linkage);
    let mut out = Vec::with_capacity(InformationSet::ALL.len());
    // Crank encoder: analytic, theta_i = g(phi_i), dg/d zero = rate.
    let (se, sp) = (j.sigma_theta, noise.crank_encoder_deg.to_radians());
    let mut enc = DMatrix::zeros(5, 5);
    let mut speed = DMatrix::zeros(6, 6);
    let travelled_end = j.sign * (tr.phi[tr.phi.len() - 1] - x[4]);
    for p in &tr.phi {
        let b = fm.beam_angle_with_gradient(*p);
        let w = (se * se + b.rate * b.rate * sp * sp).sqrt();
        let g = [b.gradient[1], b.gradient[2], b.gradient[3], b.gradient[4], b.rate];
        // Motor speed: phi = phase + s u travelled, u = N_true / N at 1;
        // d phi / d u = s travelled.
        let travelled = j.sign * (p - x[4]);
        let gs = [
            g[0],
            g[1],
            g[2],
            g[3],
            g[4],
            b.rate * j.sign * travelled / travelled_end,
        ];
        for r in 0..5 {
            for c in 0..5 {
                enc[(r, c)] += g[r] * g[c] / (w * w);
            }
        }
        for r in 0..6 {
            for c in 0..6 {
                speed[(r, c)] += gs[r] * gs[c] / (se * se);
            }
        }
    }
    out.push(Bound::from_std_dev(
        InformationSet::CrankEncoder,
        &linkage,
        length_sd(&enc),
    ));
    let sd_speed = length_sd(&speed);
    out.push(Bound::from_std_dev(
        InformationSet::MotorSpeed,
        &linkage,
        sd_speed,
    ));
    out.push(Bound::from_std_dev(
        InformationSet::MotorPowerNameplate,
        &linkage,
        sd_speed,
    ));
    // Load + switch, load + time.
    let info_of = |jt: &Joint, xv: &[f64]| -> [f64; 4] {
        match jt.jacobian(xv) {
            Some((_, jac)) => length_sd(&(jac.transpose() * &jac)),
            None => [f64::INFINITY; 4],
        }
    };
    let has_marks = !j.marks.is_empty();
    let mut no_switch = j.clone();
    no_switch.marks.clear();
    let x_no_switch = if has_marks { &x[..x.len() - 1] } else { x };
    let load_switch = if has_marks {
        info_of(&j, x)
    } else {
        [f64::INFINITY; 4]
    };
    out.push(Bound::from_std_dev(
        InformationSet::LoadSwitch,
        &linkage,
        load_switch,
    ));
    out.push(Bound::from_std_dev(
        InformationSet::LoadTime,
        &linkage,
        info_of(&no_switch, x_no_switch),
    ));
    // Switch only and time only: the path's speed as K harmonics of phi.
    let k = noise.harmonics;
    let coef = harmonics_of(&tr.phi, &tr.speed, k)?;
    let mut harm = j.clone();
    harm.speed = SpeedModel::Harmonics(k);
    harm.load = None;
    let mut xh = x[..5].to_vec();
    xh.push(coef[0]);
    xh.extend_from_slice(&coef[1..]);
    let mut xs = xh.clone();
    if has_marks {
        xs.push(x[x.len() - 1]);
    }
    let switch_only = if has_marks {
        info_of(&harm, &xs)
    } else {
        [f64::INFINITY; 4]
    };
    out.push(Bound::from_std_dev(
        InformationSet::SwitchOnly,
        &linkage,
        switch_only,
    ));
    let mut harm_time = harm.clone();
    harm_time.marks.clear();
    out.push(Bound::from_std_dev(
        InformationSet::TimeOnly,
        &linkage,
        info_of(&harm_time, &xh),
    ));
    Some(out)
}

/// `[w0, a_1, b_1, ..., a_K, b_K]` of `w = w0 (1 + sum a_k cos k phi + b_k
/// sin k phi)` by linear least squares of the speed on the path.
fn harmonics_of(phi: &[f64], speed: &[f64], k: usize) -> Option<Vec<f64>> {
    let cols = 2 * k + 1;
    let a = DMatrix::from_fn(phi.len(), cols, |i, c| {
        if c == 0 {
            1.0
        } else {
            let h = c.div_ceil(2) as f64;
            if c % 2 == 1 {
                (h * phi[i]).cos()
            } else {
                (h * phi[i]).sin()
            }
        }
    });
    let b = nalgebra::DVector::from_column_slice(speed);
    let coef = (a.transpose() * &a).cholesky()?.solve(&(a.transpose() * b));
    let w0 = coef[0];
    Some(
        (0..cols)
            .map(|c| if c == 0 { w0 } else { coef[c] / w0 })
            .collect(),
    )
}
