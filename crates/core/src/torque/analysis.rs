//! One call for the whole analysis of a card: what the service's torque
//! endpoint will hand over ([`TorqueInput`]) and get back
//! ([`TorqueAnalysis`]). Every input is a validated type of this module;
//! the rules that relate them are checked here, and what the caller should
//! know but that does not stop the analysis (a load above the structure's
//! rating, an omitted inertia term, an estimated noise) is a warning.

use crate::identify::input::InputError;
use crate::shown::Shown;

use super::card::Card;
use super::counterbalance::{
    counterbalance_effect_n, counterbalance_effect_std_error_n, counterbalance_from_effect,
    fit_from_motor_power, ideal_counterbalance, CounterbalanceFit, CounterweightLayout, IdealCounterbalance,
    ImpliedCounterbalance, MotorPower, DEFAULT_MOTOR_EFFICIENCY,
};
use super::designation::{Designation, DESIGNATION_FIELD};
use super::envelope::{permissible_load, PermissibleLoad};
use super::net::add_rotary_torque;
use super::net::{net_torque, torque_table, Counterbalance, TorqueSample, TorqueUnit};
use super::peak::RotaryUncertainty;
use super::peak::{
    extremes, gearbox_loading, CrankAngleNoise, Extreme, GearboxLoading, LengthCovariance, TorqueUncertainty,
    CORNER_HALF_WINDOW_DEG, PEAK_HALF_WINDOW_DEG,
};
use super::rotary::{
    crank_speed_variation, fit_with_motions, rotary_torque, Motions, RotaryOptions, EFFICIENCY_PRIOR_STD,
    MAX_ROTARY_INERTIA_KG_M2, MIN_SPEED_VARIATION, ROTARY_INERTIA_PRIOR_KG_M2, UNTOLD_INERTIA_RELATIVE_ERROR,
};
use super::units::METRES_PER_INCH;
use super::work::{articulating_inertia_torque, crank_motion, work, CrankMotion, Work};

/// Largest declared load noise (N).
pub const MAX_LOAD_NOISE_N: f64 = 1.0e5;

/// Largest gearbox (N m) or structure (N) rating accepted: beyond the
/// largest catalogued units, so that a larger one is a unit error.
pub const MAX_RATING: f64 = 2.0e6;
/// Largest declared articulating inertia (kg m^2).
pub const MAX_ARTICULATING_INERTIA_KG_M2: f64 = 1.0e8;
/// Largest gap between consecutive crank angles (deg) below which the
/// peak is resolved; beyond it a warning says it may be missed.
pub const RESOLVED_STEP_DEG: f64 = 5.0;

/// Where the counterbalance comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum CounterbalanceSource {
    /// Declared: the unit's data sheet, or the counterweights' layout.
    Declared(Counterbalance),
    /// Estimated from the motor's power (Rowlan, McCoy and Podio's method
    /// 2), SU too if `fit_unbalance`.
    MotorPower {
        /// The power per sample and the efficiency.
        power: MotorPower,
        /// Whether to fit SU as well.
        fit_unbalance: bool,
        /// Whether the power's efficiency is declared; else, on a card with
        /// time stamps, it is fitted with the counterbalance
        /// ([`super::rotary`]), and on one without it is taken as given.
        efficiency_declared: bool,
    },
    /// From a counterbalance-effect test's reading (their method 3), with
    /// the crank's offset.
    Effect {
        /// The CBE (N).
        effect_n: f64,
        /// tau (deg).
        offset_deg: f64,
    },
    /// Implied by another fit of the record, with its uncertainty: the
    /// `load` method's fit of the crank's speed.
    Implied(ImpliedCounterbalance),
}

