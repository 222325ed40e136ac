//! The crank reading of a record, by the best method its channels allow:
//! the stage that runs before the identification when a record has no
//! crank-angle channel (docs/crank-angle.md).
//!
//! In order of preference ([`Method`]):
//!
//! 1. `measured`: the record's own crank angle, used as it is;
//! 2. `motor_speed`: the motor's speed integrated through the drive ratio
//!    ([`crank_angle::from_motor_speed`]);
//! 3. `motor_power`: the motor's speed read from its input power through
//!    the nameplate's slip line ([`crank_angle::speed_from_power`]), then
//!    as 2. The nameplate is taken as it is: fitting its slip
//!    ([`crank_angle::fit_slip_scale`]) costs about twelve
//!    identifications a record;
//! 4. `load`: the crank's speed tied to the net torque through the
//!    motor's slip line, fitted jointly with the lengths from the beam
//!    angle, the polished-rod load, time and the switch
//!    ([`crate::sensorless::load::from_load`]); the reading is the joint
//!    fit's, kept per sample ([`LoadReading`]). When the fit fails the
//!    reading is the time method's, and [`Found::load_failure`] says why;
//! 5. `time`: constant crank speed, between the switch's firings when it
//!    fired twice or more ([`crank_angle::from_switch`], the field
//!    packages' baseline), else over the record at the beam angle's period
//!    in time. The crank's speed varies 3 % to 15 % within a turn, which
//!    this method cannot see: its lengths can be off by tens of per cent.
//!
//! The drive ratio N (motor turns per crank turn) is the caller's when
//! given, else the beam angle's period in motor revolutions (the switch's
//! when the beam angle shows none). Its standard error enters the lengths'
//! ([`add_ratio_uncertainty`]): the lengths are fitted again, from the
//! identification's result, on the readings at N - se and N + se, and half
//! the difference is a standard error of each length, added in quadrature
//! (and its outer product to the lengths' covariance).

use crate::crank_angle::{
    self, coarse_period, from_motor_speed, from_switch, motor_revolutions, period_from_beam_angle,
    CrankAngleError, RatioSource,
};
use crate::drive::InductionMotor;
use crate::identify::beam_fit::{fit, BeamData, FitStart};
use crate::identify::uncertainty::{horizontal_offset_variance, Z_95};
use crate::identify::{Identification, IdentifyConfig, IdentifyError};
use crate::sensorless::crb::{InformationSet, SensorNoise};
use crate::sensorless::load::{from_load_observed, DriveCoefficients, LoadSettings};
use crate::sensorless::{Record, SensorlessError};
use crate::torque::{CounterbalanceFallback, ImpliedCounterbalance, ImpliedDrive};

/// The fastest motor speed a record may carry (rpm): the fastest
/// synchronous speed [`InductionMotor::check`] accepts.
pub const MAX_MOTOR_RPM: f64 = crate::drive::MAX_SYNCHRONOUS_RPM;

/// The largest drive ratio accepted (motor turns per crank turn). Pumping
/// units' reducers are about 30:1 and their belts up to about 6:1.
pub const MAX_DRIVE_RATIO: f64 = 1000.0;

/// The least drive ratio accepted.
pub const MIN_DRIVE_RATIO: f64 = 1.0;

/// The motor efficiency taken when the nameplate gives none: NEMA Design
/// D's, as [`InductionMotor::nema_d`] has it.
pub const DEFAULT_MOTOR_EFFICIENCY: f64 = 0.9;

/// How the crank reading was found, best first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Method {
    /// A crank-angle sensor's.
    Measured,
    /// From the motor's speed.
    MotorSpeed,
    /// From the motor's input power and its nameplate.
    MotorPower,
    /// From the polished-rod load, the speed tied to the net torque
    /// ([`crate::sensorless::load`]).
    Load,
    /// At constant crank speed, from the time stamps (and the switch).
    Time,
}

impl Method {
    /// The channels the crank angle was found from, as a sentence names
    /// them.
    pub fn channels_named(self) -> &'static str {
        match self {
            Method::MotorSpeed => "the motor's speed",
            Method::MotorPower => "the motor's power",
            Method::Load => "the polished-rod load",
            Method::Measured | Method::Time => "the time stamps",
        }
    }

    /// Every method, best first.
    pub const ALL: [Method; 5] = [
        Method::Measured,
        Method::MotorSpeed,
        Method::MotorPower,
        Method::Load,
        Method::Time,
    ];

    /// The name used in the API and the stores.
    pub fn as_str(self) -> &'static str {
        match self {
            Method::Measured => "measured",
            Method::MotorSpeed => "motor_speed",
            Method::MotorPower => "motor_power",
            Method::Load => "load",
            Method::Time => "time",
        }
    }

    /// Parses [`Method::as_str`].
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.as_str() == s)
    }

    /// Whether the lengths identified on this method's reading have
    /// standard errors and 95 % intervals to report: not for `time`
    /// ([`LENGTHS_NOT_DETERMINED`]).
    pub fn determines_length_intervals(self) -> bool {
        self != Method::Time
    }
}

