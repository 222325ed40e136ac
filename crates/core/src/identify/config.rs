//! Settings of an identification, with documented defaults for each preset
//! and validating setters. Every limit on the settings is defined here,
//! once; the service and its OpenAPI document read them from here.

use crate::optimize::{Cepso, ConfigError, Pso, Stagnation, SwarmConfig};
use crate::shown::Shown;

use super::front_arm::FrontArmMethod;

/// Most restarts accepted.
pub const MAX_RESTARTS: usize = 50;
/// Largest Delta (deg) of the paper preset: half a turn, beyond which any
/// record meets it.
pub const MAX_TOLERANCE_DEG: f64 = 180.0;
/// Widest absolute search box of the paper preset (m).
pub const MAX_BOUND_M: f64 = 100.0;
/// Widest search box of the field preset, in multiples of R_m.
pub const MAX_BOUND_RATIO: f64 = 50.0;
/// Most model evaluations one job may need: `(1 + max_restarts) x
/// evaluations per run x samples` (for the field preset, twice that when
/// the rotation is estimated). About a minute on two cores.
pub const MAX_WORK: f64 = 4e9;
/// Fewest samples the global stage of the field preset may use.
pub const MIN_SUBSAMPLE: usize = 32;
/// Most samples the field preset's global stage may use: a record's most
/// (a larger subsample uses every sample).
pub const MAX_SUBSAMPLE: usize = crate::identify::input::MAX_SAMPLES;

/// Which procedure runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Preset {
    /// The best identification this service can make: R fixed at R_m, the
    /// crank zero and the rotation estimated unless declared, a CEPSO
    /// global stage over four lengths and the zero shift on a subsample of
    /// eq 11, then a robust weighted fit of the beam angles.
    Field,
    /// Exactly the paper's procedure (section 2.3): Table 2 CEPSO over five
    /// lengths in [0, 10] m on eq 11, restarts until f <= Delta, the scale
    /// of eq 15, L_A by eq 14 with Chauvenet's criterion, no refinement, and
    /// the crank zero at BDC turning counterclockwise unless declared.
    Paper,
}

impl Preset {
    /// The name used in the API.
    pub fn as_str(self) -> &'static str {
        match self {
            Preset::Field => "field",
            Preset::Paper => "paper",
        }
    }

    /// Parses [`Preset::as_str`].
    pub fn parse(s: &str) -> Option<Self> {
        [Preset::Field, Preset::Paper]
            .into_iter()
            .find(|v| v.as_str() == s)
    }
}

/// What the field preset's global stage minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GlobalObjective {
    /// Mean absolute beam-angle residual of the forward model (default).
    BeamAngle,
    /// The paper's eq 11: mean absolute crank-angle residual.
    CrankAngle,
}

impl GlobalObjective {
    /// The name used in the API.
    pub fn as_str(self) -> &'static str {
        match self {
            GlobalObjective::BeamAngle => "beam_angle",
            GlobalObjective::CrankAngle => "crank_angle",
        }
    }

    /// Parses [`GlobalObjective::as_str`].
    pub fn parse(s: &str) -> Option<Self> {
        [GlobalObjective::BeamAngle, GlobalObjective::CrankAngle]
            .into_iter()
            .find(|v| v.as_str() == s)
    }
}

/// The optimiser of the global stage.
#[derive(Debug, Clone, PartialEq)]
pub enum Algorithm {
    /// The paper's CEPSO (section 2.4).
    Cepso(Cepso),
    /// Traditional PSO, the paper's baseline.
    Pso(Pso),
}

impl Algorithm {
    /// The solver.
    pub fn solver(&self) -> &dyn crate::optimize::Solver {
        match self {
            Algorithm::Cepso(c) => c,
            Algorithm::Pso(p) => p,
        }
    }

    /// Evaluations one full run makes.
    pub fn evaluations_per_run(&self) -> usize {
        match self {
            Algorithm::Cepso(c) => c.evaluations_per_run(),
            Algorithm::Pso(p) => p.evaluations_per_run(),
        }
    }

