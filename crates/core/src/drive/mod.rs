//! The prime mover of a beam pumping unit and the crank's equation of
//! motion, for simulated records whose crank speed varies within the turn
//! the way a real unit's does.
//!
//! # The physics
//!
//! An induction motor drives the crank through belts and a gear reducer of
//! ratio N (motor turns per crank turn). In the operating region the
//! motor's torque is close to proportional to its slip:
//!
//! ```text
//! T_m / T_rated = s / s_rated,   s = 1 - w_m / w_sync,   w_m = N w
//! ```
//!
//! (API TR 11L6: 1200 rpm synchronous at 60 Hz, NEMA Design D with a rated
//! slip of 5 % to 8 %, or ultra-high slip). The line holds on both sides of
//! synchronous speed: below it the motor drives the unit, above it the
//! unit drives the motor and it generates. The crank obeys
//!
//! ```text
//! J dw/dt = T_d(w) - T_net(theta)
//! T_d = eta N T_m      while the motor drives (T_m >= 0)
//! T_d = N T_m / eta    while it generates
//! ```
//!
//! with J the rotating inertia at the crank (cranks and counterweights,
//! plus the rotor and sheaves reflected through N^2), eta the efficiency of
//! belts and gear reducer, and T_net the net torque of API Spec 11E's
//! convention ([`crate::torque::net`]): `TF (W - SU) - M sin(theta + tau)`.
//! The articulating (beam) inertia is not in it (Takacs, Kis and Koncz,
//! JPEPT 2015, give that term). The crank therefore slows where the net
//! torque is high, with its two humps a turn, and the motor's slip and J
//! set by how much: for a rated slip s_rated the quasi-static crank speed
//! is `w_sync / N (1 - s_rated T_net / (eta N T_rated))`, and J adds a lag
//! of time constant `J s_rated w_sync / (eta N^2 T_rated)`.
//!
//! The motor's input power is `T_m w_m / eta_m` while it drives and
//! `T_m w_m eta_m` while it generates (Rowlan, McCoy and Podio, CIPC
//! 2004-132, read the net torque back from it the same way).
//!
//! # The modules
//!
//! - this one: the motor ([`InductionMotor`]), the drive ([`Drive`]) and
//!   the fixed-step RK4 integration of the crank's motion ([`run`]);
//! - [`record`]: a simulated record of the drive's sensors (crank encoder,
//!   motor speed, motor power, a once-per-turn switch, time) beside the
//!   beam angle and the load.

pub mod record;

use crate::shown::Shown;
use std::f64::consts::TAU;

use crate::identify::InputError;

/// rpm to rad/s.
const RPM: f64 = TAU / 60.0;

/// Why a drive cannot be simulated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DriveError {
    /// A setting is out of its range.
    #[error("{field}: {rule}")]
    Invalid {
        /// The setting's name.
        field: &'static str,
        /// The rule it broke, with its value.
        rule: String,
    },
    /// The unit, the rod string, the well or the record's settings.
    #[error(transparent)]
    Input(#[from] InputError),
    /// The motor could not keep the crank turning: the net torque exceeds
    /// what the motor gives before the crank stops.
    #[error("the crank stalled at {crank_angle_deg:.1} deg after {time_s:.2} s: the motor is too small for the load")]
    Stalled {
        /// Time from the start of the run (s).
        time_s: f64,
        /// API crank angle (deg) where it stopped.
        crank_angle_deg: f64,
    },
}

fn invalid(field: &'static str, rule: String) -> DriveError {
    DriveError::Invalid { field, rule }
}

/// The slowest synchronous speed a motor may have (rpm).
pub const MIN_SYNCHRONOUS_RPM: f64 = 100.0;
/// The fastest synchronous speed a motor may have (rpm).
pub const MAX_SYNCHRONOUS_RPM: f64 = 4000.0;
/// The largest rated power of a motor (W).
pub const MAX_RATED_POWER_W: f64 = 2.0e6;
/// The least efficiency of a motor.
pub const MIN_EFFICIENCY: f64 = 0.05;

