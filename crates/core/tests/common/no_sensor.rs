//! Drive-simulated records without a crank sensor (`tests/common/drive.rs`)
//! run through the service's procedure for them: the crank reading by
//! `crank_reading::find`, the identification with the field preset, the
//! drive ratio's share of the lengths' uncertainty
//! (`crank_reading::ratio_sensitivity`, `add_ratio_uncertainty`) and, with
//! the load channel, the torque analysis of the unit identified
//! (`torque::analyse_record`). What the coverage sweep
//! (`tests/suite/crank_coverage.rs`, `examples/crank_coverage.rs`) counts.

use super::drive::{drive_record_on_curve, drive_units};
use bpu_ssp_core::crank_reading::{self, CrankChannels, Found, Method};
use bpu_ssp_core::drive::record::DriveCycle;
use bpu_ssp_core::identify::uncertainty::Z_95;
use bpu_ssp_core::identify::{identify_quietly, Identification, IdentifyConfig, Measurements, Verdict};
use bpu_ssp_core::model::TiltConvention;
use bpu_ssp_core::torque::{
    analyse_record, crank_motion, LoadChannelsRecord, RecordAnalysis, RecordTorque, UnitData,
};

/// The first seed of the sweep's records.
pub const FIRST_SEED: u64 = 40_000;

/// The crank speed's variation within the turn the sweep keeps (relative
/// amplitude): what a pumping unit's induction motor gives.
pub const SPEED_VARIATION: std::ops::RangeInclusive<f64> = 0.03..=0.15;

/// The served methods without a crank sensor, in the service's names.
pub const METHODS: [Method; 3] = [Method::MotorSpeed, Method::MotorPower, Method::Time];

/// A record of the sweep: its seed, which unit, and the simulated record.
pub struct SweepRecord {
    pub seed: u64,
    pub which: usize,
    pub cycle: DriveCycle,
}

/// The tilt sensor's convention of record `seed`: each unit's records
/// alternate between the two.
pub fn tilt_of(seed: u64) -> TiltConvention {
    TiltConvention::BOTH[((seed / 2) % 2) as usize]
}

/// The first `n` records from [`FIRST_SEED`] on whose crank speed varies
/// within [`SPEED_VARIATION`], the two units alternating by the seed and
/// each unit's tilt conventions by [`tilt_of`] (the encoder's frame, and
/// so the rotation, is drawn per record).
/// Simulated on the rayon pool a block of seeds at a time, in the seeds'
/// order (each record is seeded, so the order of the work does not
/// matter): simulating them one by one left a core idle for a third of the
/// coverage sweep's time.
pub fn sweep_records(n: usize) -> std::vec::IntoIter<SweepRecord> {
    sweep_records_of(n, RecordShape::default())
}

/// How long the sweep's records are: each its own 2 to 3 turns of 511
/// samples a turn by default; a controller's card of one stroke is one
/// turn, often of fewer samples.
#[derive(Debug, Clone, Copy)]
pub struct RecordShape {
    /// Turns of every record, instead of each its own.
    pub turns: Option<f64>,
    /// Samples a turn.
    pub samples_per_turn: f64,
}

impl Default for RecordShape {
    fn default() -> Self {
        RecordShape {
            turns: None,
            samples_per_turn: 511.0,
        }
    }
}

impl RecordShape {
    /// The shape a sweep program's arguments ask for: `--turns T` and
    /// `--per-turn S`.
    pub fn from_args(args: &[String]) -> Self {
        let after = |flag: &str| {
            args.iter()
                .position(|a| a == flag)
                .and_then(|i| args.get(i + 1)?.parse::<f64>().ok())
        };
        RecordShape {
            turns: after("--turns"),
            samples_per_turn: after("--per-turn").unwrap_or(511.0),
        }
    }
}

/// [`sweep_records`] of the shape `shape`.
pub fn sweep_records_of(n: usize, shape: RecordShape) -> std::vec::IntoIter<SweepRecord> {
    use rayon::prelude::*;
    const BLOCK: u64 = 64;
    let mut out: Vec<SweepRecord> = Vec::with_capacity(n);
    let mut start = FIRST_SEED;
    while out.len() < n {
        let block: Vec<SweepRecord> = (start..start + BLOCK)
            .into_par_iter()
            .filter_map(|seed| {
                let which = (seed % 2) as usize;
                let (mut rec, curve) = drive_record_on_curve(which, seed);
                // The tilt sign is not the load curve's.
                rec.synthetic.tilt = tilt_of(seed);
                if let Some(t) = shape.turns {
                    rec.synthetic.turns = t;
                }
                rec.synthetic.samples = (shape.samples_per_turn * rec.synthetic.turns).round() as usize;
                let cycle = rec.generate_on(&curve).ok()?;
                SPEED_VARIATION
                    .contains(&cycle.speed_variation)
                    .then_some(SweepRecord { seed, which, cycle })
            })
            .collect();
        out.extend(block);
        start += BLOCK;
    }
    out.truncate(n);
    out.into_iter()
}

