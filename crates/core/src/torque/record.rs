//! The torque analysis of a record's own load channel: the load cell's,
//! the clock's and the motor's samples recorded beside the beam and crank
//! angles, with the unit's data (ratings, SU, counterbalance), analysed on
//! the unit identified from the same record ([`super::identified`]), so
//! that the gearbox torque carries the geometry's uncertainty.
//!
//! [`RecordTorque::new`] checks everything that can be checked before the
//! identification (lengths, bounds, that a counterbalance source is
//! given); [`analyse_record`] runs [`analyse`] once the
//! identification has given the unit and the API crank angles.

use crate::identify::quality::{Quality, Verdict};
use crate::identify::{Identification, InputError};
use crate::shown::Shown;

use super::analysis::{
    analyse, check_optional, CounterbalanceSource, TorqueAnalysis, TorqueInput,
    MAX_ARTICULATING_INERTIA_KG_M2, MAX_LOAD_NOISE_N, MAX_RATING,
};
use super::card::{Card, LOAD_FIELD, MAX_LOAD_N, MAX_TIME_S, TIME_FIELD};
use super::counterbalance::{
    check_efficiency, fit_from_motor_power, CounterbalanceFit, CounterweightLayout, ImpliedCounterbalance,
    MotorPower, POWER_FIELD,
};
use super::designation::Designation;
use super::identified::{api_crank_angles, identified_unit, length_covariance, NotAnalysable};
use super::net::add_rotary_torque;
use super::net::{net_torque, Counterbalance, TorqueSample, TorqueUnit};
use super::peak::LengthCovariance;
use super::rotary::{fit_with_motions, rotary_torque, Motions, RotaryOptions, MAX_ROTARY_INERTIA_KG_M2};
use super::work::{articulating_inertia_torque, crank_motion};
use crate::identify::uncertainty::Z_95;

pub use super::counterbalance::DEFAULT_MOTOR_EFFICIENCY;

pub use super::card::{MAX_STROKES_PER_MINUTE, MIN_STROKES_PER_MINUTE};

/// The unit's data the torque analysis takes besides its dimensions.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct UnitData {
    /// Its API 11E designation, whose ratings are used unless declared.
    pub designation: Option<Designation>,
    /// The gear reducer's rating (N m), overriding the designation's.
    pub gearbox_rating_n_m: Option<f64>,
    /// The structure's rating (N), overriding the designation's.
    pub structure_rating_n: Option<f64>,
    /// SU (N); 0 when not declared.
    pub structural_unbalance_n: Option<f64>,
    /// The counterbalance, if declared; else estimated from motor power.
    pub counterbalance: Option<Counterbalance>,
    /// The efficiency of motor and drive, if declared.
    pub motor_efficiency: Option<f64>,
    /// The articulating inertia about the centre bearing (kg m^2).
    pub articulating_inertia_kg_m2: Option<f64>,
    /// The rotating inertia reduced to the crank (kg m^2), if known; else,
    /// with motor power and time stamps, fitted.
    pub rotary_inertia_kg_m2: Option<f64>,
    /// The crank's speed for a record without time stamps (strokes per
    /// minute).
    pub strokes_per_minute: Option<f64>,
    /// The load channel's noise (N), if known.
    pub load_noise_n: Option<f64>,
    /// Where the counterweights sit, to say where to move them.
    pub counterweights: Option<CounterweightLayout>,
}

/// A record's channels for the torque analysis, one value per sample.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadChannelsRecord {
    /// The polished-rod load (N).
    pub polished_rod_load_n: Vec<f64>,
    /// Time (s), strictly increasing.
    pub time_s: Option<Vec<f64>>,
    /// The motor's input power (W), negative while it generates.
    pub motor_power_w: Option<Vec<f64>>,
}

/// A record's load channels and the unit's data, checked.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordTorque {
    channels: LoadChannelsRecord,
    data: UnitData,
    fallback: CounterbalanceFallback,
}

/// Where a record's counterbalance may come from when its unit data
/// declare none and it has no motor power.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CounterbalanceFallback {
    /// Nowhere: the record is refused.
    Refused,
    /// The `load` method, which finds the record's crank angle from the
    /// load, implies it with its fit of the crank's speed (the slip line's
    /// counterbalance term, `sensorless::load::Counterbalance`).
    LoadMethod,
}

