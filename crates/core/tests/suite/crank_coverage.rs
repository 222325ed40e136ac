//! Records without a crank sensor through the service's procedure
//! (`tests/common/no_sensor.rs`): how often the lengths' 95 % intervals
//! hold the truth by method, that a constant-speed reading is never
//! graded `good` and that its intervals, widened or not, either miss its
//! lengths or span a third of them (why the service reports them as not
//! determined), the drive ratio found from the motor, and the torque
//! analysis' energy identity on the unit identified. The records are the sweep's (`examples/crank_coverage.rs`
//! prints the same figures record by record): the Table 1 unit and the
//! Mark II alternating, every rotation and tilt, 2 to 3 turns, the crank's
//! speed varying 3 % to 15 % within the turn.
//!
//! `cargo test --release -p bpu-ssp-core --test suite crank_coverage:: -- --nocapture`

use crate::common;

use bpu_ssp_core::crank_reading::Method;
use bpu_ssp_core::identify::Verdict;
use common::drive::drive_units;
use common::no_sensor::{
    drive_ratio_error, energy_misfit, run, sweep_records, time_widened, torque, MethodOutcome, SweepRecord,
};
use std::sync::OnceLock;

/// Records of each sweep.
const RECORDS: usize = 300;

/// The first `n` (at most [`RECORDS`]) of the sweep's records, simulated
/// once for all the tests.
fn records(n: usize) -> &'static [SweepRecord] {
    static RECORDS_MADE: OnceLock<Vec<SweepRecord>> = OnceLock::new();
    &RECORDS_MADE.get_or_init(|| sweep_records(RECORDS).collect())[..n]
}

/// Each record of [`records`] read by `method` (the motor's speed, its
/// power, or time), computed once for all the tests that use them.
fn outcomes(method: Method) -> &'static [MethodOutcome] {
    static SPEED: OnceLock<Vec<MethodOutcome>> = OnceLock::new();
    static POWER: OnceLock<Vec<MethodOutcome>> = OnceLock::new();
    static TIME: OnceLock<Vec<MethodOutcome>> = OnceLock::new();
    let cell = match method {
        Method::MotorSpeed => &SPEED,
        Method::MotorPower => &POWER,
        Method::Time => &TIME,
        other => panic!("the sweep does not read records by {}", other.as_str()),
    };
    // On the rayon pool, so that a test waiting for another's records
    // does not leave a core idle; each record's reading is seeded, so the
    // order does not matter.
    cell.get_or_init(|| {
        use rayon::prelude::*;
        records(RECORDS)
            .par_iter()
            .map(|r| run(r, method).unwrap_or_else(|| panic!("record {} identified", r.seed)))
            .collect()
    })
}

/// The pairs (record, length) whose interval holds the truth, of how many,
/// the worst error (%) and the pairs beyond 3 standard errors.
fn coverage(method: Method, n: usize) -> (usize, usize, f64, usize) {
    let (mut held, mut pairs, mut worst, mut beyond) = (0, 0, 0.0f64, 0);
    for o in &outcomes(method)[..n] {
        held += o.held().iter().filter(|h| **h).count();
        pairs += 4;
        worst = worst.max(o.worst_percent());
        beyond += o.z.iter().filter(|z| **z > 3.0).count();
    }
    println!(
        "{}: intervals hold {held} / {pairs} = {:.1} %, worst error {worst:.3} %, {beyond} pairs beyond 3 \
         standard errors",
        method.as_str(),
        100.0 * held as f64 / pairs as f64
    );
    (held, pairs, worst, beyond)
}

/// The coverage lies within 93 % to 97 %, every length within 1.5 %, and
/// no more pairs beyond 3 standard errors than 1 % (a normal error puts
/// 0.27 % there).
fn assert_coverage(method: Method) {
    let (held, pairs, worst, beyond) = coverage(method, RECORDS);
    let share = held as f64 / pairs as f64;
    assert!((0.93..=0.97).contains(&share), "{held} / {pairs}");
    assert!(worst < 1.5, "{worst} %");
    assert!(beyond as f64 <= 0.01 * pairs as f64, "{beyond} of {pairs}");
}

#[test]
fn from_the_motor_s_speed_the_lengths_95_percent_intervals_hold_93_to_97_percent_of_the_truths() {
    assert_coverage(Method::MotorSpeed);
}

