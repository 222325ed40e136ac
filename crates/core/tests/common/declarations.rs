//! Records of every declaration a job can carry, for the property that an
//! identification ends in a result or a typed error, never a panic, and
//! that a true declaration never makes the answer worse
//! (`tests/suite/declarations.rs`, `examples/declarations_sweep.rs`).
//!
//! A case draws a unit of the mixed fleet (both lever classes), the
//! sensor's zero, rotation and tilt convention, the start phase, 0.9 to 3
//! turns of 40 to 700 samples, noise or none, spikes, a dropout, with or
//! without displacement and stroke flags, with or without the load
//! channels (the polished-rod load, with or without time stamps and motor
//! power, a gearbox rating or none); then, for each of `unit_class`,
//! `cycle.beam_angle_positive` (the tilt convention), `rotation` and
//! `crank_angle_at_bdc_deg`, whether it is left out, declared true or
//! declared false.

use super::fleet::{fleet, FleetUnit};
use bpu_ssp_core::identify::{
    identify_quietly, FrameSpec, Identification, IdentifyConfig, IdentifyError, LeverSpec, Measurements,
};
use bpu_ssp_core::model::lever::bottom_crank_angle;
use bpu_ssp_core::model::{CrankFrame, Kinematics, LeverClass, Rotation, TiltConvention, UnitType};
use bpu_ssp_core::synthetic::{Imperfections, Noise, Spikes, Synthetic, SyntheticCycle};
use bpu_ssp_core::torque::{
    analyse_record, load_channels, LoadChannelsRecord, LoadModel, RecordTorque, UnitData,
};
use proptest::prelude::*;

/// How a case states one property of the unit or its sensor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Declared {
    /// Not sent: the service estimates it.
    Absent,
    /// Sent, and true of the record.
    True,
    /// Sent, and false: the service must still answer, with a typed error
    /// or a result whose verdict may say the fit is poor.
    False,
}

impl Declared {
    fn strategy() -> impl Strategy<Value = Declared> {
        prop_oneof![
            Just(Declared::Absent),
            Just(Declared::True),
            Just(Declared::False)
        ]
    }
}

/// What a case declares.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Declarations {
    /// `unit_class`.
    pub unit_class: Declared,
    /// `cycle.beam_angle_positive`.
    pub tilt: Declared,
    /// `rotation`.
    pub rotation: Declared,
    /// `crank_angle_at_bdc_deg`.
    pub bdc_reading: Declared,
}

impl Declarations {
    /// Nothing declared.
    pub const NONE: Declarations = Declarations {
        unit_class: Declared::Absent,
        tilt: Declared::Absent,
        rotation: Declared::Absent,
        bdc_reading: Declared::Absent,
    };

    /// Whether every declaration made is true.
    pub fn all_true(&self) -> bool {
        [self.unit_class, self.tilt, self.rotation, self.bdc_reading]
            .iter()
            .all(|d| *d != Declared::False)
    }

    /// Whether anything is declared.
    pub fn any(&self) -> bool {
        *self != Declarations::NONE
    }
}

/// The load channels a case sends beside the motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LoadSet {
    /// Time stamps.
    pub time: bool,
    /// Motor power (which needs the time stamps to estimate the
    /// counterbalance; sent without them, it is refused by name).
    pub motor_power: bool,
    /// A gearbox rating (without one, nor a designation, the record is
    /// refused by name).
    pub rating: bool,
}

/// One drawn record and its declarations.
#[derive(Debug, Clone)]
pub struct Case {
    /// Index into [`fleet`].
    pub unit: usize,
    /// The generator's settings.
    pub synthetic: Synthetic,
    /// Whether the record carries displacement.
    pub displacement: bool,
    /// Whether the record carries stroke flags.
    pub strokes: bool,
    /// The load channels, if any.
    pub load: Option<LoadSet>,
    /// What the case declares.
    pub declarations: Declarations,
}

fn rotation_strategy() -> impl Strategy<Value = Rotation> {
    prop_oneof![Just(Rotation::Clockwise), Just(Rotation::Counterclockwise)]
}

fn tilt_strategy() -> impl Strategy<Value = TiltConvention> {
    prop_oneof![
        Just(TiltConvention::PitmanEndUp),
        Just(TiltConvention::HorseheadUp)
    ]
}

