//! The tool routes' bodies to the numeric core, and back.

use bpu_ssp_core::shown::Shown;
use std::f64::consts::TAU;

use bpu_ssp_core::identify::input::{MAX_BEAM_ANGLE_DEG, MAX_DISPLACEMENT_M, MAX_SAMPLES};
use bpu_ssp_core::model::api11e::{broken_grashof_rule_in_letters, inches, metres, METRES_PER_INCH};
use bpu_ssp_core::model::linkage::{MAX_LENGTH_M, MIN_LENGTH_M};
use bpu_ssp_core::model::{
    CrankAngleReference, CrankFrame, Kinematics, LeverClass, Linkage, PumpingUnit, Rotation, Stroke,
    TiltConvention, UnitError, UnitMotion, UnitType,
};
use bpu_ssp_core::synthetic::{Imperfections, Noise, Spikes, Synthetic, SyntheticCycle, PAPER_SAMPLES};
use bpu_ssp_core::torque::analysis::{MAX_LOAD_NOISE_N, MAX_RATING};
use bpu_ssp_core::torque::card::{MAX_LOAD_N, MIN_CARD_SAMPLES};
use bpu_ssp_core::torque::channels::MAX_POWER_NOISE_FRACTION;
use bpu_ssp_core::torque::counterbalance::counterbalance_from_effect;
use bpu_ssp_core::torque::net::torque_at;
use bpu_ssp_core::torque::rod_string::{
    FLUID_DENSITY_RANGE_KG_M3, MAX_DAMPING_PER_S, MAX_HEAD_PRESSURE_PA, MAX_SECTIONS, MAX_STRING_LENGTH_M,
    MIN_SECTION_LENGTH_M, PLUNGER_DIAMETER_RANGE_M, ROD_DIAMETER_RANGE_M,
};
use bpu_ssp_core::torque::units::newton_metres;
use bpu_ssp_core::torque::LoadChannelsRecord;
use bpu_ssp_core::torque::{
    load_channels, Counterbalance, Designation, LoadModel, RodSection, RodString, Simulation, TorqueUnit,
    Well,
};

use bpu_ssp_core::crank_reading::MAX_DRIVE_RATIO;
use bpu_ssp_core::drive::record::{mean_net_torque_n_m, sized_drive, DriveRecord, MAX_SPEED_NOISE_FRACTION};
use bpu_ssp_core::drive::{
    Drive, DriveError, InductionMotor, MAX_RATED_POWER_W, MAX_SYNCHRONOUS_RPM, MIN_EFFICIENCY,
    MIN_SYNCHRONOUS_RPM,
};
use bpu_ssp_core::torque::LoadCurve;

use super::job_request::{check_seed, check_well_id};
use crate::channels::Channels;
use crate::http::channels::ChannelValues;
use crate::http::error::ApiError;
use crate::http::wire::torque::CounterbalanceSpec;
use crate::http::wire::{
    Api11eIn, CrankAngleReferenceName, Cycle, JobRequest, KinematicsRequest, KinematicsResponse, MotorSpec,
    RotationName, SensorSetName, SimulateRequest, SimulatedDrive, SimulatedLoad, Ssp, TorqueFactorRow,
    KINEMATICS_GEOMETRY,
};

/// Crank angles of `POST /v1/kinematics` without any: every 15 deg.
pub const DEFAULT_KINEMATICS_STEP_DEG: f64 = 15.0;

/// Crank-angle step of the torque-factor table: API 11E tables list the
/// torque factor every 15 deg.
pub const TORQUE_FACTOR_TABLE_STEP_DEG: f64 = 15.0;

/// Most strokes per minute `POST /v1/kinematics` accepts: beam units run
/// at a few to about 20; beyond 30 the constant-speed kinematics describe
/// no unit in service.
pub const MAX_STROKES_PER_MINUTE: f64 = 30.0;

/// Slowest crank of a simulated load (strokes per minute): the rod-string
/// model steps through every stroke at its wave speed's time step, so its
/// work grows as the speed falls; the slowest units run at about 1.
pub const MIN_SIMULATED_STROKES_PER_MINUTE: f64 = 0.5;

/// How closely a given I must agree with `sqrt(K^2 - (H - G)^2)` when K is
/// given too (relative): catalogue values are rounded to 0.01 in, which
/// moves I by far less, while H given for H - G, or letters of two
/// different units, miss by far more.
pub const API_11E_I_TOLERANCE: f64 = 0.005;

/// The wire name of each dimension's field in `ssp` and its API 11E letter
/// in `api_11e_in`, so that an error about a unit names what the caller
/// sent.
const API_11E_LETTERS: [(&str, &str); 6] = [
    ("crank_radius_m", "R"),
    ("link_length_m", "P"),
    ("base_length_m", "K"),
    ("height_m", "H_minus_G"),
    ("rear_arm_m", "C"),
    ("front_arm_m", "A"),
];

impl TryFrom<&Ssp> for PumpingUnit {
    type Error = ApiError;

    /// Every dimension's range and the geometry, by [`PumpingUnit::new`].
    fn try_from(s: &Ssp) -> Result<Self, ApiError> {
        let linkage = Linkage {
            crank_radius: s.crank_radius_m,
            link_length: s.link_length_m,
            base_length: s.base_length_m,
            height: s.height_m,
            rear_arm: s.rear_arm_m,
        };
        PumpingUnit::new(linkage, s.front_arm_m).map_err(|e| match e.field() {
            Some(f) => ApiError::invalid(format!("ssp.{f}"), e.to_string()),
            None => ApiError::invalid("ssp", e.to_string()),
        })
    }
}

impl TryFrom<&Api11eIn> for PumpingUnit {
    type Error = ApiError;

    /// The letters in metres, then the rules of [`PumpingUnit::new`], each
    /// error naming the letter it is about (K's rules name I when K was
    /// derived from it); with both K and I given, I must agree with
    /// `sqrt(K^2 - (H - G)^2)` within [`API_11E_I_TOLERANCE`].
    fn try_from(a: &Api11eIn) -> Result<Self, ApiError> {
        if let Some(i) = a.i {
            // I is a length of the unit as the others are, with their floor
            // and ceiling (K, which is at least I, is held to them too, but
            // from I alone only when H - G is small).
            let (lo, hi) = (inches(MIN_LENGTH_M), inches(MAX_LENGTH_M));
            if !(lo..=hi).contains(&i) {
                return Err(ApiError::invalid(
                    "api_11e_in.I",
                    format!(
                        "must be at least {lo:.4} in and at most {hi:.1} in ({MIN_LENGTH_M} m to {MAX_LENGTH_M} m), got {i}"
                    ),
                ));
            }
        }
        let base_letter = if a.k.is_some() { "K" } else { "I" };
        let k =
            match (a.k, a.i) {
                (Some(k), _) => k,
                (None, Some(i)) => i.hypot(a.h_minus_g),
                (None, None) => return Err(ApiError::invalid(
                    "api_11e_in.K",
                    "one of K (centre bearing to crankshaft) or I (their horizontal distance) is required",
                )),
            };
        let linkage = Linkage {
            crank_radius: metres(a.r),
            link_length: metres(a.p),
            base_length: metres(k),
            height: metres(a.h_minus_g),
            rear_arm: metres(a.c),
        };
        let unit =
            PumpingUnit::new(linkage, metres(a.a)).map_err(|e| letters_error(&e, &linkage, base_letter))?;
        if let (Some(_), Some(i)) = (a.k, a.i) {
            let expected = inches(unit.linkage.horizontal_offset());
            if (i - expected).abs() > API_11E_I_TOLERANCE * expected {
                return Err(ApiError::invalid(
                    "api_11e_in.I",
                    format!(
                        "must agree with sqrt(K^2 - (H - G)^2) = {expected:.2} in within {} %, got {i} in (give K or I alone to use it)",
                        API_11E_I_TOLERANCE * 100.0
                    ),
                ));
            }
        }
        Ok(unit)
    }
}