/// What the fit that found a record's crank angle implies about its drive
/// (the `load` method's: `sensorless::load::DriveCoefficients`), which the
/// torque analysis takes where the unit's data and the motor's power say
/// nothing.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ImpliedDrive {
    /// The counterbalance, for a record declaring none and without the
    /// motor's power ([`CounterbalanceFallback::LoadMethod`]).
    pub counterbalance: Option<ImpliedCounterbalance>,
    /// J and its standard error (kg m^2), for a record declaring none
    /// whose J is not fitted from the motor's power.
    pub rotary_inertia_kg_m2: Option<(f64, f64)>,
}

fn check_channel(
    field: &'static str,
    values: &[f64],
    samples: usize,
    max: f64,
    unit: &str,
) -> Result<(), InputError> {
    if values.len() != samples {
        return Err(InputError::new(
            field,
            format!(
                "must have one value per sample of cycle.crank_angle_deg ({samples}), got {}",
                values.len()
            ),
        ));
    }
    match values.iter().position(|v| !(v.is_finite() && v.abs() <= max)) {
        Some(i) => Err(InputError::at(
            field,
            i,
            format!(
                "must be a finite number between -{max} and {max} {unit}, got {}",
                Shown(values[i])
            ),
        )),
        None => Ok(()),
    }
}

impl RecordTorque {
    /// Checks the channels of a record of `samples` samples and the unit's
    /// data: each channel one value per sample within its bounds (loads
    /// within +-[`MAX_LOAD_N`], beyond any rod string), times strictly
    /// increasing, the data within theirs; a counterbalance (declared, or
    /// motor power with times or a declared speed) to analyse with. A gear
    /// reducer's rating (declared or designated) is optional: without one
    /// the analysis has no loading and no envelope.
    pub fn new(samples: usize, channels: LoadChannelsRecord, data: UnitData) -> Result<Self, InputError> {
        Self::with_fallback(samples, channels, data, CounterbalanceFallback::Refused)
    }

    /// The same, with a counterbalance that may come from `fallback` when
    /// neither the data nor the motor's power give one.
    pub fn with_fallback(
        samples: usize,
        channels: LoadChannelsRecord,
        data: UnitData,
        fallback: CounterbalanceFallback,
    ) -> Result<Self, InputError> {
        check_channel(
            LOAD_FIELD,
            &channels.polished_rod_load_n,
            samples,
            MAX_LOAD_N,
            "N (2 MN, beyond any rod string)",
        )?;
        if let Some(t) = &channels.time_s {
            check_channel(TIME_FIELD, t, samples, MAX_TIME_S, "s")?;
            if let Some(i) = (1..t.len()).find(|&i| t[i] <= t[i - 1]) {
                return Err(InputError::at(
                    TIME_FIELD,
                    i,
                    format!(
                        "must increase strictly, got {} after {}",
                        Shown(t[i]),
                        Shown(t[i - 1])
                    ),
                ));
            }
        }
        check_optional(
            "gearbox_rating_n_m",
            data.gearbox_rating_n_m,
            1.0,
            MAX_RATING,
            "N m",
        )?;
        check_optional(
            "structure_rating_n",
            data.structure_rating_n,
            1.0,
            MAX_RATING,
            "N",
        )?;
        check_optional(
            "structural_unbalance_n",
            data.structural_unbalance_n,
            -MAX_LOAD_N,
            MAX_LOAD_N,
            "N",
        )?;
        check_optional("load_noise_n", data.load_noise_n, 0.0, MAX_LOAD_NOISE_N, "N")?;
        check_optional(
            "articulating_inertia_kg_m2",
            data.articulating_inertia_kg_m2,
            0.0,
            MAX_ARTICULATING_INERTIA_KG_M2,
            "kg m^2",
        )?;
        check_optional(
            "rotary_inertia_kg_m2",
            data.rotary_inertia_kg_m2,
            0.0,
            MAX_ROTARY_INERTIA_KG_M2,
            "kg m^2",
        )?;
        check_optional(
            "strokes_per_minute",
            data.strokes_per_minute,
            MIN_STROKES_PER_MINUTE,
            MAX_STROKES_PER_MINUTE,
            "strokes per minute",
        )?;
        if let Some(e) = data.motor_efficiency {
            check_efficiency("motor_efficiency", e)?;
        }
        // Checked whether or not it is used (a declared counterbalance
        // leaves it unused), so that no value beyond a rule is kept.
        if let Some(p) = &channels.motor_power_w {
            if p.len() != samples {
                return Err(InputError::new(
                    POWER_FIELD,
                    format!(
                        "must have one value per sample of cycle.crank_angle_deg ({samples}), got {}",
                        p.len()
                    ),
                ));
            }
            MotorPower::new(
                p.clone(),
                data.motor_efficiency.unwrap_or(DEFAULT_MOTOR_EFFICIENCY),
            )?;
        }
        if data.counterbalance.is_none() {
            if channels.motor_power_w.is_none() && fallback == CounterbalanceFallback::Refused {
                return Err(InputError::new(
                    "counterbalance",
                    "is needed with a load channel and no cycle.motor_power_w: give the cranks' max_moment_n_m and \
                     offset_deg, or the motor's power with cycle.time_s to estimate them (a record whose crank angle \
                     the load method finds, with neither cycle.crank_angle_deg nor a motor channel, implies them)",
                ));
            }
            if channels.time_s.is_none() && data.strokes_per_minute.is_none() {
                return Err(InputError::new(
                    TIME_FIELD,
                    "is needed with cycle.motor_power_w: the crank's speed turns power into torque (or declare \
                     strokes_per_minute for a constant speed)",
                ));
            }
        }
        Ok(RecordTorque {
            channels,
            data,
            fallback,
        })
    }