/// An induction motor on its linear slip-torque line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InductionMotor {
    /// Synchronous speed (rpm): 1200 at 60 Hz, 1000 at 50 Hz (API TR 11L6).
    pub synchronous_rpm: f64,
    /// Speed at rated torque (rpm), below the synchronous speed.
    pub rated_rpm: f64,
    /// Shaft power at rated speed (W).
    pub rated_power_w: f64,
    /// Efficiency from the line to the shaft, in (0, 1]; the same while it
    /// generates.
    pub efficiency: f64,
}

impl InductionMotor {
    /// A NEMA Design D motor of 1200 rpm synchronous speed with the rated
    /// slip `rated_slip` (API TR 11L6: 5 % to 8 %) and an efficiency of 0.9.
    pub fn nema_d(rated_power_w: f64, rated_slip: f64) -> Self {
        InductionMotor {
            synchronous_rpm: 1200.0,
            rated_rpm: 1200.0 * (1.0 - rated_slip),
            rated_power_w,
            efficiency: 0.9,
        }
    }

    /// Checks: synchronous speed 100 to 4000 rpm, rated speed between half
    /// of it and below it, rated power above 0 and at most 2 MW,
    /// efficiency in [0.05, 1].
    pub fn check(&self) -> Result<(), DriveError> {
        if !(self.synchronous_rpm.is_finite()
            && (MIN_SYNCHRONOUS_RPM..=MAX_SYNCHRONOUS_RPM).contains(&self.synchronous_rpm))
        {
            return Err(invalid(
                "motor.synchronous_rpm",
                format!(
                    "must be between {MIN_SYNCHRONOUS_RPM} and {MAX_SYNCHRONOUS_RPM} rpm, got {}",
                    Shown(self.synchronous_rpm)
                ),
            ));
        }
        if !(self.rated_rpm >= 0.5 * self.synchronous_rpm && self.rated_rpm < self.synchronous_rpm) {
            return Err(invalid(
                "motor.rated_rpm",
                format!(
                    "must be at least half the synchronous speed and below it ({} rpm), got {}",
                    self.synchronous_rpm,
                    Shown(self.rated_rpm)
                ),
            ));
        }
        if !(self.rated_power_w > 0.0 && self.rated_power_w <= MAX_RATED_POWER_W) {
            return Err(invalid(
                "motor.rated_power_w",
                format!(
                    "must be above 0 and at most 2 MW, got {}",
                    Shown(self.rated_power_w)
                ),
            ));
        }
        if !(MIN_EFFICIENCY..=1.0).contains(&self.efficiency) {
            return Err(invalid(
                "motor.efficiency",
                format!("must be between 0.05 and 1, got {}", Shown(self.efficiency)),
            ));
        }
        Ok(())
    }

    /// The rated slip `1 - rated / synchronous`.
    pub fn rated_slip(&self) -> f64 {
        1.0 - self.rated_rpm / self.synchronous_rpm
    }

    /// The rated torque (N m): rated power over rated speed.
    pub fn rated_torque_n_m(&self) -> f64 {
        self.rated_power_w / (self.rated_rpm * RPM)
    }

    /// The slip at `rpm`.
    pub fn slip(&self, rpm: f64) -> f64 {
        1.0 - rpm / self.synchronous_rpm
    }

    /// The shaft torque (N m) at `rpm`: `T_rated s / s_rated`, negative
    /// above synchronous speed (generating).
    pub fn torque_n_m(&self, rpm: f64) -> f64 {
        self.rated_torque_n_m() * self.slip(rpm) / self.rated_slip()
    }

    /// The input power (W) at `rpm`: shaft power over the efficiency while
    /// it drives, times it while it generates (negative).
    pub fn input_power_w(&self, rpm: f64) -> f64 {
        let shaft = self.torque_n_m(rpm) * rpm * RPM;
        if shaft >= 0.0 {
            shaft / self.efficiency
        } else {
            shaft * self.efficiency
        }
    }
}