/// Why the lengths of a `time` reading have no standard errors or
/// intervals. The identification's covariance takes the constant-speed
/// reading as exact, so its intervals held 39 of 1,200 (record, length)
/// pairs of the coverage sweep (3.2 %), and no local figure brings that to
/// the 93 % to 97 % aimed at (docs/crank-angle.md, "Uncertainty of the
/// time method"; `cargo run --release -p bpu-ssp-sweeps --example
/// crank_coverage -- 300`): widened by the Cramer-Rao bound of the
/// switch-and-time information set with two free harmonics of speed
/// (`sensorless::crb`, at the constant-speed estimate) they held 85.9 %
/// of the pairs, with a median half-width of 19.6 % of the length and 142
/// over 100 %; with the shift to the K = 2 fit added as the constant
/// speed's bias, 90.3 %, median 33.6 %. The free-harmonic fit of
/// `sensorless::time` held 84 % (Class I) and 53 % (Class III) with its
/// own covariance, at six joint fits a record. An interval wide enough to
/// hold the truth says nothing a length could be used for (1.5 % pins
/// one), so the result says the lengths are not determined instead.
pub const LENGTHS_NOT_DETERMINED: &str = "The lengths L, P, H and L_B are not determined: with the crank angle \
     taken at constant crank speed the identification's intervals, which take that crank angle as exact, held \
     the true length on 3 % of simulated records' lengths, and intervals that carry the crank speed's unknown \
     variation span from a tenth of the length to several times it, so the lengths' standard errors and \
     intervals are not reported.";

/// Where the drive ratio came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RatioOrigin {
    /// The caller's `drive_ratio`.
    Given,
    /// The beam angle's period in motor revolutions.
    BeamAngle,
    /// Motor revolutions between the switch's firings.
    Switch,
}

impl RatioOrigin {
    /// The name used in the API and the stores.
    pub fn as_str(self) -> &'static str {
        match self {
            RatioOrigin::Given => "given",
            RatioOrigin::BeamAngle => "beam_angle",
            RatioOrigin::Switch => "switch",
        }
    }

    /// Parses [`RatioOrigin::as_str`].
    pub fn parse(s: &str) -> Option<Self> {
        [RatioOrigin::Given, RatioOrigin::BeamAngle, RatioOrigin::Switch]
            .into_iter()
            .find(|m| m.as_str() == s)
    }
}

/// The drive ratio a reading used.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveRatio {
    /// N (motor turns per crank turn).
    pub ratio: f64,
    /// Its standard error; 0 when given, `None` when it could not be
    /// measured.
    pub std_error: Option<f64>,
    /// Where it came from.
    pub origin: RatioOrigin,
}

impl DriveRatio {
    /// N and its standard error when the record measured it (from the
    /// beam angle's period or the switch, not given), for what follows a
    /// well's drive over its jobs.
    pub fn measured(&self) -> Option<(f64, f64)> {
        let se = self.std_error.filter(|se| se.is_finite())?;
        (self.origin != RatioOrigin::Given).then_some((self.ratio, se))
    }
}

/// The channels a reading may be found from, by their names in the API.
#[derive(Debug, Clone, Copy, Default)]
pub struct CrankChannels<'a> {
    /// The beam angle per sample (deg).
    pub beam_angle_deg: &'a [f64],
    /// Time per sample (s), increasing.
    pub time_s: &'a [f64],
    /// The motor's speed per sample (rpm).
    pub motor_speed_rpm: Option<&'a [f64]>,
    /// The motor's input power per sample (W).
    pub motor_power_w: Option<&'a [f64]>,
    /// The once-per-turn switch's firings (s, from the first time stamp).
    pub switch_times_s: Option<&'a [f64]>,
    /// The motor's nameplate, for the power.
    pub motor: Option<InductionMotor>,
    /// The drive ratio, if known.
    pub drive_ratio: Option<f64>,
    /// The polished-rod load per sample (N), for the `load` method.
    pub polished_rod_load_n: Option<&'a [f64]>,
    /// The polished rod's displacement per sample (m), if recorded: the
    /// `load` method's starts use the rod's power.
    pub displacement_m: Option<&'a [f64]>,
    /// The measured crank radius R_m (m), for the `load` method.
    pub crank_radius_m: f64,
    /// The counterbalance's offset tau (deg, API Spec 11E's), if the
    /// unit's data declare it: the `load` method then fits one
    /// counterbalance coefficient fewer, which pins the Table 1 unit's
    /// lengths on most simulated records (docs/crank-angle.md).
    pub counterbalance_offset_deg: Option<f64>,
    /// SU (N), API Spec 11E's structural unbalance; 0 when not declared.
    pub structural_unbalance_n: f64,
}

/// What the crank-reading stage found, enough to build the reading again
/// from the same channels without searching ([`reading`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Found {
    /// The method used.
    pub method: Method,
    /// The drive ratio, for the motor's methods.
    pub drive_ratio: Option<DriveRatio>,
    /// The crank's period (s), for the time method without two switch
    /// firings.
    pub period_s: Option<f64>,
    /// The reading at the first sample (deg), for every method but the
    /// switch's constant speed.
    pub first_reading_deg: f64,
    /// The crank speed's variation within the turn (the relative amplitude
    /// (largest - smallest) / (2 mean)), for the motor's methods and the
    /// load's; the time method assumes none.
    pub speed_variation: Option<f64>,
    /// The RMS of the motor speed about its Fourier series in the crank
    /// angle (rpm): the speed model's residual, for the motor's methods.
    pub speed_residual_rpm: Option<f64>,
    /// Whether a switch firing set the reading's zero.
    pub zero_at_switch: bool,
    /// The joint fit of the `load` method.
    pub load: Option<LoadReading>,
    /// Why the `load` method was not used on a record that has the load:
    /// its fit failed, and the reading is the time method's.
    pub load_failure: Option<String>,
    /// The 95 % half-width of each of `[L, P, H, L_B]` relative to it,
    /// from the covariance that carries the crank reading's uncertainty
    /// ([`relative_half_widths`]), once the lengths are identified.
    pub length_half_width: Option<[f64; 4]>,
    /// Why the switch's firings were left out: they are not once a turn
    /// of the beam angle's period ([`switch_mismatch`]).
    pub switch_ignored: Option<SwitchMismatch>,
    /// The record's own drive ratio, where the declared one (which the
    /// reading uses) contradicts it ([`ratio_contradicts`]).
    pub ratio_contradicted: Option<DriveRatio>,
}

