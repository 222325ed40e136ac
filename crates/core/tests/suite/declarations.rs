//! Every combination of what a job may declare (`unit_class`,
//! `cycle.beam_angle_positive`, `rotation`, `crank_angle_at_bdc_deg`,
//! stroke flags, displacement), true or false, over records of both lever
//! classes with noise, spikes, dropouts and few samples, with or without
//! the load channels: an identification (and the torque analysis of a
//! record with a load) ends in a result or a typed error, never a panic;
//! and a declaration
//! that is true never makes the answer worse (see
//! `common/declarations.rs`). `examples/declarations_sweep.rs` runs many
//! more cases and prints how they ended.

use crate::common;

use common::declarations::{case, check, Declarations, Declared};
use proptest::test_runner::{Config, RngAlgorithm, TestCaseError, TestRunner};

/// Cases run by the test suite: enough that a path taken by a tenth of
/// the declarations is met several times.
const CASES: u32 = 48;

fn runner(cases: u32, seed: u64) -> TestRunner {
    TestRunner::new_with_rng(
        Config {
            cases,
            failure_persistence: None,
            rng_algorithm: RngAlgorithm::ChaCha,
            ..Config::default()
        },
        proptest::test_runner::TestRng::from_seed(RngAlgorithm::ChaCha, &seed_bytes(seed)),
    )
}

fn seed_bytes(seed: u64) -> [u8; 32] {
    let mut b = [0u8; 32];
    b[..8].copy_from_slice(&seed.to_le_bytes());
    b
}

#[test]
fn every_declaration_ends_in_a_result_or_a_typed_error_and_a_true_one_costs_no_accuracy() {
    runner(CASES, 23)
        .run(&case(), |c| check(&c).map(|_| ()).map_err(TestCaseError::fail))
        .unwrap();
}

/// The record a user met: a Class I unit declared `conventional`, its tilt
/// sent horsehead-up and undeclared, with displacement, one turn, the
/// readings decreasing. Declaring the class and sending displacement
/// leaves one sign of the tilt possible, which the field preset once
/// assumed it always had both of.
#[test]
fn a_class_i_record_declared_conventional_with_its_tilt_read_horsehead_up_is_identified() {
    use bpu_ssp_core::model::{CrankFrame, PumpingUnit, Rotation, TiltConvention};
    use bpu_ssp_core::synthetic::{Noise, Synthetic};
    use common::declarations::{run, Case, Ending};
    let case = Case {
        unit: 0,
        synthetic: Synthetic {
            tilt: TiltConvention::HorseheadUp,
            frame: CrankFrame::new(40.0, Rotation::Clockwise),
            noise: Noise::REALISTIC,
            seed: 3,
            ..Synthetic::of(PumpingUnit::TABLE1)
        },
        displacement: true,
        strokes: false,
        load: None,
        declarations: Declarations {
            unit_class: Declared::True,
            ..Declarations::NONE
        },
    };
    match run(&case, case.declarations) {
        Ending::Identified(r, _) => {
            let worst = common::errors_percent(&r, &PumpingUnit::TABLE1)
                .into_iter()
                .fold(0.0_f64, |m, (_, e)| m.max(e));
            assert!(worst < 1.0, "worst length error {worst:.3} %");
            assert_eq!(r.lever.beam_sign, -1.0);
        }
        other => panic!("not identified: {other:?}"),
    }
}
