//! Synthetic records built on the forward model, for tests, the paper
//! reproduction, the benchmarks and the service's simulate endpoint: a unit
//! (the paper's Table 1 unit is the preset), a sensor frame, a number of
//! turns, speed variation within the turn, Gaussian noise and beam-angle
//! spikes, all from one seed.

use crate::identify::input::{InputError, Measurements, MAX_SAMPLES, MIN_SAMPLES};
use crate::identify::stroke::paper_branch;
use crate::model::angles::{wrap_360, wrap_tau};
use crate::model::{
    CrankFrame, Kinematics, LeverClass, Linkage, PumpingUnit, Stroke, TiltConvention, UnitMotion,
};
use crate::shown::Shown;
use rand::seq::index::sample;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use std::f64::consts::TAU;

/// Sample count of the paper's experiment (section 3.1).
pub const PAPER_SAMPLES: usize = 511;
/// Fewest turns a record may cover.
pub const MIN_TURNS: f64 = 0.9;
/// Most turns a record may cover.
pub const MAX_TURNS: f64 = 32.0;
/// Largest relative speed variation within a turn.
pub const MAX_SPEED_VARIATION: f64 = 0.9;
/// Largest noise standard deviations: beam angle (deg), crank angle (deg),
/// displacement (m).
pub const MAX_NOISE: (f64, f64, f64) = (5.0, 20.0, 1.0);
/// Largest spike on the beam angle (deg).
pub const MAX_SPIKE_DEG: f64 = 45.0;

/// Standard deviations of the Gaussian noise added to each signal.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Noise {
    /// On the beam angle (deg), at most 5.
    pub beam_angle_deg: f64,
    /// On the crank angle (deg), at most 20.
    pub crank_angle_deg: f64,
    /// On the displacement (m), at most 1.
    pub displacement_m: f64,
}

impl Noise {
    /// Realistic field sensors: beam angle 0.05 deg, crank angle 0.2 deg,
    /// displacement 5 mm.
    pub const REALISTIC: Noise = Noise {
        beam_angle_deg: 0.05,
        crank_angle_deg: 0.2,
        displacement_m: 0.005,
    };
}

/// Spikes added to the beam angle at random samples: sensor glitches.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Spikes {
    /// How many samples get one (at most a tenth of the samples).
    pub count: usize,
    /// Smallest and largest size (deg); each spike has a random sign.
    pub size_deg: (f64, f64),
}

/// What real sensors and records add beyond noise and spikes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Imperfections {
    /// Relative amplitude of a second harmonic of the crank speed,
    /// `omega(t) = omega0 (1 + a sin(2 pi t / T) + a2 sin(4 pi t / T + 1))`;
    /// `a + a2` at most [`MAX_SPEED_VARIATION`].
    pub second_harmonic: f64,
    /// Quantisation steps of the beam-angle and crank-angle channels
    /// (deg), 0 for none: a reading is rounded to a whole step.
    pub quantum_deg: (f64, f64),
    /// Samples lost: (start, as a fraction of the record; length, in
    /// turns).
    pub dropout: Option<(f64, f64)>,
}

/// Largest quantisation step (deg).
pub const MAX_QUANTUM_DEG: f64 = 5.0;

/// How to generate one record.
#[derive(Debug, Clone, PartialEq)]
pub struct Synthetic {
    /// The unit.
    pub unit: PumpingUnit,
    /// Samples n, evenly spaced in time.
    pub samples: usize,
    /// The unit's lever class: which side of the pivot its horsehead is on.
    pub class: LeverClass,
    /// How the tilt sensor counts: the beam angle written is
    /// `theta * tilt.beam_sign(class)`.
    pub tilt: TiltConvention,
    /// The sensor's frame in the paper's terms: its reading at the paper's
    /// phi = 0 and the paper's direction ([`UnitMotion::sensor_frame`]
    /// gives it from the reading at the horsehead's bottom).
    pub frame: CrankFrame,
    /// The paper's crank angle at the first sample (deg); 0 starts at BDC.
    pub start_phase_deg: f64,
    /// Relative amplitude a of the crank speed variation within each turn,
    /// `omega(t) = omega0 (1 + a sin(2 pi t / T))`, in [0, 0.9]. Real units
    /// slow down under load, which makes samples uneven in crank angle.
    pub speed_variation: f64,
    /// Turns of the crank the record covers, in [0.9, 32].
    pub turns: f64,
    /// Report the crank angle as if interpolated from time at constant
    /// speed (what a once-per-turn switch gives), not as measured.
    pub crank_angle_from_time: bool,
    /// Sensor noise.
    pub noise: Noise,
    /// A second speed harmonic, quantisation and lost samples.
    pub imperfections: Imperfections,
    /// Beam-angle spikes.
    pub spikes: Spikes,
    /// Seed for the noise and the spikes.
    pub seed: u64,
}