/// Every case: the whole space of declarations over records of both
/// classes, short and long, clean and not.
pub fn case() -> impl Strategy<Value = Case> {
    let units = fleet().len();
    let record = (
        0..units,
        tilt_strategy(),
        (0.0..360.0f64, rotation_strategy()),
        0.0..360.0f64,
        0.9..3.0f64,
        40usize..700,
        any::<bool>(),
        (0usize..4, prop::option::of((0.0..1.0f64, 0.05..0.3f64))),
        0.0..0.12f64,
        any::<u64>(),
    );
    let declarations = (
        Declared::strategy(),
        Declared::strategy(),
        Declared::strategy(),
        Declared::strategy(),
    )
        .prop_map(|(unit_class, tilt, rotation, bdc_reading)| Declarations {
            unit_class,
            tilt,
            rotation,
            bdc_reading,
        });
    let load = prop::option::weighted(
        0.3,
        (any::<bool>(), any::<bool>(), any::<bool>()).prop_map(|(time, motor_power, rating)| LoadSet {
            time,
            motor_power,
            rating,
        }),
    );
    (record, any::<bool>(), any::<bool>(), load, declarations).prop_map(
        |(
            (unit, tilt, (zero, rotation), start, turns, samples, noisy, (spikes, dropout), speed, seed),
            displacement,
            strokes,
            load,
            declarations,
        )| {
            let FleetUnit { unit: u, class, .. } = fleet()[unit];
            let synthetic = Synthetic {
                class,
                tilt,
                samples,
                frame: CrankFrame::new(zero, rotation),
                start_phase_deg: start,
                speed_variation: speed,
                turns,
                noise: if noisy { Noise::REALISTIC } else { Noise::default() },
                imperfections: Imperfections {
                    dropout,
                    ..Imperfections::default()
                },
                spikes: Spikes {
                    count: spikes.min(samples / 10),
                    size_deg: (2.0, 5.0),
                },
                seed,
                ..Synthetic::of(u)
            };
            Case {
                unit,
                synthetic,
                displacement,
                strokes,
                load,
                declarations,
            }
        },
    )
}

/// The type a job would declare for `class`, true or not.
fn unit_type(class: LeverClass) -> UnitType {
    match class {
        LeverClass::I => UnitType::Conventional,
        LeverClass::III => UnitType::MarkII,
    }
}

/// The reading at the horsehead's bottom dead centre of the record's
/// sensor.
fn bdc_reading(s: &Synthetic) -> f64 {
    let k = Kinematics::new(s.unit.linkage).map_or(0.0, |k| bottom_crank_angle(&k, s.class));
    s.frame.to_reading(k)
}

fn pick<T>(d: Declared, truth: T, falsehood: T) -> Option<T> {
    match d {
        Declared::Absent => None,
        Declared::True => Some(truth),
        Declared::False => Some(falsehood),
    }
}

/// The record of `case` with `declarations` (the case's own or others),
/// or the typed error its generation or validation gives.
pub fn measurements(
    case: &Case,
    declarations: Declarations,
) -> Result<(Measurements, SyntheticCycle), String> {
    let s = &case.synthetic;
    let c = s.generate().map_err(|e| e.to_string())?;
    let cycle = c.clone();
    let lever = LeverSpec {
        unit_type: pick(
            declarations.unit_class,
            unit_type(s.class),
            unit_type(s.class.other()),
        ),
        tilt: pick(
            declarations.tilt,
            s.tilt,
            match s.tilt {
                TiltConvention::PitmanEndUp => TiltConvention::HorseheadUp,
                TiltConvention::HorseheadUp => TiltConvention::PitmanEndUp,
            },
        ),
    };
    let named = s.class.named_rotation(s.frame.rotation);
    let frame = FrameSpec {
        rotation: pick(declarations.rotation, named, named.opposite()),
        bdc_reading_deg: pick(
            declarations.bdc_reading,
            bdc_reading(s),
            (bdc_reading(s) + 90.0).rem_euclid(360.0),
        ),
    };
    Measurements::new(
        c.beam_angle_deg,
        c.crank_angle_deg,
        case.displacement.then_some(c.displacement_m),
        case.strokes.then_some(c.stroke),
        s.unit.linkage.crank_radius,
    )
    .map_err(|e| e.to_string())?
    .with_lever(lever)
    .with_frame(frame)
    .map(|m| (m, cycle))
    .map_err(|e| e.to_string())
}

/// The record's load channels checked as a job's are, or the typed error
/// that names what is wrong.
fn torque_record(
    case: &Case,
    cycle: &SyntheticCycle,
    samples: usize,
) -> Option<Result<RecordTorque, String>> {
    let set = case.load?;
    let model = match LoadModel::example(45_000.0, 0.0) {
        Ok(m) => m,
        Err(e) => return Some(Err(e.to_string())),
    };
    let l = match load_channels(cycle, &model, case.synthetic.seed) {
        Ok(l) => l,
        Err(e) => return Some(Err(e.to_string())),
    };
    let channels = LoadChannelsRecord {
        polished_rod_load_n: l.polished_rod_load_n,
        time_s: set.time.then_some(l.time_s),
        motor_power_w: set.motor_power.then_some(l.motor_power_w),
    };
    let data = UnitData {
        gearbox_rating_n_m: set.rating.then_some(40_000.0),
        ..UnitData::default()
    };
    Some(RecordTorque::new(samples, channels, data).map_err(|e| e.to_string()))
}

