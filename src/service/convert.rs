//! Wire types -> the numeric core's types, once, with every rule checked
//! (and every failure an [`ApiError`] naming its field). Also the way back:
//! core results -> wire types.

use crate::identify::{Algorithm, Identification, IdentifyConfig, IdentifyError};
use crate::input::{Measurements, MAX_CRANK_RADIUS_M, MAX_SAMPLES};
use crate::kinematics::{GeometryError, Kinematics, Linkage, Stroke};
use crate::optimize::{Cepso, Pso, SwarmConfig};
use crate::synthetic::{Noise, Synthetic, PAPER_SAMPLES};

use super::error::ApiError;
use super::wire::{
    AlgorithmName, Cycle, IdentifiedSsp, JobError, JobOptions, JobRequest, JobResult, KinematicsRequest,
    MinMax, SimulateRequest, Ssp, StrokeFlag,
};

/// Largest swarm accepted.
pub const MAX_POPULATION: u32 = 1000;
/// Most iterations per run accepted.
pub const MAX_ITERATIONS: u32 = 5000;
/// Most model evaluations (objective evaluations x samples) one job may
/// make: about a minute on two cores. Table 2 defaults at 8192 samples make
/// at most 3.6e9.
pub const MAX_WORK: f64 = 4e9;
/// Largest accepted v_max (m per iteration): the widest search box, so a
/// larger limit could not change anything (and would overflow the draw of
/// the start velocities).
pub const MAX_VELOCITY_LIMIT: f64 = 100.0;
/// Largest accepted w, c1 or c2 (the paper's are at most 3): beyond it the
/// velocity update overflows to infinity.
pub const MAX_COEFFICIENT: f64 = 10.0;
/// Longest accepted `well_id` (characters).
pub const MAX_WELL_ID_CHARS: usize = 128;
/// Largest accepted length of a unit (m), as the largest search bound.
pub const MAX_LENGTH_M: f64 = 100.0;
/// Largest accepted front arm (m).
pub const MAX_FRONT_ARM_M: f64 = 20.0;
/// Crank angles of `POST /v1/kinematics` without any: every 15 deg.
pub const DEFAULT_KINEMATICS_STEP_DEG: f64 = 15.0;

impl From<StrokeFlag> for Stroke {
    fn from(s: StrokeFlag) -> Self {
        match s {
            StrokeFlag::Up => Stroke::Up,
            StrokeFlag::Down => Stroke::Down,
        }
    }
}

impl From<Stroke> for StrokeFlag {
    fn from(s: Stroke) -> Self {
        match s {
            Stroke::Up => StrokeFlag::Up,
            Stroke::Down => StrokeFlag::Down,
        }
    }
}

fn check_well_id(well_id: Option<&str>, field: &str) -> Result<(), ApiError> {
    if let Some(w) = well_id {
        let n = w.chars().count();
        if n == 0 || n > MAX_WELL_ID_CHARS || w.chars().any(char::is_control) {
            return Err(ApiError::invalid(
                field,
                format!("must be 1 to {MAX_WELL_ID_CHARS} characters without control characters"),
            ));
        }
    }
    Ok(())
}

/// A validated job: what the runner needs, and the effective options.
#[derive(Debug, Clone)]
pub struct Submission {
    /// The request as received.
    pub request: JobRequest,
    /// The cycle.
    pub measurements: Measurements,
    /// The procedure's settings.
    pub config: IdentifyConfig,
    /// The options as they will be used, seed included.
    pub effective: JobOptions,
}

/// A seed below 2^53 (exact in a JavaScript number), from the OS's random
/// source via a v4 UUID.
pub fn draw_seed() -> u64 {
    uuid::Uuid::new_v4().as_u64_pair().0 & ((1u64 << 53) - 1)
}

impl TryFrom<JobRequest> for Submission {
    type Error = ApiError;

