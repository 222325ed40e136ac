//! The load cell's and the motor's channels of a simulated record: what a
//! rod pump controller records beside the beam and crank angles, from the
//! rod-string model ([`super::rod_string`], Gibbs' damped wave equation)
//! and the net torque of API Spec 11E's convention.
//!
//! The model's assumptions, which the simulated channels inherit:
//!
//! - The crank turns at a constant `strokes_per_minute`: a record with
//!   speed variation gets the constant-speed load at each sample's crank
//!   angle, and times as if the speed were constant (from the crank's
//!   progress).
//! - A full pump, the fluid level and the well's pressures as given, steel
//!   rods in sections, viscous damping (see [`super::rod_string::Well`]).
//! - The motor's power is the net torque times the crank speed over the
//!   efficiency while it drives the unit, times the efficiency while it
//!   generates; the articulating and rotary inertia are not in it.

use crate::shown::Shown;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use std::f64::consts::TAU;

use crate::identify::InputError;
use crate::model::{CrankAngleReference, LeverClass, PumpingUnit, Rotation};
use crate::synthetic::SyntheticCycle;

use super::counterbalance::{check_efficiency, motor_power_w};
use super::net::{torque_at, Counterbalance, TorqueUnit};
use super::rod_string::{simulate, RodString, Simulation, Well};

/// The largest power-meter noise accepted, as a fraction of the largest
/// |power| of the turn.
pub const MAX_POWER_NOISE_FRACTION: f64 = 0.5;

/// What produces the load and the motor's power of a simulated record.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadModel {
    /// The rod string.
    pub rods: RodString,
    /// The well.
    pub well: Well,
    /// Crank speed (strokes per minute, above 0 and at most 30).
    pub strokes_per_minute: f64,
    /// The structural unbalance SU (N).
    pub structural_unbalance_n: f64,
    /// The cranks' counterbalance.
    pub counterbalance: Counterbalance,
    /// The efficiency of motor and drive, in (0, 1].
    pub motor_efficiency: f64,
    /// Standard deviation of the load cell's Gaussian noise (N).
    pub load_noise_n: f64,
    /// Standard deviation of the power meter's Gaussian noise, as a
    /// fraction of the largest |power| of the turn.
    pub power_noise_fraction: f64,
}

impl LoadModel {
    /// The example string in the example well ([`RodString::example`],
    /// [`Well::EXAMPLE`]) at 6 strokes per minute with the counterbalance
    /// `m_n_m`, `tau_deg`, no SU, a motor and drive of 0.9, and a field
    /// record's noise: 200 N on the load cell, 2 % on the power meter (of
    /// the largest |power| of the turn).
    pub fn example(m_n_m: f64, tau_deg: f64) -> Result<Self, InputError> {
        Ok(LoadModel {
            rods: RodString::example(),
            well: Well::EXAMPLE,
            strokes_per_minute: 6.0,
            structural_unbalance_n: 0.0,
            counterbalance: Counterbalance::new(m_n_m, tau_deg)?,
            motor_efficiency: 0.9,
            load_noise_n: 200.0,
            power_noise_fraction: 0.02,
        })
    }
}

/// The polished-rod load over one turn against API 11E's crank angle, from
/// the rod-string model at the load model's constant crank speed: 720
/// samples of the settled stroke, interpolated linearly (and across 360
/// deg) between them. It is what [`load_channels`] and the drive's
/// simulation ([`crate::drive`]) read the load from.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadCurve {
    /// (API crank angle in [0, 360) deg, load N), sorted by angle.
    curve: Vec<(f64, f64)>,
    /// What it was simulated from.
    source: CurveSource,
}

/// What a [`LoadCurve`] depends on: the unit's geometry and the way it
/// turns, the rod string, the well and the crank's speed (not the
/// counterbalance, the structural unbalance, the efficiency or the noise).
#[derive(Debug, Clone, PartialEq)]
struct CurveSource {
    unit: PumpingUnit,
    class: LeverClass,
    rotation: Rotation,
    rods: RodString,
    well: Well,
    strokes_per_minute: f64,
}