    /// The swarm's velocity limit.
    pub fn velocity_limit(&self) -> f64 {
        match self {
            Algorithm::Cepso(c) => c.velocity_limit(),
            Algorithm::Pso(p) => p.velocity_limit(),
        }
    }
}

/// The field preset's global stage: CEPSO with m = 24, t_max = 60,
/// v_max = 0.25 of each range, stopping once the best cost has fallen by
/// less than 0.1 % over 10 iterations (the other settings Table 2's), on 64
/// samples spread evenly in crank angle. Measured on seeded field-like
/// records of five units (`tests/suite/accuracy.rs`), this finds the basin of the
/// beam-angle fit every time at a tenth of Table 2's cost.
pub mod field_defaults {
    /// Swarm size.
    pub const POPULATION: usize = 24;
    /// Iterations per run.
    pub const MAX_ITERATIONS: usize = 60;
    /// Velocity limit, as a fraction of each coordinate's range.
    pub const VELOCITY_LIMIT: f64 = 0.25;
    /// Stagnation window (iterations).
    pub const STAGNATION_WINDOW: usize = 10;
    /// Stagnation tolerance (relative fall of the best cost).
    pub const STAGNATION_TOLERANCE: f64 = 1e-3;
    /// Samples the global stage uses, spread evenly in crank angle.
    pub const SUBSAMPLE: usize = 64;
    /// Lengths searched, as multiples of R_m: L, P and L_B in
    /// [1, 12] R_m, H in [0, 12] R_m.
    pub const BOUNDS_RATIO: (f64, f64) = (1.0, 12.0);
    /// How far the global stage moves the crank zero from the reading at
    /// the beam angle's maximum (deg).
    pub const SHIFT_LIMIT_DEG: f64 = 15.0;
    /// Restarts of the global stage while no run fits as well as a smooth
    /// curve.
    pub const MAX_RESTARTS: usize = 2;
}

/// The paper's settings (Table 2 and section 3): bounds [0, 10] m,
/// Delta = 1 deg, at most 10 restarts.
pub mod paper_defaults {
    /// Search box for all five lengths (m).
    pub const BOUNDS_M: (f64, f64) = (0.0, 10.0);
    /// Restarts while f > Delta.
    pub const MAX_RESTARTS: usize = 10;
}

/// Delta (deg) of both presets.
pub const DEFAULT_TOLERANCE_DEG: f64 = 1.0;

/// Settings of the procedure. [`IdentifyConfig::default`] is the field
/// preset; [`IdentifyConfig::paper`] the paper's procedure.
#[derive(Debug, Clone, PartialEq)]
pub struct IdentifyConfig {
    preset: Preset,
    algorithm: Algorithm,
    bounds: (f64, f64),
    tolerance_deg: Option<f64>,
    max_restarts: usize,
    seed: u64,
    refine: bool,
    subsample: usize,
    front_arm_method: FrontArmMethod,
    global_objective: GlobalObjective,
}

impl Default for IdentifyConfig {
    fn default() -> Self {
        Self::field()
    }
}

/// The field preset's CEPSO.
pub fn field_cepso() -> Cepso {
    use field_defaults as d;
    Cepso::new()
        .with_population(d::POPULATION)
        .and_then(|c| c.with_max_iterations(d::MAX_ITERATIONS))
        .and_then(|c| c.with_velocity_limit(d::VELOCITY_LIMIT))
        .map(|c| {
            c.with_stagnation(Some(Stagnation {
                window: d::STAGNATION_WINDOW,
                tolerance: d::STAGNATION_TOLERANCE,
            }))
        })
        .expect("the field defaults are valid")
}

impl IdentifyConfig {
    /// The field preset with its defaults and seed 0.
    pub fn field() -> Self {
        IdentifyConfig {
            preset: Preset::Field,
            algorithm: Algorithm::Cepso(field_cepso()),
            bounds: field_defaults::BOUNDS_RATIO,
            tolerance_deg: None,
            max_restarts: field_defaults::MAX_RESTARTS,
            seed: 0,
            refine: true,
            subsample: field_defaults::SUBSAMPLE,
            front_arm_method: FrontArmMethod::LeastSquares,
            global_objective: GlobalObjective::BeamAngle,
        }
    }