/// A [`PumpingUnit::new`] error about a unit given by its letters, in the
/// letters' terms.
fn letters_error(e: &UnitError, linkage: &Linkage, base_letter: &str) -> ApiError {
    match e.field() {
        Some(field) => {
            let letter = API_11E_LETTERS
                .iter()
                .find(|(f, _)| *f == field)
                .map_or("", |(_, l)| *l);
            let letter = if letter == "K" { base_letter } else { letter };
            ApiError::invalid(
                format!("api_11e_in.{letter}"),
                format!("{e} (the letters are in inches, 1 in = {METRES_PER_INCH} m)"),
            )
        }
        None => match broken_grashof_rule_in_letters(linkage) {
            Some((rule, lhs, rhs)) => ApiError::invalid(
                "api_11e_in",
                format!(
                    "the crank cannot turn a full circle: requires {rule}, but {lhs:.2} in >= {rhs:.2} in"
                ),
            ),
            None => ApiError::invalid("api_11e_in", e.to_string()),
        },
    }
}

/// The unit of a tool request, given either in metres (`ssp`) or by its
/// API 11E letters in inches (`api_11e_in`), exactly one of the two.
pub fn unit_of(ssp: Option<&Ssp>, api_11e_in: Option<&Api11eIn>) -> Result<PumpingUnit, ApiError> {
    match (ssp, api_11e_in) {
        (Some(s), None) => PumpingUnit::try_from(s),
        (None, Some(a)) => PumpingUnit::try_from(a),
        (Some(_), Some(_)) => Err(ApiError::invalid(
            "api_11e_in",
            "give either ssp (metres) or api_11e_in (inches), not both",
        )),
        (None, None) => Err(ApiError::invalid(
            "ssp",
            "one of ssp (metres) or api_11e_in (API 11E letters, inches) is required",
        )),
    }
}

impl TryFrom<&SimulateRequest> for Synthetic {
    type Error = ApiError;

    /// The unit and the sensor frame; the other rules (sample count, turns,
    /// noise, spikes) are checked by [`Synthetic::generate`].
    fn try_from(r: &SimulateRequest) -> Result<Self, ApiError> {
        let unit = unit_of(r.ssp.as_ref(), r.api_11e_in.as_ref())?;
        check_well_id(r.well_id.as_deref(), "well_id")?;
        let bdc = r.crank_angle_at_bdc_deg.unwrap_or(0.0);
        if !(bdc.is_finite() && (0.0..=360.0).contains(&bdc)) {
            return Err(ApiError::invalid(
                "crank_angle_at_bdc_deg",
                format!("must be between 0 and 360 deg, got {}", Shown(bdc)),
            ));
        }
        let class = r.unit_class.map_or(LeverClass::I, |u| UnitType::from(u).class());
        let rotation = r.rotation.map_or(Rotation::Counterclockwise, Into::into);
        let unit_field = if r.ssp.is_some() { "ssp" } else { "api_11e_in" };
        let kinematics =
            Kinematics::new(unit.linkage).map_err(|e| ApiError::invalid(unit_field, e.to_string()))?;
        // The answer is a job body, so the record must keep to a job's
        // ranges: a unit whose beam swings beyond them makes none.
        let (bdc_theta, tdc_theta) = (kinematics.theta_bdc(), kinematics.theta_tdc());
        let swing_deg = bdc_theta.abs().max(tdc_theta.abs()).to_degrees();
        if swing_deg > MAX_BEAM_ANGLE_DEG {
            return Err(ApiError::invalid(
                unit_field,
                format!(
                    "the beam of this unit tilts to {swing_deg:.1} deg, beyond the +-{MAX_BEAM_ANGLE_DEG} deg of a \
                     record (cycle.beam_angle_deg): no beam pumping unit swings so far"
                ),
            ));
        }
        let stroke_m = unit.front_arm * (bdc_theta - tdc_theta).abs();
        if stroke_m > MAX_DISPLACEMENT_M {
            return Err(ApiError::invalid(
                if r.ssp.is_some() { "ssp.front_arm_m" } else { "api_11e_in.A" },
                format!(
                    "the polished rod of this unit travels {stroke_m:.1} m, beyond the {MAX_DISPLACEMENT_M} m of a \
                     record (cycle.displacement_m)"
                ),
            ));
        }
        // The reading given is at the horsehead's bottom, which is the
        // paper's phi = 0 only on a Class I unit.
        let frame = UnitMotion::new(kinematics, unit.front_arm, class, rotation).sensor_frame(bdc);
        let noise = r.noise.unwrap_or_default();
        let spikes = r.spikes.map_or_else(Spikes::default, |s| Spikes {
            count: s.count as usize,
            size_deg: (s.size_deg.min, s.size_deg.max),
        });
        Ok(Synthetic {
            unit,
            class,
            tilt: r
                .beam_angle_positive
                .map_or(TiltConvention::PitmanEndUp, Into::into),
            samples: r.samples.map_or(PAPER_SAMPLES, |n| n as usize),
            frame,
            imperfections: Imperfections::default(),
            start_phase_deg: r.start_phase_deg.unwrap_or(0.0),
            speed_variation: r.speed_variation.unwrap_or(0.0),
            turns: r.turns.unwrap_or(1.0),
            crank_angle_from_time: r.crank_angle_from_time.unwrap_or(false),
            noise: Noise {
                beam_angle_deg: noise.beam_angle_deg,
                crank_angle_deg: noise.crank_angle_deg,
                displacement_m: noise.displacement_m,
            },
            spikes,
            seed: check_seed(r.seed.unwrap_or(0), "seed")?,
        })
    }
}

/// A validated `load` of `POST /v1/simulate`.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadSpec {
    /// The rod-string model and the channels' noise.
    pub model: LoadModel,
    /// Whether the answer declares the counterbalance.
    pub declare_counterbalance: bool,
    /// The rating to copy into the answer, if given.
    pub gearbox_rating_n_m: Option<f64>,
    /// The designation to copy into the answer, if given.
    pub api_designation: Option<String>,
}

/// API Spec 11E's standard peak torque ratings of gear reducers (thousand
/// in-lb), the sizes of its designations (the 320 of C-320D-256-120).
pub const API_GEARBOX_RATINGS_KIN_LB: [f64; 18] = [
    6.4, 10.0, 16.0, 25.0, 40.0, 57.0, 80.0, 114.0, 160.0, 228.0, 320.0, 456.0, 640.0, 912.0, 1_280.0,
    1_824.0, 2_560.0, 3_648.0,
];

use bpu_ssp_core::torque::counterbalance::check_efficiency;
/// The default efficiency of motor and drive: the torque analysis' own.
pub use bpu_ssp_core::torque::record::DEFAULT_MOTOR_EFFICIENCY;

/// The seed of the load's and the power's noise: the request's, moved so
/// that their draws are not the angle noise's (drawn from the seed itself
/// by the same generator), which would make the channels' noise
/// correlated.
fn load_seed(seed: u64) -> u64 {
    seed ^ 0x6c6f_6164_0000_0000
}

