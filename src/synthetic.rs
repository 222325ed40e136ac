//! Synthetic stroke cycles built on the forward model, for tests, the paper
//! reproduction and the service's simulate endpoint. The Table 1 unit of the
//! paper is the named preset.

use crate::input::{InputError, Measurements, MAX_SAMPLES, MIN_SAMPLES};
use crate::kinematics::{wrap_tau, Kinematics, Linkage, Stroke};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use std::f64::consts::TAU;

/// Front arm L_A of the paper's Table 1 unit (m).
pub const TABLE1_FRONT_ARM: f64 = 3.640;
/// Sample count of the paper's experiment (section 3.1).
pub const PAPER_SAMPLES: usize = 511;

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

/// How to generate one cycle.
#[derive(Debug, Clone, PartialEq)]
pub struct Synthetic {
    /// The unit.
    pub linkage: Linkage,
    /// Its front arm L_A (m).
    pub front_arm: f64,
    /// Samples n, evenly spaced in time.
    pub samples: usize,
    /// Crank angle of the first sample (deg); 0 starts at BDC.
    pub start_phase_deg: f64,
    /// Relative amplitude a of the crank speed variation, `omega(t) =
    /// omega0 (1 + a sin(2 pi t / T))`, in [0, 0.9]. Real units slow down
    /// under load, which makes samples uneven in crank angle.
    pub speed_variation: f64,
    /// Turns of the crank the record covers, in [0.9, 1.1].
    pub turns: f64,
    /// Sensor noise.
    pub noise: Noise,
    /// Seed for the noise.
    pub seed: u64,
}

impl Noise {
    /// Realistic field sensors (as in `shared/notes/kinematics.md`): beam
    /// angle 0.05 deg, crank angle 0.2 deg, displacement 5 mm.
    pub const REALISTIC: Noise = Noise {
        beam_angle_deg: 0.05,
        crank_angle_deg: 0.2,
        displacement_m: 0.005,
    };
}

impl Synthetic {
    /// The Table 1 unit, n = 511, starting at BDC, uniform speed, one turn,
    /// no noise, seed 0.
    pub fn table1() -> Self {
        Synthetic {
            linkage: Linkage::TABLE1,
            front_arm: TABLE1_FRONT_ARM,
            samples: PAPER_SAMPLES,
            start_phase_deg: 0.0,
            speed_variation: 0.0,
            turns: 1.0,
            noise: Noise::default(),
            seed: 0,
        }
    }

    fn check(&self) -> Result<Kinematics, InputError> {
        let k = Kinematics::new(self.linkage).map_err(|e| InputError::new("ssp", e.to_string()))?;
        if !(self.front_arm.is_finite() && self.front_arm > 0.0 && self.front_arm <= 20.0) {
            return Err(InputError::new(
                "ssp.front_arm_m",
                "must be greater than 0 and at most 20 m",
            ));
        }
        if !(MIN_SAMPLES..=MAX_SAMPLES).contains(&self.samples) {
            return Err(InputError::new(
                "samples",
                format!("must be between {MIN_SAMPLES} and {MAX_SAMPLES}"),
            ));
        }
        if !self.start_phase_deg.is_finite() {
            return Err(InputError::new("start_phase_deg", "must be a finite number"));
        }
        if !(0.0..=0.9).contains(&self.speed_variation) {
            return Err(InputError::new("speed_variation", "must be between 0 and 0.9"));
        }
        if !(0.9..=1.1).contains(&self.turns) {
            return Err(InputError::new("turns", "must be between 0.9 and 1.1"));
        }
        for (field, value, max) in [
            ("noise.beam_angle_deg", self.noise.beam_angle_deg, 5.0),
            ("noise.crank_angle_deg", self.noise.crank_angle_deg, 20.0),
            ("noise.displacement_m", self.noise.displacement_m, 1.0),
        ] {
            if !(0.0..=max).contains(&value) {
                return Err(InputError::new(field, format!("must be between 0 and {max}")));
            }
        }
        Ok(k)
    }

    /// Generates the cycle, or says which setting is invalid.
    pub fn generate(&self) -> Result<SyntheticCycle, InputError> {
        let k = self.check()?;
        let n = self.samples;
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let normal = |sd: f64| Normal::new(0.0, sd).expect("sd checked finite and >= 0");
        let (nt, np, ns) = (
            normal(self.noise.beam_angle_deg),
            normal(self.noise.crank_angle_deg),
            normal(self.noise.displacement_m),
        );
        let theta_bdc = k.theta_bdc();
        let a = self.speed_variation;
        let start = self.start_phase_deg.to_radians();
        let mut out = SyntheticCycle {
            beam_angle_deg: Vec::with_capacity(n),
            crank_angle_deg: Vec::with_capacity(n),
            displacement_m: Vec::with_capacity(n),
            stroke: Vec::with_capacity(n),
            true_crank_angle_deg: Vec::with_capacity(n),
            linkage: self.linkage,
            front_arm: self.front_arm,
        };
        for i in 0..n {
            let t = i as f64 / n as f64;
            // Integral of omega0 (1 + a sin(2 pi t)), normalised to `turns` turns.
            let phi = wrap_tau(start + self.turns * (TAU * t + a * (1.0 - (TAU * t).cos())));
            let theta = k.beam_angle(phi);
            out.true_crank_angle_deg.push(phi.to_degrees());
            out.stroke.push(k.stroke_at(phi));
            out.beam_angle_deg.push(theta.to_degrees() + nt.sample(&mut rng));
            out.crank_angle_deg
                .push((phi.to_degrees() + np.sample(&mut rng)).rem_euclid(360.0));
            out.displacement_m
                .push(self.front_arm * (theta_bdc - theta) + ns.sample(&mut rng));
        }
        Ok(out)
    }
}

/// A generated cycle and the truth behind it.
#[derive(Debug, Clone, PartialEq)]
pub struct SyntheticCycle {
    /// Beam angle per sample, with noise (deg).
    pub beam_angle_deg: Vec<f64>,
    /// Crank angle per sample in [0, 360), with noise (deg).
    pub crank_angle_deg: Vec<f64>,
    /// Displacement above BDC per sample, with noise (m).
    pub displacement_m: Vec<f64>,
    /// True stroke per sample.
    pub stroke: Vec<Stroke>,
    /// Crank angle per sample without noise (deg).
    pub true_crank_angle_deg: Vec<f64>,
    /// The unit.
    pub linkage: Linkage,
    /// Its front arm (m).
    pub front_arm: f64,
}

impl SyntheticCycle {
    /// The cycle as measurements with the unit's crank radius as R_m; stroke
    /// flags are included only if `with_strokes`.
    pub fn measurements(&self, with_strokes: bool) -> Result<Measurements, InputError> {
        Measurements::new(
            self.beam_angle_deg.clone(),
            self.crank_angle_deg.clone(),
            Some(self.displacement_m.clone()),
            with_strokes.then(|| self.stroke.clone()),
            self.linkage.crank_radius,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stroke;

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
        let a = s.generate().unwrap();
        assert_eq!(a, s.generate().unwrap());
        s.seed = 1;
        assert_ne!(a.beam_angle_deg, s.generate().unwrap().beam_angle_deg);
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
        s.linkage.crank_radius = 4.0;
        assert_eq!(s.generate().unwrap_err().field, "ssp");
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
        for (phase, speed, turns) in [(137.0, 0.3, 1.0), (250.0, 0.0, 1.05), (20.0, 0.5, 0.95)] {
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