/// Everything the analysis of one card needs.
#[derive(Debug, Clone)]
pub struct TorqueInput {
    /// The unit: dimensions, class, rotation and SU.
    pub unit: TorqueUnit,
    /// Its API 11E designation, whose ratings are used unless declared.
    pub designation: Option<Designation>,
    /// The gear reducer's rating (N m), overriding the designation's.
    pub gearbox_rating_n_m: Option<f64>,
    /// The structure's rating (N), overriding the designation's.
    pub structure_rating_n: Option<f64>,
    /// The card.
    pub card: Card,
    /// The counterbalance.
    pub counterbalance: CounterbalanceSource,
    /// The covariance of the identified lengths, if they are uncertain.
    pub geometry_covariance: Option<LengthCovariance>,
    /// The load channel's noise (N), if known; else estimated from the
    /// card.
    pub load_noise_n: Option<f64>,
    /// The noise of the crank-angle readings the card's angles come from
    /// (deg), as the identification estimates it; `None` when the angles
    /// are taken as exact.
    pub crank_angle_noise_deg: Option<f64>,
    /// The articulating inertia about the centre bearing (kg m^2), if
    /// known; with time stamps it adds the articulating-inertia torque.
    pub articulating_inertia_kg_m2: Option<f64>,
    /// The rotating inertia reduced to the crank (cranks, counterweights,
    /// and the sheaves and rotor through the drive ratio squared, kg m^2),
    /// if known; with time stamps its torque `J epsilon` joins the net
    /// torque, and with motor power and no declared J it is fitted.
    pub rotary_inertia_kg_m2: Option<f64>,
    /// The crank's speed (strokes per minute) for a card without time
    /// stamps, taken as constant.
    pub strokes_per_minute: Option<f64>,
    /// The counterweights' layout, to say where to move them.
    pub counterweights: Option<CounterweightLayout>,
    /// J and its standard error (kg m^2) as another fit of the record
    /// implies it (the `load` method's lag), taken with time stamps when
    /// J is neither declared nor fitted from the motor's power.
    pub implied_rotary_inertia_kg_m2: Option<(f64, f64)>,
}

impl TorqueInput {
    /// The input of `card` on `unit` with `counterbalance` and nothing
    /// else known: no designation or ratings, the lengths exact, the load's
    /// noise estimated from the card, the crank angles exact, no inertia,
    /// speed or counterweights declared. Callers set the fields they know.
    pub fn new(unit: TorqueUnit, card: Card, counterbalance: CounterbalanceSource) -> Self {
        TorqueInput {
            unit,
            designation: None,
            gearbox_rating_n_m: None,
            structure_rating_n: None,
            card,
            counterbalance,
            geometry_covariance: None,
            load_noise_n: None,
            crank_angle_noise_deg: None,
            articulating_inertia_kg_m2: None,
            rotary_inertia_kg_m2: None,
            strokes_per_minute: None,
            counterweights: None,
            implied_rotary_inertia_kg_m2: None,
        }
    }
}

/// The counterbalance the analysis used and what it says.
#[derive(Debug, Clone, PartialEq)]
pub struct CounterbalanceReport {
    /// M and tau used.
    pub used: Counterbalance,
    /// The fit, when estimated from motor power.
    pub fit: Option<CounterbalanceFit>,
    /// The implied counterbalance, when it is the one used.
    pub implied: Option<ImpliedCounterbalance>,
    /// SU used (N): the unit's, or the fitted one.
    pub structural_unbalance_n: f64,
    /// The counterbalance effect, the polished-rod load the counterweights
    /// balance at 90 deg (N).
    pub effect_n: Option<f64>,
    /// Its standard error (N), for a fitted counterbalance.
    pub effect_std_error_n: Option<f64>,
    /// The counterweights' moment from their layout (N m), when given.
    pub layout_moment_n_m: Option<f64>,
}

/// The ideal counterbalance and how to get there.
#[derive(Debug, Clone, PartialEq)]
pub struct IdealReport {
    /// M, the peak it gives and the change from the present M.
    pub ideal: IdealCounterbalance,
    /// The counterbalance effect of the ideal M (N).
    pub effect_n: Option<f64>,
    /// How far to move every counterweight along the crank (m, outward
    /// positive), when the layout is given: the layout's assumption that
    /// all weights move together, in line with the crank's offset.
    pub counterweight_shift_m: Option<f64>,
}

/// The rotary inertia the net torque includes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotaryReport {
    /// J used (kg m^2).
    pub inertia_kg_m2: f64,
    /// Its standard error (kg m^2), when fitted from motor power; `None`
    /// when declared.
    pub std_error_kg_m2: Option<f64>,
    /// The largest |J epsilon| (N m).
    pub largest_torque_n_m: f64,
    /// The largest |J epsilon| in % of the largest |net torque|.
    pub share_percent: f64,
    /// The crank's speed variation, (largest - smallest) / (2 mean), of
    /// the smoothed speed.
    pub speed_variation: f64,
    /// Whether J is the one another fit of the record implies
    /// ([`TorqueInput::implied_rotary_inertia_kg_m2`]).
    pub implied: bool,
}