    /// The channels.
    pub fn channels(&self) -> &LoadChannelsRecord {
        &self.channels
    }

    /// The unit's data.
    pub fn data(&self) -> &UnitData {
        &self.data
    }
}

/// The torque analysis of a record: the identified unit, the card in API
/// 11E's crank angles and the analysis.
#[derive(Debug, Clone)]
pub struct RecordAnalysis {
    /// The identified unit, with the SU used.
    pub unit: TorqueUnit,
    /// The card: the load against the API crank angle.
    pub card: Card,
    /// The analysis.
    pub analysis: TorqueAnalysis,
    /// The motor's mean input power over the record (W), trapezoid rule
    /// over its time stamps, when it has both.
    pub motor_mean_power_w: Option<f64>,
}

impl RecordTorque {
    /// Analyses the card of `unit` whose API 11E crank angles (deg, one
    /// path over the record's turns) are `crank_api_deg`, with the
    /// covariance of its lengths, if uncertain, and the noise of the
    /// crank-angle readings the angles come from (deg), if they are
    /// readings.
    pub fn analyse(
        &self,
        unit: TorqueUnit,
        crank_api_deg: Vec<f64>,
        geometry_covariance: Option<LengthCovariance>,
        crank_angle_noise_deg: Option<f64>,
        implied: ImpliedDrive,
    ) -> Result<RecordAnalysis, InputError> {
        let (data, channels) = (&self.data, &self.channels);
        let (unit, card) = self.card(unit, crank_api_deg)?;
        let counterbalance =
            match (&data.counterbalance, &channels.motor_power_w) {
                (Some(c), _) => CounterbalanceSource::Declared(*c),
                (None, Some(power)) => CounterbalanceSource::MotorPower {
                    power: MotorPower::new(
                        power.clone(),
                        data.motor_efficiency.unwrap_or(DEFAULT_MOTOR_EFFICIENCY),
                    )?,
                    fit_unbalance: false,
                    efficiency_declared: data.motor_efficiency.is_some(),
                },
                (None, None) => match (implied.counterbalance, self.fallback) {
                    (Some(i), CounterbalanceFallback::LoadMethod) => CounterbalanceSource::Implied(i),
                    (None, CounterbalanceFallback::LoadMethod) => return Err(InputError::new(
                        "counterbalance",
                        "is needed: the load method, whose fit of the crank's speed gives it for a record \
                         without cycle.motor_power_w, did not fit this record (a warning says why)",
                    )),
                    // `RecordTorque::new` refuses a record with neither.
                    (_, CounterbalanceFallback::Refused) => {
                        return Err(InputError::new(
                            "counterbalance",
                            "is needed without cycle.motor_power_w",
                        ))
                    }
                },
            };
        let input = TorqueInput {
            unit,
            designation: data.designation,
            gearbox_rating_n_m: data.gearbox_rating_n_m,
            structure_rating_n: data.structure_rating_n,
            card: card.clone(),
            counterbalance,
            geometry_covariance,
            load_noise_n: data.load_noise_n,
            crank_angle_noise_deg,
            articulating_inertia_kg_m2: data.articulating_inertia_kg_m2,
            rotary_inertia_kg_m2: data.rotary_inertia_kg_m2,
            strokes_per_minute: data.strokes_per_minute,
            counterweights: data.counterweights.clone(),
            implied_rotary_inertia_kg_m2: implied.rotary_inertia_kg_m2,
        };
        let analysis = analyse(&input)?;
        let unit = unit.with_structural_unbalance(analysis.counterbalance.structural_unbalance_n)?;
        let motor_mean_power_w = match (&channels.motor_power_w, card.time_s()) {
            (Some(p), Some(t)) => mean_over_time(p, t),
            _ => None,
        };
        Ok(RecordAnalysis {
            unit,
            card,
            analysis,
            motor_mean_power_w,
        })
    }
}