/// `v` must be finite and within `[lo, hi]` (`unit` after the numbers).
fn within(field: &str, v: f64, lo: f64, hi: f64, unit: &str) -> Result<f64, ApiError> {
    if v.is_finite() && lo <= v && v <= hi {
        Ok(v)
    } else {
        Err(ApiError::invalid(
            field,
            format!("must be between {lo} and {hi}{unit}, got {}", Shown(v)),
        ))
    }
}

/// A diameter in inches within the core's `range` in metres; the message
/// gives the bounds in both, the inches rounded.
fn diameter_in(field: &str, v: f64, (lo, hi): (f64, f64)) -> Result<f64, ApiError> {
    if v.is_finite() && inches(lo) <= v && v <= inches(hi) {
        Ok(metres(v))
    } else {
        Err(ApiError::invalid(
            field,
            format!(
                "must be between {:.3} and {:.3} in ({} to {} mm), got {}",
                inches(lo),
                inches(hi),
                lo * 1e3,
                hi * 1e3,
                Shown(v)
            ),
        ))
    }
}

/// The wire's name of a field the rod-string model names, so that a rule
/// only the core checks (the string's total length, a fluid load below
/// 0, rods lighter than the liquid) still names what the caller sent.
fn load_field(e: &bpu_ssp_core::identify::InputError) -> String {
    let name = match e.field {
        "rod_string" => "rods",
        "rod_string.length_m" => "length_m",
        "rod_string.diameter_m" => "diameter_in",
        "well.plunger_diameter_m" => "well.plunger_diameter_in",
        other => other,
    };
    match (e.field.starts_with("rod_string."), e.index) {
        (true, Some(i)) => format!("load.rods[{i}].{name}"),
        _ => format!("load.{name}"),
    }
}

fn from_core(e: bpu_ssp_core::identify::InputError) -> ApiError {
    ApiError::invalid(load_field(&e), e.rule)
}

/// Checks every field of `load` once, into the rod-string model's types,
/// each error naming the field as sent (`load.rods[1].diameter_in`). The
/// unit and its frame come from the simulated record's `synthetic`.
pub fn load_spec(load: &SimulatedLoad, synthetic: &Synthetic) -> Result<LoadSpec, ApiError> {
    let rods = match &load.rods {
        None => RodString::example(),
        Some(sections) => {
            if sections.is_empty() || sections.len() > MAX_SECTIONS {
                return Err(ApiError::invalid(
                    "load.rods",
                    format!("must have 1 to {MAX_SECTIONS} sections, got {}", sections.len()),
                ));
            }
            let mut steel = Vec::with_capacity(sections.len());
            for (i, r) in sections.iter().enumerate() {
                let length = within(
                    &format!("load.rods[{i}].length_m"),
                    r.length_m,
                    MIN_SECTION_LENGTH_M,
                    MAX_STRING_LENGTH_M,
                    " m",
                )?;
                let diameter = diameter_in(
                    &format!("load.rods[{i}].diameter_in"),
                    r.diameter_in,
                    ROD_DIAMETER_RANGE_M,
                )?;
                steel.push(RodSection::steel(length, diameter));
            }
            RodString::new(steel).map_err(from_core)?
        }
    };
    let depth = rods.length_m();
    let example = Well::EXAMPLE;
    let well = match &load.well {
        None => example,
        Some(w) => {
            let (rho_lo, rho_hi) = FLUID_DENSITY_RANGE_KG_M3;
            let p = MAX_HEAD_PRESSURE_PA;
            Well {
                plunger_diameter_m: diameter_in(
                    "load.well.plunger_diameter_in",
                    w.plunger_diameter_in,
                    PLUNGER_DIAMETER_RANGE_M,
                )?,
                fluid_level_m: if w.fluid_level_m.is_finite() && (0.0..=depth).contains(&w.fluid_level_m) {
                    w.fluid_level_m
                } else {
                    // A full pump is under its fluid level: the model has
                    // no pumped-off well.
                    return Err(ApiError::invalid(
                        "load.well.fluid_level_m",
                        format!(
                            "must be between 0 and the pump's depth, {depth} m (the rod string's length), got {}",
                            Shown(w.fluid_level_m)
                        ),
                    ));
                },
                fluid_density_kg_m3: within(
                    "load.well.fluid_density_kg_m3",
                    w.fluid_density_kg_m3.unwrap_or(example.fluid_density_kg_m3),
                    rho_lo,
                    rho_hi,
                    " kg/m^3",
                )?,
                tubing_head_pressure_pa: within(
                    "load.well.tubing_head_pressure_pa",
                    w.tubing_head_pressure_pa
                        .unwrap_or(example.tubing_head_pressure_pa),
                    -p,
                    p,
                    " Pa",
                )?,
                casing_head_pressure_pa: within(
                    "load.well.casing_head_pressure_pa",
                    w.casing_head_pressure_pa
                        .unwrap_or(example.casing_head_pressure_pa),
                    -p,
                    p,
                    " Pa",
                )?,
                damping_per_s: within(
                    "load.well.damping_per_s",
                    w.damping_per_s.unwrap_or(example.damping_per_s),
                    0.0,
                    MAX_DAMPING_PER_S,
                    " 1/s",
                )?,
            }
        }
    };
    // The default well is the default string's; under another string its
    // fluid level may lie below the pump.
    well.check(&rods).map_err(from_core)?;
    let spm = load
        .strokes_per_minute
        .unwrap_or(Simulation::DEFAULT.strokes_per_minute);
    if !(MIN_SIMULATED_STROKES_PER_MINUTE..=MAX_STROKES_PER_MINUTE).contains(&spm) {
        return Err(ApiError::invalid(
            "load.strokes_per_minute",
            format!(
                "must be between {MIN_SIMULATED_STROKES_PER_MINUTE} and {MAX_STROKES_PER_MINUTE}, got {}",
                Shown(spm)
            ),
        ));
    }
    let su = within(
        "load.structural_unbalance_n",
        load.structural_unbalance_n.unwrap_or(0.0),
        -MAX_LOAD_N,
        MAX_LOAD_N,
        " N",
    )?;
    let efficiency = load.motor_efficiency.unwrap_or(DEFAULT_MOTOR_EFFICIENCY);
    check_efficiency("load.motor_efficiency", efficiency)?;
    let load_noise_n = within(
        "load.noise_n",
        load.noise_n.unwrap_or(0.0),
        0.0,
        MAX_LOAD_NOISE_N,
        " N",
    )?;
    let power_noise_fraction = within(
        "load.power_noise_fraction",
        load.power_noise_fraction.unwrap_or(0.0),
        0.0,
        MAX_POWER_NOISE_FRACTION,
        "",
    )?;
    let gearbox_rating_n_m = load
        .gearbox_rating_n_m
        .map(|r| within("load.gearbox_rating_n_m", r, 1.0, MAX_RATING, " N m"))
        .transpose()?;
    if let Some(d) = load.api_designation.as_deref() {
        Designation::parse(d).map_err(|e| ApiError::invalid("load.api_designation", e.to_string()))?;
    }
    let rotation = synthetic.class.named_rotation(synthetic.frame.rotation);
    let unit = TorqueUnit::new(synthetic.unit, synthetic.class, rotation, su).map_err(from_core)?;
    let counterbalance = match load.counterbalance {
        Some(CounterbalanceSpec {
            max_moment_n_m,
            offset_deg,
        }) => Counterbalance::new(max_moment_n_m, offset_deg).map_err(from_core)?,
        None => {
            // The textbook balance (Takacs' handbook; Lone Star's CBE sheet):
            // the weights hold the rods' weight in the liquid and half the
            // fluid load with the crank at 90 deg, so the upstroke's and
            // the downstroke's torques are about even. Class III cranks
            // carry their weights opposite the pin.
            let effect = rods.weight_in_fluid_n(well.fluid_density_kg_m3) + 0.5 * well.fluid_load_n();
            let offset = match synthetic.class {
                LeverClass::I => 0.0,
                LeverClass::III => 180.0,
            };
            counterbalance_from_effect(&unit, effect, offset)
                .and_then(|c| Counterbalance::new(c.max_moment_n_m(), c.offset_deg()))
                .map_err(|e| {
                    ApiError::invalid(
                        "load.counterbalance",
                        format!(
                            "the default (a counterbalance effect of {effect:.0} N, the rods' weight in the \
                             liquid plus half the fluid load) makes no counterbalance on this unit ({}): give one",
                            e.rule
                        ),
                    )
                })?
        }
    };
    Ok(LoadSpec {
        model: LoadModel {
            rods,
            well,
            strokes_per_minute: spm,
            structural_unbalance_n: su,
            counterbalance,
            motor_efficiency: efficiency,
            load_noise_n,
            power_noise_fraction,
        },
        declare_counterbalance: load.declare_counterbalance.unwrap_or(false),
        gearbox_rating_n_m,
        api_designation: load.api_designation.clone(),
    })
}