    /// Checks the cycle ([`Measurements::new`]) and the options, and draws
    /// a seed if there is none.
    fn try_from(request: JobRequest) -> Result<Self, ApiError> {
        check_well_id(request.well_id.as_deref(), "well_id")?;
        let Cycle {
            beam_angle_deg,
            crank_angle_deg,
            displacement_m,
            stroke,
        } = request.cycle.clone();
        let measurements = Measurements::new(
            beam_angle_deg,
            crank_angle_deg,
            displacement_m,
            stroke.map(|s| s.into_iter().map(Stroke::from).collect()),
            request.crank_radius_m,
        )?;
        let options = request.options.clone().unwrap_or_default();
        let (config, effective) = identify_config(&options, measurements.len())?;
        Ok(Submission {
            request,
            measurements,
            config,
            effective,
        })
    }
}

/// The options both swarm solvers take (population, max_iterations,
/// velocity_limit), applied to `solver`.
fn swarm_options<S: SwarmConfig>(mut solver: S, o: &JobOptions) -> Result<S, ApiError> {
    if let Some(m) = o.population {
        solver = solver.with_population(m as usize)?;
    }
    if let Some(t) = o.max_iterations {
        solver = solver.with_max_iterations(t as usize)?;
    }
    if let Some(v) = o.velocity_limit {
        solver = solver.with_velocity_limit(v)?;
    }
    Ok(solver)
}

/// The procedure's settings from `options`, for a cycle of `samples`
/// samples, and the effective options.
pub fn identify_config(
    options: &JobOptions,
    samples: usize,
) -> Result<(IdentifyConfig, JobOptions), ApiError> {
    let o = options;
    if let Some(m) = o.population {
        if m > MAX_POPULATION {
            return Err(ApiError::invalid(
                "options.population",
                format!("must be at most {MAX_POPULATION}"),
            ));
        }
    }
    if let Some(t) = o.max_iterations {
        if t > MAX_ITERATIONS {
            return Err(ApiError::invalid(
                "options.max_iterations",
                format!("must be at most {MAX_ITERATIONS}"),
            ));
        }
    }
    if let Some(v) = o.velocity_limit {
        if v > MAX_VELOCITY_LIMIT {
            return Err(ApiError::invalid(
                "options.velocity_limit",
                format!("must be at most {MAX_VELOCITY_LIMIT} (the widest search box)"),
            ));
        }
    }
    for (field, range) in [
        ("options.inertia", o.inertia),
        ("options.cognitive", o.cognitive),
        ("options.social", o.social),
    ] {
        if range.is_some_and(|r| r.max > MAX_COEFFICIENT) {
            return Err(ApiError::invalid(
                field,
                format!("max must be at most {MAX_COEFFICIENT}"),
            ));
        }
    }
    let name = o.algorithm.unwrap_or(AlgorithmName::Cepso);
    let algorithm = match name {
        AlgorithmName::Cepso => {
            let mut c = swarm_options(Cepso::new(), o)?;
            if let Some(r) = o.inertia {
                c = c.with_inertia(r.min, r.max)?;
            }
            if let Some(r) = o.cognitive {
                c = c.with_cognitive(r.min, r.max)?;
            }
            if let Some(r) = o.social {
                c = c.with_social(r.min, r.max)?;
            }
            if let Some(on) = o.opposition {
                c = c.with_opposition(on);
            }
            if let Some(on) = o.boundary_rebound {
                c = c.with_boundary_rebound(on);
            }
            Algorithm::Cepso(c)
        }
        AlgorithmName::Pso => {
            for (field, given) in [
                ("options.inertia", o.inertia.is_some()),
                ("options.cognitive", o.cognitive.is_some()),
                ("options.social", o.social.is_some()),
                ("options.opposition", o.opposition.is_some()),
                ("options.boundary_rebound", o.boundary_rebound.is_some()),
            ] {
                if given {
                    return Err(ApiError::invalid(
                        field,
                        "applies to algorithm \"cepso\" only; \"pso\" uses the constant coefficients \
                         w = 0.7298, c1 = c2 = 1.49618 and clamps at the bounds",
                    ));
                }
            }
            Algorithm::Pso(swarm_options(Pso::new(), o)?)
        }
    };
    let mut config = IdentifyConfig::default().with_algorithm(algorithm);
    if let Some(b) = o.bounds_m {
        config = config.with_bounds(b.min, b.max)?;
    }
    if let Some(t) = o.tolerance_deg {
        config = config.with_tolerance(Some(t))?;
    }
    if let Some(n) = o.max_restarts {
        config = config.with_max_restarts(n as usize)?;
    }
    if let Some(r) = o.refine {
        config = config.with_refine(r);
    }
    let seed = o.seed.unwrap_or_else(draw_seed);
    config = config.with_seed(seed);

    let work = config.max_evaluations() as f64 * samples as f64;
    if work > MAX_WORK {
        return Err(ApiError::JobTooLarge(format!(
            "options: the job could take up to {work:.3e} model evaluations ((1 + max_restarts) x \
             evaluations per run x {samples} samples), more than the limit of {MAX_WORK:.0e}; \
             lower population, max_iterations or max_restarts"
        )));
    }
    let effective = effective_options(&config);
    Ok((config, effective))
}