impl InductionMotor {
    /// The speed (rpm) at which the motor draws the input power `p` (W),
    /// or `None` beyond the slip line's reach. With `c = T_rated w_sync /
    /// s_rated` the shaft power is `c s (1 - s)`, so the slip is the
    /// operating root `s = (1 - sqrt(1 - 4 P_shaft / c)) / 2` of that
    /// quadratic (crank-angle.md, "From motor power"), the shaft power
    /// being `p eta` while the motor drives and `p / eta` while it
    /// generates.
    pub fn speed_from_power(&self, p_w: f64) -> Option<f64> {
        let shaft = if p_w >= 0.0 {
            p_w * self.efficiency
        } else {
            p_w / self.efficiency
        };
        let c = self.rated_torque_n_m() * self.synchronous_rpm * RPM / self.rated_slip();
        let d = 1.0 - 4.0 * shaft / c;
        (d >= 0.0 && p_w.is_finite()).then(|| self.synchronous_rpm * (1.0 - 0.5 * (1.0 - d.sqrt())))
    }
}

/// The motor, the drive train and the rotating inertia.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drive {
    /// The motor.
    pub motor: InductionMotor,
    /// N: motor turns per crank turn (belts times gear reducer), 5 to 2000.
    pub ratio: f64,
    /// J: the rotating inertia at the crank (kg m^2), above 0.
    pub inertia_kg_m2: f64,
    /// eta: the efficiency of belts and gear reducer, in [0.05, 1].
    pub efficiency: f64,
}

impl Drive {
    /// The ratio that turns the crank at `strokes_per_minute` at half the
    /// motor's rated slip, about where a balanced unit's mean load puts it.
    pub fn ratio_for(motor: &InductionMotor, strokes_per_minute: f64) -> f64 {
        motor.synchronous_rpm * (1.0 - 0.5 * motor.rated_slip()) / strokes_per_minute
    }

    /// Checks the motor, N, J and eta.
    pub fn check(&self) -> Result<(), DriveError> {
        self.motor.check()?;
        if !(self.ratio.is_finite() && (5.0..=2000.0).contains(&self.ratio)) {
            return Err(invalid(
                "drive.ratio",
                format!("must be between 5 and 2000, got {}", Shown(self.ratio)),
            ));
        }
        if !(self.inertia_kg_m2.is_finite() && self.inertia_kg_m2 > 0.0 && self.inertia_kg_m2 <= 1e8) {
            return Err(invalid(
                "drive.inertia_kg_m2",
                format!(
                    "must be above 0 and at most 1e8 kg m^2, got {}",
                    Shown(self.inertia_kg_m2)
                ),
            ));
        }
        if !(MIN_EFFICIENCY..=1.0).contains(&self.efficiency) {
            return Err(invalid(
                "drive.efficiency",
                format!("must be between 0.05 and 1, got {}", Shown(self.efficiency)),
            ));
        }
        Ok(())
    }

    /// The motor's speed (rpm) at the crank speed `w` (rad/s).
    pub fn motor_rpm(&self, crank_speed_rad_s: f64) -> f64 {
        self.ratio * crank_speed_rad_s / RPM
    }

    /// T_d (N m): the drive's torque at the crank at the crank speed `w`
    /// (rad/s), `eta N T_m` driving, `N T_m / eta` generating.
    pub fn crank_torque_n_m(&self, crank_speed_rad_s: f64) -> f64 {
        let tm = self.motor.torque_n_m(self.motor_rpm(crank_speed_rad_s));
        if tm >= 0.0 {
            self.efficiency * self.ratio * tm
        } else {
            self.ratio * tm / self.efficiency
        }
    }

    /// The crank speed (rad/s) at synchronous motor speed, where the motor
    /// gives no torque.
    pub fn synchronous_crank_speed(&self) -> f64 {
        self.motor.synchronous_rpm * RPM / self.ratio
    }