/// The smallest of API 11E's standard ratings (N m) at or above the
/// record's peak |net torque| under `spec`'s counterbalance (the largest
/// when none is), so that a simulated unit is sized as a designer would.
fn default_gearbox_rating_n_m(c: &SyntheticCycle, spec: &LoadSpec, load_n: &[f64]) -> Result<f64, ApiError> {
    let m = &spec.model;
    let rotation = c.class.named_rotation(c.frame.rotation);
    let unit = TorqueUnit::new(c.unit, c.class, rotation, m.structural_unbalance_n).map_err(from_core)?;
    let api = unit.motion().crank_frame(CrankAngleReference::TwelveOClock);
    let peak = c
        .true_crank_angle_deg
        .iter()
        .zip(load_n)
        .map(|(phi, w)| {
            let angle = api.to_reading(phi.to_radians());
            torque_at(&unit, &m.counterbalance, angle, *w, None)
                .net_torque_n_m
                .abs()
        })
        .fold(0.0, f64::max);
    Ok(smallest_rating_at_least(peak))
}

/// The job body of a simulated record: the crank radius, the angles and the
/// displacement, nothing of the frame declared (so the service estimates
/// it, as it must for field data). With `load`, also the load, the times
/// and the motor's power of the rod-string model, and the unit's data the
/// torque analysis needs (the counterbalance only if it is to be declared).
pub fn simulated_job(
    well_id: Option<String>,
    synthetic: &Synthetic,
    load: Option<&LoadSpec>,
) -> Result<JobRequest, ApiError> {
    let c = synthetic.generate()?;
    check_record_ranges(synthetic, &c.beam_angle_deg, &c.displacement_m)?;
    let mut job = JobRequest {
        well_id,
        crank_radius_m: c.linkage().crank_radius,
        crank_radius_std_m: None,
        unit_class: None,
        cycle: Cycle {
            beam_angle_deg: c.beam_angle_deg.clone(),
            crank_angle_deg: Some(c.crank_angle_deg.clone()),
            displacement_m: Some(c.displacement_m.clone()),
            stroke: None,
            crank_angle_at_bdc_deg: None,
            rotation: None,
            beam_angle_positive: None,
            ..Cycle::default()
        },
        options: None,
        callback_url: None,
        ..JobRequest::default()
    };
    let Some(spec) = load else {
        return Ok(job);
    };
    if c.crank_angle_deg.len() < MIN_CARD_SAMPLES {
        return Err(ApiError::invalid(
            "samples",
            format!("must be at least {MIN_CARD_SAMPLES} with load, the fewest samples of a card"),
        ));
    }
    let channels = load_channels(&c, &spec.model, load_seed(synthetic.seed))?;
    // The job holds its channels to their declared bounds, so must the
    // answer.
    let record = Channels::from_load(&LoadChannelsRecord {
        polished_rod_load_n: channels.polished_rod_load_n.clone(),
        time_s: Some(channels.time_s),
        motor_power_w: Some(channels.motor_power_w),
    });
    check_channel_bounds(&record, "load")?;
    declare_unit_data(&mut job, spec, || {
        default_gearbox_rating_n_m(&c, spec, &channels.polished_rod_load_n)
    })?;
    job.cycle.channels = ChannelValues::from(&record);
    Ok(job)
}

/// The unit keeps within a record's ranges (checked with the request);
/// noise and spikes on top of it may still carry a sample beyond them.
fn check_record_ranges(
    synthetic: &Synthetic,
    beam_angle_deg: &[f64],
    displacement_m: &[f64],
) -> Result<(), ApiError> {
    for (values, max, cause) in [
        (
            beam_angle_deg,
            MAX_BEAM_ANGLE_DEG,
            if synthetic.spikes.count > 0 {
                "spikes.size_deg"
            } else {
                "noise.beam_angle_deg"
            },
        ),
        (displacement_m, MAX_DISPLACEMENT_M, "noise.displacement_m"),
    ] {
        if let Some(v) = values.iter().find(|v| v.abs() > max) {
            return Err(ApiError::invalid(
                cause,
                format!("carries a simulated sample to {v:.2}, beyond the +-{max} of a record"),
            ));
        }
    }
    Ok(())
}

/// The job holds its channels to their declared bounds, so must the
/// answer; a sample beyond them is `cause`'s.
fn check_channel_bounds(record: &Channels, cause: &str) -> Result<(), ApiError> {
    for (name, values) in record.iter() {
        let max = crate::channels::spec(name).map_or(f64::INFINITY, |s| s.bound);
        if let Some(v) = values.iter().find(|v| !v.is_finite() || v.abs() > max) {
            return Err(ApiError::invalid(
                cause,
                format!(
                    "makes a simulated sample of {v:.0} in {name}, beyond the +-{max} of a record's channel"
                ),
            ));
        }
    }
    Ok(())
}

/// The smallest of API 11E's standard ratings (N m) at or above `peak`
/// (the largest when none is).
fn smallest_rating_at_least(peak: f64) -> f64 {
    let ratings = API_GEARBOX_RATINGS_KIN_LB.map(|k| newton_metres(k * 1_000.0));
    ratings
        .iter()
        .copied()
        .find(|r| *r >= peak)
        .unwrap_or(ratings[ratings.len() - 1])
}

/// The unit's data the torque analysis needs, from `spec`: the rating
/// (given, the designation's, or `default_rating`'s), SU, the efficiency,
/// the designation and, if declared, the counterbalance.
fn declare_unit_data(
    job: &mut JobRequest,
    spec: &LoadSpec,
    default_rating: impl FnOnce() -> Result<f64, ApiError>,
) -> Result<(), ApiError> {
    let gearbox_rating_n_m = match (spec.gearbox_rating_n_m, &spec.api_designation) {
        (Some(r), _) => Some(r),
        (None, Some(_)) => None,
        (None, None) => Some(default_rating()?),
    };
    for (name, v) in [
        ("gearbox_rating_n_m", gearbox_rating_n_m),
        ("structural_unbalance_n", Some(spec.model.structural_unbalance_n)),
        ("motor_efficiency", Some(spec.model.motor_efficiency)),
    ] {
        job.unit
            .set(name, v)
            .map_err(|name| ApiError::Internal(format!("{name} is not a number of the unit's data")))?;
    }
    job.unit.api_designation = spec.api_designation.clone();
    job.unit.counterbalance = spec.declare_counterbalance.then(|| CounterbalanceSpec {
        max_moment_n_m: spec.model.counterbalance.max_moment_n_m(),
        offset_deg: spec.model.counterbalance.offset_deg(),
    });
    Ok(())
}