/// The analysis of one card.
#[derive(Debug, Clone, PartialEq)]
pub struct TorqueAnalysis {
    /// The torque per sample.
    pub samples: Vec<TorqueSample>,
    /// The torque every 15 deg.
    pub table: Vec<TorqueSample>,
    /// The peak net torque.
    pub peak: Extreme,
    /// The minimum net torque.
    pub minimum: Extreme,
    /// The gear reducer's loading; `None` without a gearbox rating (none
    /// declared and no designation).
    pub loading: Option<GearboxLoading>,
    /// The structure's rating used (N), if any.
    pub structure_rating_n: Option<f64>,
    /// The card's largest load in % of the structure's rating.
    pub structure_loading_percent: Option<f64>,
    /// The counterbalance.
    pub counterbalance: CounterbalanceReport,
    /// The ideal counterbalance.
    pub ideal: IdealReport,
    /// The permissible load envelope (API Spec 11E), which the gearbox
    /// rating bounds; `None` without one.
    pub envelope: Option<PermissibleLoad>,
    /// Work and power.
    pub work: Work,
    /// The load noise used (N).
    pub load_noise_n: f64,
    /// Whether it was estimated from the card.
    pub load_noise_estimated: bool,
    /// Whether the articulating-inertia torque is in the net torque.
    pub inertia_included: bool,
    /// The rotary inertia's torque, where it is in the net torque.
    pub rotary: Option<RotaryReport>,
    /// What the caller should know.
    pub warnings: Vec<String>,
}

pub(crate) fn check_optional(
    field: &'static str,
    v: Option<f64>,
    lo: f64,
    hi: f64,
    unit: &str,
) -> Result<(), InputError> {
    match v {
        Some(x) if !(x.is_finite() && x >= lo && x <= hi) => Err(InputError::new(
            field,
            format!("must be between {lo} and {hi} {unit}, got {}", Shown(x)),
        )),
        _ => Ok(()),
    }
}

/// Analyses one card: API Spec 11E's net torque with its uncertainty, the
/// counterbalance, the permissible load, work and power.
pub fn analyse(input: &TorqueInput) -> Result<TorqueAnalysis, InputError> {
    check_inputs(input)?;
    let mut warnings = designation_warnings(input);
    let ratings = Ratings::of(input);
    let mut drive = Drive::of(input, &mut warnings);
    let balance = Balance::of(input, &mut drive, &mut warnings)?;
    let net = Net::of(input, &balance, &drive, ratings.gearbox, &mut warnings);
    let structure_loading_percent = card_warnings(&input.card, ratings.structure, &mut warnings);
    let ideal = ideal_report(input, &balance, &net.samples, &mut warnings);
    let unit = &balance.unit;
    let envelope = ratings
        .gearbox
        .map(|rating| permissible_load(unit, &input.card, &net.samples, &balance.used, rating));
    match &envelope {
        Some(envelope) => {
            let crossings = envelope.above.len() + envelope.below.len();
            if crossings > 0 {
                warnings.push(format!(
                    "{crossings} samples of the card lie outside the permissible load envelope ({} above, {} \
                     below).",
                    envelope.above.len(),
                    envelope.below.len()
                ));
            }
        }
        None => warnings.push(
            "No gearbox rating was given (gearbox_rating_n_m, or the unit's api_designation): the net torque and \
             the counterbalance are reported, the gear reducer's loading and the permissible load envelope are \
             not."
                .to_string(),
        ),
    }
    let mut work = work(unit, &input.card, &net.samples);
    if work.strokes_per_minute.is_none() {
        if let Some(spm) = input.strokes_per_minute {
            work.strokes_per_minute = Some(spm);
            work.polished_rod_power_w = Some(work.polished_rod_work_per_stroke_j * spm / 60.0);
        }
    }
    let effect_std_error_n = balance
        .covariance()
        .and_then(|c| counterbalance_effect_std_error_n(&balance.unit, &c));
    let Balance {
        unit,
        used,
        fit,
        implied,
    } = balance;
    Ok(TorqueAnalysis {
        samples: net.samples,
        table: net.table,
        peak: net.peak,
        minimum: net.minimum,
        loading: net.loading,
        structure_rating_n: ratings.structure,
        structure_loading_percent,
        counterbalance: CounterbalanceReport {
            used,
            effect_n: counterbalance_effect_n(&unit, &used),
            effect_std_error_n,
            fit,
            implied,
            structural_unbalance_n: unit.structural_unbalance_n(),
            layout_moment_n_m: input.counterweights.as_ref().map(CounterweightLayout::moment_n_m),
        },
        ideal,
        envelope,
        work,
        load_noise_n: net.load_noise_n,
        load_noise_estimated: net.load_noise_estimated,
        inertia_included: drive.inertia.is_some(),
        rotary: net.rotary,
        warnings,
    })
}