/// The options that `config` stands for, every applicable field filled.
pub fn effective_options(config: &IdentifyConfig) -> JobOptions {
    let bounds = config.bounds();
    let common = JobOptions {
        tolerance_deg: config.tolerance_deg(),
        max_restarts: Some(config.max_restarts() as u32),
        bounds_m: Some(MinMax {
            min: bounds.lower()[0],
            max: bounds.upper()[0],
        }),
        refine: Some(config.refine()),
        seed: Some(config.seed()),
        ..JobOptions::default()
    };
    let pair = |r: crate::optimize::Range| {
        Some(MinMax {
            min: r.min,
            max: r.max,
        })
    };
    match config.algorithm() {
        Algorithm::Cepso(c) => JobOptions {
            algorithm: Some(AlgorithmName::Cepso),
            population: Some(c.population() as u32),
            max_iterations: Some(c.max_iterations() as u32),
            velocity_limit: Some(c.velocity_limit()),
            inertia: pair(c.inertia()),
            cognitive: pair(c.cognitive()),
            social: pair(c.social()),
            opposition: Some(c.opposition()),
            boundary_rebound: Some(c.boundary_rebound()),
            ..common
        },
        Algorithm::Pso(p) => JobOptions {
            algorithm: Some(AlgorithmName::Pso),
            population: Some(p.population() as u32),
            max_iterations: Some(p.max_iterations() as u32),
            velocity_limit: Some(p.velocity_limit()),
            ..common
        },
    }
}

/// A unit given by its six dimensions, checked to assemble and turn.
#[derive(Debug, Clone, Copy)]
pub struct Unit {
    /// Its kinematics (R, L, P, H, L_B).
    pub kinematics: Kinematics,
    /// L_A (m).
    pub front_arm: f64,
}

fn geometry_field(e: &GeometryError) -> String {
    let wire = |p: &str| format!("ssp.{p}_m");
    match e {
        GeometryError::NotFinite { parameter } | GeometryError::NotPositive { parameter, .. } => {
            wire(parameter)
        }
        GeometryError::Height { .. } => "ssp.height_m".to_string(),
        GeometryError::NotCrankRocker { .. } => "ssp".to_string(),
    }
}

impl TryFrom<&Ssp> for Unit {
    type Error = ApiError;

    fn try_from(s: &Ssp) -> Result<Self, ApiError> {
        for (field, value, max) in [
            ("ssp.crank_radius_m", s.crank_radius_m, MAX_CRANK_RADIUS_M),
            ("ssp.link_length_m", s.link_length_m, MAX_LENGTH_M),
            ("ssp.base_length_m", s.base_length_m, MAX_LENGTH_M),
            ("ssp.rear_arm_m", s.rear_arm_m, MAX_LENGTH_M),
            ("ssp.front_arm_m", s.front_arm_m, MAX_FRONT_ARM_M),
        ] {
            if !(value > 0.0 && value <= max) {
                return Err(ApiError::invalid(
                    field,
                    format!("must be greater than 0 and at most {max} m, got {value}"),
                ));
            }
        }
        if !(s.height_m >= 0.0 && s.height_m <= MAX_LENGTH_M) {
            return Err(ApiError::invalid(
                "ssp.height_m",
                format!("must be between 0 and {MAX_LENGTH_M} m, got {}", s.height_m),
            ));
        }
        let linkage = Linkage {
            crank_radius: s.crank_radius_m,
            link_length: s.link_length_m,
            base_length: s.base_length_m,
            height: s.height_m,
            rear_arm: s.rear_arm_m,
        };
        let kinematics =
            Kinematics::new(linkage).map_err(|e| ApiError::invalid(geometry_field(&e), e.to_string()))?;
        Ok(Unit {
            kinematics,
            front_arm: s.front_arm_m,
        })
    }
}