/// What `POST /v1/kinematics` computes.
#[derive(Debug, Clone)]
pub enum KinematicsQuery {
    /// Forward model at these crank angles: as given (deg) and as the
    /// paper's phi (rad).
    Forward(Vec<(f64, f64)>),
    /// Inverse model (eq 10) at these beam angles (rad) and the paper's
    /// branches.
    Inverse(Vec<(f64, Stroke)>),
}

/// A validated `POST /v1/kinematics`.
#[derive(Debug, Clone)]
pub struct KinematicsJob {
    /// The unit, its class and its rotation.
    pub motion: UnitMotion,
    /// Where its crank angles are counted from.
    pub reference: CrankAngleReference,
    /// The frame in which the caller's crank angles are readings.
    pub frame: CrankFrame,
    /// The crank's angular speed (rad/s), if given.
    pub omega: Option<f64>,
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
                format!("must be between {lo} and {hi} deg, got {}", Shown(*v)),
            ));
        }
    }
    Ok(())
}

impl From<CrankAngleReferenceName> for CrankAngleReference {
    fn from(r: CrankAngleReferenceName) -> Self {
        match r {
            CrankAngleReferenceName::Bdc => CrankAngleReference::BottomDeadCentre,
            CrankAngleReferenceName::Api => CrankAngleReference::TwelveOClock,
        }
    }
}

impl From<CrankAngleReference> for CrankAngleReferenceName {
    fn from(r: CrankAngleReference) -> Self {
        match r {
            CrankAngleReference::BottomDeadCentre => CrankAngleReferenceName::Bdc,
            CrankAngleReference::TwelveOClock => CrankAngleReferenceName::Api,
        }
    }
}

/// The crank's angular speed (rad/s) at `strokes_per_minute`, which must be
/// greater than 0 and at most [`MAX_STROKES_PER_MINUTE`].
pub fn crank_speed(strokes_per_minute: f64) -> Result<f64, ApiError> {
    if !(strokes_per_minute > 0.0 && strokes_per_minute <= MAX_STROKES_PER_MINUTE) {
        return Err(ApiError::invalid(
            "strokes_per_minute",
            format!(
                "must be greater than 0 and at most {MAX_STROKES_PER_MINUTE}, got {}",
                Shown(strokes_per_minute)
            ),
        ));
    }
    Ok(strokes_per_minute * TAU / 60.0)
}

impl TryFrom<KinematicsRequest> for KinematicsJob {
    type Error = ApiError;

    fn try_from(r: KinematicsRequest) -> Result<Self, ApiError> {
        let g = r.geometry.resolve(KINEMATICS_GEOMETRY, || Ok(None))?;
        let kinematics =
            Kinematics::new(g.unit.linkage).map_err(|e| ApiError::invalid(g.unit_field, e.to_string()))?;
        let motion = UnitMotion::new(kinematics, g.unit.front_arm, g.class, g.rotation);
        let reference = g.reference;
        let frame = motion.crank_frame(reference);
        let omega = r.strokes_per_minute.map(crank_speed).transpose()?;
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
            (Some(angles), None, None) => {
                check_angles("crank_angle_deg", &angles, 0.0, 360.0)?;
                KinematicsQuery::Forward(angles.iter().map(|a| (*a, frame.to_paper(*a))).collect())
            }
            (None, None, None) => {
                let n = (360.0 / DEFAULT_KINEMATICS_STEP_DEG) as usize;
                KinematicsQuery::Forward(
                    (0..n)
                        .map(|i| i as f64 * DEFAULT_KINEMATICS_STEP_DEG)
                        .map(|a| (a, frame.to_paper(a)))
                        .collect(),
                )
            }
            (None, Some(theta), Some(stroke)) => {
                let b = MAX_BEAM_ANGLE_DEG;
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
                        .map(|(t, s)| (t.to_radians(), motion.physical_stroke(Stroke::from(s))))
                        .collect(),
                )
            }
        };
        Ok(KinematicsJob {
            motion,
            reference,
            frame,
            omega,
            query,
        })
    }
}

impl KinematicsJob {
    /// Evaluates the model (CPU work: run it on the worker side).
    pub fn run(&self) -> KinematicsResponse {
        let m = &self.motion;
        let k = m.kinematics();
        // (the crank angle as reported, phi, theta): given angles come back
        // as given, not as a round trip through the frame.
        let rows: Vec<(f64, f64, f64)> = match &self.query {
            KinematicsQuery::Forward(v) => v.iter().map(|(a, p)| (*a, *p, k.beam_angle(*p))).collect(),
            KinematicsQuery::Inverse(v) => v
                .iter()
                .map(|(t, s)| {
                    let p = k.crank_angle(*t, *s);
                    (self.frame.to_reading(p), p, *t)
                })
                .collect(),
        };
        let points: Vec<(f64, f64)> = rows.iter().map(|(_, p, t)| (*p, *t)).collect();
        let stroke = match &self.query {
            KinematicsQuery::Forward(_) => points.iter().map(|(p, _)| m.stroke_at(*p).into()).collect(),
            KinematicsQuery::Inverse(v) => v.iter().map(|(_, s)| m.physical_stroke(*s).into()).collect(),
        };
        let stroke_length = m.stroke_length();
        let table = (0..(360.0 / TORQUE_FACTOR_TABLE_STEP_DEG) as usize)
            .map(|i| {
                let angle = i as f64 * TORQUE_FACTOR_TABLE_STEP_DEG;
                let phi = self.frame.to_paper(angle);
                let theta = k.beam_angle(phi);
                let s = m.displacement(theta);
                TorqueFactorRow {
                    crank_angle_deg: angle,
                    torque_factor_in: inches(m.torque_factor(phi)),
                    polished_rod_position_fraction: s / stroke_length,
                    polished_rod_position_in: inches(s),
                    beam_angle_deg: theta.to_degrees(),
                }
            })
            .collect();
        // dS/dphi in the paper's frame: the API factor is s dS/dphi.
        let paper_sign = m.paper_rotation().sign();
        KinematicsResponse {
            lever_class: m.class().into(),
            rotation: RotationName::from(m.rotation()),
            crank_angle_reference: self.reference.into(),
            crank_angle_deg: rows.iter().map(|(a, _, _)| *a).collect(),
            beam_angle_deg: points.iter().map(|(_, t)| t.to_degrees()).collect(),
            stroke,
            polished_rod_position_m: points.iter().map(|(_, t)| m.displacement(*t)).collect(),
            torque_factor_m: points
                .iter()
                .map(|(p, _)| paper_sign * m.torque_factor(*p))
                .collect(),
            torque_factor_api_in: points.iter().map(|(p, _)| inches(m.torque_factor(*p))).collect(),
            polished_rod_velocity_m_per_s: self
                .omega
                .map(|w| points.iter().map(|(p, _)| m.velocity(*p, w)).collect()),
            polished_rod_acceleration_m_per_s2: self
                .omega
                .map(|w| points.iter().map(|(p, _)| m.acceleration(*p, w)).collect()),
            stroke_length_m: stroke_length,
            bdc_crank_angle_deg: self.frame.to_reading(m.bdc_crank_angle()),
            tdc_crank_angle_deg: self.frame.to_reading(m.tdc_crank_angle()),
            torque_factor_table: table,
        }
    }
}

