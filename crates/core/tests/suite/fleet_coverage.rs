//! Calibration of the 95 % intervals over a mixed fleet: 300 seeded
//! records of Class I and Class III units with everything a field record
//! brings (random sensor zero, rotation, tilt convention and start; 0.9 to
//! 10 turns of 90 to 5,000 samples; two speed harmonics; quantised
//! sensors, realistic noise, a dropout and spikes: `common/fleet.rs`),
//! each identified with the field preset from displacement and angles. The
//! same sweep, with more records or every record listed, is
//! `cargo run --release -p bpu-ssp-sweeps --example fleet_sweep`.

use crate::common;

use common::fleet::{report, sweep, Coverage, Failures, NAMES, RECORDS};

/// With 300 records a calibrated interval's coverage has a binomial
/// standard deviation of 1.3 points, so this band is about +-1.6 of them.
const BAND: (f64, f64) = (0.93, 0.97);

#[test]
fn the_95_percent_intervals_hold_the_truth_93_to_97_percent_of_the_time_over_a_mixed_fleet() {
    let outcomes = sweep(RECORDS);
    println!("{}", report(&outcomes));
    let failures = Failures::of(&outcomes);
    assert!(
        failures.errors.is_empty(),
        "not identified: {:?}",
        failures.errors
    );
    // Class and sign follow from the displacement in every record.
    assert!(
        failures.wrong_class.is_empty(),
        "wrong class: records {:?}",
        failures.wrong_class
    );
    assert!(
        failures.wrong_sign.is_empty(),
        "wrong sign: records {:?}",
        failures.wrong_sign
    );
    // A result without standard errors is never called good.
    for i in &failures.no_uncertainty {
        assert!(
            failures.not_good.iter().any(|(j, _)| j == i),
            "record {i} has no uncertainty yet a good verdict"
        );
    }
    // The coverage is over the records that report intervals.
    let coverage = Coverage::of(&outcomes);
    assert!(
        coverage.records + failures.no_uncertainty.len() == outcomes.len(),
        "{} with intervals, {} without, of {}",
        coverage.records,
        failures.no_uncertainty.len(),
        outcomes.len()
    );
    for (j, fraction) in coverage.fraction().iter().enumerate() {
        assert!(
            (BAND.0..=BAND.1).contains(fraction),
            "{}: the 95 % interval held the truth in {} of {} records ({:.1} %)",
            NAMES[j],
            coverage.held[j],
            coverage.records,
            100.0 * fraction
        );
    }
}

/// The subsample fits that rank the readings stop once a pass changes
/// their likelihood by less than `beam_fit::RANK_NLL_TOLERANCE` (0.05).
/// Record 1714 of the fleet (a C-320D on crank hole 32, 100 outliers,
/// four global runs) is the one of 2,000 that a stop at 0.2 sent to the
/// wrong sign and class: it keeps both at the tolerance used.
#[test]
fn the_fleet_record_a_looser_stop_of_the_ranking_fits_misreads_keeps_its_class_and_sign() {
    let outcome = common::fleet::run(1714);
    assert!(outcome.class_right(), "{:?}", outcome.found);
    assert!(outcome.sign_right(), "{:?}", outcome.found);
    assert!(
        (0..4).all(|j| outcome.error_percent(j).is_some_and(|e| e < 1.5)),
        "{:?}",
        outcome.found
    );
}