    /// The paper's procedure with its defaults and seed 0.
    pub fn paper() -> Self {
        IdentifyConfig {
            preset: Preset::Paper,
            algorithm: Algorithm::Cepso(Cepso::default()),
            bounds: paper_defaults::BOUNDS_M,
            tolerance_deg: Some(DEFAULT_TOLERANCE_DEG),
            max_restarts: paper_defaults::MAX_RESTARTS,
            seed: 0,
            refine: false,
            subsample: usize::MAX,
            front_arm_method: FrontArmMethod::Chauvenet,
            global_objective: GlobalObjective::CrankAngle,
        }
    }

    /// The preset's defaults.
    pub fn for_preset(preset: Preset) -> Self {
        match preset {
            Preset::Field => Self::field(),
            Preset::Paper => Self::paper(),
        }
    }

    /// The default algorithm of the preset, CEPSO or PSO.
    pub fn default_algorithm(preset: Preset, pso: bool) -> Algorithm {
        match (preset, pso) {
            (Preset::Field, false) => Algorithm::Cepso(field_cepso()),
            (Preset::Field, true) => Algorithm::Pso(
                Pso::new()
                    .with_population(field_defaults::POPULATION)
                    .and_then(|p| p.with_max_iterations(field_defaults::MAX_ITERATIONS))
                    .and_then(|p| p.with_velocity_limit(field_defaults::VELOCITY_LIMIT))
                    .map(|p| {
                        p.with_stagnation(Some(Stagnation {
                            window: field_defaults::STAGNATION_WINDOW,
                            tolerance: field_defaults::STAGNATION_TOLERANCE,
                        }))
                    })
                    .expect("the field defaults are valid"),
            ),
            (Preset::Paper, false) => Algorithm::Cepso(Cepso::default()),
            (Preset::Paper, true) => Algorithm::Pso(Pso::default()),
        }
    }

    /// The optimiser of the global stage. The field preset searches
    /// coordinates scaled to [0, 1], so its velocity limit is at most 1
    /// (the whole range per iteration).
    pub fn with_algorithm(mut self, algorithm: Algorithm) -> Result<Self, ConfigError> {
        if self.preset == Preset::Field && algorithm.velocity_limit() > 1.0 {
            return Err(ConfigError::new(
                "velocity_limit",
                format!(
                    "the field preset searches coordinates scaled to [0, 1]: must be at most 1, got {}",
                    Shown(algorithm.velocity_limit())
                ),
            ));
        }
        self.algorithm = algorithm;
        Ok(self)
    }

    /// The search box. Paper preset: `xi_min <= xi <= xi_max` of eq 13 for
    /// all five lengths (m), `0 <= min < max <= MAX_BOUND_M`. Field preset:
    /// L, P, L_B in `[min, max]` and H in `[0, max]` multiples of R_m,
    /// `1 <= min < max <= MAX_BOUND_RATIO` (the crank is the shortest link).
    pub fn with_bounds(mut self, min: f64, max: f64) -> Result<Self, ConfigError> {
        let (field, lo, hi, unit) = match self.preset {
            Preset::Paper => ("bounds_m", 0.0, MAX_BOUND_M, " m"),
            Preset::Field => ("bounds_ratio", 1.0, MAX_BOUND_RATIO, " x R_m"),
        };
        if !(min.is_finite() && max.is_finite()) || min < lo || max > hi {
            return Err(ConfigError::new(
                field,
                format!("min and max must lie in [{lo}, {hi}]{unit}, got [{min}, {max}]"),
            ));
        }
        if min >= max {
            return Err(ConfigError::new(field, "min must be less than max"));
        }
        self.bounds = (min, max);
        Ok(self)
    }