impl TryFrom<&SimulateRequest> for Synthetic {
    type Error = ApiError;

    /// The unit and sampling; the rest of the rules (sample count, noise
    /// levels, speed variation) are checked by [`Synthetic::generate`].
    fn try_from(r: &SimulateRequest) -> Result<Self, ApiError> {
        let unit = Unit::try_from(&r.ssp)?;
        check_well_id(r.well_id.as_deref(), "well_id")?;
        let start_phase_deg = r.start_phase_deg.unwrap_or(0.0);
        if !(0.0..=360.0).contains(&start_phase_deg) {
            return Err(ApiError::invalid(
                "start_phase_deg",
                format!("must be between 0 and 360 deg, got {start_phase_deg}"),
            ));
        }
        let noise = r.noise.unwrap_or_default();
        Ok(Synthetic {
            linkage: *unit.kinematics.linkage(),
            front_arm: unit.front_arm,
            samples: r.samples.map_or(PAPER_SAMPLES, |n| n as usize),
            start_phase_deg,
            speed_variation: r.speed_variation.unwrap_or(0.0),
            turns: 1.0,
            noise: Noise {
                beam_angle_deg: noise.beam_angle_deg,
                crank_angle_deg: noise.crank_angle_deg,
                displacement_m: noise.displacement_m,
            },
            seed: r.seed.unwrap_or(0),
        })
    }
}

/// What `POST /v1/kinematics` computes.
#[derive(Debug, Clone)]
pub enum KinematicsQuery {
    /// Forward model at these crank angles (rad).
    Forward(Vec<f64>),
    /// Inverse model (eq 10) at these beam angles (rad) and strokes.
    Inverse(Vec<(f64, Stroke)>),
}

/// A validated `POST /v1/kinematics`.
#[derive(Debug, Clone)]
pub struct KinematicsJob {
    /// The unit.
    pub unit: Unit,
    /// The angles.
    pub query: KinematicsQuery,
}

fn check_angles(field: &str, values: &[f64], lo: f64, hi: f64) -> Result<(), ApiError> {
    if values.is_empty() || values.len() > MAX_SAMPLES {
        return Err(ApiError::invalid(
            field,
            format!(
                "must have between 1 and {MAX_SAMPLES} angles, got {}",
                values.len()
            ),
        ));
    }
    for (i, v) in values.iter().enumerate() {
        if !(*v >= lo && *v <= hi) {
            return Err(ApiError::invalid(
                format!("{field}[{i}]"),
                format!("must be between {lo} and {hi} deg, got {v}"),
            ));
        }
    }
    Ok(())
}

impl TryFrom<KinematicsRequest> for KinematicsJob {
    type Error = ApiError;

