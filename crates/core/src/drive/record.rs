//! A simulated record of a unit whose crank is turned by an induction motor
//! ([`super::run`]): the beam angle, the polished-rod load and displacement
//! as [`crate::synthetic`] and [`crate::torque::channels`] make them, and
//! the drive's own sensors: a crank encoder, the motor's speed (rpm) and
//! input power (W), a once-per-turn switch and the time stamps.
//!
//! The load is the rod-string model's (Gibbs' damped wave equation) at the
//! load model's constant crank speed, read at each sample's crank angle
//! ([`LoadCurve`]): the rods' dynamics do not see the crank's speed
//! variation within the turn, only the crank does. The net torque is API
//! Spec 11E's `TF (W - SU) - M sin(theta + tau)` ([`torque_at`]).

use crate::shown::Shown;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use std::f64::consts::TAU;

use crate::identify::stroke::paper_branch;
use crate::identify::InputError;
use crate::model::angles::{wrap_360, wrap_tau};
use crate::model::{CrankAngleReference, Kinematics};
use crate::synthetic::{Synthetic, SyntheticCycle};
use crate::torque::channels::LOAD_CURVE_RULE;
use crate::torque::counterbalance::ideal_counterbalance;
use crate::torque::net::{torque_at, Counterbalance, TorqueUnit};
use crate::torque::{LoadCurve, LoadModel};

use super::{run, speed_variation, Drive, DriveError, InductionMotor, Run};

/// The largest relative noise of the motor-speed channel.
pub const MAX_SPEED_NOISE_FRACTION: f64 = 0.1;

/// How to generate a record with the drive's sensors.
#[derive(Debug, Clone, PartialEq)]
pub struct DriveRecord {
    /// The unit, its class, the tilt sensor's convention, the crank
    /// encoder's frame, the samples, the turns (at the load model's
    /// nominal speed: the record lasts `turns * 60 / strokes_per_minute`
    /// s), the noise of beam angle, encoder and displacement, and the
    /// seed. Its speed variation, crank-from-time flag, imperfections and
    /// spikes are not used: the speed comes from the drive.
    pub synthetic: Synthetic,
    /// The rod string, the well, the nominal speed, SU, the counterbalance
    /// and the load cell's and power meter's noise (the power meter's as a
    /// fraction of the record's largest |power|). Its `motor_efficiency`
    /// is not used: the motor's own is.
    pub load: LoadModel,
    /// The motor, N, J and eta.
    pub drive: Drive,
    /// Standard deviation of the motor-speed channel's Gaussian noise, as a
    /// fraction of each reading (0.002 is a 0.2 % tachometer).
    pub motor_speed_noise_fraction: f64,
    /// Standard deviation of the switch's timing jitter (s).
    pub switch_jitter_s: f64,
    /// API crank angle (deg) at which the once-per-turn switch fires.
    pub switch_deg: f64,
    /// Turns run before the record starts, for the periodic steady state.
    pub settle_turns: f64,
}

/// A generated record and the truth behind it.
#[derive(Debug, Clone)]
pub struct DriveCycle {
    /// Beam angle, crank encoder reading, displacement (with noise), the
    /// true strokes and the paper's true crank angle per sample.
    pub cycle: SyntheticCycle,
    /// Time per sample (s), evenly spaced, from 0.
    pub time_s: Vec<f64>,
    /// The motor's speed per sample (rpm), with noise.
    pub motor_speed_rpm: Vec<f64>,
    /// The motor's input power per sample (W), negative while it
    /// generates, with noise.
    pub motor_power_w: Vec<f64>,
    /// The polished-rod load per sample (N), with noise.
    pub polished_rod_load_n: Vec<f64>,
    /// Times at which the switch fired (s), with jitter.
    pub switch_times_s: Vec<f64>,
    /// The true API crank angle per sample (deg), unwrapped.
    pub api_crank_angle_deg: Vec<f64>,
    /// The true crank speed per sample (rad/s).
    pub crank_speed_rad_s: Vec<f64>,
    /// The true net torque per sample (N m).
    pub net_torque_n_m: Vec<f64>,
    /// The true crank speed's variation over the record: its relative
    /// amplitude, (largest - smallest) / (2 mean).
    pub speed_variation: f64,
    /// The drive that turned it.
    pub drive: Drive,
    /// The unit as the torque analysis sees it.
    pub torque_unit: TorqueUnit,
    /// The integration step (s).
    pub step_s: f64,
}

impl DriveRecord {
    /// Simulates the rod string and the drive on the unit and samples the
    /// record.
    pub fn generate(&self) -> Result<DriveCycle, DriveError> {
        let (kinematics, unit) = self.checked()?;
        let curve = LoadCurve::new(&unit, &self.load)?;
        self.sample(kinematics, unit, &curve)
    }