#[test]
fn from_the_motor_s_power_through_its_nameplate_the_lengths_95_percent_intervals_hold_93_to_97_percent() {
    assert_coverage(Method::MotorPower);
}

/// The worst relative error of the drive ratio found on `records` read
/// as `outcomes`, and how many of its 95 % intervals hold the true ratio.
fn drive_ratio_errors<'a>(
    records: &[SweepRecord],
    outcomes: impl IntoIterator<Item = &'a MethodOutcome>,
) -> (f64, usize) {
    let (mut worst, mut held) = (0.0f64, 0);
    for (r, o) in records.iter().zip(outcomes) {
        let (error, inside) =
            drive_ratio_error(r, o).unwrap_or_else(|| panic!("record {}: no drive ratio", r.seed));
        worst = worst.max(error);
        held += inside as usize;
    }
    (worst, held)
}

#[test]
fn the_drive_ratio_found_from_the_motor_lies_within_half_a_drive_ratio_change_of_the_truth() {
    // So that two records of one drive never differ by a history's
    // `drive_ratio` change (`changes::DRIVE_RATIO_FRACTION`).
    let half = bpu_ssp_core::changes::DRIVE_RATIO_FRACTION / 2.0;
    for method in [Method::MotorSpeed, Method::MotorPower] {
        let (worst, held) = drive_ratio_errors(records(RECORDS), outcomes(method));
        println!(
            "{}: drive ratio within {:.3} % of the truth, its interval holding it on {held} of {RECORDS}",
            method.as_str(),
            100.0 * worst
        );
        assert!(worst < half, "{worst}");
        assert!(held as f64 >= 0.93 * RECORDS as f64, "{held}");
    }
}

#[test]
fn one_turn_records_from_the_motor_s_speed_all_find_a_crank_angle_and_their_intervals_hold_the_truth() {
    // A controller's card of one stroke. Each record begins at its own
    // phase, so some begin and end inside the beam angle's mid-level band
    // (their crossings count only with the record's ends), and the
    // crossings' estimate of the period can lie beyond the first grid.
    let records: Vec<SweepRecord> = common::no_sensor::sweep_records_of(
        120,
        common::no_sensor::RecordShape {
            turns: Some(1.0),
            ..Default::default()
        },
    )
    .collect();
    let (mut held, mut pairs, mut good) = (0, 0, 0);
    let mut read = Vec::new();
    for r in &records {
        let o = run(r, Method::MotorSpeed).unwrap_or_else(|| panic!("record {} read and identified", r.seed));
        held += o.held().iter().filter(|h| **h).count();
        pairs += 4;
        if o.job_good() {
            good += 1;
            // No good record's interval misses the truth by more than its
            // own width (the error within three half-widths).
            assert!(o.worst_z() < 3.0 * 1.959_964, "record {}: {:?}", r.seed, o.z);
        }
        read.push(o);
    }
    let share = held as f64 / pairs as f64;
    let (ratio_worst, ratio_held) = drive_ratio_errors(&records, &read);
    println!(
        "one turn, motor speed: intervals hold {held} / {pairs} = {:.1} %, {good} of 120 records good; drive \
         ratio within {:.3} %, its interval holding it on {ratio_held}",
        100.0 * share,
        100.0 * ratio_worst
    );
    assert!((0.93..=0.97).contains(&share), "{held} / {pairs}");
    assert!(good >= 80, "{good}");
    // Even at one turn two records of one drive are no drive_ratio change.
    assert!(
        ratio_worst < bpu_ssp_core::changes::DRIVE_RATIO_FRACTION / 2.0,
        "{ratio_worst}"
    );
}

#[test]
fn a_record_read_at_constant_crank_speed_is_never_graded_good_by_the_identification_itself() {
    // The service makes every `time` record poor; the identification's
    // own verdict, before that rule, must not contradict it.
    let (mut good, mut off) = (0, 0);
    for o in outcomes(Method::Time) {
        good += (o.verdict() == Verdict::Good) as usize;
        off += (o.worst_percent() > 1.5 || o.held().contains(&false)) as usize;
    }
    println!("time: {good} of {RECORDS} graded good; {off} with a length over 1.5 % or outside its interval");
    assert_eq!(good, 0);
}