/// The ranges of the optional numbers.
fn check_inputs(input: &TorqueInput) -> Result<(), InputError> {
    check_optional(
        "gearbox_rating_n_m",
        input.gearbox_rating_n_m,
        1.0,
        MAX_RATING,
        "N m",
    )?;
    check_optional(
        "structure_rating_n",
        input.structure_rating_n,
        1.0,
        MAX_RATING,
        "N",
    )?;
    check_optional("load_noise_n", input.load_noise_n, 0.0, MAX_LOAD_NOISE_N, "N")?;
    check_optional(
        "articulating_inertia_kg_m2",
        input.articulating_inertia_kg_m2,
        0.0,
        MAX_ARTICULATING_INERTIA_KG_M2,
        "kg m^2",
    )?;
    check_optional(
        "rotary_inertia_kg_m2",
        input.rotary_inertia_kg_m2,
        0.0,
        MAX_ROTARY_INERTIA_KG_M2,
        "kg m^2",
    )?;
    check_optional(
        "strokes_per_minute",
        input.strokes_per_minute,
        0.1,
        30.0,
        "strokes per minute",
    )
}

/// What a designation that disagrees with the unit makes worth saying.
fn designation_warnings(input: &TorqueInput) -> Vec<String> {
    let mut warnings = Vec::new();
    let Some(d) = &input.designation else {
        return warnings;
    };
    // A designation is typed by hand from a nameplate or a catalogue;
    // the unit's class (declared, or identified from the record) is
    // what the torque factors follow, and the designation still gives
    // the ratings.
    if d.class() != input.unit.class() {
        warnings.push(format!(
            "{d} designates a Class {} unit, but the unit is Class {}: the torque follows the unit's class; \
             check {DESIGNATION_FIELD} or unit_class.",
            d.class().as_str(),
            input.unit.class().as_str()
        ));
    }
    let stroke = input.unit.motion().stroke_length();
    // Catalogues round the stroke they designate; 3 % more is a
    // different unit or a wrong dimension.
    if stroke > 1.03 * d.stroke_m() {
        warnings.push(format!(
            "The unit's stroke, {:.1} in, is longer than the {d}'s longest ({} in): check the dimensions or the \
             designation.",
            stroke / METRES_PER_INCH,
            d.stroke_in()
        ));
    }
    warnings
}

/// The ratings used: declared, else the designation's (API Spec 11E).
struct Ratings {
    /// The gear reducer's (N m), if any.
    gearbox: Option<f64>,
    /// The structure's (N), if any.
    structure: Option<f64>,
}

impl Ratings {
    fn of(input: &TorqueInput) -> Self {
        let gearbox = input
            .gearbox_rating_n_m
            .or(input.designation.map(|d| d.peak_torque_rating_n_m()));
        let structure = input
            .structure_rating_n
            .or(input.designation.map(|d| d.structure_rating_n()));
        Ratings { gearbox, structure }
    }
}

/// The crank's speed and the inertia torques.
struct Drive {
    /// Per sample (rad/s): from time stamps, or declared and constant.
    speed: Option<Vec<f64>>,
    /// Per sample (N m), with time stamps and a declared inertia.
    inertia: Option<Vec<f64>>,
    /// The crank's motion, with time stamps.
    motion: Option<CrankMotion>,
    /// The motions the fit from motor power takes, with time stamps.
    motions: Option<Motions>,
    /// J used and its standard error (kg m^2), declared or fitted.
    rotary: Option<(f64, Option<f64>)>,
    /// J's covariance with `(M cos tau, M sin tau, SU)`, when fitted.
    rotary_covariance: [f64; 3],
    /// Whether J is the implied one.
    rotary_implied: bool,
}