/// How one identification of a case ended.
#[derive(Debug)]
pub enum Ending {
    /// The record or its declarations were refused, by name.
    Refused(String),
    /// The identification ended with a typed error.
    Failed(IdentifyError),
    /// It ended with a result; with load channels, the torque analysis
    /// ended too, with its analysis or a typed reason there is none.
    Identified(Box<Identification>, Option<Result<(), String>>),
}

/// The settings a case is identified with (seeded by the record's seed).
pub fn config(case: &Case) -> IdentifyConfig {
    IdentifyConfig::default().with_seed(case.synthetic.seed)
}

/// Identifies `case` with `declarations`. A panic propagates: that is
/// what the property forbids.
pub fn run(case: &Case, declarations: Declarations) -> Ending {
    let (m, cycle) = match measurements(case, declarations) {
        Err(e) => return Ending::Refused(e),
        Ok(pair) => pair,
    };
    let torque = match torque_record(case, &cycle, m.len()) {
        Some(Err(e)) => return Ending::Refused(e),
        Some(Ok(t)) => Some(t),
        None => None,
    };
    match identify_quietly(&m, &config(case)) {
        Ok(r) => {
            let analysed = torque.map(|t| {
                analyse_record(&r, m.crank_angle_deg(), &t)
                    .map(|_| ())
                    .map_err(|e| e.to_string())
            });
            Ending::Identified(Box::new(r), analysed)
        }
        Err(e) => Ending::Failed(e),
    }
}

/// Errors (m) and standard errors of `[L, P, H, L_B]` and, when both are
/// known, L_A.
fn errors(r: &Identification, case: &Case) -> Option<Vec<(f64, f64)>> {
    let u = r.uncertainty.as_ref()?;
    let truth = case.synthetic.unit;
    let t = truth.linkage.to_vector();
    let f = r.linkage.to_vector();
    let mut v: Vec<(f64, f64)> = (0..4)
        .map(|j| ((f[j + 1] - t[j + 1]).abs(), u.lengths[j + 1]))
        .collect();
    if let (Some(la), Some(se)) = (&r.front_arm, u.front_arm) {
        v.push(((la.front_arm - truth.front_arm).abs(), se));
    }
    Some(v)
}

/// How many of the declared answer's standard errors its error may exceed
/// the undeclared answer's by. A true declaration (a constraint) makes the
/// estimate more efficient, yet on one record the data can be in tension
/// with it by a few standard errors (a Class III record of 143 samples
/// with its bottom declared came out 2.9 off, its undeclared fit 0.3);
/// four makes a chance failure about 6e-5 per length of a normal error,
/// while what the property is for,
/// a declaration applied wrongly (a wrong extreme held as the bottom, a
/// wrong basin, a runaway iteration), is off by many more.
pub const GROSS_Z: f64 = 4.0;

/// The property of one case: no identification ends in an internal
/// inconsistency (and none panics, which the caller sees as a failure);
/// where every declaration is true and both the declared and the
/// undeclared record are identified with standard errors, no length of
/// the declared answer is further from the truth than the undeclared
/// one's error plus [`GROSS_Z`] of the declared answer's standard errors.
pub fn check(case: &Case) -> Result<Ending, String> {
    let declared = run(case, case.declarations);
    if let Ending::Failed(IdentifyError::Internal(what)) = &declared {
        return Err(format!("internal inconsistency: {what}"));
    }
    if !(case.declarations.any() && case.declarations.all_true()) {
        return Ok(declared);
    }
    let Ending::Identified(with, _) = &declared else {
        return Ok(declared);
    };
    let without = run(case, Declarations::NONE);
    if let Ending::Failed(IdentifyError::Internal(what)) = &without {
        return Err(format!("internal inconsistency without declarations: {what}"));
    }
    let Ending::Identified(plain, _) = &without else {
        return Ok(declared);
    };
    let (Some(a), Some(b)) = (errors(with, case), errors(plain, case)) else {
        return Ok(declared);
    };
    for (k, ((e_with, se_with), (e_plain, _))) in a.iter().zip(&b).enumerate() {
        if *e_with > e_plain + GROSS_Z * se_with {
            return Err(format!(
                "length {k}: declared error {e_with:.5} m against {e_plain:.5} m undeclared, standard error \
                 {se_with:.5} m (verdicts {:?} and {:?})",
                with.quality.verdict, plain.quality.verdict
            ));
        }
    }
    Ok(declared)
}