/// What one method gave on one record.
pub struct MethodOutcome {
    pub method: Method,
    pub found: Found,
    /// The identification, with the drive ratio's share added.
    pub identification: Identification,
    /// The reading the identification used (deg).
    pub reading_deg: Vec<f64>,
    /// Of L, P, H and L_B: the relative error (%), the error in standard
    /// errors without the drive ratio's share, and with it.
    pub error_percent: [f64; 4],
    pub z_without_ratio: [f64; 4],
    pub z: [f64; 4],
}

impl MethodOutcome {
    /// Whether each length's 95 % interval holds the true length.
    pub fn held(&self) -> [bool; 4] {
        self.z.map(|z| z <= Z_95)
    }

    /// The worst relative error (%).
    pub fn worst_percent(&self) -> f64 {
        self.error_percent.iter().copied().fold(0.0, f64::max)
    }

    /// The worst error in standard errors.
    pub fn worst_z(&self) -> f64 {
        self.z.iter().copied().fold(0.0, f64::max)
    }

    /// The identification's own verdict (before the service's rule that a
    /// `time` reading is `poor`).
    pub fn verdict(&self) -> Verdict {
        self.identification.quality.verdict
    }

    /// Whether a job would grade the record `good`: the identification's
    /// verdict and the pin rule on the half-widths that carry the crank
    /// reading's uncertainty (`crank_reading::may_be_good`). The torque
    /// stage, which can only lower a verdict, is left out.
    pub fn job_good(&self) -> bool {
        let mut found = self.found.clone();
        found.length_half_width = crank_reading::relative_half_widths(&self.identification);
        self.verdict() == Verdict::Good && crank_reading::may_be_good(&found, &self.identification)
    }
}

/// The drive ratio `o` found on record `r`: its error relative to the
/// simulated ratio, and whether its 95 % interval holds that ratio; none
/// for a method without a ratio.
pub fn drive_ratio_error(r: &SweepRecord, o: &MethodOutcome) -> Option<(f64, bool)> {
    let n = o.found.drive_ratio?;
    let truth = r.cycle.drive.ratio;
    let held = n.std_error.is_some_and(|se| (n.ratio - truth).abs() <= Z_95 * se);
    Some(((n.ratio / truth - 1.0).abs(), held))
}

/// The channels of `d` that `method` reads, with the switch.
pub fn channels(d: &DriveCycle, method: Method) -> CrankChannels<'_> {
    CrankChannels {
        beam_angle_deg: &d.cycle.beam_angle_deg,
        time_s: &d.time_s,
        motor_speed_rpm: (method == Method::MotorSpeed).then_some(&d.motor_speed_rpm[..]),
        motor_power_w: (method == Method::MotorPower).then_some(&d.motor_power_w[..]),
        switch_times_s: Some(&d.switch_times_s[..]),
        motor: (method == Method::MotorPower).then_some(d.drive.motor),
        drive_ratio: None,
        ..CrankChannels::default()
    }
}

/// Runs `method` on record `r` as the service does, `None` when a stage
/// fails.
pub fn run(r: &SweepRecord, method: Method) -> Option<MethodOutcome> {
    let d = &r.cycle;
    let (_, unit, _) = drive_units()[r.which];
    let c = channels(d, method);
    let (found, reading) = crank_reading::find(&c).ok()?;
    assert_eq!(found.method, method, "record {}", r.seed);
    let m = Measurements::new(
        d.cycle.beam_angle_deg.clone(),
        reading.clone(),
        Some(d.cycle.displacement_m.clone()),
        None,
        unit.linkage.crank_radius,
    )
    .ok()?;
    let mut id = identify_quietly(&m, &IdentifyConfig::default().with_seed(r.seed)).ok()?;
    let truth = unit.linkage.to_vector();
    let errors = |id: &Identification| -> ([f64; 4], [f64; 4]) {
        let f = id.linkage.to_vector();
        let se = id.uncertainty.map(|u| u.lengths).unwrap_or([f64::NAN; 5]);
        let e: [f64; 4] = std::array::from_fn(|j| (f[j + 1] - truth[j + 1]).abs());
        (
            std::array::from_fn(|j| 100.0 * e[j] / truth[j + 1]),
            std::array::from_fn(|j| e[j] / se[j + 1]),
        )
    };
    let (_, z_without_ratio) = errors(&id);
    if let Some(shift) = crank_reading::ratio_sensitivity(&c, &found, &id) {
        crank_reading::add_ratio_uncertainty(&mut id, &shift);
    }
    let (error_percent, z) = errors(&id);
    Some(MethodOutcome {
        method,
        found,
        identification: id,
        reading_deg: reading,
        error_percent,
        z_without_ratio,
        z,
    })
}