impl Synthetic {
    /// The Table 1 unit, n = 511, the paper's frame (zero at BDC,
    /// counterclockwise), starting at BDC, uniform speed, one turn, no
    /// noise, no spikes, seed 0.
    pub fn table1() -> Self {
        Synthetic {
            unit: PumpingUnit::TABLE1,
            class: LeverClass::I,
            tilt: TiltConvention::PitmanEndUp,
            samples: PAPER_SAMPLES,
            frame: CrankFrame::PAPER,
            start_phase_deg: 0.0,
            speed_variation: 0.0,
            turns: 1.0,
            crank_angle_from_time: false,
            noise: Noise::default(),
            imperfections: Imperfections::default(),
            spikes: Spikes::default(),
            seed: 0,
        }
    }

    /// The same record settings for another unit.
    pub fn of(unit: PumpingUnit) -> Self {
        Synthetic {
            unit,
            ..Synthetic::table1()
        }
    }

    pub(crate) fn check(&self) -> Result<Kinematics, InputError> {
        let unit = PumpingUnit::new(self.unit.linkage, self.unit.front_arm).map_err(|e| match e.field() {
            Some(f) => InputError::new(unit_field(f), e.to_string()),
            None => InputError::new("ssp", e.to_string()),
        })?;
        let k = Kinematics::new(unit.linkage).map_err(|e| InputError::new("ssp", e.to_string()))?;
        if !(MIN_SAMPLES..=MAX_SAMPLES).contains(&self.samples) {
            return Err(InputError::new(
                "samples",
                format!(
                    "must be between {MIN_SAMPLES} and {MAX_SAMPLES}, got {}",
                    self.samples
                ),
            ));
        }
        if !(0.0..=360.0).contains(&self.start_phase_deg) {
            return Err(InputError::new(
                "start_phase_deg",
                format!(
                    "must be between 0 and 360 deg, got {}",
                    Shown(self.start_phase_deg)
                ),
            ));
        }
        if !(0.0..=MAX_SPEED_VARIATION).contains(&self.speed_variation) {
            return Err(InputError::new(
                "speed_variation",
                format!(
                    "must be between 0 and {MAX_SPEED_VARIATION}, got {}",
                    Shown(self.speed_variation)
                ),
            ));
        }
        let im = &self.imperfections;
        if !(im.second_harmonic >= 0.0 && self.speed_variation + im.second_harmonic <= MAX_SPEED_VARIATION) {
            return Err(InputError::new(
                "second_harmonic",
                format!(
                    "must be at least 0, with speed_variation at most {MAX_SPEED_VARIATION} together, got {}",
                    Shown(im.second_harmonic)
                ),
            ));
        }
        for (field, q) in [
            ("quantum_deg.beam", im.quantum_deg.0),
            ("quantum_deg.crank", im.quantum_deg.1),
        ] {
            if !(0.0..=MAX_QUANTUM_DEG).contains(&q) {
                return Err(InputError::new(
                    field,
                    format!("must be between 0 and {MAX_QUANTUM_DEG} deg, got {}", Shown(q)),
                ));
            }
        }
        if let Some((at, length)) = im.dropout {
            if !((0.0..=1.0).contains(&at) && length >= 0.0 && length <= self.turns) {
                return Err(InputError::new(
                    "dropout",
                    format!("must start within the record and last at most its turns, got ({at}, {length})"),
                ));
            }
        }
        if !(MIN_TURNS..=MAX_TURNS).contains(&self.turns) {
            return Err(InputError::new(
                "turns",
                format!("must be between {MIN_TURNS} and {MAX_TURNS}, got {}", self.turns),
            ));
        }
        let (mt, mp, ms) = MAX_NOISE;
        for (field, value, max) in [
            ("noise.beam_angle_deg", self.noise.beam_angle_deg, mt),
            ("noise.crank_angle_deg", self.noise.crank_angle_deg, mp),
            ("noise.displacement_m", self.noise.displacement_m, ms),
        ] {
            if !(0.0..=max).contains(&value) {
                return Err(InputError::new(
                    field,
                    format!("must be between 0 and {max}, got {}", Shown(value)),
                ));
            }
        }
        if self.spikes.count > self.samples / 10 {
            return Err(InputError::new(
                "spikes.count",
                format!(
                    "must be at most a tenth of the samples ({}), got {}",
                    self.samples / 10,
                    self.spikes.count
                ),
            ));
        }
        let (lo, hi) = self.spikes.size_deg;
        if self.spikes.count > 0 && !(lo >= 0.0 && lo <= hi && hi <= MAX_SPIKE_DEG) {
            return Err(InputError::new(
                "spikes.size_deg",
                format!("must satisfy 0 <= min <= max <= {MAX_SPIKE_DEG} deg, got [{lo}, {hi}]"),
            ));
        }
        Ok(k)
    }