/// What the `load` method's joint fit found
/// ([`crate::sensorless::load::LoadFit`]), as the stage keeps it.
///
/// The reading is kept per sample rather than as the fit's parameters:
/// rebuilding it from them needs the whole joint model (the lever's and
/// the rotation's signs of the start, the scaled load, the speed model's
/// layout), which is the model's business and not a stored record's.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadReading {
    /// The crank reading per sample (deg, in [0, 360)), increasing with
    /// time: 0 where the switch fires if it fired, else at the first
    /// sample.
    pub reading_deg: Vec<f64>,
    /// The joint fit's `[L, P, H, L_B]` (m).
    pub lengths_m: [f64; 4],
    /// Their covariance (m^2) from the joint Fisher information: it
    /// carries the uncertainty of the reading (the speed model's
    /// coefficients, the zero), which a fit on the reading taken as exact
    /// leaves out.
    pub length_covariance: [[f64; 4]; 4],
    /// RMS of the joint fit's beam-angle residuals (deg): the speed
    /// model's residual.
    pub beam_rms_deg: f64,
    /// The drive's coefficients fitted.
    pub drive: DriveCoefficients,
    /// The Cramer-Rao bound at the estimate per information set
    /// ([`crate::sensorless::crb::bounds`], the beam angle's noise the
    /// fit's): the 95 % half-width of each of `[L, P, H, L_B]` relative
    /// to it. Sets without a finite bound (the switch's on a record
    /// without firings, a singular information) are left out.
    pub bounds: Vec<(InformationSet, [f64; 4])>,
}

/// The largest 95 % half-width of a length, relative to it, that counts
/// as pinned ([`crate::sensorless::time::PIN_FRACTION`]): a record
/// without a crank sensor is `good` only when every length is pinned.
pub const PIN_FRACTION: f64 = crate::sensorless::time::PIN_FRACTION;

/// Whether every half-width of `half_width` ([`relative_half_widths`]) is
/// within [`PIN_FRACTION`].
pub fn pinned(half_width: &[f64; 4]) -> bool {
    half_width.iter().all(|h| *h <= PIN_FRACTION)
}

/// The normal quantile of the interval that the lengths of a record whose
/// crank angle was found need within [`PIN_FRACTION`] to be `good`
/// ([`may_be_good`]): 99 %, so that the 95 % half-widths must be within
/// `PIN_FRACTION * Z_95 / GOOD_Z`, 1.14 %.
pub const GOOD_Z: f64 = 2.576;

/// Whether the stage's findings allow a `good` verdict for a record
/// without a crank sensor whose lengths `id` identified: never for the
/// time method (constant speed puts the lengths off far beyond their
/// intervals); else only when every length's 99 % interval ([`GOOD_Z`]),
/// from the covariance that carries the crank reading's uncertainty
/// ([`Found::length_half_width`]), is within [`PIN_FRACTION`]: where the
/// half-widths sit near 1.5 % a 95 % interval leaves one length in twenty
/// beyond it. On the 240 drive-simulated records of
/// `examples/load_verdicts.rs` with the offset declared, the 95 % rule
/// alone made 73 Table 1 records good, one of them 1.96 % off (2.6
/// standard errors); this rule makes 57 good and none off. From the
/// motor's speed on records of one turn (`examples/crank_coverage.rs
/// --turns 1`, 300 records), the 95 % rule made 252 good, one of them
/// 1.51 % off, and at 200 samples a turn 197, three off; this rule makes
/// 229 and 148, none off (docs/crank-angle.md, "Records of one turn").
/// The `load` method also needs a lever other than Class III, whose
/// intervals hold the truth less often than they say (89 % of 512 pairs
/// with the offset declared).
pub fn may_be_good(found: &Found, id: &Identification) -> bool {
    let Some(h) = found.length_half_width else {
        return false;
    };
    match found.method {
        Method::Time => false,
        Method::Load => pinned(&at_good_z(&h)) && load_lever_may_be_good(id),
        Method::Measured => pinned(&h),
        Method::MotorSpeed | Method::MotorPower => pinned(&at_good_z(&h)),
    }
}

/// The 95 % half-widths `h` as the 99 % ones ([`GOOD_Z`]) that
/// [`may_be_good`] judges by.
fn at_good_z(h: &[f64; 4]) -> [f64; 4] {
    h.map(|x| x * GOOD_Z / Z_95)
}

/// Whether the lever of a `load` record's identification `id` allows a
/// `good` verdict at all: not Class III ([`may_be_good`]).
fn load_lever_may_be_good(id: &Identification) -> bool {
    id.lever.class != Some(crate::model::LeverClass::III)
}