    /// The crank speed (rad/s) at which the drive gives the crank the
    /// torque `t` (N m): the slip line solved for the speed, `w_sync / N
    /// (1 - s_rated t / (eta N T_rated))` while the motor drives and `w_sync
    /// / N (1 - s_rated eta t / (N T_rated))` while it generates.
    pub fn slip_line_speed(&self, torque_n_m: f64) -> f64 {
        let per = self.ratio * self.motor.rated_torque_n_m();
        let tm = if torque_n_m >= 0.0 {
            torque_n_m / (self.efficiency * per)
        } else {
            torque_n_m * self.efficiency / per
        };
        self.synchronous_crank_speed() * (1.0 - self.motor.rated_slip() * tm)
    }

    /// The time constant (s) of the crank's speed about its slip line,
    /// `J / |dT_d/dw|` with the steeper (generating) slope: the lag J adds
    /// and the scale the integration step must resolve.
    pub fn time_constant_s(&self) -> f64 {
        let slope = self.ratio * self.ratio * self.motor.rated_torque_n_m()
            / (self.motor.rated_slip() * self.motor.synchronous_rpm * RPM * self.efficiency);
        self.inertia_kg_m2 / slope
    }
}

/// The crank's motion sampled at even time steps.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Time per sample (s) from the first.
    pub time_s: Vec<f64>,
    /// API crank angle per sample (deg), unwrapped: it grows by 360 a turn.
    pub crank_angle_deg: Vec<f64>,
    /// Crank speed per sample (rad/s).
    pub crank_speed_rad_s: Vec<f64>,
    /// Net torque per sample (N m).
    pub net_torque_n_m: Vec<f64>,
    /// Times (s, on the samples' clock) at which the crank passed the
    /// switch's angle.
    pub switch_times_s: Vec<f64>,
    /// The integration step (s).
    pub step_s: f64,
}

/// How to run the drive: where the crank starts, how long it settles, how
/// it is sampled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Run {
    /// API crank angle (deg) at which the run starts, at the speed of the
    /// slip line at the turn's mean net torque.
    pub start_deg: f64,
    /// Time run before the first sample (s), for the periodic steady state.
    pub settle_s: f64,
    /// Samples, at least 2.
    pub samples: usize,
    /// Time between samples (s).
    pub sample_interval_s: f64,
    /// API crank angle (deg) at which the once-per-turn switch fires.
    pub switch_deg: f64,
}

/// Integration steps per sample interval: the step must resolve both the
/// turn (at least `MIN_STEPS_PER_TURN` a turn at the mean speed) and the
/// drive's time constant (at most half of it, well inside RK4's stability
/// limit of 2.78 time constants).
const MIN_STEPS_PER_TURN: f64 = 2000.0;