    /// The unit's motion in its own terms: its class and the rotation its
    /// frame gives, named with the well on the right.
    pub fn motion(&self, kinematics: Kinematics) -> UnitMotion {
        UnitMotion::new(
            kinematics,
            self.unit.front_arm,
            self.class,
            self.class.named_rotation(self.frame.rotation),
        )
    }

    /// Generates the record, or says which setting is invalid.
    pub fn generate(&self) -> Result<SyntheticCycle, InputError> {
        let k = self.check()?;
        let n = self.samples;
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let normal = |field: &'static str, sd: f64| {
            Normal::new(0.0, sd).map_err(|_| InputError::new(field, "must be a finite number of at least 0"))
        };
        let (nt, np, ns) = (
            normal("noise.beam_angle_deg", self.noise.beam_angle_deg)?,
            normal("noise.crank_angle_deg", self.noise.crank_angle_deg)?,
            normal("noise.displacement_m", self.noise.displacement_m)?,
        );
        let motion = self.motion(k);
        let tilt = self.tilt.beam_sign(self.class);
        let a = self.speed_variation;
        let a2 = self.imperfections.second_harmonic;
        let (qb, qc) = self.imperfections.quantum_deg;
        let quantise = |v: f64, q: f64| if q > 0.0 { (v / q).round() * q } else { v };
        let lost = |tau: f64| {
            self.imperfections
                .dropout
                .is_some_and(|(at, length)| tau >= at * self.turns && tau < at * self.turns + length)
        };
        let s = self.frame.rotation.sign();
        let start = self.start_phase_deg.to_radians();
        let mut out = SyntheticCycle {
            beam_angle_deg: Vec::with_capacity(n),
            crank_angle_deg: Vec::with_capacity(n),
            displacement_m: Vec::with_capacity(n),
            stroke: Vec::with_capacity(n),
            true_crank_angle_deg: Vec::with_capacity(n),
            unit: self.unit,
            class: self.class,
            tilt: self.tilt,
            frame: self.frame,
        };
        for i in 0..n {
            // Time in turns; the crank's progress integrates
            // omega0 (1 + a sin(2 pi tau) + a2 sin(4 pi tau + 1)) over it.
            let tau = self.turns * i as f64 / n as f64;
            let progress = TAU * tau
                + a * (1.0 - (TAU * tau).cos())
                + 0.5 * a2 * (1f64.cos() - (2.0 * TAU * tau + 1.0).cos());
            let phi = wrap_tau(start + s * progress);
            let theta = k.beam_angle(phi);
            let reading = if self.crank_angle_from_time {
                self.frame.to_reading(start) + (TAU * tau).to_degrees()
            } else {
                self.frame.to_reading(phi)
            };
            // Every sample draws its noise, lost or not, so that a dropout
            // leaves the other samples as they were.
            let (et, ep, es) = (nt.sample(&mut rng), np.sample(&mut rng), ns.sample(&mut rng));
            if lost(tau) {
                continue;
            }
            out.true_crank_angle_deg.push(phi.to_degrees());
            out.stroke
                .push(paper_branch(k.stroke_at(phi), self.class, self.frame.rotation));
            out.beam_angle_deg
                .push(quantise(tilt * theta.to_degrees() + et, qb));
            out.crank_angle_deg.push(wrap_360(quantise(reading + ep, qc)));
            out.displacement_m.push(motion.displacement(theta) + es);
        }
        let n = out.beam_angle_deg.len();
        if n < MIN_SAMPLES {
            return Err(InputError::new(
                "dropout",
                format!("leaves {n} samples, fewer than {MIN_SAMPLES}"),
            ));
        }
        if self.spikes.count > 0 {
            let (lo, hi) = self.spikes.size_deg;
            for i in sample(&mut rng, n, self.spikes.count).into_vec() {
                let size = if hi > lo { rng.random_range(lo..=hi) } else { lo };
                let sign = if rng.random::<bool>() { 1.0 } else { -1.0 };
                out.beam_angle_deg[i] += sign * size;
            }
        }
        Ok(out)
    }
}