impl CurveSource {
    fn of(unit: &TorqueUnit, model: &LoadModel) -> Self {
        CurveSource {
            unit: *unit.unit(),
            class: unit.class(),
            rotation: unit.rotation(),
            rods: model.rods.clone(),
            well: model.well,
            strokes_per_minute: model.strokes_per_minute,
        }
    }
}

impl LoadCurve {
    /// Simulates `model`'s rod string in its well on `unit` (Gibbs' damped
    /// wave equation, [`simulate`]) and keeps the settled stroke.
    pub fn new(unit: &TorqueUnit, model: &LoadModel) -> Result<Self, InputError> {
        let sim = Simulation {
            strokes_per_minute: model.strokes_per_minute,
            samples_per_stroke: 720,
            ..Simulation::DEFAULT
        };
        let card = simulate(unit, &model.rods, &model.well, &sim)?;
        let mut curve: Vec<(f64, f64)> = card
            .crank_angle_deg
            .iter()
            .zip(&card.polished_rod_load_n)
            .map(|(a, w)| (a.rem_euclid(360.0), *w))
            .collect();
        curve.sort_by(|a, b| a.0.total_cmp(&b.0));
        Ok(LoadCurve {
            curve,
            source: CurveSource::of(unit, model),
        })
    }

    /// Whether this is the curve [`LoadCurve::new`] makes of `unit` and
    /// `model`.
    pub fn is_of(&self, unit: &TorqueUnit, model: &LoadModel) -> bool {
        self.source == CurveSource::of(unit, model)
    }

    /// The polished-rod load (N) at the API crank angle (deg, any turn).
    pub fn load_n(&self, crank_angle_deg: f64) -> f64 {
        let curve = &self.curve;
        let a = crank_angle_deg.rem_euclid(360.0);
        let k = curve.partition_point(|p| p.0 <= a);
        let (lo, hi) = match k {
            0 => (curve[curve.len() - 1], (curve[0].0 + 360.0, curve[0].1)),
            k if k == curve.len() => (curve[k - 1], (curve[0].0 + 360.0, curve[0].1)),
            k => (curve[k - 1], curve[k]),
        };
        let a = if a < lo.0 { a + 360.0 } else { a };
        let t = if hi.0 > lo.0 {
            (a - lo.0) / (hi.0 - lo.0)
        } else {
            0.0
        };
        lo.1 + t * (hi.1 - lo.1)
    }
}

/// The channels of a simulated record.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadChannels {
    /// The polished-rod load per sample (N), with noise.
    pub polished_rod_load_n: Vec<f64>,
    /// Time per sample (s), from the first.
    pub time_s: Vec<f64>,
    /// The motor's input power per sample (W), negative while it
    /// generates, with noise.
    pub motor_power_w: Vec<f64>,
}

/// The rule a load curve given for a record breaks when it is another
/// unit's, rod string's, well's or speed's (`load_curve`).
pub const LOAD_CURVE_RULE: &str =
    "must be the load curve of the record's unit, rod string, well and strokes per minute";

/// The load, times and motor power of `cycle`'s samples under `model`,
/// with noise drawn from `seed`.
pub fn load_channels(
    cycle: &SyntheticCycle,
    model: &LoadModel,
    seed: u64,
) -> Result<LoadChannels, InputError> {
    let unit = checked_unit(cycle, model)?;
    let curve = LoadCurve::new(&unit, model)?;
    channels_on(cycle, model, &unit, &curve, seed)
}

/// [`load_channels`] on the load curve that [`LoadCurve::new`] made
/// beforehand of `cycle`'s unit and `model`: the rod string's simulation
/// is most of the cost, and records of one unit in one well share it. A
/// curve of another unit, rod string, well or speed is refused.
pub fn load_channels_on(
    cycle: &SyntheticCycle,
    model: &LoadModel,
    curve: &LoadCurve,
    seed: u64,
) -> Result<LoadChannels, InputError> {
    let unit = checked_unit(cycle, model)?;
    if !curve.is_of(&unit, model) {
        return Err(InputError::new("load_curve", LOAD_CURVE_RULE));
    }
    channels_on(cycle, model, &unit, curve, seed)
}

