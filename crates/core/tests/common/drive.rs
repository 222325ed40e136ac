//! Records of units turned by an induction motor (`bpu_ssp_core::drive`)
//! for the crank-angle reconstruction's tests and its sweep
//! (`tests/suite/crank_angle.rs`, `examples/crank_sweep.rs`).
//!
//! A record draws from its seed: the unit (the paper's Table 1 unit as
//! Class I, or the Mark II M-912D-365-168 on its longest crank hole as
//! Class III), the encoder's zero and rotation, the start, 2 to 3 turns of
//! 511 samples a turn, 5 to 9 strokes per minute, a NEMA D motor of rated
//! slip 5 % to 8 % (API TR 11L6) or an ultra-high-slip one of 8 % to 12 %,
//! loaded on average to 10 % to 35 % of its rating (oversized, as pumping
//! motors often are, which keeps the speed's amplitude within 3 % to 15 %), J from 2.5e4 to 8e4
//! kg m^2 at the crank, a drive efficiency of 0.93 to 0.97, and the
//! counterbalance within +-10 % of the ideal (offset 0 for Class I, 180
//! deg for Class III). The noise is a field record's: beam angle 0.05 deg,
//! encoder 0.2 deg, displacement 5 mm, load 200 N, motor speed 0.2 %,
//! motor power 2 % of its largest, switch jitter 2 ms.

use super::{errors_percent, random_frame, MARK_II};
use bpu_ssp_core::crank_angle::PowerRecord;
use bpu_ssp_core::drive::record::{
    balanced_counterbalance, mean_net_torque_n_m, sized_drive, DriveCycle, DriveRecord,
};
use bpu_ssp_core::drive::InductionMotor;
use bpu_ssp_core::identify::{identify_quietly, IdentifyConfig, Measurements};
use bpu_ssp_core::model::{LeverClass, PumpingUnit};
use bpu_ssp_core::synthetic::{Noise, Synthetic};
use bpu_ssp_core::torque::{LoadCurve, LoadModel, TorqueUnit};
use rand::{Rng, SeedableRng};

/// The two units of the sweep: (name, unit, class).
pub fn drive_units() -> [(&'static str, PumpingUnit, LeverClass); 2] {
    [
        ("Table 1", PumpingUnit::TABLE1, LeverClass::I),
        ("Mark II R 63.56", MARK_II.unit(0), LeverClass::III),
    ]
}

/// The settings of record `seed` of unit `which` (0 or 1 of
/// [`drive_units`]).
pub fn drive_record(which: usize, seed: u64) -> DriveRecord {
    drive_record_on_curve(which, seed).0
}

/// [`drive_record`] with the load curve its counterbalance and motor were
/// sized on, which [`DriveRecord::generate_on`] takes instead of
/// simulating the rod string again.
pub fn drive_record_on_curve(which: usize, seed: u64) -> (DriveRecord, LoadCurve) {
    let (_, unit, class) = drive_units()[which];
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut s = Synthetic::of(unit);
    s.class = class;
    s.frame = random_frame(&mut rng);
    s.start_phase_deg = rng.random_range(0.0..360.0);
    s.turns = rng.random_range(2.0..3.0);
    s.samples = (511.0 * s.turns).round() as usize;
    s.noise = Noise::REALISTIC;
    s.seed = seed;
    let spm = rng.random_range(5.0..9.0);
    let offset = if class == LeverClass::III { 180.0 } else { 0.0 };
    let mut load = LoadModel::example(0.0, offset).expect("a valid counterbalance");
    load.strokes_per_minute = spm;
    let torque_unit =
        TorqueUnit::new(unit, class, class.named_rotation(s.frame.rotation), 0.0).expect("a working unit");
    let curve = LoadCurve::new(&torque_unit, &load).expect("the example well");
    let ideal = balanced_counterbalance(&torque_unit, &curve, offset).expect("a counterbalance");
    load.counterbalance = ideal.with_moment(ideal.max_moment_n_m() * rng.random_range(0.9..1.1));
    let mean = mean_net_torque_n_m(&torque_unit, &curve, &load.counterbalance);
    let slip = if rng.random::<f64>() < 0.7 {
        rng.random_range(0.05..0.08)
    } else {
        rng.random_range(0.08..0.12)
    };
    let drive = sized_drive(
        mean,
        spm,
        rng.random_range(0.1..0.35),
        slip,
        rng.random_range(2.5e4..8.0e4),
        rng.random_range(0.93..0.97),
    );
    let record = DriveRecord {
        synthetic: s,
        load,
        drive,
        motor_speed_noise_fraction: 0.002,
        switch_jitter_s: 0.002,
        switch_deg: rng.random_range(0.0..360.0),
        settle_turns: 4.0,
    };
    (record, curve)
}

/// The worst relative error (%) of the lengths identified from `crank`
/// readings with `beam` and `displacement`, `None` when no identification
/// is made.
pub fn worst_error(
    beam: &[f64],
    crank: &[f64],
    displacement: &[f64],
    unit: &PumpingUnit,
    seed: u64,
) -> Option<f64> {
    let m = Measurements::new(
        beam.to_vec(),
        crank.to_vec(),
        Some(displacement.to_vec()),
        None,
        unit.linkage.crank_radius,
    )
    .ok()?;
    let r = identify_quietly(&m, &IdentifyConfig::default().with_seed(seed)).ok()?;
    Some(
        errors_percent(&r, unit)
            .iter()
            .map(|(_, e)| *e)
            .fold(0.0, f64::max),
    )
}

/// The motor-power channels of `d` (a record of `r`) with the switch and
/// the displacement, read through `nameplate`.
pub fn power_record<'a>(r: &DriveRecord, d: &'a DriveCycle, nameplate: InductionMotor) -> PowerRecord<'a> {
    PowerRecord {
        time_s: &d.time_s,
        motor_power_w: &d.motor_power_w,
        beam_angle_deg: &d.cycle.beam_angle_deg,
        displacement_m: Some(&d.cycle.displacement_m),
        switch_times_s: Some(&d.switch_times_s),
        crank_radius_m: r.synthetic.unit.linkage.crank_radius,
        nameplate,
    }
}

