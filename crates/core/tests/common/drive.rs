//! Records of units turned by an induction motor (`bpu_ssp_core::drive`)
//! for the crank-angle reconstruction's tests and its sweep
//! (`tests/crank_angle.rs`, `examples/crank_sweep.rs`).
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
    DriveRecord {
        synthetic: s,
        load,
        drive,
        motor_speed_noise_fraction: 0.002,
        switch_jitter_s: 0.002,
        switch_deg: rng.random_range(0.0..360.0),
        settle_turns: 4.0,
    }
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
