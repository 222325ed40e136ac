//! The identification procedure: from one record of measurements to the
//! structural size parameters, with their uncertainty and a verdict.
//!
//! Two presets ([`Preset`]):
//! - [`Preset::Field`] (the default, [`field`]): R fixed at R_m; the crank
//!   zero located from the data (the beam angle is highest at BDC) and both
//!   rotations tried unless declared; a CEPSO global stage over four lengths
//!   and the zero shift on a subsample of eq 11; a robust weighted fit of
//!   the beam angles with the zero free ([`beam_fit`]); L_A by a
//!   least-squares slope of eq 14.
//! - [`Preset::Paper`] ([`paper`]): exactly the paper's section 2.3.
//!
//! Both end the same way: standard errors and intervals from the Fisher
//! information at the result ([`uncertainty`]) and a verdict by documented
//! rules ([`quality`]).

pub mod beam_fit;
pub mod config;
mod field;
pub mod front_arm;
pub mod input;
pub mod lever;
pub mod objective;
mod paper;
pub mod quality;
pub mod settings;
pub mod stroke;
pub mod uncertainty;

use std::ops::ControlFlow;

pub use config::{Algorithm, GlobalObjective, IdentifyConfig, Preset, TooMuchWork};
pub use front_arm::{FrontArmEstimate, FrontArmMethod};
pub use input::{FrameSpec, InputError, Measurements, StrokeMeaning};
pub use lever::{LeverFinding, LeverSpec, Source};
pub use quality::{Quality, Verdict};
pub use settings::{AlgorithmKind, CepsoSettings, PsoSettings, Settings};
pub use uncertainty::Uncertainty;

use crate::model::{CrankFrame, Linkage};
use crate::optimize::{Observer, Termination};
use beam_fit::NoiseEstimate;

/// What the procedure's observer sees after every iteration of the global
/// stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdentifyProgress {
    /// Run number over the whole procedure (restarts and rotations), from 0.
    pub restart: usize,
    /// Iteration within the run, from 1.
    pub iteration: usize,
    /// Best objective so far in this run (deg, eq 11).
    pub best_objective_deg: f64,
}

/// The identified unit.
#[derive(Debug, Clone, PartialEq)]
pub struct Identification {
    /// The procedure that ran.
    pub preset: Preset,
    /// R, L, P, H, L_B (m); R equals R_m.
    pub linkage: Linkage,
    /// L_A, absent without displacement data.
    pub front_arm: Option<FrontArmEstimate>,
    /// The crank-angle sensor's frame in the paper's terms: the reading at
    /// the paper's phi = 0 (theta largest) and the paper's rotation; see
    /// [`Identification::unit_frame`] for the unit's own.
    pub frame: CrankFrame,
    /// The lever class and the tilt sensor's sign: `beam_angle_deg` of the
    /// record times `lever.beam_sign` is the paper's theta.
    pub lever: LeverFinding,
    /// Whether the reading at BDC was estimated (not declared).
    pub offset_estimated: bool,
    /// Whether the rotation was estimated (not declared).
    pub rotation_estimated: bool,
    /// Standard errors; absent when no working linkage could be assessed.
    pub uncertainty: Option<Uncertainty>,
    /// Noise of the two angle channels estimated from the residuals.
    pub noise: Option<NoiseEstimate>,
    /// The verdict and its reasons.
    pub quality: Quality,
    /// Things the caller should know: the verdict's reasons first.
    pub warnings: Vec<String>,
    /// f of eq 11 at the result over every sample (deg).
    pub objective_deg: f64,
    /// RMS of the beam-angle residuals of the inliers (deg).
    pub beam_rms_deg: Option<f64>,
    /// Samples rejected as outliers of the beam-angle fit, by index.
    pub outliers: Vec<usize>,
    /// The optimiser's best vector before scaling (m): xi_if of eq 15 for
    /// the paper preset; the same as `linkage` for the field preset.
    pub raw: Linkage,
    /// k = R_m / R_if of eq 15 (1 for the field preset).
    pub scale: f64,
    /// Whether the global stage reached `f <= Delta` (always true without
    /// a Delta).
    pub tolerance_met: bool,
    /// Runs of the global stage after the first (over both rotations).
    pub restarts: usize,
    /// Iterations of the global stage over all runs.
    pub iterations: usize,
    /// Objective evaluations of the global stage over all runs.
    pub evaluations: usize,
    /// Best objective after each iteration of the run that gave the result
    /// (deg): the convergence curve of the paper's Fig 6.
    pub convergence: Vec<f64>,
    /// Whether the beam-angle fit refined the global stage's result.
    pub refined: bool,
    /// How the global stage's last run ended.
    pub termination: Termination,
    /// Whether the strokes were derived from the data.
    pub strokes_detected: bool,
    /// Turns the record covers.
    pub turns: f64,
}

