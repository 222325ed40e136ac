//! [`Settings`]: every setting of an identification as plain data, so that
//! the service's wire options and its stores each map one flat struct
//! rather than the solver types; the mapping to and from
//! [`IdentifyConfig`] (which validates) is defined here, once.

use crate::optimize::{Cepso, ConfigError, InertiaSchedule, Pso, Range, Stagnation, SwarmConfig};

use super::config::{Algorithm, GlobalObjective, IdentifyConfig, Preset};
use super::front_arm::FrontArmMethod;

/// The optimiser of the global stage, by kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AlgorithmKind {
    /// CEPSO (section 2.4).
    Cepso,
    /// Traditional PSO.
    Pso,
}

impl AlgorithmKind {
    /// The name used in the API.
    pub fn as_str(self) -> &'static str {
        match self {
            AlgorithmKind::Cepso => "cepso",
            AlgorithmKind::Pso => "pso",
        }
    }

    /// Parses [`AlgorithmKind::as_str`].
    pub fn parse(s: &str) -> Option<Self> {
        [AlgorithmKind::Cepso, AlgorithmKind::Pso]
            .into_iter()
            .find(|v| v.as_str() == s)
    }
}

/// CEPSO's own settings (eqs 18-23).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CepsoSettings {
    /// w_min, w_max (eq 18).
    pub inertia: Range,
    /// c1_min, c1_max (eq 19).
    pub cognitive: Range,
    /// c2_min, c2_max (eq 20).
    pub social: Range,
    /// Opposition-based learning (eq 21).
    pub opposition: bool,
    /// Boundary rebound (eqs 22-23).
    pub boundary_rebound: bool,
}

/// PSO's coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PsoSettings {
    /// w, constant or moving linearly over the run.
    pub inertia: InertiaSchedule,
    /// c1.
    pub cognitive: f64,
    /// c2.
    pub social: f64,
}

impl PsoSettings {
    /// Clerc and Kennedy's constriction coefficients ([`Pso::default`]).
    pub fn constriction() -> Self {
        Self::of(&Pso::default())
    }

    /// Shi and Eberhart's linearly decreasing inertia ([`Pso::shi_eberhart`]).
    pub fn shi_eberhart() -> Self {
        Self::of(&Pso::shi_eberhart())
    }

    fn of(p: &Pso) -> Self {
        let (_, cognitive, social) = p.coefficients();
        PsoSettings {
            inertia: p.inertia_schedule(),
            cognitive,
            social,
        }
    }
}

/// Every setting of an identification, resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// The procedure.
    pub preset: Preset,
    /// The optimiser of the global stage.
    pub algorithm: AlgorithmKind,
    /// Swarm size m.
    pub population: usize,
    /// t_max.
    pub max_iterations: usize,
    /// v_max.
    pub velocity_limit: f64,
    /// The stagnation stop, if any.
    pub stagnation: Option<Stagnation>,
    /// CEPSO's settings (with `algorithm` CEPSO).
    pub cepso: Option<CepsoSettings>,
    /// PSO's settings (with `algorithm` PSO).
    pub pso: Option<PsoSettings>,
    /// The search box: metres (paper) or multiples of R_m (field).
    pub bounds: (f64, f64),
    /// Delta (deg).
    pub tolerance_deg: Option<f64>,
    /// Restarts after the first run.
    pub max_restarts: usize,
    /// Whether the field preset refines by the beam-angle fit.
    pub refine: bool,
    /// Samples of the field preset's global stage (`None` for the paper's,
    /// which uses every sample).
    pub subsample: Option<usize>,
    /// How L_A is estimated.
    pub front_arm_method: FrontArmMethod,
    /// What the global stage minimises.
    pub global_objective: GlobalObjective,
    /// Seed of every random draw.
    pub seed: u64,
}

impl Settings {
    /// The defaults of `preset` with `algorithm`, seed 0.
    pub fn defaults(preset: Preset, algorithm: AlgorithmKind) -> Self {
        let config = IdentifyConfig::for_preset(preset)
            .with_algorithm(IdentifyConfig::default_algorithm(
                preset,
                algorithm == AlgorithmKind::Pso,
            ))
            .expect("the defaults are valid");
        Settings::from(&config)
    }
}