impl Drive {
    fn of(input: &TorqueInput, warnings: &mut Vec<String>) -> Self {
        let card = &input.card;
        let fitted = matches!(input.counterbalance, CounterbalanceSource::MotorPower { .. });
        // The fit from motor power needs J's regressor too; its smoother's
        // motion is the one the speed comes from, computed once.
        let motions = if fitted { Motions::of(card) } else { None };
        let motion = match &motions {
            Some(m) => Some(m.motion().clone()),
            None => crank_motion(card),
        };
        let speed: Option<Vec<f64>> = match (&motion, input.strokes_per_minute) {
            (Some(m), _) => Some(m.speed_rad_s.clone()),
            (None, Some(spm)) => Some(vec![spm * std::f64::consts::TAU / 60.0; card.len()]),
            (None, None) => None,
        };
        let inertia = match (input.articulating_inertia_kg_m2, &motion) {
            (Some(i), Some(m)) => Some(articulating_inertia_torque(&input.unit, card, m, i)),
            (Some(_), None) => {
                warnings.push(
                    "The articulating-inertia torque is omitted: it needs the crank's acceleration, and the card has \
                     no time stamps."
                        .into(),
                );
                None
            }
            (None, _) => {
                warnings.push(
                    "The articulating-inertia torque is omitted: no articulating inertia was declared."
                        .into(),
                );
                None
            }
        };
        let rotary = match (input.rotary_inertia_kg_m2, &motion) {
            (Some(j), Some(_)) => Some((j, None)),
            (Some(_), None) => {
                warnings.push(
                    "The rotary-inertia torque is omitted: it needs the crank's acceleration, and the card has no \
                     time stamps."
                        .into(),
                );
                None
            }
            (None, Some(_)) if !fitted => match input.implied_rotary_inertia_kg_m2 {
                Some((j, se)) => {
                    warnings.push(format!(
                        "No rotary_inertia_kg_m2 was declared and the record has no motor power: the rotary-inertia \
                         torque takes J = {j:.0} +- {se:.0} kg m^2, which the load method's fit of the crank's speed \
                         implies (its lag's time constant), its uncertainty in the net torque's intervals."
                    ));
                    Some((j, Some(se)))
                }
                None => {
                    warnings.push(
                        "The rotary-inertia torque is omitted: no rotary_inertia_kg_m2 was declared, and without \
                         motor power it cannot be estimated."
                            .into(),
                    );
                    None
                }
            },
            _ => None,
        };
        Drive {
            speed,
            inertia,
            motion,
            motions,
            rotary_implied: rotary.is_some() && input.rotary_inertia_kg_m2.is_none(),
            rotary,
            rotary_covariance: [0.0; 3],
        }
    }
}

/// The counterbalance used and the unit with the SU used.
struct Balance {
    unit: TorqueUnit,
    used: Counterbalance,
    /// The fit, when estimated from motor power.
    fit: Option<CounterbalanceFit>,
    /// The implied counterbalance, when it is the one used.
    implied: Option<ImpliedCounterbalance>,
}

