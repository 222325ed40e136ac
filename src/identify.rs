//! The identification procedure of paper section 2.3 (Fig 2): detect or take
//! the strokes, minimise the objective of eq 11 over `[R, L, P, H, L_B]`
//! within the bounds of eq 13 with CEPSO (or the PSO baseline), restarting
//! from a fresh Latin hypercube until `f <= Delta` or the restart budget is
//! spent, scale the best vector by `k = R_m / R_if` (eq 15) and estimate the
//! front arm by eq 14 with Chauvenet's criterion.

use crate::front_arm::{self, FrontArmEstimate};
use crate::input::Measurements;
use crate::kinematics::{theta_at_q, Linkage, Stroke};
use crate::objective::CrankAngleObjective;
use crate::optimize::{Bounds, Cepso, ConfigError, Observer, Progress, Pso, Solver, Termination};
use crate::refine;
use crate::stroke;
use std::ops::ControlFlow;

/// Most restarts accepted: with Table 2 settings a run is ~40,000
/// evaluations, so this caps a job at a few minutes.
pub const MAX_RESTARTS: usize = 50;

/// The optimiser to use.
#[derive(Debug, Clone, PartialEq)]
pub enum Algorithm {
    /// The paper's CEPSO (section 2.4).
    Cepso(Cepso),
    /// Traditional PSO, the paper's baseline.
    Pso(Pso),
}

impl Algorithm {
    fn solver(&self) -> &dyn Solver {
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
}

/// Settings of the procedure. [`IdentifyConfig::default`] is the paper's:
/// CEPSO at Table 2, bounds [0, 10] m, Delta = 1 deg, with at most 10
/// restarts and seed 0; plus the least-squares refinement of
/// [`crate::refine`], which the paper does not have (turn it off with
/// [`IdentifyConfig::with_refine`] to run the paper's method alone).
#[derive(Debug, Clone, PartialEq)]
pub struct IdentifyConfig {
    algorithm: Algorithm,
    bounds: Bounds,
    tolerance_deg: Option<f64>,
    max_restarts: usize,
    seed: u64,
    refine: bool,
}

impl Default for IdentifyConfig {
    fn default() -> Self {
        IdentifyConfig {
            algorithm: Algorithm::Cepso(Cepso::default()),
            bounds: Bounds::uniform(5, 0.0, 10.0).expect("valid constant bounds"),
            tolerance_deg: Some(1.0),
            max_restarts: 10,
            seed: 0,
            refine: true,
        }
    }
}

impl IdentifyConfig {
    /// The optimiser.
    pub fn with_algorithm(mut self, algorithm: Algorithm) -> Self {
        self.algorithm = algorithm;
        self
    }

    /// The box `xi_min <= xi <= xi_max` of eq 13 (m), the same for all five
    /// lengths as in the paper: `0 <= min < max <= 100`.
    pub fn with_bounds(mut self, min: f64, max: f64) -> Result<Self, ConfigError> {
        if !(min.is_finite() && max.is_finite()) || min < 0.0 || max > 100.0 {
            return Err(ConfigError::new("bounds_m", "min and max must lie in [0, 100] m"));
        }
        if min >= max {
            return Err(ConfigError::new("bounds_m", "min must be less than max"));
        }
        self.bounds = Bounds::uniform(5, min, max)?;
        Ok(self)
    }