/// Integrates `J dw/dt = T_d(w) - T_net(theta)` by the classical RK4 method
/// with a fixed step (deterministic: the same inputs give the same
/// samples), `net_torque` giving T_net (N m) at the API crank angle (deg).
/// The step divides the sample interval, so samples fall on steps; switch
/// times are found by cubic Hermite interpolation of theta within a step
/// (theta and w at both ends).
pub fn run(drive: &Drive, net_torque: &dyn Fn(f64) -> f64, run: &Run) -> Result<Trajectory, DriveError> {
    drive.check()?;
    if run.samples < 2 || !(run.sample_interval_s > 0.0 && run.sample_interval_s.is_finite()) {
        return Err(invalid(
            "run",
            format!(
                "needs at least 2 samples and a positive interval, got {} and {} s",
                run.samples,
                Shown(run.sample_interval_s)
            ),
        ));
    }
    if !(run.settle_s >= 0.0 && run.settle_s.is_finite()) {
        return Err(invalid(
            "run.settle_s",
            format!("must be at least 0, got {}", Shown(run.settle_s)),
        ));
    }
    let stalled = |t: f64, theta: f64| DriveError::Stalled {
        time_s: t,
        crank_angle_deg: theta.to_degrees().rem_euclid(360.0),
    };
    // Start on the slip line at the turn's mean net torque, where the
    // periodic steady state's mean speed lies, so that settling only has
    // the within-turn swing to damp, however long J makes the time
    // constant.
    let mean_torque = (0..720)
        .map(|i| net_torque(run.start_deg + 0.5 * i as f64))
        .sum::<f64>()
        / 720.0;
    let w0 = drive.slip_line_speed(mean_torque);
    if !turning(w0) {
        return Err(stalled(0.0, run.start_deg.to_radians()));
    }
    let period = TAU / w0;
    let max_step = (period / MIN_STEPS_PER_TURN).min(0.5 * drive.time_constant_s());
    let per_sample = (run.sample_interval_s / max_step).ceil().max(1.0) as usize;
    let h = run.sample_interval_s / per_sample as f64;
    let j = drive.inertia_kg_m2;
    // theta in rad, unwrapped; the right-hand side of the state (theta, w).
    let accel = |theta: f64, w: f64| (drive.crank_torque_n_m(w) - net_torque(theta.to_degrees())) / j;
    let step = |theta: f64, w: f64| {
        let (k1t, k1w) = (w, accel(theta, w));
        let (k2t, k2w) = (w + 0.5 * h * k1w, accel(theta + 0.5 * h * k1t, w + 0.5 * h * k1w));
        let (k3t, k3w) = (w + 0.5 * h * k2w, accel(theta + 0.5 * h * k2t, w + 0.5 * h * k2w));
        let (k4t, k4w) = (w + h * k3w, accel(theta + h * k3t, w + h * k3w));
        (
            theta + h / 6.0 * (k1t + 2.0 * k2t + 2.0 * k3t + k4t),
            w + h / 6.0 * (k1w + 2.0 * k2w + 2.0 * k3w + k4w),
        )
    };
    let (mut theta, mut w) = (run.start_deg.to_radians(), w0);
    let settle_steps = (run.settle_s / h).round() as usize;
    for i in 0..settle_steps {
        (theta, w) = step(theta, w);
        if !turning(w) {
            return Err(stalled(i as f64 * h, theta));
        }
    }
    let switch = run.switch_deg.to_radians();
    let turns_past = |theta: f64| ((theta - switch) / TAU).floor();
    let mut out = Trajectory {
        time_s: Vec::with_capacity(run.samples),
        crank_angle_deg: Vec::with_capacity(run.samples),
        crank_speed_rad_s: Vec::with_capacity(run.samples),
        net_torque_n_m: Vec::with_capacity(run.samples),
        switch_times_s: Vec::new(),
        step_s: h,
    };
    let total = (run.samples - 1) * per_sample;
    for i in 0..=total {
        let t = i as f64 * h;
        if i % per_sample == 0 {
            out.time_s.push(t);
            out.crank_angle_deg.push(theta.to_degrees());
            out.crank_speed_rad_s.push(w);
            out.net_torque_n_m.push(net_torque(theta.to_degrees()));
        }
        if i == total {
            break;
        }
        let (next_theta, next_w) = step(theta, w);
        if !turning(next_w) {
            return Err(stalled(t + h, next_theta));
        }
        if turns_past(next_theta) > turns_past(theta) {
            let target = switch + TAU * turns_past(next_theta);
            out.switch_times_s
                .push(t + h * hermite_crossing(theta, w * h, next_theta, next_w * h, target));
        }
        (theta, w) = (next_theta, next_w);
    }
    Ok(out)
}

/// Whether the crank still turns forwards: a positive, finite speed (a NaN
/// from a diverging step counts as stalled).
fn turning(w: f64) -> bool {
    w.is_finite() && w > 0.0
}

/// The fraction u in [0, 1] of a step where the cubic Hermite curve with
/// end values `a`, `b` and end slopes (per step) `da`, `db` reaches
/// `target`, by bisection (the curve rises through the step: w > 0).
fn hermite_crossing(a: f64, da: f64, b: f64, db: f64, target: f64) -> f64 {
    let at = |u: f64| {
        let (u2, u3) = (u * u, u * u * u);
        (2.0 * u3 - 3.0 * u2 + 1.0) * a
            + (u3 - 2.0 * u2 + u) * da
            + (-2.0 * u3 + 3.0 * u2) * b
            + (u3 - u2) * db
    };
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if at(mid) < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The speed variation of a sampled speed: its relative amplitude
/// (largest - smallest) / (2 mean), the `a` of a speed `w0 (1 + a sin)`
/// as [`crate::synthetic::Synthetic::speed_variation`] counts it.
pub fn speed_variation(speed: &[f64]) -> f64 {
    let (lo, hi) = speed
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(*v), hi.max(*v))
        });
    let mean = speed.iter().sum::<f64>() / speed.len() as f64;
    0.5 * (hi - lo) / mean
}