impl Balance {
    fn of(input: &TorqueInput, drive: &mut Drive, warnings: &mut Vec<String>) -> Result<Self, InputError> {
        let mut unit = input.unit;
        let implied = match &input.counterbalance {
            CounterbalanceSource::Implied(i) => Some(*i),
            _ => None,
        };
        let (used, fit) = match &input.counterbalance {
            CounterbalanceSource::Declared(c) => (*c, None),
            CounterbalanceSource::Implied(i) => {
                let (lo, hi) = i.interval_moment_n_m();
                warnings.push(format!(
                    "No counterbalance was declared and the record has no motor power: the torque takes the one the \
                     load method's fit of the crank's speed implies, a maximum moment of {:.0} N m (95 % interval \
                     {lo:.0} to {hi:.0}) at an offset of {:.1} deg ({}), its uncertainty in the net torque's \
                     intervals. Declare counterbalance if it is measured.",
                    i.counterbalance.max_moment_n_m(),
                    i.counterbalance.offset_deg(),
                    match i.std_error_offset_deg {
                        Some(se) => format!("+- {se:.1} deg, estimated"),
                        None => "declared".to_string(),
                    }
                ));
                (i.counterbalance, None)
            }
            CounterbalanceSource::Effect { effect_n, offset_deg } => {
                (counterbalance_from_effect(&unit, *effect_n, *offset_deg)?, None)
            }
            CounterbalanceSource::MotorPower {
                power,
                fit_unbalance,
                efficiency_declared,
            } => {
                let speed = drive.speed.as_ref().ok_or_else(|| {
                    InputError::new(
                        "cycle.time_s",
                        "is needed to turn motor power into torque, or declare strokes_per_minute",
                    )
                })?;
                let fit = if let Some(motions) = &drive.motions {
                    let r = fit_with_motions(
                        &unit,
                        &input.card,
                        power,
                        &RotaryOptions {
                            inertia_kg_m2: input.rotary_inertia_kg_m2,
                            efficiency_declared: *efficiency_declared,
                            fit_unbalance: *fit_unbalance,
                            articulating_inertia_kg_m2: input.articulating_inertia_kg_m2,
                        },
                        motions,
                    )?;
                    rotary_warnings(&r.fit, &r.motion, warnings);
                    let variation = crank_speed_variation(&r.motion);
                    if input.rotary_inertia_kg_m2.is_none() && variation < MIN_SPEED_VARIATION {
                        let (lo, hi) = ROTARY_INERTIA_PRIOR_KG_M2;
                        warnings.push(format!(
                            "The record cannot tell the rotary inertia: the crank's speed varies by only {:.2} % \
                             (below {:.0} %), so J is taken as {:.0} +- {:.0} kg m^2 (the range {lo:.0} to {hi:.0} \
                             kg m^2 of pumping units' drives, uniform), its uncertainty in the counterbalance's and \
                             the net torque's intervals. Declare rotary_inertia_kg_m2 to narrow them.",
                            100.0 * variation,
                            100.0 * MIN_SPEED_VARIATION,
                            0.5 * (lo + hi),
                            (hi - lo) / 12f64.sqrt()
                        ));
                    }
                    if let Some(rf) = r.fit.rotary {
                        drive.rotary = Some((rf.inertia_kg_m2, rf.std_error_kg_m2));
                        drive.rotary_covariance = rf.covariance_with_counterbalance;
                    }
                    r.fit
                } else {
                    if !*efficiency_declared {
                        warnings.push(format!(
                            "No motor_efficiency was given: {} is taken. The estimated counterbalance moment \
                             scales with it; give the motor and drive's efficiency, or time stamps to estimate it.",
                            power.efficiency()
                        ));
                    }
                    fit_from_motor_power(
                        &unit,
                        &input.card,
                        power,
                        speed,
                        drive.inertia.as_deref(),
                        *fit_unbalance,
                    )?
                };
                if let Some(se) = fit.std_error_unbalance_n {
                    if se > fit.structural_unbalance_n.abs() {
                        warnings.push(format!(
                            "The structural unbalance fitted from motor power, {:.0} N, has a standard error of \
                             {se:.0} N: the motor's torque hardly tells it from the counterbalance. Declare SU if \
                             it is published.",
                            fit.structural_unbalance_n
                        ));
                    }
                    unit = unit.with_structural_unbalance(fit.structural_unbalance_n)?;
                }
                (fit.counterbalance, Some(fit))
            }
        };
        if let Some(layout) = &input.counterweights {
            let m = layout.moment_n_m();
            if (m - used.max_moment_n_m()).abs() > 0.05 * used.max_moment_n_m().max(1.0) {
                warnings.push(format!(
                    "The counterweights' layout gives a moment of {m:.0} N m, {:.0} % off the counterbalance used \
                     ({:.0} N m).",
                    100.0 * (m / used.max_moment_n_m() - 1.0),
                    used.max_moment_n_m()
                ));
            }
        }
        Ok(Balance {
            unit,
            used,
            fit,
            implied,
        })
    }

    /// The covariance of `(M cos tau, M sin tau, SU)`, when estimated.
    fn covariance(&self) -> Option<[[f64; 3]; 3]> {
        self.fit
            .as_ref()
            .map(|f| f.covariance)
            .or(self.implied.map(|i| i.covariance()))
    }
}

/// The net torque (API Spec 11E), its extremes with their uncertainty and
/// the gear reducer's loading.
struct Net {
    samples: Vec<TorqueSample>,
    table: Vec<TorqueSample>,
    peak: Extreme,
    minimum: Extreme,
    loading: Option<GearboxLoading>,
    load_noise_n: f64,
    load_noise_estimated: bool,
    rotary: Option<RotaryReport>,
}