impl RecordTorque {
    /// `unit` with the declared SU, and the card of its API crank angles.
    fn card(&self, unit: TorqueUnit, crank_api_deg: Vec<f64>) -> Result<(TorqueUnit, Card), InputError> {
        let unit = unit.with_structural_unbalance(self.data.structural_unbalance_n.unwrap_or(0.0))?;
        let card = Card::new(
            self.channels.polished_rod_load_n.clone(),
            crank_api_deg,
            self.channels.time_s.clone(),
        )?;
        Ok((unit, card))
    }

    /// The counterbalance fitted from motor power alone, on `unit` with the
    /// API crank angles `crank_api_deg`: the part of [`RecordTorque::analyse`]
    /// that the geometry's share of its errors is taken from, on the
    /// record's crank motion `motions` (`None` without time stamps).
    fn fit_counterbalance(
        &self,
        unit: TorqueUnit,
        crank_api_deg: Vec<f64>,
        motions: Option<&Motions>,
    ) -> Result<CounterbalanceFit, InputError> {
        let (data, channels) = (&self.data, &self.channels);
        let (unit, card) = self.card(unit, crank_api_deg)?;
        let power = channels
            .motor_power_w
            .clone()
            .ok_or_else(|| InputError::new(POWER_FIELD, "is needed to fit the counterbalance"))?;
        let power = MotorPower::new(power, data.motor_efficiency.unwrap_or(DEFAULT_MOTOR_EFFICIENCY))?;
        // The record's motion exactly when it has time stamps
        // ([`Motions::of`]).
        if let Some(m) = motions {
            let options = RotaryOptions {
                inertia_kg_m2: data.rotary_inertia_kg_m2,
                efficiency_declared: data.motor_efficiency.is_some(),
                fit_unbalance: false,
                articulating_inertia_kg_m2: data.articulating_inertia_kg_m2,
            };
            return Ok(fit_with_motions(&unit, &card, &power, &options, m)?.fit);
        }
        let motion = crank_motion(&card);
        let speed = match (&motion, data.strokes_per_minute) {
            (Some(m), _) => m.speed_rad_s.clone(),
            (None, Some(spm)) => vec![spm * std::f64::consts::TAU / 60.0; card.len()],
            (None, None) => {
                return Err(InputError::new(
                    TIME_FIELD,
                    "is needed to turn motor power into torque",
                ))
            }
        };
        let inertia = match (data.articulating_inertia_kg_m2, &motion) {
            (Some(i), Some(m)) => Some(articulating_inertia_torque(&unit, &card, m, i)),
            _ => None,
        };
        fit_from_motor_power(&unit, &card, &power, &speed, inertia.as_deref(), false)
    }
}

/// The per-sample torque of an analysis kept without its rows (a job's),
/// computed again from the record on the unit `id` identified, with the
/// counterbalance, SU and rotary inertia (kg m^2, if its torque was in the
/// net torque) the analysis used: the rows [`analyse_record`] gives,
/// without the peak's, the counterbalance's or the envelope's work.
pub fn record_samples(
    id: &Identification,
    readings_deg: &[f64],
    record: &RecordTorque,
    used: &Counterbalance,
    structural_unbalance_n: f64,
    rotary_inertia_kg_m2: Option<f64>,
) -> Result<Vec<TorqueSample>, NotAnalysable> {
    let unit = identified_unit(id, 0.0)?;
    let crank = api_crank_angles(id, &unit, readings_deg);
    let (unit, card) = record.card(unit, crank).map_err(NotAnalysable::Input)?;
    let unit = unit
        .with_structural_unbalance(structural_unbalance_n)
        .map_err(NotAnalysable::Input)?;
    let motion = crank_motion(&card);
    let inertia = match (record.data.articulating_inertia_kg_m2, &motion) {
        (Some(i), Some(m)) => Some(articulating_inertia_torque(&unit, &card, m, i)),
        _ => None,
    };
    let mut samples = net_torque(&unit, &card, used, inertia.as_deref());
    if let (Some(j), Some(m)) = (rotary_inertia_kg_m2, &motion) {
        add_rotary_torque(&card, &mut samples, &mut [], &rotary_torque(j, m));
    }
    Ok(samples)
}