/// The factor on the samples [`load_samples_to_pin`] asks for beyond the
/// square-root rule: the Mark II's half-widths fall a little slower than
/// the rule (5.17 % at 1,533 samples, 2.76 % at 6,132 where the rule
/// gives 2.59 %, and 1.75 % at 16,352 against 1.58 %), the Table 1 unit's
/// as the rule says.
pub const PIN_SAMPLES_MARGIN: f64 = 1.25;

/// The samples a `load` record like the one `id` identified from
/// `samples` would need, at its noise, to pass [`may_be_good`]'s
/// half-width rule: the Fisher information of independent beam readings
/// adds, so each half-width shrinks as one over the square root of the
/// samples, and the widest at 99 % ([`GOOD_Z`]) must come within
/// [`PIN_FRACTION`]: `samples (h / PIN_FRACTION)^2` times
/// [`PIN_SAMPLES_MARGIN`], in hundreds. It is the samples that count, not
/// the turns, while the readings' noise is independent from sample to
/// sample: on `/v1/simulate`'s Table 1 records with a drive and a switch
/// (seeds 5 and 6), the widest 95 % half-width was 1.25 % and 1.26 % at
/// 1,533 samples over 3 turns, 1.20 % and 1.21 % at 1,533 over 12, and
/// 0.62 % at 6,132 over 3. `None` unless the method is `load`, the lever
/// not Class III (whose load fits are never good, [`may_be_good`]) and
/// the rule not met already.
pub fn load_samples_to_pin(found: &Found, id: &Identification, samples: usize) -> Option<usize> {
    let h = found.length_half_width?;
    if found.method != Method::Load || !load_lever_may_be_good(id) {
        return None;
    }
    let widest = at_good_z(&h).into_iter().fold(0.0f64, f64::max);
    if widest <= PIN_FRACTION || !widest.is_finite() {
        return None;
    }
    let needed = samples as f64 * (widest / PIN_FRACTION).powi(2) * PIN_SAMPLES_MARGIN;
    Some(((needed / 100.0).ceil() * 100.0) as usize)
}

/// The 95 % half-width `1.96 sd` of each of `[L, P, H, L_B]` relative to
/// it, from the identification's length covariance (the lengths' standard
/// errors when it has none); `None` without standard errors, or finite
/// ones.
pub fn relative_half_widths(id: &Identification) -> Option<[f64; 4]> {
    let u = id.uncertainty.as_ref()?;
    let v = id.linkage.to_vector();
    let h: [f64; 4] = std::array::from_fn(|j| {
        let sd = match &u.length_covariance {
            Some(c) => c[j][j].max(0.0).sqrt(),
            None => u.lengths[j + 1],
        };
        Z_95 * sd / v[j + 1].abs()
    });
    h.iter().all(|x| x.is_finite()).then_some(h)
}

/// The information set named `name` ([`InformationSet::as_str`]).
pub fn information_set(name: &str) -> Option<InformationSet> {
    InformationSet::ALL.into_iter().find(|s| s.as_str() == name)
}

impl Found {
    /// The stage's answer for a measured crank angle.
    pub const MEASURED: Found = Found {
        method: Method::Measured,
        drive_ratio: None,
        period_s: None,
        first_reading_deg: 0.0,
        speed_variation: None,
        speed_residual_rpm: None,
        zero_at_switch: false,
        load: None,
        load_failure: None,
        length_half_width: None,
        switch_ignored: None,
        ratio_contradicted: None,
    };

    /// What the `load` method's fit implies about the drive, with standard
    /// errors: the counterbalance at the offset it estimated, or at
    /// `declared_offset_deg` where it took that one, and J. Nothing for
    /// the other methods or a failed fit.
    pub fn implied_drive(&self, declared_offset_deg: Option<f64>) -> ImpliedDrive {
        let Some(drive) = self.load.as_ref().map(|l| &l.drive) else {
            return ImpliedDrive::default();
        };
        let counterbalance = drive.counterbalance_moment_n_m.and_then(|m| {
            let (offset, offset_se) = match drive.counterbalance_offset_deg {
                Some(o) => (o.value, Some(o.std_error)),
                None => (declared_offset_deg?, None),
            };
            ImpliedCounterbalance::new(m.value, m.std_error, offset, offset_se).ok()
        });
        ImpliedDrive {
            counterbalance,
            rotary_inertia_kg_m2: drive
                .rotary_inertia_kg_m2
                .map(|j| (j.value.max(0.0), j.std_error)),
        }
    }
}

/// The best method the channels allow (never `Measured`: a record with
/// a crank angle skips the stage).
pub fn method_for(c: &CrankChannels) -> Method {
    Method::allowed(
        c.motor_speed_rpm.is_some(),
        c.motor_power_w.is_some() && c.motor.is_some(),
        c.polished_rod_load_n.is_some(),
    )
}

/// Where the torque analysis's counterbalance may come from when neither
/// the unit's data nor the motor's power give it, for a record whose crank
/// angle is found by `method` (`None`: measured): the `load` method's fit.
pub fn counterbalance_fallback(method: Option<Method>) -> CounterbalanceFallback {
    match method {
        Some(Method::Load) => CounterbalanceFallback::LoadMethod,
        _ => CounterbalanceFallback::Refused,
    }
}