/// The model's noise and efficiency checked, and `cycle`'s unit as the
/// torque analysis sees it.
fn checked_unit(cycle: &SyntheticCycle, model: &LoadModel) -> Result<TorqueUnit, InputError> {
    if !(model.load_noise_n.is_finite() && model.load_noise_n >= 0.0) {
        return Err(InputError::new(
            "load.noise_n",
            format!(
                "must be a finite number of at least 0 N, got {}",
                Shown(model.load_noise_n)
            ),
        ));
    }
    if !(model.power_noise_fraction.is_finite()
        && (0.0..=MAX_POWER_NOISE_FRACTION).contains(&model.power_noise_fraction))
    {
        return Err(InputError::new(
            "load.power_noise_fraction",
            format!(
                "must be between 0 and {MAX_POWER_NOISE_FRACTION}, got {}",
                Shown(model.power_noise_fraction)
            ),
        ));
    }
    check_efficiency("load.motor_efficiency", model.motor_efficiency)?;
    let rotation = cycle.class.named_rotation(cycle.frame.rotation);
    TorqueUnit::new(cycle.unit, cycle.class, rotation, model.structural_unbalance_n)
}

/// The channels of `cycle` on `unit` and its load curve `curve`.
fn channels_on(
    cycle: &SyntheticCycle,
    model: &LoadModel,
    unit: &TorqueUnit,
    curve: &LoadCurve,
    seed: u64,
) -> Result<LoadChannels, InputError> {
    let load_at = |angle: f64| curve.load_n(angle);
    let api = unit.motion().crank_frame(CrankAngleReference::TwelveOClock);
    let omega = model.strokes_per_minute * TAU / 60.0;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let load_noise =
        Normal::new(0.0, model.load_noise_n).map_err(|e| InputError::new("load.noise_n", e.to_string()))?;
    let (mut load, mut time, mut clean_power) = (Vec::new(), Vec::new(), Vec::new());
    let mut progress = 0.0_f64;
    let mut previous: Option<f64> = None;
    for phi_deg in &cycle.true_crank_angle_deg {
        let angle = api.to_reading(phi_deg.to_radians());
        if let Some(p) = previous {
            progress += (angle - p).rem_euclid(360.0);
        }
        previous = Some(angle);
        let w = load_at(angle);
        let net = torque_at(unit, &model.counterbalance, angle, w, None).net_torque_n_m;
        clean_power.push(motor_power_w(net, omega, model.motor_efficiency));
        time.push(progress.to_radians() / omega);
        load.push(w + load_noise.sample(&mut rng));
    }
    let largest = clean_power.iter().fold(0.0_f64, |m, p| m.max(p.abs()));
    let power_noise = Normal::new(0.0, model.power_noise_fraction * largest)
        .map_err(|e| InputError::new("load.power_noise_fraction", e.to_string()))?;
    let motor_power_w = clean_power
        .iter()
        .map(|p| p + power_noise.sample(&mut rng))
        .collect();
    Ok(LoadChannels {
        polished_rod_load_n: load,
        time_s: time,
        motor_power_w,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{LeverClass, PumpingUnit};
    use crate::synthetic::Synthetic;
    use crate::torque::analysis::{analyse, CounterbalanceSource, TorqueInput};
    use crate::torque::counterbalance::MotorPower;
    use crate::torque::Card;

    fn model(moment_n_m: f64) -> LoadModel {
        LoadModel {
            rods: RodString::example(),
            well: Well::EXAMPLE,
            strokes_per_minute: 7.0,
            structural_unbalance_n: 0.0,
            counterbalance: Counterbalance::new(moment_n_m, 0.0).unwrap(),
            motor_efficiency: 0.9,
            load_noise_n: 0.0,
            power_noise_fraction: 0.0,
        }
    }

    #[test]
    fn the_motor_power_of_a_simulated_record_gives_back_its_counterbalance_and_the_loads_do_their_work() {
        let cycle = Synthetic::of(PumpingUnit::TABLE1).generate().unwrap();
        let m = model(60_000.0);
        let channels = load_channels(&cycle, &m, 7).unwrap();
        assert_eq!(channels.polished_rod_load_n.len(), cycle.crank_angle_deg.len());
        let rotation = LeverClass::I.named_rotation(cycle.frame.rotation);
        let unit = TorqueUnit::new(cycle.unit, LeverClass::I, rotation, 0.0).unwrap();
        let api = unit.motion().crank_frame(CrankAngleReference::TwelveOClock);
        let angles: Vec<f64> = cycle
            .true_crank_angle_deg
            .iter()
            .map(|phi| api.to_reading(phi.to_radians()))
            .collect();
        let card = Card::new(
            channels.polished_rod_load_n.clone(),
            angles,
            Some(channels.time_s.clone()),
        )
        .unwrap();
        let input = TorqueInput {
            gearbox_rating_n_m: Some(60_000.0),
            load_noise_n: Some(1.0),
            ..TorqueInput::new(
                unit,
                card,
                CounterbalanceSource::MotorPower {
                    power: MotorPower::new(channels.motor_power_w.clone(), 0.9).unwrap(),
                    fit_unbalance: false,
                    efficiency_declared: true,
                },
            )
        };
        let a = analyse(&input).unwrap();
        let moment = a.counterbalance.used.max_moment_n_m();
        assert!((moment - 60_000.0).abs() < 0.005 * 60_000.0, "{moment}");
        let w = a.work;
        assert!(
            (w.net_torque_work_per_stroke_j - w.polished_rod_work_per_stroke_j).abs()
                < 0.005 * w.polished_rod_work_per_stroke_j,
            "{w:?}"
        );
        assert!((w.strokes_per_minute.unwrap() - 7.0).abs() < 0.05, "{w:?}");
    }

    #[test]
    fn the_same_seed_gives_the_same_noisy_channels_and_another_seed_others() {
        let cycle = Synthetic::of(PumpingUnit::TABLE1).generate().unwrap();
        let mut m = model(50_000.0);
        m.load_noise_n = 200.0;
        m.power_noise_fraction = 0.02;
        let a = load_channels(&cycle, &m, 1).unwrap();
        assert_eq!(a, load_channels(&cycle, &m, 1).unwrap());
        assert_ne!(
            a.polished_rod_load_n,
            load_channels(&cycle, &m, 2).unwrap().polished_rod_load_n
        );
        m.motor_efficiency = 1.5;
        assert_eq!(
            load_channels(&cycle, &m, 1).unwrap_err().field,
            "load.motor_efficiency"
        );
    }

    #[test]
    fn channels_on_a_shared_load_curve_are_those_made_from_scratch_and_another_curve_is_refused() {
        let cycle = Synthetic::of(PumpingUnit::TABLE1).generate().unwrap();
        let m = model(50_000.0);
        let rotation = LeverClass::I.named_rotation(cycle.frame.rotation);
        let unit = TorqueUnit::new(cycle.unit, LeverClass::I, rotation, 0.0).unwrap();
        let curve = LoadCurve::new(&unit, &m).unwrap();
        // The counterbalance is not the curve's: one curve serves both.
        let heavier = model(70_000.0);
        for model in [&m, &heavier] {
            assert_eq!(
                load_channels_on(&cycle, model, &curve, 3).unwrap(),
                load_channels(&cycle, model, 3).unwrap()
            );
        }
        let mut faster = m.clone();
        faster.strokes_per_minute += 1.0;
        assert_eq!(
            load_channels_on(&cycle, &faster, &curve, 3).unwrap_err().field,
            "load_curve"
        );
        let other = TorqueUnit::new(cycle.unit, LeverClass::I, rotation.opposite(), 0.0).unwrap();
        assert!(!LoadCurve::new(&other, &m).unwrap().is_of(&unit, &m));
    }
}