impl Net {
    fn of(
        input: &TorqueInput,
        balance: &Balance,
        drive: &Drive,
        rating: Option<f64>,
        warnings: &mut Vec<String>,
    ) -> Self {
        let (unit, card, used) = (&balance.unit, &input.card, &balance.used);
        let mut samples = net_torque(unit, card, used, drive.inertia.as_deref());
        let mut table = torque_table(unit, card, used, drive.inertia.as_deref());
        let rotary_torque = match (drive.rotary, &drive.motion) {
            (Some((j, _)), Some(m)) => {
                let per_sample = rotary_torque(j, m);
                add_rotary_torque(card, &mut samples, &mut table, &per_sample);
                Some(per_sample)
            }
            _ => None,
        };
        let rotary = match (drive.rotary, &drive.motion, &rotary_torque) {
            (Some((j, se)), Some(m), Some(per_sample)) => {
                let largest = per_sample.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
                let peak = samples.iter().fold(0.0_f64, |a, s| a.max(s.net_torque_n_m.abs()));
                Some(RotaryReport {
                    inertia_kg_m2: j,
                    std_error_kg_m2: se,
                    largest_torque_n_m: largest,
                    share_percent: if peak > 0.0 { 100.0 * largest / peak } else { 0.0 },
                    speed_variation: crank_speed_variation(m),
                    implied: drive.rotary_implied,
                })
            }
            _ => None,
        };
        let (load_noise_n, load_noise_estimated) = match input.load_noise_n {
            Some(n) => (n, false),
            None => (card.load_noise_n(), true),
        };
        let counterbalance_covariance = balance.covariance();
        let uncertainty = TorqueUncertainty {
            geometry: input.geometry_covariance.as_ref(),
            load_noise_n,
            crank_angle_noise: input
                .crank_angle_noise_deg
                .filter(|n| n.is_finite() && *n > 0.0)
                .map(|std_dev_deg| CrankAngleNoise { std_dev_deg }),
            counterbalance: counterbalance_covariance.as_ref(),
            rotary: match (drive.rotary, &drive.motion) {
                (Some((_, Some(se))), Some(m)) => Some(RotaryUncertainty {
                    acceleration_rad_s2: &m.acceleration_rad_s2,
                    variance: se * se,
                    covariance_with_counterbalance: drive.rotary_covariance,
                }),
                _ => None,
            },
        };
        let (peak, minimum) = extremes(unit, card, &samples, &uncertainty);
        let loading = rating.map(|r| gearbox_loading(&peak, &minimum, r));
        for (e, what, sample) in [(&peak, "peak", "largest"), (&minimum, "minimum", "smallest")] {
            if let Some(c) = &e.corner {
                warnings.push(format!(
                    "The net torque's {what} near {:.0} deg is a corner (as where the valves act) that the quadratic \
                     over +-{PEAK_HALF_WINDOW_DEG:.0} deg rounds off to {:.0} N m: a quadratic with a kink over \
                     +-{CORNER_HALF_WINDOW_DEG:.0} deg measured it, {:.0} N m +- {:.0}. A record whose noise hides \
                     the corner gets the quadratic's value, so compare a well's records by the trend of both.",
                    e.crank_angle_deg, c.quadratic_n_m, e.net_torque_n_m, e.std_error_n_m
                ));
            }
            if let Some(m) = e.misfit_n_m {
                warnings.push(format!(
                    "The net torque's {what} near {:.0} deg is sharper than the {} that measures it (a corner, as \
                     where the valves act): the samples there stray from it by {m:.0} N m beyond their noise, so \
                     the estimate, {:.0} N m, and its interval round the corner off. The card's {sample} sample is \
                     {:.0} N m.",
                    e.crank_angle_deg,
                    match e.corner {
                        Some(_) => format!("kinked quadratic over +-{CORNER_HALF_WINDOW_DEG:.0} deg"),
                        None => format!("quadratic over +-{PEAK_HALF_WINDOW_DEG:.0} deg"),
                    },
                    e.net_torque_n_m,
                    e.sample_net_torque_n_m
                ));
            }
        }
        if let Some(loading) = loading.filter(|l| l.loading_percent > 100.0) {
            warnings.push(format!(
                "The gear reducer is loaded to {:.0} % of its rating ({:.0} N m): the probability that the net \
                 torque exceeds it is {:.2}.",
                loading.loading_percent, loading.rating_n_m, loading.probability_exceeds
            ));
        }
        Net {
            samples,
            table,
            peak,
            minimum,
            loading,
            load_noise_n,
            load_noise_estimated,
            rotary,
        }
    }
}