    fn try_from(r: KinematicsRequest) -> Result<Self, ApiError> {
        let unit = Unit::try_from(&r.ssp)?;
        let query = match (r.crank_angle_deg, r.beam_angle_deg, r.stroke) {
            (Some(_), Some(_), _) => {
                return Err(ApiError::invalid(
                    "beam_angle_deg",
                    "give either crank_angle_deg (forward model) or beam_angle_deg with stroke (inverse model), not both",
                ))
            }
            (Some(_), None, Some(_)) => {
                return Err(ApiError::invalid(
                    "stroke",
                    "goes with beam_angle_deg; the forward model finds the stroke itself",
                ))
            }
            (None, None, Some(_)) => {
                return Err(ApiError::invalid("beam_angle_deg", "is required with stroke"));
            }
            (None, Some(_), None) => {
                return Err(ApiError::invalid(
                    "stroke",
                    "is required with beam_angle_deg: each beam angle occurs once on each stroke",
                ));
            }
            (Some(phi), None, None) => {
                check_angles("crank_angle_deg", &phi, 0.0, 360.0)?;
                KinematicsQuery::Forward(phi.iter().map(|p| p.to_radians()).collect())
            }
            (None, None, None) => {
                let n = (360.0 / DEFAULT_KINEMATICS_STEP_DEG) as usize;
                KinematicsQuery::Forward(
                    (0..n)
                        .map(|i| (i as f64 * DEFAULT_KINEMATICS_STEP_DEG).to_radians())
                        .collect(),
                )
            }
            (None, Some(theta), Some(stroke)) => {
                let b = crate::input::MAX_BEAM_ANGLE_DEG;
                check_angles("beam_angle_deg", &theta, -b, b)?;
                if stroke.len() != theta.len() {
                    return Err(ApiError::invalid(
                        "stroke",
                        format!(
                            "must have as many entries as beam_angle_deg ({}), got {}",
                            theta.len(),
                            stroke.len()
                        ),
                    ));
                }
                KinematicsQuery::Inverse(
                    theta
                        .iter()
                        .zip(stroke)
                        .map(|(t, s)| (t.to_radians(), s.into()))
                        .collect(),
                )
            }
        };
        Ok(KinematicsJob { unit, query })
    }
}

impl KinematicsJob {
    /// Evaluates the model (CPU work: run it on the worker pool).
    pub fn run(&self) -> super::wire::KinematicsResponse {
        let k = &self.unit.kinematics;
        let la = self.unit.front_arm;
        let points: Vec<(f64, f64)> = match &self.query {
            KinematicsQuery::Forward(phi) => phi.iter().map(|p| (*p, k.beam_angle(*p))).collect(),
            KinematicsQuery::Inverse(v) => v.iter().map(|(t, s)| (k.crank_angle(*t, *s), *t)).collect(),
        };
        let stroke = match &self.query {
            KinematicsQuery::Forward(_) => points.iter().map(|(p, _)| k.stroke_at(*p).into()).collect(),
            KinematicsQuery::Inverse(v) => v.iter().map(|(_, s)| (*s).into()).collect(),
        };
        super::wire::KinematicsResponse {
            crank_angle_deg: points.iter().map(|(p, _)| p.to_degrees()).collect(),
            beam_angle_deg: points.iter().map(|(_, t)| t.to_degrees()).collect(),
            stroke,
            polished_rod_position_m: points.iter().map(|(_, t)| k.displacement(*t, la)).collect(),
            torque_factor_m: points.iter().map(|(p, _)| k.torque_factor(*p, la)).collect(),
            stroke_length_m: k.stroke_length(la),
            tdc_crank_angle_deg: k.tdc_crank_angle().to_degrees(),
        }
    }
}

/// The wire result of an identification that took `elapsed_ms`.
pub fn job_result(id: &Identification, elapsed_ms: u64) -> JobResult {
    let l = &id.linkage;
    JobResult {
        ssp: IdentifiedSsp {
            crank_radius_m: l.crank_radius,
            link_length_m: l.link_length,
            base_length_m: l.base_length,
            height_m: l.height,
            rear_arm_m: l.rear_arm,
            front_arm_m: id.front_arm.as_ref().map(|f| f.front_arm),
        },
        objective_deg: id.objective_deg,
        tolerance_met: id.tolerance_met,
        restarts: id.restarts as u32,
        iterations: id.iterations as u64,
        evaluations: id.evaluations as u64,
        elapsed_ms,
        convergence: id.convergence.clone(),
        refined: id.refined,
        strokes_detected: id.strokes_detected,
        scale_factor: id.scale,
        warnings: id.warnings.clone(),
    }
}

/// The wire error of a failed identification.
pub fn job_error(e: &IdentifyError) -> JobError {
    let code = match e {
        IdentifyError::StrokeDetection => "stroke_detection_failed",
        IdentifyError::DegenerateScale(_) => "degenerate_scale",
    };
    JobError {
        code: code.to_string(),
        message: e.to_string(),
    }
}