#[test]
fn intervals_of_a_constant_speed_reading_either_miss_its_lengths_or_span_a_third_of_them() {
    // Why the service reports a `time` record's lengths as not determined
    // (`crank_reading::LENGTHS_NOT_DETERMINED`) rather than with
    // intervals: the identification's own, which take the constant-speed
    // reading as exact, miss nearly every length; widened by the K = 2
    // Cramer-Rao bound they still hold short of the 93 % aimed at; with
    // the shift to the K = 2 fit added they come near it only by spanning
    // a large part of each length, far beyond the 1.5 % that would make
    // a length of use. On the first sixth of the records: the widening is
    // a fit of its own per record, the largest share of this binary's
    // time over all 300, and the three figures sit far from their limits
    // (3.2 %, 85.9 % and 33.6 % over the 300, `examples/crank_coverage.rs`).
    const WIDENED: usize = RECORDS / 6;
    let (mut pairs, mut own, mut bound, mut shifted) = (0, 0, 0, 0);
    let mut widths = Vec::new();
    // Widened on the rayon pool, counted in order.
    let widened: Vec<Option<common::no_sensor::TimeWidened>> = {
        use rayon::prelude::*;
        records(WIDENED)
            .par_iter()
            .zip(outcomes(Method::Time))
            .map(|(r, o)| time_widened(r, o))
            .collect()
    };
    for ((r, o), w) in records(WIDENED).iter().zip(outcomes(Method::Time)).zip(widened) {
        pairs += 4;
        own += o.held().iter().filter(|h| **h).count();
        let Some(w) = w else { continue };
        let truth = drive_units()[r.which].1.linkage.to_vector();
        let f = o.identification.linkage.to_vector();
        for j in 0..4 {
            let e = (f[j + 1] - truth[j + 1]).abs();
            bound += (e <= w.crb_half_width_m[j]) as usize;
            shifted += (e <= w.with_shift_half_width_m[j]) as usize;
            widths.push(w.with_shift_half_width_m[j] / truth[j + 1]);
        }
    }
    widths.sort_by(f64::total_cmp);
    let median = widths[widths.len() / 2];
    let share = |n: usize| n as f64 / pairs as f64;
    println!(
        "time: intervals hold {own} / {pairs}; widened by the K = 2 bound {bound}, with the shift {shifted}, whose \
         median half-width is {:.1} % of the length",
        100.0 * median
    );
    assert!(share(own) < 0.1, "{own} / {pairs}");
    assert!(share(bound) < 0.93, "{bound} / {pairs}");
    assert!(median > 0.1, "{median}");
}

#[test]
fn every_record_s_once_per_turn_switch_agrees_with_the_beam_angle_s_period_and_a_bouncing_one_does_not() {
    // The check that leaves out a switch whose firings are not once a
    // turn (`crank_reading::switch_mismatch`) must pass every switch the
    // sweep's drive records carry, whatever their speed variation, class
    // and rotation; the same switch bouncing (a second firing 10 ms after
    // one) or missing a firing must fail it.
    use bpu_ssp_core::crank_reading::{switch_mismatch, SWITCH_PERIOD_TOLERANCE};
    use rayon::prelude::*;
    let worst = records(RECORDS)
        .par_iter()
        .map(|r| {
            let mut c = common::no_sensor::channels(&r.cycle, Method::Time);
            assert_eq!(switch_mismatch(&c), None, "record {}", r.seed);
            let m = &r.cycle.switch_times_s;
            let bounced = [m[0], m[0] + 0.01, m[1]];
            c.switch_times_s = Some(&bounced);
            let b = switch_mismatch(&c).unwrap_or_else(|| panic!("record {} bounced", r.seed));
            assert_eq!(b.index, 1, "record {}", r.seed);
            // A missed firing, on the records whose third firing falls
            // within them.
            let last = r.cycle.time_s[r.cycle.time_s.len() - 1];
            if m.len() >= 3 && m[2] <= last {
                let missed = [m[0], m[2]];
                c.switch_times_s = Some(&missed);
                assert!(switch_mismatch(&c).is_some(), "record {} missed a firing", r.seed);
            }
            // How far the sent switch's turns are from the beam's period.
            (m[1] - m[0]) / b.period_s - 1.0
        })
        .map(f64::abs)
        .reduce(|| 0.0, f64::max);
    println!(
        "switch intervals within {:.2} % of the beam angle's period",
        100.0 * worst
    );
    assert!(worst < SWITCH_PERIOD_TOLERANCE / 5.0, "{worst}");
}