/// One number of a simulated drive (`SimulatedDrive`): its bounds, stated
/// once for the check and the document.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveField {
    /// The wire name under `drive`.
    pub name: &'static str,
    /// The least value.
    pub lo: f64,
    /// Whether `lo` itself is refused.
    pub lo_exclusive: bool,
    /// The largest value.
    pub hi: f64,
    /// The unit, said after the bounds.
    pub unit: &'static str,
}

const fn drive_field(
    name: &'static str,
    lo: f64,
    lo_exclusive: bool,
    hi: f64,
    unit: &'static str,
) -> DriveField {
    DriveField {
        name,
        lo,
        lo_exclusive,
        hi,
        unit,
    }
}

/// Most turns of the motor per crank turn of a simulated drive: the
/// drive simulator takes up to 2,000, a job's `drive_ratio` up to
/// [`MAX_DRIVE_RATIO`], and the answer must be a job.
pub const MAX_SIMULATED_DRIVE_RATIO: f64 = if MAX_DRIVE_RATIO < 2000.0 {
    MAX_DRIVE_RATIO
} else {
    2000.0
};

/// Most switch jitter of a simulated drive (s): a second is a tenth of a
/// turn at the fastest speeds, past any switch worth reading.
pub const MAX_SWITCH_JITTER_S: f64 = 1.0;

/// The least rated slip of a simulated motor: premium NEMA B motors slip
/// 1 % to 3 %, and a stiffer slip line only shortens the drive's time
/// constant, so the integration's step.
pub const MIN_RATED_SLIP: f64 = 0.005;

/// Most RK4 steps of a simulated drive's run: the step resolves the drive's
/// time constant (`Drive::time_constant_s`), which a small J on a stiff
/// motor makes tiny. A default drive takes 2,000 steps a turn; 2e6 are
/// about a second and a half of work.
pub const MAX_DRIVE_STEPS: f64 = 2.0e6;

/// The numbers of `SimulatedDrive`, with their bounds (the core's: the
/// motor's by [`InductionMotor::check`], N, J and eta by [`Drive::check`],
/// the noise by [`DriveRecord::generate`]).
pub const DRIVE_FIELDS: [DriveField; 11] = [
    drive_field("rated_power_w", 0.0, true, MAX_RATED_POWER_W, " W"),
    drive_field("rated_slip", MIN_RATED_SLIP, false, 0.5, ""),
    drive_field("rated_rpm", 0.0, true, MAX_SYNCHRONOUS_RPM, " rpm"),
    drive_field(
        "synchronous_rpm",
        MIN_SYNCHRONOUS_RPM,
        false,
        MAX_SYNCHRONOUS_RPM,
        " rpm",
    ),
    drive_field("motor_efficiency", MIN_EFFICIENCY, false, 1.0, ""),
    drive_field("efficiency", MIN_EFFICIENCY, false, 1.0, ""),
    drive_field("inertia_kg_m2", 0.0, true, 1e8, " kg m^2"),
    drive_field("drive_ratio", 5.0, false, MAX_SIMULATED_DRIVE_RATIO, ""),
    drive_field(
        "motor_speed_noise_fraction",
        0.0,
        false,
        MAX_SPEED_NOISE_FRACTION,
        "",
    ),
    drive_field("switch_jitter_s", 0.0, false, MAX_SWITCH_JITTER_S, " s"),
    drive_field("switch_deg", 0.0, false, 360.0, " deg"),
];

/// The value of the drive's number `name`, if sent.
fn drive_value(d: &SimulatedDrive, name: &str) -> Option<f64> {
    match name {
        "rated_power_w" => d.rated_power_w,
        "rated_slip" => d.rated_slip,
        "rated_rpm" => d.rated_rpm,
        "synchronous_rpm" => d.synchronous_rpm,
        "motor_efficiency" => d.motor_efficiency,
        "efficiency" => d.efficiency,
        "inertia_kg_m2" => d.inertia_kg_m2,
        "drive_ratio" => d.drive_ratio,
        "motor_speed_noise_fraction" => d.motor_speed_noise_fraction,
        "switch_jitter_s" => d.switch_jitter_s,
        "switch_deg" => d.switch_deg,
        _ => None,
    }
}

/// The drive's defaults: a NEMA D motor of 6 % rated slip at 1200 rpm
/// synchronous and 0.9 efficiency (API TR 11L6), belts and gear reducer of
/// 0.95, J of 5e4 kg m^2.
pub const DEFAULT_RATED_SLIP: f64 = 0.06;
/// See [`DEFAULT_RATED_SLIP`].
pub const DEFAULT_SYNCHRONOUS_RPM: f64 = 1200.0;
/// See [`DEFAULT_RATED_SLIP`].
pub const DEFAULT_MOTOR_EFFICIENCY_OF_DRIVE: f64 = 0.9;
/// See [`DEFAULT_RATED_SLIP`].
pub const DEFAULT_DRIVE_EFFICIENCY: f64 = 0.95;
/// See [`DEFAULT_RATED_SLIP`].
pub const DEFAULT_INERTIA_KG_M2: f64 = 5.0e4;
/// The mean load of a default-sized motor, as a fraction of its rating.
pub const DEFAULT_LOAD_FRACTION: f64 = 0.25;
/// Turns run before the record starts, for the periodic steady state:
/// four turns damp the start's transient (J's time constant is well below a
/// turn for every J within a factor of a few of the default).
pub const SETTLE_TURNS: f64 = 4.0;

/// A validated `drive` of `POST /v1/simulate`, before the motor is sized.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveSpec {
    /// Rated power (W), if given; else sized from the load.
    pub rated_power_w: Option<f64>,
    /// The motor with any rated power (replaced when sized).
    pub motor: InductionMotor,
    /// N, if given; else [`Drive::ratio_for`] at the load's speed.
    pub ratio: Option<f64>,
    /// J (kg m^2).
    pub inertia_kg_m2: f64,
    /// eta of belts and gear reducer.
    pub efficiency: f64,
    /// Motor-speed noise (fraction).
    pub motor_speed_noise_fraction: f64,
    /// Switch jitter (s).
    pub switch_jitter_s: f64,
    /// The switch's API crank angle (deg).
    pub switch_deg: f64,
}

/// The sensors of a validated `POST /v1/simulate`, and its drive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorsSpec {
    /// The sensor set.
    pub set: SensorSetName,
    /// The drive, if given.
    pub drive: Option<DriveSpec>,
}