/// A drive-simulated record (`tests/common/drive.rs`: an induction motor
/// on its slip line turning the crank, `J dw/dt = T_d - T_net`) analysed
/// with its true unit and its crank encoder's angle (0.2 deg of noise):
/// the counterbalance's error (relative), whether its 95 % interval holds
/// the truth, and the energy identity's relative misfit.
pub struct DriveOutcome {
    pub speed_variation: f64,
    pub moment_error: f64,
    /// M's relative error without the rotary term, at the default
    /// efficiency (0.85): the analysis before the term.
    pub moment_error_without: f64,
    pub relative_std_error: f64,
    pub holds: bool,
    pub energy_misfit: f64,
    pub inertia: (f64, f64, f64),
}

pub fn drive_outcome(which: usize, seed: u64) -> Option<DriveOutcome> {
    let (rec, curve) = drive_record_on_curve(which, seed);
    drive_outcome_of(&rec, &curve, seed, 0.03..=0.15)
}

/// A stiff motor's record: record `seed` of unit `which` turned by a NEMA
/// D motor of rated slip 0.5 % to 1.5 % (the rest as [`drive_record`]),
/// whose crank speed varies by about 1 % or less within the turn; with
/// its load curve, as [`drive_record_on_curve`].
pub fn stiff_record(which: usize, seed: u64) -> (DriveRecord, LoadCurve) {
    let (mut rec, curve) = drive_record_on_curve(which, seed);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x5717_ff00);
    let (_, unit, class) = drive_units()[which];
    let torque_unit = TorqueUnit::new(
        unit,
        class,
        class.named_rotation(rec.synthetic.frame.rotation),
        0.0,
    )
    .expect("a working unit");
    let mean = mean_net_torque_n_m(&torque_unit, &curve, &rec.load.counterbalance);
    rec.drive = sized_drive(
        mean,
        rec.load.strokes_per_minute,
        rng.random_range(0.1..0.35),
        rng.random_range(0.005..0.015),
        rng.random_range(2.5e4..8.0e4),
        rng.random_range(0.93..0.97),
    );
    (rec, curve)
}

/// [`drive_outcome`] of the record `rec` (seeded `seed`) made on its load
/// curve `curve`, `None` unless its crank speed varies within `variation`.
pub fn drive_outcome_of(
    rec: &DriveRecord,
    curve: &LoadCurve,
    seed: u64,
    variation: std::ops::RangeInclusive<f64>,
) -> Option<DriveOutcome> {
    use bpu_ssp_core::torque::{analyse, crank_motion, Card, MotorPower};
    use rand_distr::{Distribution, Normal};
    let d = rec.generate_on(curve).ok()?;
    if !variation.contains(&d.speed_variation) {
        return None;
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, 0.2).unwrap();
    let angles: Vec<f64> = d
        .api_crank_angle_deg
        .iter()
        .map(|a| (a + noise.sample(&mut rng)).rem_euclid(360.0))
        .collect();
    let card = Card::new(d.polished_rod_load_n.clone(), angles, Some(d.time_s.clone())).unwrap();
    let truth = rec.load.counterbalance.max_moment_n_m();
    let a = analyse(&motor_power_input(&d, card.clone())).unwrap();
    let fit = a.counterbalance.fit.clone().unwrap();
    let rotary = a.rotary.unwrap();
    let eta = fit.efficiency.efficiency;
    // The motor's work, the static net torque's over the same samples,
    // and the change of the rotating masses' kinetic energy.
    let motor = motor_work_j(&d, eta);
    let net = static_net_work_j(&a, &card);
    let w = crank_motion(&card).unwrap().speed_rad_s;
    let kinetic = 0.5 * rotary.inertia_kg_m2 * (w[w.len() - 1].powi(2) - w[0].powi(2));
    let m = fit.counterbalance.max_moment_n_m();
    let without = bpu_ssp_core::torque::fit_from_motor_power(
        &d.torque_unit,
        &card,
        &MotorPower::new(d.motor_power_w.clone(), 0.85).unwrap(),
        &w,
        None,
        false,
    )
    .ok()?
    .counterbalance
    .max_moment_n_m();
    Some(DriveOutcome {
        moment_error_without: without / truth - 1.0,
        speed_variation: d.speed_variation,
        moment_error: m / truth - 1.0,
        relative_std_error: fit.std_error_moment_n_m / truth,
        holds: fit.interval_moment_n_m.0 <= truth && truth <= fit.interval_moment_n_m.1,
        energy_misfit: (motor - net - kinetic).abs() / motor.abs(),
        inertia: (
            rotary.inertia_kg_m2,
            rotary.std_error_kg_m2.unwrap_or(0.0),
            d.drive.inertia_kg_m2,
        ),
    })
}