/// Analyses the load channel of the record `readings_deg` (its crank
/// readings) came from, on the unit `id` identified from it, with the
/// geometry's covariance and the readings' noise (as the beam-angle fit
/// estimates it) carried into the peak.
pub fn analyse_record(
    id: &Identification,
    readings_deg: &[f64],
    record: &RecordTorque,
) -> Result<RecordAnalysis, NotAnalysable> {
    analyse_record_with(id, readings_deg, record, ImpliedDrive::default())
}

/// The same, with what the fit that found the record's crank angle
/// `implied` about its drive ([`ImpliedDrive`]).
pub fn analyse_record_with(
    id: &Identification,
    readings_deg: &[f64],
    record: &RecordTorque,
    implied: ImpliedDrive,
) -> Result<RecordAnalysis, NotAnalysable> {
    let unit = identified_unit(id, 0.0)?;
    let crank = api_crank_angles(id, &unit, readings_deg);
    let covariance = length_covariance(id);
    let mut analysed = record
        .analyse(
            unit,
            crank,
            covariance,
            id.noise.map(|n| n.crank_angle_deg),
            implied,
        )
        .map_err(NotAnalysable::Input)?;
    if let (Some(fit), Some(cov)) = (analysed.analysis.counterbalance.fit.as_mut(), covariance) {
        // The crank's motion once, on the identified unit's card: moving a
        // length leaves it as it is ([`Motions`]).
        let motions = Motions::of(&analysed.card);
        widen_by_geometry(fit, id, readings_deg, record, cov.matrix(), motions.as_ref())?;
    }
    check_finite(&analysed.analysis)?;
    Ok(analysed)
}

/// The figures a poorly identified unit can leave undefined: the peak's
/// and the minimum's errors (the torque factor at lengths a standard error
/// away may not exist), and what follows from them.
fn check_finite(a: &TorqueAnalysis) -> Result<(), NotAnalysable> {
    let mut figures = vec![
        ("peak", a.peak.net_torque_n_m),
        ("peak's standard error", a.peak.std_error_n_m),
        ("peak's interval", a.peak.interval_95_n_m.0),
        ("peak's interval", a.peak.interval_95_n_m.1),
        ("minimum", a.minimum.net_torque_n_m),
        ("minimum's standard error", a.minimum.std_error_n_m),
        ("minimum's interval", a.minimum.interval_95_n_m.0),
        ("minimum's interval", a.minimum.interval_95_n_m.1),
    ];
    if let Some(l) = &a.loading {
        figures.push(("gearbox loading", l.loading_percent));
        for p in [
            l.probability_exceeds,
            l.probability_peak_exceeds,
            l.probability_minimum_exceeds,
        ] {
            figures.push(("probability of exceeding the rating", p));
        }
    }
    if let Some(f) = &a.counterbalance.fit {
        figures.push(("counterbalance's standard error", f.std_error_moment_n_m));
        figures.push(("counterbalance's standard error", f.std_error_offset_deg));
    }
    match figures.into_iter().find(|(_, v)| !v.is_finite()) {
        Some((what, _)) => Err(NotAnalysable::TooUncertain(what)),
        None => Ok(()),
    }
}