impl Method {
    /// The best method for a record without a crank angle that has the
    /// motor's speed, the motor's power with its nameplate, the load: in
    /// that order, else time.
    pub fn allowed(motor_speed: bool, motor_power_with_nameplate: bool, load: bool) -> Method {
        if motor_speed {
            Method::MotorSpeed
        } else if motor_power_with_nameplate {
            Method::MotorPower
        } else if load {
            Method::Load
        } else {
            Method::Time
        }
    }
}

/// The motor's speed per sample (rpm) of the motor's methods.
fn motor_speed(c: &CrankChannels, method: Method) -> Result<Option<Vec<f64>>, CrankAngleError> {
    match (method, c.motor_speed_rpm, c.motor_power_w, c.motor) {
        (Method::MotorSpeed, Some(s), _, _) => Ok(Some(s.to_vec())),
        (Method::MotorPower, _, Some(p), Some(motor)) => {
            crank_angle::speed_from_power(p, &motor, 1.0).map(Some)
        }
        _ => Ok(None),
    }
}

/// Finds the crank reading by the best method the channels allow: what
/// was found and the reading per sample (deg, in [0, 360)).
pub fn find(c: &CrankChannels) -> Result<(Found, Vec<f64>), CrankAngleError> {
    find_with(c, &IdentifyConfig::default())
}

/// [`find`] with the identification's settings of the job: the `load`
/// method's joint fit starts from an identification made with them (its
/// seed and preset), so that the same request with the same seed finds the
/// same reading.
pub fn find_with(c: &CrankChannels, config: &IdentifyConfig) -> Result<(Found, Vec<f64>), CrankAngleError> {
    find_observed(c, config, &mut || true)
}

/// [`find_with`], asking `keep_going` within the `load` method's fit
/// ([`crate::sensorless::load::from_load_observed`]): when it answers
/// false the search stops with [`IdentifyError::Cancelled`].
pub fn find_observed(
    c: &CrankChannels,
    config: &IdentifyConfig,
    keep_going: &mut dyn FnMut() -> bool,
) -> Result<(Found, Vec<f64>), CrankAngleError> {
    let Some(mismatch) = switch_mismatch(c) else {
        return find_by_method(c, config, keep_going);
    };
    let without_switch = CrankChannels {
        switch_times_s: None,
        ..*c
    };
    let (found, r) = find_by_method(&without_switch, config, keep_going)?;
    let found = Found {
        switch_ignored: Some(mismatch),
        ..found
    };
    Ok((found, r))
}

/// Standard errors of the record's own drive ratio beyond which a
/// declared one contradicts it ([`ratio_contradicts`]), as
/// `load::DECLARED_MOMENT_Z` does for a declared counterbalance.
pub const DECLARED_RATIO_Z: f64 = 6.0;

/// The least relative difference between a declared drive ratio and the
/// record's that contradicts it, whatever the standard error (which a
/// record of few turns can understate). On the Table 1 unit's simulated
/// record of `/v1/simulate` seed 11 (N = 166.29 +- 0.013 from the beam
/// angle), a declared ratio 0.4 % off already made the residuals
/// systematic (`questionable`) and 9.8 % off made the fit `poor`.
pub const DECLARED_RATIO_FRACTION: f64 = 0.002;

/// Whether a declared drive ratio `declared` contradicts the one the
/// record gives (`estimated`, from the beam angle's period or the
/// switch): more than [`DECLARED_RATIO_Z`] of its standard errors and
/// [`DECLARED_RATIO_FRACTION`] of it apart. The crank angle from a ratio
/// off by a fraction f drifts by f of a turn each turn.
pub fn ratio_contradicts(declared: f64, estimated: &DriveRatio) -> bool {
    let d = (declared - estimated.ratio).abs();
    d > DECLARED_RATIO_FRACTION * estimated.ratio
        && estimated.std_error.is_none_or(|se| d > DECLARED_RATIO_Z * se)
}

/// How far an interval between a once-per-turn switch's successive
/// firings may be from the beam angle's period, as a share of it, for the
/// switch to be used. The crank's speed varies within a turn but little
/// from one turn to the next, so a turn's interval stays within a few
/// percent of the period; a bouncing contact (two firings milliseconds
/// apart) or a missed firing (two turns) lies far outside.
pub const SWITCH_PERIOD_TOLERANCE: f64 = 0.25;

/// A once-per-turn switch whose firings are not once a turn: the interval
/// that ends at firing `index` against the beam angle's period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwitchMismatch {
    /// The index of the later firing of the two.
    pub index: usize,
    /// The interval between the two firings (s).
    pub interval_s: f64,
    /// The beam angle's period from its mid-level crossings
    /// ([`coarse_period`], s).
    pub period_s: f64,
}