/// The API name of a unit's dimension, under `ssp`.
fn unit_field(name: &str) -> &'static str {
    match name {
        "crank_radius_m" => "ssp.crank_radius_m",
        "link_length_m" => "ssp.link_length_m",
        "base_length_m" => "ssp.base_length_m",
        "height_m" => "ssp.height_m",
        "rear_arm_m" => "ssp.rear_arm_m",
        _ => "ssp.front_arm_m",
    }
}

/// A generated record and the truth behind it.
#[derive(Debug, Clone, PartialEq)]
pub struct SyntheticCycle {
    /// Beam angle per sample as the tilt sensor reads it, with noise and
    /// spikes (deg).
    pub beam_angle_deg: Vec<f64>,
    /// Crank-angle reading per sample in [0, 360), with noise (deg).
    pub crank_angle_deg: Vec<f64>,
    /// Displacement above BDC per sample, with noise (m).
    pub displacement_m: Vec<f64>,
    /// True stroke per sample: `up` while the polished rod rises (the
    /// readings increase as the unit turns).
    pub stroke: Vec<Stroke>,
    /// The paper's crank angle per sample, without noise (deg).
    pub true_crank_angle_deg: Vec<f64>,
    /// The unit.
    pub unit: PumpingUnit,
    /// Its lever class.
    pub class: LeverClass,
    /// How the tilt sensor counts.
    pub tilt: TiltConvention,
    /// The sensor's frame (the paper's terms).
    pub frame: CrankFrame,
}

impl SyntheticCycle {
    /// The linkage.
    pub fn linkage(&self) -> &Linkage {
        &self.unit.linkage
    }