/// What a fit with the rotary inertia makes worth saying: a J or an
/// efficiency the record hardly tells.
fn rotary_warnings(fit: &CounterbalanceFit, motion: &CrankMotion, warnings: &mut Vec<String>) {
    // Below the least speed variation J is the prior's, said apart.
    let told = crank_speed_variation(motion) >= MIN_SPEED_VARIATION;
    if let Some(r) = fit.rotary.filter(|_| told) {
        if let Some(se) = r.std_error_kg_m2 {
            if !(r.inertia_kg_m2 > 0.0 && se <= UNTOLD_INERTIA_RELATIVE_ERROR * r.inertia_kg_m2) {
                warnings.push(format!(
                    "The record hardly tells the rotary inertia: J = {:.0} +- {se:.0} kg m^2 at a crank speed varying \
                     by {:.1} %. Its uncertainty is in the counterbalance's interval; declare rotary_inertia_kg_m2 if \
                     it is known.",
                    r.inertia_kg_m2,
                    100.0 * crank_speed_variation(motion)
                ));
            }
        }
    }
    let e = fit.efficiency;
    if let (Some(se), Some(data_se)) = (e.std_error, e.data_std_error) {
        if data_se > 0.5 * EFFICIENCY_PRIOR_STD {
            warnings.push(format!(
                "No motor_efficiency was given and the record hardly tells it: {:.3} +- {se:.3} is taken, mostly the \
                 default of {DEFAULT_MOTOR_EFFICIENCY} +- {EFFICIENCY_PRIOR_STD}, and its uncertainty is in the \
                 counterbalance's interval. Give the motor and drive's efficiency.",
                e.efficiency
            ));
        }
    }
}

/// What the card itself makes worth saying: a load above the structure's
/// rating, negative loads, crank angles too far apart. Returns the largest
/// load in % of the structure's rating.
fn card_warnings(card: &Card, structure: Option<f64>, warnings: &mut Vec<String>) -> Option<f64> {
    let (largest_index, largest) =
        card.load_n()
            .iter()
            .copied()
            .enumerate()
            .fold(
                (0, f64::NEG_INFINITY),
                |best, (i, w)| if w > best.1 { (i, w) } else { best },
            );
    let structure_loading_percent = structure.map(|s| 100.0 * largest / s);
    if let (Some(s), Some(p)) = (structure, structure_loading_percent) {
        if p > 100.0 {
            warnings.push(format!(
                "The card's largest polished-rod load, {largest:.0} N at sample {largest_index}, exceeds the \
                 structure's rating of {s:.0} N ({p:.0} %)."
            ));
        }
    }
    let negative = card.load_n().iter().filter(|w| **w < 0.0).count();
    if negative > 0 {
        warnings.push(format!(
            "{negative} samples carry a negative polished-rod load: rods in compression at the polished rod, or a \
             load cell's offset."
        ));
    }
    let widest = card
        .unwrapped_deg()
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(0.0, f64::max);
    if widest > RESOLVED_STEP_DEG {
        warnings.push(format!(
            "The card's crank angles are up to {widest:.1} deg apart: a sharp peak of the net torque between samples \
             may be missed."
        ));
    }
    structure_loading_percent
}

/// The ideal counterbalance and, with the counterweights' layout, how far
/// to move them.
fn ideal_report(
    input: &TorqueInput,
    balance: &Balance,
    samples: &[TorqueSample],
    warnings: &mut Vec<String>,
) -> IdealReport {
    let used = &balance.used;
    let ideal = ideal_counterbalance(samples, used);
    let counterweight_shift_m = input.counterweights.as_ref().map(|layout| {
        let shift = layout.shift_for(ideal.max_moment_n_m);
        if let Err(e) = layout.moved(shift) {
            warnings.push(format!(
                "The ideal counterbalance needs every counterweight moved {:.3} m, which {e}.",
                shift
            ));
        }
        shift
    });
    IdealReport {
        effect_n: counterbalance_effect_n(&balance.unit, &used.with_moment(ideal.max_moment_n_m)),
        ideal,
        counterweight_shift_m,
    }
}