    /// [`DriveRecord::generate`] on the load curve that
    /// [`LoadCurve::new`] made beforehand of this record's unit and load
    /// model, as a caller that sized the record's counterbalance or motor
    /// on it has ([`balanced_counterbalance`], [`mean_net_torque_n_m`]):
    /// the rod string's simulation is most of a record's cost. A curve of
    /// another unit, rod string, well or speed is refused.
    pub fn generate_on(&self, curve: &LoadCurve) -> Result<DriveCycle, DriveError> {
        let (kinematics, unit) = self.checked()?;
        if !curve.is_of(&unit, &self.load) {
            return Err(DriveError::Invalid {
                field: "load_curve",
                rule: LOAD_CURVE_RULE.into(),
            });
        }
        self.sample(kinematics, unit, curve)
    }

    /// The record's settings checked: the unit's kinematics and the unit as
    /// the torque analysis sees it.
    fn checked(&self) -> Result<(Kinematics, TorqueUnit), DriveError> {
        let s = &self.synthetic;
        let kinematics = s.check()?;
        if !(0.0..=MAX_SPEED_NOISE_FRACTION).contains(&self.motor_speed_noise_fraction) {
            return Err(DriveError::Invalid {
                field: "motor_speed_noise_fraction",
                rule: format!(
                    "must be between 0 and {MAX_SPEED_NOISE_FRACTION}, got {}",
                    Shown(self.motor_speed_noise_fraction)
                ),
            });
        }
        if !(self.switch_jitter_s.is_finite() && self.switch_jitter_s >= 0.0) {
            return Err(DriveError::Invalid {
                field: "switch_jitter_s",
                rule: format!("must be at least 0 s, got {}", Shown(self.switch_jitter_s)),
            });
        }
        if !(self.settle_turns.is_finite() && (0.0..=50.0).contains(&self.settle_turns)) {
            return Err(DriveError::Invalid {
                field: "settle_turns",
                rule: format!("must be between 0 and 50, got {}", Shown(self.settle_turns)),
            });
        }
        let rotation = s.class.named_rotation(s.frame.rotation);
        let unit = TorqueUnit::new(s.unit, s.class, rotation, self.load.structural_unbalance_n)?;
        Ok((kinematics, unit))
    }