    /// Delta (deg) of the paper preset: restart the global stage until
    /// `f <= Delta`. `None` makes exactly one run, as in the paper's
    /// comparison of 50 runs. The field preset has its own criterion: it
    /// restarts while no run finds a linkage that follows the data as
    /// closely as a smooth curve does.
    pub fn with_tolerance(mut self, tolerance_deg: Option<f64>) -> Result<Self, ConfigError> {
        if self.preset == Preset::Field && tolerance_deg.is_some() {
            return Err(ConfigError::new(
                "tolerance_deg",
                "applies to preset \"paper\" only: the field preset restarts while its fit is not as close as a smooth curve's",
            ));
        }
        if tolerance_deg.is_some_and(|d| !(d.is_finite() && d > 0.0 && d <= MAX_TOLERANCE_DEG)) {
            return Err(ConfigError::new(
                "tolerance_deg",
                format!("must be a finite number greater than 0 and at most {MAX_TOLERANCE_DEG}"),
            ));
        }
        self.tolerance_deg = tolerance_deg;
        Ok(self)
    }

    /// Restarts allowed after the first run (at most [`MAX_RESTARTS`]).
    pub fn with_max_restarts(mut self, n: usize) -> Result<Self, ConfigError> {
        if n > MAX_RESTARTS {
            return Err(ConfigError::new(
                "max_restarts",
                format!("must be at most {MAX_RESTARTS}"),
            ));
        }
        self.max_restarts = n;
        Ok(self)
    }

    /// Seed of every random draw.
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// Whether the field preset refines the global stage's result by the
    /// robust beam-angle fit (default on; the paper preset never refines).
    pub fn with_refine(mut self, on: bool) -> Result<Self, ConfigError> {
        if on && self.preset == Preset::Paper {
            return Err(ConfigError::new(
                "refine",
                "the paper preset has no refinement; use the field preset",
            ));
        }
        self.refine = on;
        Ok(self)
    }

    /// Samples the field preset's global stage uses (at least
    /// [`MIN_SUBSAMPLE`] and at most [`MAX_SUBSAMPLE`]; all when the record
    /// has fewer).
    pub fn with_subsample(mut self, n: usize) -> Result<Self, ConfigError> {
        if self.preset == Preset::Paper {
            return Err(ConfigError::new(
                "subsample",
                "the paper preset uses every sample; use the field preset",
            ));
        }
        if !(MIN_SUBSAMPLE..=MAX_SUBSAMPLE).contains(&n) {
            return Err(ConfigError::new(
                "subsample",
                format!("must be between {MIN_SUBSAMPLE} and {MAX_SUBSAMPLE}, got {n}"),
            ));
        }
        self.subsample = n;
        Ok(self)
    }

    /// How L_A is estimated.
    pub fn with_front_arm_method(mut self, method: FrontArmMethod) -> Self {
        self.front_arm_method = method;
        self
    }

    /// What the field preset's global stage minimises (the paper preset
    /// always minimises eq 11).
    pub fn with_global_objective(mut self, objective: GlobalObjective) -> Result<Self, ConfigError> {
        if self.preset == Preset::Paper && objective != GlobalObjective::CrankAngle {
            return Err(ConfigError::new(
                "global_objective",
                "the paper preset minimises eq 11 (crank_angle); use the field preset",
            ));
        }
        self.global_objective = objective;
        Ok(self)
    }

    /// The preset.
    pub fn preset(&self) -> Preset {
        self.preset
    }
    /// The optimiser.
    pub fn algorithm(&self) -> &Algorithm {
        &self.algorithm
    }
    /// The search box: metres (paper) or multiples of R_m (field).
    pub fn bounds(&self) -> (f64, f64) {
        self.bounds
    }
    /// Delta (deg).
    pub fn tolerance_deg(&self) -> Option<f64> {
        self.tolerance_deg
    }
    /// Restart budget.
    pub fn max_restarts(&self) -> usize {
        self.max_restarts
    }
    /// Seed.
    pub fn seed(&self) -> u64 {
        self.seed
    }
    /// Whether the field preset refines.
    pub fn refine(&self) -> bool {
        self.refine
    }
    /// Samples of the field preset's global stage.
    pub fn subsample(&self) -> usize {
        self.subsample
    }
    /// How L_A is estimated.
    pub fn front_arm_method(&self) -> FrontArmMethod {
        self.front_arm_method
    }
    /// What the global stage minimises.
    pub fn global_objective(&self) -> GlobalObjective {
        self.global_objective
    }