impl From<&IdentifyConfig> for Settings {
    fn from(c: &IdentifyConfig) -> Self {
        let (algorithm, population, max_iterations, velocity_limit, stagnation, cepso, pso) =
            match c.algorithm() {
                Algorithm::Cepso(s) => (
                    AlgorithmKind::Cepso,
                    s.population(),
                    s.max_iterations(),
                    s.velocity_limit(),
                    s.stagnation(),
                    Some(CepsoSettings {
                        inertia: s.inertia(),
                        cognitive: s.cognitive(),
                        social: s.social(),
                        opposition: s.opposition(),
                        boundary_rebound: s.boundary_rebound(),
                    }),
                    None,
                ),
                Algorithm::Pso(s) => (
                    AlgorithmKind::Pso,
                    s.population(),
                    s.max_iterations(),
                    s.velocity_limit(),
                    s.stagnation(),
                    None,
                    Some(PsoSettings::of(s)),
                ),
            };
        Settings {
            preset: c.preset(),
            algorithm,
            population,
            max_iterations,
            velocity_limit,
            stagnation,
            cepso,
            pso,
            bounds: c.bounds(),
            tolerance_deg: c.tolerance_deg(),
            max_restarts: c.max_restarts(),
            refine: c.refine(),
            subsample: (c.preset() == Preset::Field).then(|| c.subsample()),
            front_arm_method: c.front_arm_method(),
            global_objective: c.global_objective(),
            seed: c.seed(),
        }
    }
}

impl TryFrom<&Settings> for IdentifyConfig {
    type Error = ConfigError;

    /// Validates every setting by the setters of the solver and the
    /// procedure; the error names the first that breaks its rule.
    fn try_from(s: &Settings) -> Result<Self, ConfigError> {
        let algorithm = match s.algorithm {
            AlgorithmKind::Cepso => {
                let mut c = Cepso::new()
                    .with_population(s.population)?
                    .with_max_iterations(s.max_iterations)?
                    .with_velocity_limit(s.velocity_limit)?
                    .with_stagnation(s.stagnation);
                if let Some(k) = &s.cepso {
                    c = c
                        .with_inertia(k.inertia.min, k.inertia.max)?
                        .with_cognitive(k.cognitive.min, k.cognitive.max)?
                        .with_social(k.social.min, k.social.max)?
                        .with_opposition(k.opposition)
                        .with_boundary_rebound(k.boundary_rebound);
                }
                Algorithm::Cepso(c)
            }
            AlgorithmKind::Pso => {
                let mut p = Pso::new()
                    .with_population(s.population)?
                    .with_max_iterations(s.max_iterations)?
                    .with_velocity_limit(s.velocity_limit)?
                    .with_stagnation(s.stagnation);
                if let Some(k) = &s.pso {
                    p = p
                        .with_inertia_schedule(k.inertia)?
                        .with_cognitive(k.cognitive)?
                        .with_social(k.social)?;
                }
                Algorithm::Pso(p)
            }
        };
        let mut config = IdentifyConfig::for_preset(s.preset)
            .with_algorithm(algorithm)?
            .with_bounds(s.bounds.0, s.bounds.1)?
            .with_tolerance(s.tolerance_deg)?
            .with_max_restarts(s.max_restarts)?
            .with_refine(s.refine)?
            .with_front_arm_method(s.front_arm_method)
            .with_global_objective(s.global_objective)?
            .with_seed(s.seed);
        if let Some(n) = s.subsample {
            config = config.with_subsample(n)?;
        }
        Ok(config)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_round_trip_through_the_config_for_every_preset_and_algorithm() {
        for preset in [Preset::Field, Preset::Paper] {
            for algorithm in [AlgorithmKind::Cepso, AlgorithmKind::Pso] {
                let mut s = Settings::defaults(preset, algorithm);
                s.seed = 12345;
                let config = IdentifyConfig::try_from(&s).unwrap();
                assert_eq!(Settings::from(&config), s, "{preset:?} {algorithm:?}");
            }
        }
    }

    #[test]
    fn the_linearly_decreasing_inertia_survives_the_round_trip() {
        for preset in [Preset::Field, Preset::Paper] {
            let mut s = Settings::defaults(preset, AlgorithmKind::Pso);
            assert_eq!(s.pso, Some(PsoSettings::constriction()));
            s.pso = Some(PsoSettings::shi_eberhart());
            let config = IdentifyConfig::try_from(&s).unwrap();
            assert_eq!(Settings::from(&config), s, "{preset:?}");
            let Algorithm::Pso(p) = config.algorithm() else {
                panic!("{preset:?}: PSO expected")
            };
            assert_eq!(p.inertia_at(1), 0.9);
            assert_eq!(p.inertia_at(s.max_iterations), 0.4);
            assert_eq!(p.coefficients().1, 2.0);
        }
    }

    #[test]
    fn a_broken_setting_is_named() {
        let mut s = Settings::defaults(Preset::Field, AlgorithmKind::Cepso);
        s.population = 1;
        assert_eq!(IdentifyConfig::try_from(&s).unwrap_err().field, "population");
        let mut s = Settings::defaults(Preset::Paper, AlgorithmKind::Pso);
        s.pso.as_mut().unwrap().inertia = InertiaSchedule::Constant(-1.0);
        assert_eq!(IdentifyConfig::try_from(&s).unwrap_err().field, "inertia");
    }
}