    /// The drive run on `curve`'s load and the record sampled, with noise.
    fn sample(
        &self,
        kinematics: Kinematics,
        unit: TorqueUnit,
        curve: &LoadCurve,
    ) -> Result<DriveCycle, DriveError> {
        let s = &self.synthetic;
        let cb = self.load.counterbalance;
        let net = |deg: f64| {
            let a = deg.rem_euclid(360.0);
            torque_at(&unit, &cb, a, curve.load_n(a), None).net_torque_n_m
        };
        let api = unit.motion().crank_frame(CrankAngleReference::TwelveOClock);
        let period = 60.0 / self.load.strokes_per_minute;
        let trajectory = run(
            &self.drive,
            &net,
            &Run {
                start_deg: api.to_reading(s.start_phase_deg.to_radians()),
                settle_s: self.settle_turns * period,
                samples: s.samples,
                sample_interval_s: s.turns * period / s.samples as f64,
                switch_deg: self.switch_deg,
            },
        )?;

        let mut rng = ChaCha8Rng::seed_from_u64(s.seed);
        let normal = |field: &'static str, sd: f64| {
            Normal::new(0.0, sd).map_err(|_| InputError::new(field, "must be a finite number of at least 0"))
        };
        let (nt, np, ns) = (
            normal("noise.beam_angle_deg", s.noise.beam_angle_deg)?,
            normal("noise.crank_angle_deg", s.noise.crank_angle_deg)?,
            normal("noise.displacement_m", s.noise.displacement_m)?,
        );
        let nw = normal("load.load_noise_n", self.load.load_noise_n)?;
        let unit_normal = normal("motor_speed_noise_fraction", 1.0)?;
        let tilt = s.tilt.beam_sign(s.class);
        let motion = s.motion(kinematics);
        let n = s.samples;
        let mut cycle = SyntheticCycle {
            beam_angle_deg: Vec::with_capacity(n),
            crank_angle_deg: Vec::with_capacity(n),
            displacement_m: Vec::with_capacity(n),
            stroke: Vec::with_capacity(n),
            true_crank_angle_deg: Vec::with_capacity(n),
            unit: s.unit,
            class: s.class,
            tilt: s.tilt,
            frame: s.frame,
        };
        let (mut speed, mut clean_power, mut load) = (Vec::new(), Vec::new(), Vec::new());
        for (deg, w) in trajectory
            .crank_angle_deg
            .iter()
            .zip(&trajectory.crank_speed_rad_s)
        {
            let phi = wrap_tau(api.to_paper(deg.rem_euclid(360.0)));
            let theta = kinematics.beam_angle(phi);
            cycle.true_crank_angle_deg.push(phi.to_degrees());
            cycle
                .stroke
                .push(paper_branch(kinematics.stroke_at(phi), s.class, s.frame.rotation));
            cycle
                .beam_angle_deg
                .push(tilt * theta.to_degrees() + nt.sample(&mut rng));
            cycle
                .crank_angle_deg
                .push(wrap_360(s.frame.to_reading(phi) + np.sample(&mut rng)));
            cycle
                .displacement_m
                .push(motion.displacement(theta) + ns.sample(&mut rng));
            let rpm = self.drive.motor_rpm(*w);
            speed.push(rpm * (1.0 + self.motor_speed_noise_fraction * unit_normal.sample(&mut rng)));
            clean_power.push(self.drive.motor.input_power_w(rpm));
            load.push(curve.load_n(deg.rem_euclid(360.0)) + nw.sample(&mut rng));
        }
        let largest = clean_power.iter().fold(0.0_f64, |m, p| m.max(p.abs()));
        let np = normal(
            "load.power_noise_fraction",
            self.load.power_noise_fraction * largest,
        )?;
        let motor_power_w = clean_power.iter().map(|p| p + np.sample(&mut rng)).collect();
        let nj = normal("switch_jitter_s", self.switch_jitter_s)?;
        let switch_times_s = trajectory
            .switch_times_s
            .iter()
            .map(|t| t + nj.sample(&mut rng))
            .collect();
        Ok(DriveCycle {
            cycle,
            time_s: trajectory.time_s,
            motor_speed_rpm: speed,
            motor_power_w,
            polished_rod_load_n: load,
            switch_times_s,
            speed_variation: speed_variation(&trajectory.crank_speed_rad_s),
            api_crank_angle_deg: trajectory.crank_angle_deg,
            crank_speed_rad_s: trajectory.crank_speed_rad_s,
            net_torque_n_m: trajectory.net_torque_n_m,
            drive: self.drive,
            torque_unit: unit,
            step_s: trajectory.step_s,
        })
    }
}

/// The counterbalance moment M (N m) that minimises the peak |net torque|
/// of `curve` on `unit` with the offset `offset_deg` (the ideal
/// counterbalance of [`ideal_counterbalance`], on the load curve every
/// 0.5 deg): a well-balanced unit, as operators set them.
pub fn balanced_counterbalance(
    unit: &TorqueUnit,
    curve: &LoadCurve,
    offset_deg: f64,
) -> Result<Counterbalance, InputError> {
    let cb = Counterbalance::new(0.0, offset_deg)?;
    let samples: Vec<_> = (0..720)
        .map(|i| {
            let a = 0.5 * i as f64;
            torque_at(unit, &cb, a, curve.load_n(a), None)
        })
        .collect();
    Counterbalance::new(ideal_counterbalance(&samples, &cb).max_moment_n_m, offset_deg)
}

/// The mean net torque over a turn (N m): the polished rod's work per
/// stroke over 2 pi (torque.md's average-torque identity), by the
/// midpoint rule every 0.5 deg.
pub fn mean_net_torque_n_m(unit: &TorqueUnit, curve: &LoadCurve, counterbalance: &Counterbalance) -> f64 {
    (0..720)
        .map(|i| {
            let a = 0.5 * i as f64 + 0.25;
            torque_at(unit, counterbalance, a, curve.load_n(a), None).net_torque_n_m
        })
        .sum::<f64>()
        / 720.0
}

/// A drive sized for a load: a NEMA D motor of `rated_slip` whose rated
/// power is the mean shaft power over `load_fraction` (motors run below
/// their rating on average: the cyclic load heats them more than its
/// mean), N for `strokes_per_minute` ([`Drive::ratio_for`]), J and eta as
/// given.
pub fn sized_drive(
    mean_net_torque_n_m: f64,
    strokes_per_minute: f64,
    load_fraction: f64,
    rated_slip: f64,
    inertia_kg_m2: f64,
    efficiency: f64,
) -> Drive {
    let shaft = mean_net_torque_n_m.max(0.0) * strokes_per_minute * TAU / 60.0 / efficiency;
    let motor = InductionMotor::nema_d(shaft / load_fraction, rated_slip);
    Drive {
        motor,
        ratio: Drive::ratio_for(&motor, strokes_per_minute),
        inertia_kg_m2,
        efficiency,
    }
}