/// The crank-angle sensor's frame in the unit's own terms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnitFrame {
    /// The reading with the horsehead at its bottom dead centre (deg).
    pub bdc_reading_deg: f64,
    /// The direction readings increase in, seen with the well on the right.
    pub rotation: crate::model::Rotation,
}

impl Identification {
    /// The sensor's frame for the identified (or, where undetermined,
    /// Class I) unit: the reading at the horsehead's bottom and the
    /// rotation named with the well on the right.
    pub fn unit_frame(&self) -> UnitFrame {
        let class = self.lever.class_or_default();
        let bottom = crate::model::Kinematics::new(self.linkage)
            .map_or(0.0, |k| crate::model::lever::bottom_crank_angle(&k, class));
        UnitFrame {
            bdc_reading_deg: self.frame.to_reading(bottom),
            rotation: class.named_rotation(self.frame.rotation),
        }
    }

    /// The displacement sensor's noise (m), estimated from the spread of S
    /// about `L_A (theta_m - theta)` less the part the beam-angle noise
    /// explains (`L_A sigma_theta`).
    pub fn displacement_noise_m(&self) -> Option<f64> {
        let f = self.front_arm.as_ref()?;
        let beam = self
            .noise
            .map_or(0.0, |n| f.front_arm * n.beam_angle_deg.to_radians());
        Some(
            (f.residual_std_m * f.residual_std_m - beam * beam)
                .max(0.0)
                .sqrt(),
        )
    }
}

/// Why an identification could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IdentifyError {
    /// The strokes could not be derived from the data.
    #[error("could not locate the dead centres from the data: give cycle.stroke explicitly")]
    StrokeDetection,
    /// The optimiser ended at a crank radius of (almost) zero, so eq 15 has no
    /// finite scale.
    #[error("the identified crank radius is {0:e} m, too small to scale by eq 15; widen the bounds or check the data")]
    DegenerateScale(f64),
    /// The observer stopped the procedure.
    #[error("cancelled")]
    Cancelled,
    /// The settings cannot be used on this record.
    #[error("{0}")]
    Config(#[from] crate::optimize::ConfigError),
    /// The settings allow too many model evaluations on this record.
    #[error("{0}")]
    TooMuchWork(#[from] TooMuchWork),
    /// A state the procedure holds impossible was reached: named, so that
    /// it is reported (and can be fixed) rather than panicking a worker.
    #[error("internal inconsistency of the identification: {0}")]
    Internal(&'static str),
}

/// Runs the procedure of `config`'s preset on one record. The observer sees
/// every iteration of the global stage and can cancel.
pub fn identify(
    data: &Measurements,
    config: &IdentifyConfig,
    observer: &mut dyn Observer<IdentifyProgress>,
) -> Result<Identification, IdentifyError> {
    match config.preset() {
        Preset::Field => field::run(data, config, observer),
        Preset::Paper => paper::run(data, config, observer),
    }
}

/// How many readings of the record (rotation and tilt sign) `preset` fits
/// with the global stage: the factor of [`IdentifyConfig::check_work`].
pub fn readings_tried(data: &Measurements, preset: Preset) -> usize {
    match preset {
        Preset::Paper => 1,
        Preset::Field => field::readings(data).len(),
    }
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

/// The samples' indices sorted by reading, `k` of them picked evenly: a
/// subsample that covers the turn however many turns the record holds.
pub(crate) fn spread_in_phase(reading_deg: &[f64], k: usize) -> Vec<usize> {
    let n = reading_deg.len();
    if k >= n {
        return (0..n).collect();
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|a, b| reading_deg[*a].total_cmp(&reading_deg[*b]).then(a.cmp(b)));
    (0..k).map(|j| order[((2 * j + 1) * n) / (2 * k)]).collect()
}

/// The verdict's reasons, then the other warnings; first, since it
/// explains the rest, that the beam angles look like radians.
pub(crate) fn warnings(quality: &Quality, data: &Measurements, others: Vec<String>) -> Vec<String> {
    let mut w: Vec<String> = data.radians_warning().into_iter().collect();
    w.extend(quality.reasons.iter().cloned());
    if data.readings_decrease() {
        w.push(
            "The crank-angle readings decrease over time: the rotation reported is the direction in which \
             readings increase, so the unit turns the other way."
                .into(),
        );
    }
    w.extend(others);
    w
}