/// The first interval between the switch's successive firings more than
/// [`SWITCH_PERIOD_TOLERANCE`] from the beam angle's period; `None` with
/// fewer than two firings, when every interval agrees, or when the beam
/// angle gives no period to check against. Each method takes the
/// switch's firings as whole turns (the constant speed between them, the
/// drive ratio as motor turns between them, the joint fit's marks), so a
/// switch that fails this is left out.
pub fn switch_mismatch(c: &CrankChannels) -> Option<SwitchMismatch> {
    let (first, last) = (*c.time_s.first()?, *c.time_s.last()?);
    let all = c.switch_times_s?;
    // The firings within the record, as the methods take them.
    let skipped = all.iter().take_while(|t| **t < first).count();
    let marks: Vec<f64> = all[skipped..]
        .iter()
        .copied()
        .take_while(|t| *t <= last)
        .collect();
    if marks.len() < 2 {
        return None;
    }
    // The crossings' period is within a few percent of the fitted one,
    // well inside the tolerance, at a fraction of its cost (the fit's
    // search took as long as the motor's speed method whole). It is a
    // difference of times, so the clock's origin does not enter.
    let period_s = coarse_period(c.time_s, c.beam_angle_deg)?;
    marks
        .windows(2)
        .enumerate()
        .map(|(i, w)| SwitchMismatch {
            index: skipped + i + 1,
            interval_s: w[1] - w[0],
            period_s,
        })
        .find(|m| (m.interval_s / m.period_s - 1.0).abs() > SWITCH_PERIOD_TOLERANCE)
}

fn find_by_method(
    c: &CrankChannels,
    config: &IdentifyConfig,
    keep_going: &mut dyn FnMut() -> bool,
) -> Result<(Found, Vec<f64>), CrankAngleError> {
    let method = method_for(c);
    if method == Method::Load {
        return find_by_load(c, config, keep_going);
    }
    let Some(speed) = motor_speed(c, method)? else {
        return find_by_time(c);
    };
    let rec = from_motor_speed(c.time_s, &speed, c.beam_angle_deg, c.switch_times_s)?;
    let estimated = DriveRatio {
        ratio: rec.ratio.ratio,
        std_error: rec.ratio.std_error,
        origin: match rec.ratio.source {
            RatioSource::BeamAngle => RatioOrigin::BeamAngle,
            RatioSource::Switch { .. } => RatioOrigin::Switch,
        },
    };
    let drive_ratio = match c.drive_ratio {
        Some(n) => DriveRatio {
            ratio: n,
            std_error: Some(0.0),
            origin: RatioOrigin::Given,
        },
        None => estimated,
    };
    let ratio_contradicted = c
        .drive_ratio
        .filter(|n| ratio_contradicts(*n, &estimated))
        .map(|_| estimated);
    let mut found = Found {
        method,
        drive_ratio: Some(drive_ratio),
        period_s: None,
        first_reading_deg: rec.crank_reading_deg[0],
        speed_variation: Some(rec.speed_variation),
        speed_residual_rpm: Some(rec.speed_noise_rpm),
        zero_at_switch: rec.zero_at_switch,
        ratio_contradicted,
        ..Found::MEASURED
    };
    if drive_ratio.origin == RatioOrigin::Given {
        // The zero stays where the estimated ratio put it (at the switch,
        // or the first sample): the reading at the first sample scales
        // with the ratio from the zero's motor revolutions.
        let zero = zero_revolutions(rec.crank_reading_deg[0], estimated.ratio);
        found.first_reading_deg = (-360.0 * zero / drive_ratio.ratio).rem_euclid(360.0);
    }
    let r = reading(c, &found, None)?;
    Ok((found, r))
}

/// The `load` method ([`crate::sensorless::load::from_load`] with its defaults, the offset of the
/// counterbalance and SU the unit data's when declared, the start's
/// identification by `config`); the time method's reading, with
/// [`Found::load_failure`] saying why, when its fit fails.
fn find_by_load(
    c: &CrankChannels,
    config: &IdentifyConfig,
    keep_going: &mut dyn FnMut() -> bool,
) -> Result<(Found, Vec<f64>), CrankAngleError> {
    let record = Record {
        time_s: c.time_s,
        beam_angle_deg: c.beam_angle_deg,
        displacement_m: c.displacement_m,
        polished_rod_load_n: c.polished_rod_load_n,
        switch_times_s: c.switch_times_s,
        crank_radius_m: c.crank_radius_m,
    };
    let settings = LoadSettings {
        counterbalance_offset_deg: c.counterbalance_offset_deg,
        structural_unbalance_n: c.structural_unbalance_n,
        identify: config.clone(),
        ..LoadSettings::default()
    };
    let fit = match from_load_observed(&record, &settings, keep_going) {
        Ok(f) => f,
        // A cancel is not a failed fit: nothing falls back.
        Err(SensorlessError::Identify(IdentifyError::Cancelled)) => {
            return Err(IdentifyError::Cancelled.into());
        }
        Err(e) => {
            let (found, r) = find_by_time(c)?;
            let found = Found {
                load_failure: Some(e.to_string()),
                ..found
            };
            return Ok((found, r));
        }
    };
    let est = &fit.estimate;
    let noise = SensorNoise {
        beam_angle_deg: est.beam_noise_deg,
        ..SensorNoise::default()
    };
    let bounds = fit
        .bounds(&noise)
        .unwrap_or_default()
        .into_iter()
        .map(|b| (b.set, b.relative.map(|r| Z_95 * r)))
        // A set the record cannot have (the switch's, without firings) or
        // whose information is singular has no finite bound.
        .filter(|(_, h)| h.iter().all(|x| x.is_finite()))
        .collect();
    let l = est.linkage;
    let load = LoadReading {
        reading_deg: est.crank_reading_deg.clone(),
        lengths_m: [l.link_length, l.base_length, l.height, l.rear_arm],
        length_covariance: std::array::from_fn(|i| std::array::from_fn(|j| est.covariance[i][j])),
        beam_rms_deg: est.beam_rms_deg,
        drive: fit.drive,
        bounds,
    };
    let found = Found {
        method: Method::Load,
        first_reading_deg: est.crank_reading_deg[0],
        speed_variation: Some(est.speed_variation),
        zero_at_switch: !record.marks().is_empty(),
        load: Some(load),
        ..Found::MEASURED
    };
    Ok((found, est.crank_reading_deg.clone()))
}