    /// The record as measurements with the unit's crank radius as R_m;
    /// stroke flags are included only if `with_strokes`. Nothing of the
    /// frame is declared.
    pub fn measurements(&self, with_strokes: bool) -> Result<Measurements, InputError> {
        Measurements::new(
            self.beam_angle_deg.clone(),
            self.crank_angle_deg.clone(),
            Some(self.displacement_m.clone()),
            with_strokes.then(|| self.stroke.clone()),
            self.unit.linkage.crank_radius,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::identify::stroke;
    use crate::model::Rotation;

    #[test]
    fn the_table1_preset_starts_at_bdc_with_zero_displacement() {
        let c = Synthetic::table1().generate().unwrap();
        assert_eq!(c.beam_angle_deg.len(), 511);
        assert!((c.beam_angle_deg[0] - 22.3833).abs() < 1e-3);
        assert!(c.displacement_m[0].abs() < 1e-12);
        let max_s = c.displacement_m.iter().copied().fold(0.0, f64::max);
        assert!((max_s - 3.0794).abs() < 1e-3, "{max_s}");
    }

    #[test]
    fn the_same_seed_gives_the_same_noise_and_another_seed_does_not() {
        let mut s = Synthetic::table1();
        s.noise = Noise::REALISTIC;
        s.spikes = Spikes {
            count: 5,
            size_deg: (2.0, 5.0),
        };
        let a = s.generate().unwrap();
        assert_eq!(a, s.generate().unwrap());
        s.seed = 1;
        assert_ne!(a.beam_angle_deg, s.generate().unwrap().beam_angle_deg);
    }

    #[test]
    fn readings_follow_the_frame_and_increase_in_time() {
        let mut s = Synthetic::table1();
        s.frame = CrankFrame::new(40.0, Rotation::Clockwise);
        s.turns = 2.5;
        let c = s.generate().unwrap();
        // At BDC (phi = 0) the reading is the frame's offset.
        assert!((c.crank_angle_deg[0] - 40.0).abs() < 1e-9);
        let m = c.measurements(false).unwrap();
        assert!(!m.readings_decrease());
        assert!((m.turns() - 2.5 * 510.0 / 511.0).abs() < 1e-6);
        for (reading, phi) in c.crank_angle_deg.iter().zip(&c.true_crank_angle_deg) {
            let back = s.frame.to_paper(*reading).to_degrees();
            let d = (back - phi).rem_euclid(360.0);
            assert!(
                !(1e-6..=360.0 - 1e-6).contains(&d),
                "{reading} -> {back} vs {phi}"
            );
        }
    }

    #[test]
    fn invalid_settings_name_their_field() {
        let mut s = Synthetic::table1();
        s.samples = 3;
        assert_eq!(s.generate().unwrap_err().field, "samples");
        let mut s = Synthetic::table1();
        s.noise.crank_angle_deg = -1.0;
        assert_eq!(s.generate().unwrap_err().field, "noise.crank_angle_deg");
        let mut s = Synthetic::table1();
        s.unit.linkage.crank_radius = 4.0;
        assert_eq!(s.generate().unwrap_err().field, "ssp");
        let mut s = Synthetic::table1();
        s.turns = 40.0;
        assert_eq!(s.generate().unwrap_err().field, "turns");
        let mut s = Synthetic::table1();
        s.spikes.count = 100;
        assert_eq!(s.generate().unwrap_err().field, "spikes.count");
    }

    const TDC_DEG: f64 = 175.5864;

    /// Samples whose detected stroke differs from the truth, as their
    /// distance (deg) from the nearest dead centre, where both strokes meet.
    fn misclassified(s: &Synthetic) -> Vec<f64> {
        let c = s.generate().unwrap();
        let (flags, _, _) = stroke::detect(&c.beam_angle_deg, &c.crank_angle_deg).unwrap();
        flags
            .iter()
            .zip(&c.stroke)
            .zip(&c.true_crank_angle_deg)
            .filter(|((a, b), _)| a != b)
            .map(|(_, phi)| phi.min(360.0 - phi).min((phi - TDC_DEG).abs()))
            .collect()
    }

    #[test]
    fn stroke_detection_matches_the_truth_on_a_clean_cycle_but_at_the_dead_centres() {
        let wrong = misclassified(&Synthetic::table1());
        assert!(wrong.iter().all(|d| *d < 0.5), "{wrong:?}");
    }

    #[test]
    fn stroke_detection_works_off_bdc_uneven_and_over_or_under_one_turn() {
        for (phase, speed, turns) in [
            (137.0, 0.3, 1.0),
            (250.0, 0.0, 1.05),
            (20.0, 0.5, 0.95),
            (300.0, 0.1, 3.3),
        ] {
            let mut s = Synthetic::table1();
            s.start_phase_deg = phase;
            s.speed_variation = speed;
            s.turns = turns;
            let wrong = misclassified(&s);
            assert!(
                wrong.iter().all(|d| *d < 1.0),
                "phase {phase}, speed {speed}, turns {turns}: {wrong:?}"
            );
        }
    }

    #[test]
    fn stroke_detection_errs_only_next_to_the_dead_centres_with_noise() {
        let mut s = Synthetic::table1();
        s.noise = Noise::REALISTIC;
        s.start_phase_deg = 90.0;
        let c = s.generate().unwrap();
        let (_, bdc, tdc) = stroke::detect(&c.beam_angle_deg, &c.crank_angle_deg).unwrap();
        assert!(bdc.min(360.0 - bdc) < 2.0, "BDC at {bdc}");
        assert!((tdc - TDC_DEG).abs() < 2.0, "TDC at {tdc}");
        let wrong = misclassified(&s);
        assert!(wrong.iter().all(|d| *d < 3.0), "{wrong:?}");
    }
}