#[test]
fn the_torque_of_a_unit_identified_without_a_crank_sensor_passes_the_energy_identity_within_half_a_percent() {
    // The identity the measured crank angle's records pass
    // (`tests/suite/record_torque.rs`): the motor's work through the fitted
    // efficiency against the static net torque's work and the change of
    // `J w^2 / 2`, over the whole record.
    let n = 100;
    for method in [Method::MotorSpeed, Method::MotorPower] {
        let (mut within, mut worst) = (0, 0.0f64);
        let misfits: Vec<f64> = {
            use rayon::prelude::*;
            records(n)
                .par_iter()
                .zip(outcomes(method))
                .map(|(r, o)| {
                    let a = torque(&r.cycle, o).unwrap_or_else(|| panic!("record {}'s torque", r.seed));
                    energy_misfit(&r.cycle, &a).expect("a fit from motor power")
                })
                .collect()
        };
        for e in misfits {
            within += (e < 0.005) as usize;
            worst = worst.max(e);
        }
        println!(
            "{}: energy identity within 0.5 % on {within} of {n}, worst {worst:.2e}",
            method.as_str()
        );
        // Most, not all: the power meter's noise (2 % of the largest
        // |power|) in the samples past the whole turns, which the
        // efficiency's energy balance leaves out, and the efficiency's own
        // error from the whole turns' noise weigh most where the motor
        // generates heavily, its net work a small difference of driving and
        // generating. Drawn again 20 times on each of the sweep's 300
        // records, that noise alone puts 2.5 of them at 0.5 % or over
        // (`examples/energy_noise.rs -- 300 20`); the records put 2 there.
        assert!(within >= 98, "{within}");
        assert!(worst < 0.01, "{worst}");
    }
}

#[test]
fn every_method_without_a_crank_sensor_gives_bit_identical_results_on_one_and_on_four_threads() {
    // The service's promise for a seeded request, whatever its pool: the
    // `load` method makes its first two starts ready side by side
    // (`rayon::join`) and the identification's swarm runs in parallel, so
    // each reading and the lengths identified from it must not depend on
    // how many threads took part. Two records of each unit, by every
    // method the service serves without a crank sensor.
    use bpu_ssp_core::crank_reading::{self, CrankChannels};
    use bpu_ssp_core::identify::{identify_quietly, IdentifyConfig, Measurements};
    use common::no_sensor::{channels, load_channels};
    let on_threads = |threads: usize, c: &CrankChannels, seed: u64| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("a pool")
            .install(|| {
                let config = IdentifyConfig::default().with_seed(seed);
                let (found, reading) = crank_reading::find_with(c, &config).expect("a crank reading");
                let m = Measurements::new(
                    c.beam_angle_deg.to_vec(),
                    reading.clone(),
                    c.displacement_m.map(<[f64]>::to_vec),
                    None,
                    c.crank_radius_m,
                )
                .expect("measurements");
                let id = identify_quietly(&m, &config).expect("identified");
                (found, reading, id)
            })
    };
    let mut compared = Vec::new();
    for r in records(4) {
        let crank_radius = drive_units()[r.which].1.linkage.crank_radius;
        let with_radius = |method: Method| CrankChannels {
            crank_radius_m: crank_radius,
            displacement_m: Some(&r.cycle.cycle.displacement_m[..]),
            ..channels(&r.cycle, method)
        };
        let by_method = [
            with_radius(Method::MotorSpeed),
            with_radius(Method::MotorPower),
            with_radius(Method::Time),
            load_channels(&r.cycle, crank_radius, r.which, false),
        ];
        for c in &by_method {
            let one = on_threads(1, c, r.seed);
            let four = on_threads(4, c, r.seed);
            assert_eq!(one, four, "record {} by {}", r.seed, one.0.method.as_str());
            compared.push(one.0.method);
        }
    }
    for method in [Method::MotorSpeed, Method::MotorPower, Method::Time, Method::Load] {
        assert_eq!(
            compared.iter().filter(|m| **m == method).count(),
            4,
            "{}",
            method.as_str()
        );
    }
}