fn find_by_time(c: &CrankChannels) -> Result<(Found, Vec<f64>), CrankAngleError> {
    let found = Found {
        method: Method::Time,
        ..Found::MEASURED
    };
    let (first, last) = (c.time_s[0], c.time_s[c.time_s.len() - 1]);
    let marks: Vec<f64> = c
        .switch_times_s
        .unwrap_or(&[])
        .iter()
        .copied()
        .filter(|t| (first..=last).contains(t))
        .collect();
    if marks.len() >= 2 {
        let found = Found {
            zero_at_switch: true,
            ..found
        };
        return Ok((found, from_switch(c.time_s, c.switch_times_s.unwrap_or(&[]))?));
    }
    let since: Vec<f64> = c.time_s.iter().map(|t| t - first).collect();
    let period = period_from_beam_angle(&since, c.beam_angle_deg)?.ratio;
    let first_reading_deg = match marks.first() {
        Some(t) => (-360.0 * (t - first) / period).rem_euclid(360.0),
        None => 0.0,
    };
    let found = Found {
        period_s: Some(period),
        first_reading_deg,
        zero_at_switch: !marks.is_empty(),
        ..found
    };
    let r = reading(c, &found, None)?;
    Ok((found, r))
}

/// The motor revolutions from the first sample to the reading's zero
/// (within the first turn) of a reading `first_reading_deg` at the first
/// sample with the drive ratio `ratio`.
fn zero_revolutions(first_reading_deg: f64, ratio: f64) -> f64 {
    (360.0 - first_reading_deg).rem_euclid(360.0) / 360.0 * ratio
}

/// The reading per sample (deg, in [0, 360)) that `found` describes, built
/// again from the same channels without searching; with `ratio`, at that
/// drive ratio instead of the one found (the zero's motor revolutions
/// kept).
pub fn reading(c: &CrankChannels, found: &Found, ratio: Option<f64>) -> Result<Vec<f64>, CrankAngleError> {
    if let Some(load) = &found.load {
        return Ok(load.reading_deg.clone());
    }
    if let Some(n0) = found.drive_ratio.map(|d| d.ratio) {
        let speed = motor_speed(c, found.method)?.ok_or(CrankAngleError::NoPeriod)?;
        let n = ratio.unwrap_or(n0);
        let m = motor_revolutions(c.time_s, &speed);
        let zero = zero_revolutions(found.first_reading_deg, n0);
        return Ok(m
            .iter()
            .map(|v| (360.0 * (v - zero) / n).rem_euclid(360.0))
            .collect());
    }
    match found.period_s {
        Some(period) => {
            let first = c.time_s[0];
            Ok(c.time_s
                .iter()
                .map(|t| (found.first_reading_deg + 360.0 * (t - first) / period).rem_euclid(360.0))
                .collect())
        }
        None if found.method == Method::Time => from_switch(c.time_s, c.switch_times_s.unwrap_or(&[])),
        None => Err(CrankAngleError::NoPeriod),
    }
}

/// The shift of each of `[R, L, P, H, L_B]` (m) for one standard error of
/// the drive ratio: half the difference of the lengths fitted from the
/// identification's result on the readings at N + se and N - se, with the
/// lever's sign of the beam angle. `None` without a ratio's standard error
/// or when a fit does not assemble.
pub fn ratio_sensitivity(c: &CrankChannels, found: &Found, id: &Identification) -> Option<[f64; 5]> {
    let d = found.drive_ratio?;
    let se = d.std_error.filter(|s| *s > 0.0 && s.is_finite())?;
    let beam: Vec<f64> = c.beam_angle_deg.iter().map(|t| id.lever.beam_sign * t).collect();
    let start = FitStart {
        linkage: id.linkage,
        frame: id.frame,
        offset_free: id.offset_estimated,
    };
    let at = |n: f64| -> Option<[f64; 5]> {
        let r = reading(c, found, Some(n)).ok()?;
        let f = fit(&BeamData::new(&beam, &r), &start)?;
        Some(f.linkage.to_vector())
    };
    let (hi, lo) = (at(d.ratio + se)?, at(d.ratio - se)?);
    Some(std::array::from_fn(|j| 0.5 * (hi[j] - lo[j])))
}

/// Adds the drive ratio's share `shift` ([`ratio_sensitivity`]) to the
/// identification's standard errors: in quadrature to each length's, its
/// outer product to the covariance of `[L, P, H, L_B]`, and the
/// horizontal offset's again from that covariance.
pub fn add_ratio_uncertainty(id: &mut Identification, shift: &[f64; 5]) {
    let linkage = id.linkage;
    let Some(u) = id.uncertainty.as_mut() else {
        return;
    };
    for (se, s) in u.lengths.iter_mut().zip(shift).skip(1) {
        *se = se.hypot(*s);
    }
    if let Some(cov) = u.length_covariance.as_mut() {
        for (row, si) in cov.iter_mut().zip(&shift[1..]) {
            for (c, sj) in row.iter_mut().zip(&shift[1..]) {
                *c += si * sj;
            }
        }
        u.horizontal_offset = Some(horizontal_offset_variance(&linkage, cov).max(0.0).sqrt());
    }
}