/// Checks `drive` and `sensors` of `r`, and the rules between them and the
/// other fields: every sensor set but `crank_encoder` needs a drive; a
/// drive sets the crank's speed, so it takes no `speed_variation` or
/// `crank_angle_from_time`, and its efficiencies replace
/// `load.motor_efficiency`; N and `load.strokes_per_minute` set the same
/// speed, so one of the two. Gives the sensors and the `load` to model (a
/// drive's load is the default rod-string model's without `load`, and its
/// speed follows N when N is given).
pub fn sensors_spec(r: &SimulateRequest) -> Result<(SensorsSpec, Option<SimulatedLoad>), ApiError> {
    let set = r.sensors.unwrap_or_default();
    let Some(d) = r.drive.as_ref() else {
        if set != SensorSetName::CrankEncoder {
            return Err(ApiError::invalid(
                "sensors",
                format!(
                    "{} needs drive (a motor turning the crank, whose speed then follows the load); give drive, {{}} for its defaults",
                    sensor_set_name(set)
                ),
            ));
        }
        return Ok((SensorsSpec { set, drive: None }, r.load.clone()));
    };
    for f in &DRIVE_FIELDS {
        if let Some(v) = drive_value(d, f.name) {
            let low_ok = if f.lo_exclusive { v > f.lo } else { v >= f.lo };
            if !(v.is_finite() && low_ok && v <= f.hi) {
                let low = if f.lo_exclusive { "above" } else { "at least" };
                return Err(ApiError::invalid(
                    format!("drive.{}", f.name),
                    format!(
                        "must be {low} {} and at most {}{}, got {}",
                        f.lo,
                        f.hi,
                        f.unit,
                        Shown(v)
                    ),
                ));
            }
        }
    }
    if r.speed_variation.is_some() {
        return Err(ApiError::invalid(
            "speed_variation",
            "goes without drive: the drive's motor and the load set the crank's speed",
        ));
    }
    if r.crank_angle_from_time.is_some() {
        return Err(ApiError::invalid(
            "crank_angle_from_time",
            "goes without drive: give sensors time for a record whose crank angle is found from time",
        ));
    }
    if r.load.as_ref().is_some_and(|l| l.motor_efficiency.is_some()) {
        return Err(ApiError::invalid(
            "load.motor_efficiency",
            "goes without drive: a drive's motor_efficiency and efficiency make the answer's",
        ));
    }
    let synchronous_rpm = d.synchronous_rpm.unwrap_or(DEFAULT_SYNCHRONOUS_RPM);
    let (rated_rpm, rated_field) = match (d.rated_slip, d.rated_rpm) {
        (Some(_), Some(_)) => {
            return Err(ApiError::invalid(
                "drive.rated_rpm",
                "give either rated_slip or rated_rpm, not both",
            ))
        }
        (None, Some(rpm)) => (rpm, "drive.rated_rpm"),
        (slip, None) => (
            synchronous_rpm * (1.0 - slip.unwrap_or(DEFAULT_RATED_SLIP)),
            "drive.rated_slip",
        ),
    };
    let motor = InductionMotor {
        synchronous_rpm,
        rated_rpm,
        // Any valid power: the check is of the slip line's speeds.
        rated_power_w: d.rated_power_w.unwrap_or(1.0),
        efficiency: d.motor_efficiency.unwrap_or(DEFAULT_MOTOR_EFFICIENCY_OF_DRIVE),
    };
    motor.check().map_err(|e| match e {
        DriveError::Invalid {
            field: "motor.rated_rpm",
            rule,
        } => ApiError::invalid(rated_field, rule),
        other => drive_error(other),
    })?;
    let mut load = r.load.clone().unwrap_or_default();
    if let Some(n) = d.drive_ratio {
        if load.strokes_per_minute.is_some() {
            return Err(ApiError::invalid(
                "drive.drive_ratio",
                "give either drive.drive_ratio or load.strokes_per_minute, not both: both set the crank's speed",
            ));
        }
        // The speed at half the rated slip, as Drive::ratio_for counts it.
        let spm = Drive::ratio_for(&motor, 1.0) / n;
        if !(MIN_SIMULATED_STROKES_PER_MINUTE..=MAX_STROKES_PER_MINUTE).contains(&spm) {
            return Err(ApiError::invalid(
                "drive.drive_ratio",
                format!(
                    "turns the crank at {spm:.2} strokes per minute with this motor, beyond the \
                     {MIN_SIMULATED_STROKES_PER_MINUTE} to {MAX_STROKES_PER_MINUTE} of a simulated load"
                ),
            ));
        }
        load.strokes_per_minute = Some(spm);
    }
    let spec = DriveSpec {
        rated_power_w: d.rated_power_w,
        motor,
        ratio: d.drive_ratio,
        inertia_kg_m2: d.inertia_kg_m2.unwrap_or(DEFAULT_INERTIA_KG_M2),
        efficiency: d.efficiency.unwrap_or(DEFAULT_DRIVE_EFFICIENCY),
        motor_speed_noise_fraction: d.motor_speed_noise_fraction.unwrap_or(0.0),
        switch_jitter_s: d.switch_jitter_s.unwrap_or(0.0),
        switch_deg: d.switch_deg.unwrap_or(0.0),
    };
    Ok((
        SensorsSpec {
            set,
            drive: Some(spec),
        },
        Some(load),
    ))
}

/// The wire name of a sensor set.
pub fn sensor_set_name(set: SensorSetName) -> &'static str {
    match set {
        SensorSetName::CrankEncoder => "crank_encoder",
        SensorSetName::MotorSpeed => "motor_speed",
        SensorSetName::MotorPower => "motor_power",
        SensorSetName::Switch => "switch",
        SensorSetName::Time => "time",
    }
}

/// Whether `field`, as the core's simulator names it, is already the
/// request's name: the record's own fields (`Synthetic::check`, its
/// noise) and the load model's already under `load.`.
fn is_record_field(field: &str) -> bool {
    matches!(
        field,
        "samples" | "start_phase_deg" | "speed_variation" | "second_harmonic" | "dropout" | "turns" | "ssp"
    ) || ["spikes.", "noise.", "ssp.", "load."]
        .iter()
        .any(|p| field.starts_with(p))
}

/// A drive simulator's error as the request's field.
fn drive_error(e: DriveError) -> ApiError {
    match e {
        DriveError::Invalid { field, rule } => {
            let name = match field {
                "motor.synchronous_rpm" => "drive.synchronous_rpm",
                "motor.rated_rpm" => "drive.rated_rpm",
                "motor.rated_power_w" => "drive.rated_power_w",
                "motor.efficiency" => "drive.motor_efficiency",
                "drive.ratio" => "drive.drive_ratio",
                "drive.inertia_kg_m2" => "drive.inertia_kg_m2",
                "drive.efficiency" => "drive.efficiency",
                "motor_speed_noise_fraction" => "drive.motor_speed_noise_fraction",
                "switch_jitter_s" => "drive.switch_jitter_s",
                _ => "drive",
            };
            ApiError::invalid(name, rule)
        }
        // The simulated record's own fields (its unit, samples, noise,
        // spikes) keep their names, which are the request's; a name the
        // load model gives is mapped to `load.`'s.
        DriveError::Input(e) if is_record_field(e.field) => ApiError::invalid(e.field, e.rule),
        DriveError::Input(e) => from_core(e),
        stalled @ DriveError::Stalled { .. } => ApiError::invalid("drive.rated_power_w", stalled.to_string()),
    }
}

/// What the drive's record was, for the answer's headers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveTruth {
    /// The true crank speed's (largest - smallest) / (2 mean).
    pub speed_variation: f64,
    /// The true mean crank speed (strokes per minute).
    pub strokes_per_minute: f64,
    /// N.
    pub drive_ratio: f64,
}