/// The load channel of `d` with its times and motor power, as a job sends
/// them, J and the efficiency not declared.
pub fn torque_record(d: &DriveCycle) -> RecordTorque {
    RecordTorque::new(
        d.time_s.len(),
        LoadChannelsRecord {
            polished_rod_load_n: d.polished_rod_load_n.clone(),
            time_s: Some(d.time_s.clone()),
            motor_power_w: Some(d.motor_power_w.clone()),
        },
        UnitData {
            gearbox_rating_n_m: Some(200_000.0),
            ..UnitData::default()
        },
    )
    .expect("a valid load record")
}

/// The torque analysis of the unit `o` identified, on the record's load
/// channel (`torque::analyse_record`, the job's stage).
pub fn torque(d: &DriveCycle, o: &MethodOutcome) -> Option<RecordAnalysis> {
    analyse_record(&o.identification, &o.reading_deg, &torque_record(d)).ok()
}

/// The energy identity's relative misfit of an analysis of record `d`:
/// the motor's work through the fitted efficiency (trapezoid rule in time)
/// against the static net torque's work (trapezoid rule in the crank
/// angle, the rotary term out) plus the change of `J w^2 / 2` between the
/// first and the last samples, over the motor's work.
pub fn energy_misfit(d: &DriveCycle, a: &RecordAnalysis) -> Option<f64> {
    let fit = a.analysis.counterbalance.fit.as_ref()?;
    let inertia = a.analysis.rotary.as_ref().map_or(0.0, |r| r.inertia_kg_m2);
    let eta = fit.efficiency.efficiency;
    let motor = super::drive::motor_work_j(d, eta);
    let net = super::drive::static_net_work_j(&a.analysis, &a.card);
    let w = crank_motion(&a.card)?.speed_rad_s;
    let kinetic = 0.5 * inertia * (w[w.len() - 1].powi(2) - w[0].powi(2));
    Some((motor - net - kinetic).abs() / motor.abs())
}

/// The `time` method's lengths with intervals that carry the crank speed's
/// variation, as the service could report them: the 95 % half-widths of
/// `[L, P, H, L_B]` (m), first of the constant-speed covariance widened
/// in quadrature by the Cramer-Rao bound of the time-and-switch model with
/// two free harmonics of speed (`sensorless::crb`'s `switch_only` set, at
/// the constant-speed estimate, the beam angle's noise the start's),
/// then the same plus the shift of each length to the K = 2 fit from
/// there (a stand-in for the bias the constant speed puts in).
pub struct TimeWidened {
    pub crb_half_width_m: [f64; 4],
    pub with_shift_half_width_m: [f64; 4],
}

/// [`TimeWidened`] of record `r` whose `time` outcome is `o`; `None` when
/// the start fails.
pub fn time_widened(r: &SweepRecord, o: &MethodOutcome) -> Option<TimeWidened> {
    use bpu_ssp_core::sensorless::fit::{inverse_spd, SpeedModel};
    use bpu_ssp_core::sensorless::{self, with_speed_parameters, DEFAULT_SWITCH_JITTER_S};
    let d = &r.cycle;
    let (_, unit, _) = drive_units()[r.which];
    let record = sensorless::Record {
        time_s: &d.time_s,
        beam_angle_deg: &d.cycle.beam_angle_deg,
        displacement_m: Some(&d.cycle.displacement_m),
        polished_rod_load_n: None,
        switch_times_s: Some(&d.switch_times_s),
        crank_radius_m: unit.linkage.crank_radius,
    };
    let config = IdentifyConfig::default().with_seed(r.seed);
    let s = sensorless::start(&record, &config, DEFAULT_SWITCH_JITTER_S).ok()?;
    let mut joint = s.joint.clone();
    joint.speed = SpeedModel::Harmonics(2);
    let x = with_speed_parameters(&s.x0, 0, &[0.0; 4]);
    let bound: [f64; 4] = match joint
        .jacobian(&x)
        .and_then(|(_, j)| inverse_spd(&(j.transpose() * &j)))
    {
        Some(c) => std::array::from_fn(|i| c[(i, i)].max(0.0).sqrt()),
        None => [f64::INFINITY; 4],
    };
    let k2 = joint.solve(&x, sensorless::time::MAX_ITERATIONS);
    let f = o.identification.linkage.to_vector();
    let se = o
        .identification
        .uncertainty
        .map_or([f64::INFINITY; 5], |u| u.lengths);
    let crb_half_width_m: [f64; 4] =
        std::array::from_fn(|j| Z_95 * (se[j + 1].powi(2) + bound[j].powi(2)).sqrt());
    let with_shift_half_width_m = std::array::from_fn(|j| {
        crb_half_width_m[j] + k2.as_ref().map_or(f64::INFINITY, |k| (k[j] - f[j + 1]).abs())
    });
    Some(TimeWidened {
        crb_half_width_m,
        with_shift_half_width_m,
    })
}