/// Adds the identified lengths' share to the errors of a counterbalance
/// fitted from motor power (the delta method, with each length's
/// derivative by a central difference): the torque factors the fit
/// divides the motor's torque among are the identified unit's, so an error
/// of the lengths moves M and tau as much as the power's noise does on a
/// long record. Every refit takes the record's crank motion `motions`.
fn widen_by_geometry(
    fit: &mut CounterbalanceFit,
    id: &Identification,
    readings_deg: &[f64],
    record: &RecordTorque,
    cov: &[[f64; 5]; 5],
    motions: Option<&Motions>,
) -> Result<(), NotAnalysable> {
    let fitted_at = |k: usize, h: f64| -> Result<(f64, f64), NotAnalysable> {
        let mut moved = id.clone();
        let l = &mut moved.linkage;
        match k {
            0 => l.link_length += h,
            1 => l.base_length += h,
            2 => l.height += h,
            3 => l.rear_arm += h,
            _ => {
                if let Some(f) = moved.front_arm.as_mut() {
                    f.front_arm += h
                }
            }
        }
        let unit = identified_unit(&moved, 0.0)?;
        let crank = api_crank_angles(&moved, &unit, readings_deg);
        let f = record
            .fit_counterbalance(unit, crank, motions)
            .map_err(NotAnalysable::Input)?;
        Ok((f.counterbalance.max_moment_n_m(), f.counterbalance.offset_deg()))
    };
    let mut jm = [0.0; 5];
    let mut jt = [0.0; 5];
    for k in 0..5 {
        // A step of a tenth of the length's standard error (at least a
        // tenth of a millimetre): small against the lengths, large against
        // rounding.
        let h = (0.1 * cov[k][k].max(0.0).sqrt()).max(1e-4);
        let (mp, tp) = fitted_at(k, h)?;
        let (mn, tn) = fitted_at(k, -h)?;
        jm[k] = (mp - mn) / (2.0 * h);
        jt[k] = (tp - tn) / (2.0 * h);
    }
    let quad = |a: &[f64; 5]| -> f64 {
        (0..5)
            .flat_map(|i| (0..5).map(move |j| (i, j)))
            .map(|(i, j)| a[i] * cov[i][j] * a[j])
            .sum::<f64>()
            .max(0.0)
    };
    let (mm, tt) = (
        fit.counterbalance.max_moment_n_m(),
        fit.counterbalance.offset_deg(),
    );
    fit.std_error_moment_n_m = fit.std_error_moment_n_m.hypot(quad(&jm).sqrt());
    fit.std_error_offset_deg = fit.std_error_offset_deg.hypot(quad(&jt).sqrt());
    let (se_m, se_t) = (fit.std_error_moment_n_m, fit.std_error_offset_deg);
    fit.interval_moment_n_m = (mm - Z_95 * se_m, mm + Z_95 * se_m);
    fit.interval_offset_deg = (tt - Z_95 * se_t, tt + Z_95 * se_t);
    Ok(())
}

/// The polished rod's power over the motor's mean input power outside
/// which the load and the power cannot be of one unit. The surface
/// system (motor, belts, gear reducer and linkage) passes on less than
/// the motor takes in and never more: 0.775 on `/v1/simulate`'s Table 1
/// record with a drive and a load (seed 11, motor efficiency 0.855), less
/// on a motor lightly loaded. The record's mean over part of a turn, and
/// its kinetic energy's change, move the ratio a little; a load in kN or
/// a power in kW or hp moves it by hundreds or thousands of times, and
/// newtons sent as `polished_rod_load_lbf` by 4.45. Pounds sent as
/// newtons (4.45 times low) are not told apart from a meter reading the
/// apparent power of a lightly loaded motor, and pass.
pub const ROD_TO_MOTOR_POWER: (f64, f64) = (0.15, 1.2);

/// The energy's check of a record with the motor's power and time stamps
/// (the identity docs/torque.md states over whole turns): the reason when
/// the polished rod's power ([`Work::polished_rod_power_w`]) lies outside
/// [`ROD_TO_MOTOR_POWER`] of the motor's mean input.
///
/// [`Work::polished_rod_power_w`]: super::work::Work::polished_rod_power_w
pub fn power_mismatch(r: &RecordAnalysis) -> Option<String> {
    let (motor, rod) = (r.motor_mean_power_w?, r.analysis.work.polished_rod_power_w?);
    let (lo, hi) = ROD_TO_MOTOR_POWER;
    let ratio = rod / motor;
    if (lo..=hi).contains(&ratio) {
        return None;
    }
    Some(format!(
        "The polished rod's power from the load card is {rod:.0} W where the motor's mean input from \
         cycle.motor_power_w is {motor:.0} W: {ratio:.3} of it, where a beam unit's motor and drive pass {lo} to \
         {hi}. The load and the power are not of one unit: check that the load is in newtons \
         (polished_rod_load_lbf takes pounds) and the power in watts."
    ))
}

/// The time mean of `v` sampled at the times `t` (trapezoid rule).
fn mean_over_time(v: &[f64], t: &[f64]) -> Option<f64> {
    let span = t.last()? - t.first()?;
    let area: f64 = (1..t.len().min(v.len()))
        .map(|i| 0.5 * (v[i] + v[i - 1]) * (t[i] - t[i - 1]))
        .sum();
    (span > 0.0).then(|| area / span)
}