/// The job body of a record whose crank a motor turns (`drive`): the beam
/// angle, the displacement, the time stamps and the sensor set's channels,
/// with `load` the polished-rod load too, and the truth behind it.
/// `model` is the rod-string model (the request's `load`, or the default);
/// `load` is what the answer declares of it, if the request had a load.
pub fn simulated_drive_job(
    well_id: Option<String>,
    synthetic: &Synthetic,
    model: &LoadSpec,
    load: Option<&LoadSpec>,
    sensors: SensorsSpec,
) -> Result<(JobRequest, DriveTruth), ApiError> {
    let spec = sensors
        .drive
        .ok_or_else(|| ApiError::Internal("a drive job without a drive".into()))?;
    if synthetic.samples < MIN_CARD_SAMPLES {
        return Err(ApiError::invalid(
            "samples",
            format!("must be at least {MIN_CARD_SAMPLES} with drive, the fewest samples of a card"),
        ));
    }
    let m = &model.model;
    let spm = m.strokes_per_minute;
    let mut motor = spec.motor;
    let ratio = spec.ratio.unwrap_or_else(|| Drive::ratio_for(&motor, spm));
    if spec.ratio.is_none() && !(5.0..=MAX_SIMULATED_DRIVE_RATIO).contains(&ratio) {
        // The default N: a job estimates N within the same range.
        return Err(ApiError::invalid(
            "drive.drive_ratio",
            format!(
                "the default (the synchronous speed at half the rated slip over {spm} strokes per minute) is \
                 {ratio:.1}, beyond 5 to {MAX_SIMULATED_DRIVE_RATIO}: give drive.drive_ratio, or another \
                 drive.synchronous_rpm or load.strokes_per_minute"
            ),
        ));
    }
    // The load curve the motor is sized on, which the record is then made
    // on: the rod string's simulation is most of a record's cost.
    let mut sized_on = None;
    if spec.rated_power_w.is_none() {
        let rotation = synthetic.class.named_rotation(synthetic.frame.rotation);
        let unit = TorqueUnit::new(
            synthetic.unit,
            synthetic.class,
            rotation,
            m.structural_unbalance_n,
        )
        .map_err(from_core)?;
        let curve = LoadCurve::new(&unit, m).map_err(from_core)?;
        let mean = mean_net_torque_n_m(&unit, &curve, &m.counterbalance);
        let sized = sized_drive(
            mean,
            spm,
            DEFAULT_LOAD_FRACTION,
            motor.rated_slip(),
            spec.inertia_kg_m2,
            spec.efficiency,
        );
        // The sized motor's power at the request's efficiency, within the
        // motor's range.
        motor.rated_power_w = (sized.motor.rated_power_w * sized.motor.efficiency / motor.efficiency)
            .clamp(1.0, MAX_RATED_POWER_W);
        sized_on = Some(curve);
    }
    let drive = Drive {
        motor,
        ratio,
        inertia_kg_m2: spec.inertia_kg_m2,
        efficiency: spec.efficiency,
    };
    // The run's steps as `drive::run` takes them: 2,000 a turn, or half
    // the time constant where that is shorter.
    let period = 60.0 / spm;
    let tc = drive.time_constant_s();
    let steps = (SETTLE_TURNS + synthetic.turns) * period / (period / 2000.0).min(0.5 * tc);
    if steps > MAX_DRIVE_STEPS {
        return Err(ApiError::invalid(
            "drive.inertia_kg_m2",
            format!(
                "is too small for this motor and drive ratio: the crank's speed settles in {tc:.2e} s \
                 (J over the slope of the drive's torque), which takes {steps:.2e} integration steps, \
                 beyond {MAX_DRIVE_STEPS:.0e}; give a larger J (real units have 1e3 to 1e6 kg m^2)"
            ),
        ));
    }
    let mut s = synthetic.clone();
    s.speed_variation = 0.0;
    s.crank_angle_from_time = false;
    let mut model = m.clone();
    model.motor_efficiency = motor.efficiency * drive.efficiency;
    let record = DriveRecord {
        synthetic: s,
        load: model.clone(),
        drive,
        motor_speed_noise_fraction: spec.motor_speed_noise_fraction,
        switch_jitter_s: spec.switch_jitter_s,
        switch_deg: spec.switch_deg,
        settle_turns: SETTLE_TURNS,
    };
    let d = match &sized_on {
        Some(curve) => record.generate_on(curve),
        None => record.generate(),
    }
    .map_err(drive_error)?;
    check_record_ranges(synthetic, &d.cycle.beam_angle_deg, &d.cycle.displacement_m)?;
    let mut channels = Channels::default();
    let with_load = load.is_some();
    if with_load {
        channels.insert("polished_rod_load_n", d.polished_rod_load_n.clone());
    }
    channels.insert("time_s", d.time_s.clone());
    let set = sensors.set;
    match set {
        SensorSetName::CrankEncoder if with_load => channels.insert("motor_power_w", d.motor_power_w.clone()),
        SensorSetName::MotorPower => channels.insert("motor_power_w", d.motor_power_w.clone()),
        SensorSetName::MotorSpeed => channels.insert("motor_speed_rpm", d.motor_speed_rpm.clone()),
        SensorSetName::Switch => {
            let last = d.time_s[d.time_s.len() - 1];
            let within: Vec<f64> = d
                .switch_times_s
                .iter()
                .copied()
                .filter(|t| (0.0..=last).contains(t))
                .collect();
            channels.insert("crank_switch_times_s", within);
        }
        SensorSetName::CrankEncoder | SensorSetName::Time => {}
    }
    check_channel_bounds(&channels, "drive")?;
    let mut job = JobRequest {
        well_id,
        crank_radius_m: synthetic.unit.linkage.crank_radius,
        cycle: Cycle {
            beam_angle_deg: d.cycle.beam_angle_deg.clone(),
            crank_angle_deg: (set == SensorSetName::CrankEncoder).then(|| d.cycle.crank_angle_deg.clone()),
            displacement_m: Some(d.cycle.displacement_m.clone()),
            channels: ChannelValues::from(&channels),
            ..Cycle::default()
        },
        ..JobRequest::default()
    };
    if set == SensorSetName::MotorPower {
        job.motor = Some(MotorSpec {
            synchronous_rpm: motor.synchronous_rpm,
            rated_rpm: motor.rated_rpm,
            rated_power_w: motor.rated_power_w,
            efficiency: Some(motor.efficiency),
        });
    }
    if let Some(spec) = load {
        // Without the motor's power the job cannot estimate the
        // counterbalance, so the answer declares it.
        let spec = LoadSpec {
            model: model.clone(),
            declare_counterbalance: spec.declare_counterbalance || !channels.has("motor_power_w"),
            ..spec.clone()
        };
        declare_unit_data(&mut job, &spec, || {
            // The rating sized on the drive's own record.
            let peak = d.net_torque_n_m.iter().fold(0.0_f64, |p, t| p.max(t.abs()));
            Ok(smallest_rating_at_least(peak))
        })?;
    }
    let mean_w = d.crank_speed_rad_s.iter().sum::<f64>() / d.crank_speed_rad_s.len() as f64;
    Ok((
        job,
        DriveTruth {
            speed_variation: d.speed_variation,
            strokes_per_minute: mean_w * 60.0 / TAU,
            drive_ratio: drive.ratio,
        },
    ))
}

#[cfg(test)]
mod drive_field_tests {
    use super::*;

    #[test]
    fn every_field_of_a_simulated_drive_has_its_one_bound_and_every_bound_its_field() {
        let all = SimulatedDrive {
            rated_power_w: Some(1.0),
            rated_slip: Some(2.0),
            rated_rpm: Some(3.0),
            synchronous_rpm: Some(4.0),
            motor_efficiency: Some(5.0),
            efficiency: Some(6.0),
            inertia_kg_m2: Some(7.0),
            drive_ratio: Some(8.0),
            motor_speed_noise_fraction: Some(9.0),
            switch_jitter_s: Some(10.0),
            switch_deg: Some(11.0),
        };
        let wire = serde_json::to_value(all).unwrap();
        let names: Vec<&str> = wire.as_object().unwrap().keys().map(String::as_str).collect();
        let mut declared: Vec<&str> = DRIVE_FIELDS.iter().map(|f| f.name).collect();
        declared.sort_unstable();
        assert_eq!(names, declared);
        for f in &DRIVE_FIELDS {
            assert_eq!(drive_value(&all, f.name), wire[f.name].as_f64(), "{}", f.name);
            assert!(f.lo < f.hi, "{}", f.name);
        }
    }
}