    /// Runs of the global stage at most, per rotation tried.
    pub fn max_runs(&self) -> usize {
        if self.tolerance_deg.is_some() || self.preset == Preset::Field {
            1 + self.max_restarts
        } else {
            1
        }
    }

    /// Most model evaluations (sample evaluations of eq 10) a record of
    /// `samples` samples can need, with `rotations` rotations tried.
    pub fn max_work(&self, samples: usize, rotations: usize) -> f64 {
        let used = samples.min(self.subsample) as f64;
        (self.max_runs() * rotations) as f64 * self.algorithm.evaluations_per_run() as f64 * used
    }

    /// Checks that a record of `samples` samples stays within [`MAX_WORK`].
    pub fn check_work(&self, samples: usize, rotations: usize) -> Result<(), TooMuchWork> {
        let work = self.max_work(samples, rotations);
        if work > MAX_WORK {
            return Err(TooMuchWork {
                work,
                samples: samples.min(self.subsample),
                rotations,
            });
        }
        Ok(())
    }
}

/// Settings that would let a job run for hours: more model evaluations
/// than [`MAX_WORK`]. Unlike a [`ConfigError`], no one setting is at fault.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error(
    "the job could take up to {work:.3e} model evaluations ((1 + max_restarts) x evaluations per run x \
     {samples} samples{}), more than the limit of {MAX_WORK:.0e}; lower population, max_iterations or \
     max_restarts",
    if *rotations > 1 { format!(" x {rotations} readings of the record (rotations and tilt signs)") } else { String::new() }
)]
pub struct TooMuchWork {
    /// Most model evaluations the job could need.
    pub work: f64,
    /// Samples the global stage uses.
    pub samples: usize,
    /// Readings of the record tried.
    pub rotations: usize,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_preset_has_its_documented_defaults() {
        let f = IdentifyConfig::default();
        assert_eq!(f.preset(), Preset::Field);
        assert_eq!(f.bounds(), (1.0, 12.0));
        assert!(f.refine());
        let p = IdentifyConfig::paper();
        assert_eq!(p.bounds(), (0.0, 10.0));
        assert_eq!(p.max_restarts(), 10);
        assert!(!p.refine());
        assert_eq!(p.algorithm().evaluations_per_run(), 40_100);
        assert_eq!(p.front_arm_method(), FrontArmMethod::Chauvenet);
    }

    #[test]
    fn setters_refuse_what_their_preset_cannot_do() {
        assert_eq!(
            IdentifyConfig::paper().with_refine(true).unwrap_err().field,
            "refine"
        );
        assert_eq!(
            IdentifyConfig::paper().with_subsample(64).unwrap_err().field,
            "subsample"
        );
        assert_eq!(
            IdentifyConfig::field().with_bounds(0.5, 10.0).unwrap_err().field,
            "bounds_ratio"
        );
        assert_eq!(
            IdentifyConfig::paper().with_bounds(0.0, 101.0).unwrap_err().field,
            "bounds_m"
        );
        assert!(IdentifyConfig::paper().with_bounds(0.0, 20.0).is_ok());
        assert_eq!(
            IdentifyConfig::field().with_max_restarts(51).unwrap_err().field,
            "max_restarts"
        );
        assert_eq!(
            IdentifyConfig::field()
                .with_tolerance(Some(0.0))
                .unwrap_err()
                .field,
            "tolerance_deg"
        );
    }

    #[test]
    fn the_work_limit_counts_restarts_rotations_and_samples() {
        let big = Cepso::new().with_population(1000).unwrap();
        let c = IdentifyConfig::paper()
            .with_algorithm(Algorithm::Cepso(big))
            .unwrap()
            .with_max_restarts(50)
            .unwrap();
        assert!(c.check_work(511, 1).is_err());
        assert!(IdentifyConfig::paper().check_work(511, 1).is_ok());
        let f = IdentifyConfig::field();
        assert_eq!(f.max_work(10_000, 2), f.max_work(128, 2));
    }
}