/// The load channels of `d` as a job without a crank sensor or a motor
/// channel sends them: time, beam angle, displacement, polished-rod load
/// and the switch; the counterbalance's offset only if `offset_declared`
/// (0 for the Class I unit, 180 deg for the Mark II, as simulated).
pub fn load_channels(
    d: &DriveCycle,
    crank_radius_m: f64,
    which: usize,
    offset_declared: bool,
) -> CrankChannels<'_> {
    CrankChannels {
        polished_rod_load_n: Some(&d.polished_rod_load_n[..]),
        displacement_m: Some(&d.cycle.displacement_m[..]),
        crank_radius_m,
        counterbalance_offset_deg: offset_declared.then_some(if which == 0 { 0.0 } else { 180.0 }),
        ..channels(d, Method::Time)
    }
}

/// What a `load` job gave on one record, verdict included.
pub struct LoadOutcome {
    pub found: Found,
    /// The identification with the joint fit's covariance added
    /// (`crank_reading::add_joint_uncertainty`).
    pub identification: Identification,
    /// The relative error of L, P, H and L_B.
    pub error: [f64; 4],
    /// Their 95 % half-widths relative to them (`crank_reading::relative_half_widths`).
    pub half_width: Option<[f64; 4]>,
    /// Whether the service's verdict would be `good`: the identification's
    /// own, and the rule for a record without a crank sensor
    /// (`crank_reading::may_be_good`).
    pub good: bool,
}

impl LoadOutcome {
    /// Whether each length's 95 % interval holds the true length.
    pub fn held(&self) -> [bool; 4] {
        let h = self.half_width.unwrap_or([0.0; 4]);
        std::array::from_fn(|j| self.error[j] <= h[j])
    }

    /// Whether the result is wrong: a length more than
    /// `crank_reading::PIN_FRACTION` off, or an interval that misses the
    /// true length by more than its own width (the error beyond three
    /// half-widths).
    pub fn wrong(&self) -> bool {
        let h = self.half_width.unwrap_or([0.0; 4]);
        (0..4).any(|j| self.error[j] > crank_reading::PIN_FRACTION || self.error[j] > 3.0 * h[j])
    }
}

/// Runs record `r` as a `load` job runs it: `crank_reading::find`, the
/// identification (field preset, the record's seed) on the reading found,
/// the joint fit's covariance added, and the verdict's rule; `None` when a
/// stage fails or the load method was not used.
pub fn run_load(r: &SweepRecord, offset_declared: bool) -> Option<LoadOutcome> {
    let d = &r.cycle;
    let (_, unit, _) = drive_units()[r.which];
    let config = IdentifyConfig::default().with_seed(r.seed);
    let c = load_channels(d, unit.linkage.crank_radius, r.which, offset_declared);
    let (mut found, reading) = crank_reading::find_with(&c, &config).ok()?;
    let load = found.load.clone()?;
    let m = Measurements::new(
        d.cycle.beam_angle_deg.clone(),
        reading,
        Some(d.cycle.displacement_m.clone()),
        None,
        unit.linkage.crank_radius,
    )
    .ok()?;
    let mut id = identify_quietly(&m, &config).ok()?;
    crank_reading::add_joint_uncertainty(&mut id, &load);
    let half_width = crank_reading::relative_half_widths(&id);
    found.length_half_width = half_width;
    let truth = unit.linkage.to_vector();
    let f = id.linkage.to_vector();
    let error = std::array::from_fn(|j| (f[j + 1] - truth[j + 1]).abs() / truth[j + 1]);
    let good = id.quality.verdict == Verdict::Good && crank_reading::may_be_good(&found, &id);
    Some(LoadOutcome {
        found,
        identification: id,
        error,
        half_width,
        good,
    })
}