    /// Delta (deg): restart until `f <= Delta`. `None` makes exactly one run,
    /// as in the paper's comparison of 50 repeated runs.
    pub fn with_tolerance(mut self, tolerance_deg: Option<f64>) -> Result<Self, ConfigError> {
        if tolerance_deg.is_some_and(|d| !(d.is_finite() && d > 0.0)) {
            return Err(ConfigError::new(
                "tolerance_deg",
                "must be a finite number greater than 0",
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

    /// Seed of every random draw (run r uses stream r of this seed).
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// Whether each run's best point is refined by least squares
    /// ([`crate::refine`]) before the Delta check (default on).
    pub fn with_refine(mut self, on: bool) -> Self {
        self.refine = on;
        self
    }

    /// Whether refinement is on.
    pub fn refine(&self) -> bool {
        self.refine
    }

    /// The optimiser.
    pub fn algorithm(&self) -> &Algorithm {
        &self.algorithm
    }
    /// The search box (m).
    pub fn bounds(&self) -> &Bounds {
        &self.bounds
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

    /// Most evaluations the procedure can make (all runs).
    pub fn max_evaluations(&self) -> usize {
        let runs = if self.tolerance_deg.is_some() {
            1 + self.max_restarts
        } else {
            1
        };
        runs * self.algorithm.evaluations_per_run()
    }
}

/// What the procedure's observer sees after every iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdentifyProgress {
    /// Restart number, 0 for the first run.
    pub restart: usize,
    /// Iteration within the run, from 1.
    pub iteration: usize,
    /// Best objective so far in this run (deg).
    pub best_objective_deg: f64,
}

/// The identified unit.
#[derive(Debug, Clone, PartialEq)]
pub struct Identification {
    /// R, L, P, H, L_B after the scale correction of eq 15 (m); R equals R_m.
    pub linkage: Linkage,
    /// L_A by eq 14, absent without displacement data.
    pub front_arm: Option<FrontArmEstimate>,
    /// The optimiser's best vector xi_if before scaling (m).
    pub raw: Linkage,
    /// k = R_m / R_if.
    pub scale: f64,
    /// f(xi_if) of eq 11 (deg); unchanged by the scaling.
    pub objective_deg: f64,
    /// Whether `f <= Delta` (always true without a Delta).
    pub tolerance_met: bool,
    /// Restarts made after the first run.
    pub restarts: usize,
    /// Index of the run that gave the result.
    pub best_run: usize,
    /// Iterations over all runs.
    pub iterations: usize,
    /// Objective evaluations over all runs.
    pub evaluations: usize,
    /// Best objective after each iteration of the best run (deg).
    pub convergence: Vec<f64>,
    /// Whether the least-squares refinement improved the best run's result
    /// (the convergence curve is the swarm's, before refinement).
    pub refined: bool,
    /// How the last run ended.
    pub termination: Termination,
    /// Whether the strokes were derived from the data.
    pub strokes_detected: bool,
    /// Things the caller should know, e.g. that the identified linkage does
    /// not assemble.
    pub warnings: Vec<String>,
}

/// Why an identification could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IdentifyError {
    /// The strokes could not be derived from the data.
    #[error("could not tell the up stroke from the down stroke: give cycle.stroke explicitly")]
    StrokeDetection,
    /// The optimiser ended at a crank radius of (almost) zero, so eq 15 has no
    /// finite scale.
    #[error("the identified crank radius is {0:e} m, too small to scale by eq 15; widen the bounds or check the data")]
    DegenerateScale(f64),
}

/// Runs the procedure on one cycle. The observer sees every iteration of
/// every run and can cancel; a cancelled identification returns the best
/// found so far with `termination == Cancelled`.
pub fn identify(
    data: &Measurements,
    config: &IdentifyConfig,
    observer: &mut dyn Observer<IdentifyProgress>,
) -> Result<Identification, IdentifyError> {
    let (strokes, strokes_detected): (Vec<Stroke>, bool) = match data.stroke() {
        Some(s) => (s.to_vec(), false),
        None => {
            let (s, _, _) = stroke::detect(data.beam_angle_deg(), data.crank_angle_deg())
                .ok_or(IdentifyError::StrokeDetection)?;
            (s, true)
        }
    };
    let objective = CrankAngleObjective::new(data.beam_angle_deg(), data.crank_angle_deg(), &strokes);
    let solver = config.algorithm.solver();
    let runs = if config.tolerance_deg.is_some() {
        1 + config.max_restarts
    } else {
        1
    };

    let mut best: Option<(usize, crate::optimize::RunReport, bool)> = None;
    let mut iterations = 0;
    let mut evaluations = 0;
    let mut termination = Termination::MaxIterations;
    let mut made = 0;
    for run in 0..runs {
        made = run + 1;
        let mut per_run = |p: &Progress| {
            observer.observe(&IdentifyProgress {
                restart: run,
                iteration: p.iteration,
                best_objective_deg: p.best_cost,
            })
        };
        let mut report = solver.minimize(&objective, &config.bounds, config.seed, run as u64, &mut per_run);
        let cancelled = report.termination == Termination::Cancelled;
        let mut refined = false;
        if config.refine && !cancelled {
            let x = &report.best_position;
            let start = Linkage::from_vector([x[0], x[1], x[2], x[3], x[4]]);
            if let Some((better, cost)) = refine::refine(&objective, &start, report.best_cost) {
                report.best_position = better.to_vector().to_vec();
                report.best_cost = cost;
                refined = true;
            }
        }
        iterations += report.iterations;
        evaluations += report.evaluations;
        termination = report.termination;
        let better = best
            .as_ref()
            .is_none_or(|(_, b, _)| report.best_cost < b.best_cost);
        if better {
            best = Some((run, report, refined));
        }
        let met = config
            .tolerance_deg
            .is_some_and(|d| best.as_ref().is_some_and(|(_, b, _)| b.best_cost <= d));
        if met || termination == Termination::Cancelled {
            break;
        }
    }
    let (best_run, report, refined) = best.expect("at least one run is made");
    let x = &report.best_position;
    let raw = Linkage::from_vector([x[0], x[1], x[2], x[3], x[4]]);
    if raw.crank_radius.is_nan() || raw.crank_radius <= 1e-9 {
        return Err(IdentifyError::DegenerateScale(raw.crank_radius));
    }
    let scale = data.crank_radius_m() / raw.crank_radius;
    let linkage = raw.scaled(scale);

    let mut warnings = Vec::new();
    if let Err(e) = linkage.check() {
        warnings.push(format!("the identified linkage is not a working unit: {e}"));
    }
    let front_arm = data.displacement_m().and_then(|s| {
        // theta_m (eq 14) from the identified model: the model is fitted to
        // the whole cycle, so its BDC angle is less noisy than any sample.
        // The clamped dead-centre formula needs no checked linkage.
        let theta_bdc = theta_at_q(&linkage, linkage.link_length + linkage.crank_radius);
        let theta_tdc = theta_at_q(&linkage, linkage.link_length - linkage.crank_radius);
        let theta: Vec<f64> = data.beam_angle_deg().iter().map(|t| t.to_radians()).collect();
        let estimate = front_arm::estimate(&theta, s, theta_bdc, theta_tdc);
        if estimate.is_none() {
            warnings.push("too few samples away from BDC to estimate the front arm".to_string());
        }
        estimate
    });
    let tolerance_met = config.tolerance_deg.is_none_or(|d| report.best_cost <= d);
    Ok(Identification {
        linkage,
        front_arm,
        raw,
        scale,
        objective_deg: report.best_cost,
        tolerance_met,
        restarts: made - 1,
        best_run,
        iterations,
        evaluations,
        convergence: report.history,
        refined,
        termination,
        strokes_detected,
        warnings,
    })
}

/// Convenience: identify without observing.
pub fn identify_quietly(
    data: &Measurements,
    config: &IdentifyConfig,
) -> Result<Identification, IdentifyError> {
    identify(
        data,
        config,
        &mut |_: &IdentifyProgress| ControlFlow::Continue(()),
    )
}