/// The torque analysis' input of record `d` on `card` (its true unit),
/// the counterbalance and the efficiency fitted from the motor's power
/// (0.85 to start), a reducer of 200,000 N m.
pub fn motor_power_input(
    d: &DriveCycle,
    card: bpu_ssp_core::torque::Card,
) -> bpu_ssp_core::torque::TorqueInput {
    use bpu_ssp_core::torque::{CounterbalanceSource, MotorPower, TorqueInput};
    TorqueInput {
        gearbox_rating_n_m: Some(200_000.0),
        ..TorqueInput::new(
            d.torque_unit,
            card,
            CounterbalanceSource::MotorPower {
                power: MotorPower::new(d.motor_power_w.clone(), 0.85).expect("a valid power channel"),
                fit_unbalance: false,
                efficiency_declared: false,
            },
        )
    }
}

/// The motor's work over record `d` (J): its input power through the
/// efficiency `eta` (`p eta` driving, `p / eta` generating), by the
/// trapezoid rule in time.
pub fn motor_work_j(d: &DriveCycle, eta: f64) -> f64 {
    let shaft = |p: f64| if p >= 0.0 { p * eta } else { p / eta };
    let (t, p) = (&d.time_s, &d.motor_power_w);
    (1..t.len())
        .map(|i| 0.5 * (shaft(p[i]) + shaft(p[i - 1])) * (t[i] - t[i - 1]))
        .sum()
}

/// The static net torque's work (J) of analysis `a` of `card`: the net
/// torque less its rotary-inertia term, by the trapezoid rule in the
/// card's unwrapped crank angle.
pub fn static_net_work_j(a: &bpu_ssp_core::torque::TorqueAnalysis, card: &bpu_ssp_core::torque::Card) -> f64 {
    let deg = card.unwrapped_deg();
    let stat: Vec<f64> = a
        .samples
        .iter()
        .map(|s| s.net_torque_n_m - s.rotary_inertia_torque_n_m.unwrap_or(0.0))
        .collect();
    (1..deg.len().min(stat.len()))
        .map(|i| 0.5 * (stat[i] + stat[i - 1]) * (deg[i] - deg[i - 1]).to_radians())
        .sum()
}

/// The channels of record `d` that the sensorless methods read: time, the
/// beam angle, displacement, the load and the switch, no crank angle.
pub fn load_switch_record(d: &DriveCycle, crank_radius_m: f64) -> bpu_ssp_core::sensorless::Record<'_> {
    bpu_ssp_core::sensorless::Record {
        time_s: &d.time_s,
        beam_angle_deg: &d.cycle.beam_angle_deg,
        displacement_m: Some(&d.cycle.displacement_m),
        polished_rod_load_n: Some(&d.polished_rod_load_n),
        switch_times_s: Some(&d.switch_times_s),
        crank_radius_m,
    }
}

/// The simulator's torque at the crank per sample: the net torque plus J
/// times the crank's true acceleration (central differences in time), the
/// torque the motor turned the crank with (`J dw/dt = T_d - T_net`).
pub fn crank_torque(d: &DriveCycle, inertia_kg_m2: f64) -> Vec<f64> {
    let (t, w) = (&d.time_s, &d.crank_speed_rad_s);
    let n = t.len();
    (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
            d.net_torque_n_m[i] + inertia_kg_m2 * (w[b] - w[a]) / (t[b] - t[a])
        })
        .collect()
}

/// The load channel of `d` and its times, without the motor's power.
pub fn load_and_time(d: &DriveCycle) -> bpu_ssp_core::torque::LoadChannelsRecord {
    bpu_ssp_core::torque::LoadChannelsRecord {
        polished_rod_load_n: d.polished_rod_load_n.clone(),
        time_s: Some(d.time_s.clone()),
        motor_power_w: None,
    }
}