/// Carries the `load` method's reading uncertainty into the lengths of
/// the identification run on its reading: the covariance of `[L, P, H,
/// L_B]` becomes the joint fit's plus `d d^T`, with `d` the
/// identification's lengths less the joint fit's, and the standard errors
/// and the horizontal offset's follow from it.
///
/// Why the identification is run on the fitted reading at all, rather
/// than the joint fit's lengths reported as they are: the identification
/// gives everything else a result has (the frame, the lever, the front
/// arm by eq 14, the outliers, the strokes, the quality's evidence), and
/// the torque analysis takes its unit. Its own covariance treats the
/// reading as exact, which it is not: the joint Fisher information has the
/// speed model's coefficients and the zero as parameters beside the
/// lengths, so its length covariance is the one that carries the
/// reading's uncertainty. The two fits' lengths differ a little (the
/// identification's preset, its outliers, its free zero); adding that
/// difference's outer product keeps the joint fit's estimate within the
/// reported lengths' intervals rather than trusting either fit alone.
pub fn add_joint_uncertainty(id: &mut Identification, load: &LoadReading) {
    let v = id.linkage.to_vector();
    let d: [f64; 4] = std::array::from_fn(|j| v[j + 1] - load.lengths_m[j]);
    let cov: [[f64; 4]; 4] =
        std::array::from_fn(|i| std::array::from_fn(|j| load.length_covariance[i][j] + d[i] * d[j]));
    let linkage = id.linkage;
    let Some(u) = id.uncertainty.as_mut() else {
        return;
    };
    for (j, se) in u.lengths.iter_mut().skip(1).enumerate() {
        *se = cov[j][j].max(0.0).sqrt();
    }
    u.horizontal_offset = Some(horizontal_offset_variance(&linkage, &cov).max(0.0).sqrt());
    u.length_covariance = Some(cov);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_best_method_is_the_motor_speed_then_power_with_a_nameplate_then_the_load_then_time() {
        let t = [0.0; 3];
        let mut c = CrankChannels {
            time_s: &t,
            motor_power_w: Some(&t),
            ..CrankChannels::default()
        };
        assert_eq!(method_for(&c), Method::Time);
        c.motor = Some(InductionMotor::nema_d(30_000.0, 0.06));
        assert_eq!(method_for(&c), Method::MotorPower);
        c.polished_rod_load_n = Some(&t);
        assert_eq!(method_for(&c), Method::MotorPower);
        c.motor = None;
        assert_eq!(method_for(&c), Method::Load);
        c.motor_speed_rpm = Some(&t);
        assert_eq!(method_for(&c), Method::MotorSpeed);
        for m in Method::ALL {
            assert_eq!(Method::parse(m.as_str()), Some(m));
        }
    }

    /// 400 time stamps 0.05 s apart and a beam angle of period 7.5 s.
    fn beam_of_period_7_5_s() -> (Vec<f64>, Vec<f64>) {
        let t: Vec<f64> = (0..400).map(|i| 0.05 * i as f64).collect();
        let beam = t
            .iter()
            .map(|s| 20.0 * (std::f64::consts::TAU * s / 7.5).cos())
            .collect();
        (t, beam)
    }

    #[test]
    fn a_reading_at_constant_speed_over_the_record_follows_the_beam_angle_s_period() {
        let (t, beam) = beam_of_period_7_5_s();
        let c = CrankChannels {
            beam_angle_deg: &beam,
            time_s: &t,
            ..CrankChannels::default()
        };
        let (found, r) = find(&c).unwrap();
        assert_eq!(found.method, Method::Time);
        assert!((found.period_s.unwrap() - 7.5).abs() < 1e-3, "{found:?}");
        // A period after the first sample, the reading is back at 0.
        assert!(r[150].min(360.0 - r[150]) < 0.1, "{}", r[150]);
        // One firing sets the zero.
        let marks = [3.0];
        let (found, r) = find(&CrankChannels {
            switch_times_s: Some(&marks),
            ..c
        })
        .unwrap();
        assert!(found.zero_at_switch);
        assert!(r[60].min(360.0 - r[60]) < 0.1, "{}", r[60]);
    }

    #[test]
    fn a_load_whose_joint_fit_fails_falls_back_to_constant_speed_saying_why() {
        let (t, beam) = beam_of_period_7_5_s();
        let n = t.len();
        let load = vec![0.0; n];
        let c = CrankChannels {
            beam_angle_deg: &beam,
            time_s: &t,
            polished_rod_load_n: Some(&load),
            crank_radius_m: 1.12,
            ..CrankChannels::default()
        };
        assert_eq!(method_for(&c), Method::Load);
        let (found, r) = find(&c).unwrap();
        assert_eq!(found.method, Method::Time);
        assert!(found.load.is_none());
        let why = found.load_failure.as_deref().unwrap_or_default();
        assert!(why.contains("polished_rod_load_n"), "{why}");
        // The reading is the time method's, and builds again the same.
        assert!((found.period_s.unwrap() - 7.5).abs() < 1e-3, "{found:?}");
        assert_eq!(reading(&c, &found, None).unwrap(), r);
    }
}