#[cfg(test)]
mod tests {
    use super::*;

    fn drive() -> Drive {
        let motor = InductionMotor::nema_d(30_000.0, 0.06);
        Drive {
            motor,
            ratio: Drive::ratio_for(&motor, 6.0),
            inertia_kg_m2: 5.0e4,
            efficiency: 0.95,
        }
    }

    #[test]
    fn the_motor_gives_its_rated_torque_at_rated_speed_and_none_at_synchronous_speed() {
        let m = InductionMotor::nema_d(30_000.0, 0.06);
        assert!((m.torque_n_m(m.rated_rpm) - m.rated_torque_n_m()).abs() < 1e-9);
        assert_eq!(m.torque_n_m(m.synchronous_rpm), 0.0);
        assert!(m.torque_n_m(1210.0) < 0.0 && m.input_power_w(1210.0) < 0.0);
        assert!((m.input_power_w(m.rated_rpm) - 30_000.0 / 0.9).abs() < 1e-6);
    }

    #[test]
    fn the_speed_read_from_the_input_power_is_the_speed_that_draws_it() {
        let m = InductionMotor::nema_d(30_000.0, 0.06);
        for rpm in [1100.0, 1128.0, 1180.0, 1200.0, 1215.0] {
            let back = m.speed_from_power(m.input_power_w(rpm)).unwrap();
            assert!((back - rpm).abs() < 1e-9, "{rpm} -> {back}");
        }
        assert_eq!(m.speed_from_power(1e9), None);
    }

    #[test]
    fn a_constant_load_settles_on_the_slip_line() {
        let d = drive();
        let load = 20_000.0;
        let t = run(
            &d,
            &|_| load,
            &Run {
                start_deg: 0.0,
                settle_s: 20.0,
                samples: 10,
                sample_interval_s: 1.0,
                switch_deg: 0.0,
            },
        )
        .unwrap();
        // T_d(w) = T_net: w = w_sync / N (1 - s_rated T / (eta N T_rated)).
        let expected = d.synchronous_crank_speed()
            * (1.0 - d.motor.rated_slip() * load / (d.efficiency * d.ratio * d.motor.rated_torque_n_m()));
        assert!((d.slip_line_speed(load) - expected).abs() < 1e-12 * expected);
        for w in &t.crank_speed_rad_s {
            assert!((w - expected).abs() < 1e-9 * expected, "{w} vs {expected}");
        }
    }

    #[test]
    fn a_motor_too_small_for_the_load_stalls_as_a_typed_error() {
        let d = drive();
        let stall = 3.0 * d.efficiency * d.ratio * d.motor.rated_torque_n_m() / d.motor.rated_slip();
        let r = run(
            &d,
            &|_| stall,
            &Run {
                start_deg: 0.0,
                settle_s: 30.0,
                samples: 10,
                sample_interval_s: 1.0,
                switch_deg: 0.0,
            },
        );
        assert!(matches!(r, Err(DriveError::Stalled { .. })), "{r:?}");
    }

    #[test]
    fn out_of_range_settings_name_their_field() {
        let mut d = drive();
        d.ratio = 1.0;
        assert!(matches!(
            d.check(),
            Err(DriveError::Invalid {
                field: "drive.ratio",
                ..
            })
        ));
        let mut d = drive();
        d.motor.rated_rpm = 1300.0;
        assert!(matches!(
            d.check(),
            Err(DriveError::Invalid {
                field: "motor.rated_rpm",
                ..
            })
        ));
    }
}