/// What the torque analysis finds that the verdict must say: a card above
/// the structure's rating, a gear reducer likely overloaded, or no torque
/// where one was asked for. None of them is an error of the record, and
/// none leaves the result a plain success.
pub fn grade(quality: &mut Quality, outcome: &Result<RecordAnalysis, NotAnalysable>) {
    match outcome {
        Ok(r) => {
            let a = &r.analysis;
            if let Some(reason) = power_mismatch(r) {
                quality.flag(Verdict::Questionable, reason);
            }
            if let (Some(p), Some(s)) = (a.structure_loading_percent, a.structure_rating_n) {
                if p > 100.0 {
                    quality.flag(
                        Verdict::Questionable,
                        format!(
                            "The polished-rod load reaches {p:.0} % of the structure's rating ({s:.0} N): the unit is \
                             overloaded."
                        ),
                    );
                }
            }
            let Some(loading) = &a.loading else { return };
            if loading.probability_exceeds > 0.5 {
                quality.flag(
                    Verdict::Questionable,
                    format!(
                        "The gear reducer is loaded to {:.0} % of its rating: the net torque more likely than not \
                         exceeds it (probability {:.2}).",
                        loading.loading_percent, loading.probability_exceeds
                    ),
                );
            } else if let Some((e, angle)) = [&a.peak, &a.minimum].into_iter().find_map(|e| {
                // The sample's own noise, which lifts the extreme sample of
                // a card, is allowed for at two standard deviations.
                let sample = a.samples.get(e.sample_index);
                let noise = sample.map_or(0.0, |s| (s.torque_factor_m * a.load_noise_n).abs());
                let above = e.sample_net_torque_n_m.abs() - 2.0 * noise > loading.rating_n_m;
                (e.misfit_n_m.is_some() && above)
                    .then(|| (e, sample.map_or(e.crank_angle_deg, |s| s.crank_angle_deg)))
            }) {
                // The smoothed extreme rounds a corner off: below the rating
                // it does not clear a card whose corner lies above it.
                quality.flag(
                    Verdict::Questionable,
                    format!(
                        "The net torque turns a corner at {angle:.0} deg that its smoothed estimate rounds off, and \
                         the card's sample there, {:.0} N m, exceeds the gear reducer's rating ({:.0} N m): the \
                         reducer may be overloaded at the corner.",
                        e.sample_net_torque_n_m, loading.rating_n_m
                    ),
                );
            }
        }
        Err(why) => quality.flag(
            Verdict::Questionable,
            format!("The record has a load channel, but no gearbox torque could be computed: {why}"),
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::identify::{identify_quietly, IdentifyConfig};
    use crate::model::{CrankFrame, Rotation};
    use crate::synthetic::{Noise, Synthetic};
    use crate::torque::peak::gearbox_loading;
    use crate::torque::{load_channels, LoadModel};

    fn record() -> (Identification, Vec<f64>, RecordTorque) {
        let mut s = Synthetic::table1();
        s.noise = Noise::REALISTIC;
        s.frame = CrankFrame::new(40.0, Rotation::Clockwise);
        let c = s.generate().unwrap();
        let model = LoadModel::example(45_000.0, 0.0).unwrap();
        let l = load_channels(&c, &model, 1).unwrap();
        let m = c.measurements(false).unwrap();
        let torque = RecordTorque::new(
            m.len(),
            LoadChannelsRecord {
                polished_rod_load_n: l.polished_rod_load_n,
                time_s: Some(l.time_s),
                motor_power_w: Some(l.motor_power_w),
            },
            UnitData {
                gearbox_rating_n_m: Some(40_000.0),
                // The default efficiency, declared: the power was made at
                // 0.9, and the counterbalance fitted at 0.85 puts the peak
                // on the card's corner, which the grading tests need.
                motor_efficiency: Some(0.85),
                ..UnitData::default()
            },
        )
        .unwrap();
        let id = identify_quietly(&m, &IdentifyConfig::default().with_seed(2)).unwrap();
        (id, c.crank_angle_deg, torque)
    }

    #[test]
    fn the_rows_computed_again_for_a_kept_analysis_are_the_rows_of_the_analysis() {
        let (id, readings, torque) = record();
        let a = analyse_record(&id, &readings, &torque).unwrap().analysis;
        let cb = &a.counterbalance;
        let j = a.rotary.map(|r| r.inertia_kg_m2);
        let rows = record_samples(&id, &readings, &torque, &cb.used, cb.structural_unbalance_n, j).unwrap();
        assert_eq!(rows, a.samples);
    }

    #[test]
    fn a_torque_whose_errors_are_undefined_is_not_analysable_rather_than_reported_with_nulls() {
        let (id, readings, torque) = record();
        let analysed = analyse_record(&id, &readings, &torque).unwrap();
        assert_eq!(check_finite(&analysed.analysis), Ok(()));
        let mut a = analysed.analysis;
        a.peak.std_error_n_m = f64::NAN;
        assert_eq!(
            check_finite(&a),
            Err(NotAnalysable::TooUncertain("peak's standard error"))
        );
    }

    #[test]
    fn a_corner_the_quadratic_rounds_off_is_measured_and_a_rating_below_it_is_more_likely_than_not_exceeded()
    {
        let (id, readings, torque) = record();
        let analysed = analyse_record(&id, &readings, &torque).unwrap();
        let peak = analysed.analysis.peak.clone();
        // The model's card turns a corner at its peak (a valve's).
        let corner = peak.corner.expect("a corner");
        let verdict = |rating: f64, misfit: Option<f64>, sample: f64| {
            let mut r = analysed.clone();
            r.analysis.peak.misfit_n_m = misfit;
            r.analysis.peak.sample_net_torque_n_m = sample;
            r.analysis.loading = Some(gearbox_loading(&r.analysis.peak, &r.analysis.minimum, rating));
            let mut q = id.quality.clone();
            grade(&mut q, &Ok(r));
            q
        };
        // A rating the quadratic's estimate clears by far, which the
        // corner's estimate exceeds.
        let below = 0.5 * (corner.quadratic_n_m + corner.quadratic_std_error_n_m * 4.0 + peak.net_torque_n_m);
        assert!(
            corner.quadratic_n_m + 4.0 * corner.quadratic_std_error_n_m < below
                && below < peak.interval_95_n_m.0,
            "{peak:?}"
        );
        let q = verdict(below, None, peak.sample_net_torque_n_m);
        assert_eq!(q.verdict, Verdict::Questionable, "{q:?}");
        assert!(
            q.reasons.iter().any(|r| r.contains("more likely than not")),
            "{q:?}"
        );
        // Where the measuring fit still rounds a corner off (a sharper
        // one, its sample above the interval by more than its noise), a
        // corner sample above the rating is not cleared by an estimate
        // below it.
        let a = &analysed.analysis;
        let noise = 2.0 * a.samples[peak.sample_index].torque_factor_m.abs() * a.load_noise_n;
        let (rating, sample) = (
            peak.interval_95_n_m.1 + 1.0,
            peak.interval_95_n_m.1 + noise + 1_000.0,
        );
        let q = verdict(rating, Some(500.0), sample);
        assert_eq!(q.verdict, Verdict::Questionable, "{q:?}");
        assert!(q.reasons.iter().any(|r| r.contains("corner")), "{q:?}");
        let q = verdict(rating, None, sample);
        assert!(!q.reasons.iter().any(|r| r.contains("corner")), "{q:?}");
        let good = verdict(2.0 * sample, Some(500.0), sample);
        assert!(!good.reasons.iter().any(|r| r.contains("corner")), "{good:?}");
    }

    #[test]
    fn a_load_channel_without_a_counterbalance_source_is_refused_by_name_and_one_without_a_rating_is_not() {
        let (_, readings, torque) = record();
        let n = readings.len();
        let channels = torque.channels().clone();
        // The rating bounds the loading and the envelope alone.
        RecordTorque::new(n, channels.clone(), UnitData::default()).unwrap();
        let rated = UnitData {
            gearbox_rating_n_m: Some(40_000.0),
            ..UnitData::default()
        };
        let powerless = LoadChannelsRecord {
            motor_power_w: None,
            ..channels.clone()
        };
        assert_eq!(
            RecordTorque::new(n, powerless, rated.clone()).unwrap_err().field,
            "counterbalance"
        );
        let timeless = LoadChannelsRecord {
            time_s: None,
            ..channels
        };
        assert_eq!(
            RecordTorque::new(n, timeless, rated).unwrap_err().field,
            TIME_FIELD
        );
    }
}
