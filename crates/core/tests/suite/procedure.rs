//! The procedures on generated records with fixed seeds: the paper preset
//! as the paper describes it, the comparison of CEPSO with PSO, the
//! verdict, reproducibility on any number of threads, the observer, and
//! what a crank angle interpolated from time costs.

use crate::common;

use bpu_ssp_core::identify::{
    identify, identify_quietly, Algorithm, IdentifyConfig, IdentifyError, IdentifyProgress, Measurements,
    Verdict,
};
use bpu_ssp_core::model::{CrankFrame, Linkage, PumpingUnit, Rotation};
use bpu_ssp_core::optimize::{Cepso, Pso, SwarmConfig};
use bpu_ssp_core::synthetic::{Noise, Synthetic};
use common::{errors_percent, field_record, units};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use std::ops::ControlFlow;

fn table1_cycle(noise: Noise, seed: u64) -> Measurements {
    let mut s = Synthetic::table1();
    s.noise = noise;
    s.seed = seed;
    s.generate().unwrap().measurements(false).unwrap()
}

#[test]
fn the_paper_preset_runs_the_papers_procedure_and_meets_its_delta() {
    let r = identify_quietly(
        &table1_cycle(Noise::REALISTIC, 7),
        &IdentifyConfig::paper().with_seed(7),
    )
    .unwrap();
    assert!(
        r.tolerance_met && r.objective_deg <= 1.0,
        "f = {}",
        r.objective_deg
    );
    assert!(!r.refined);
    assert_eq!(r.frame, CrankFrame::PAPER);
    assert!(!r.offset_estimated && !r.rotation_estimated);
    assert_eq!(r.linkage.crank_radius, Linkage::TABLE1.crank_radius);
    assert!((r.scale - Linkage::TABLE1.crank_radius / r.raw.crank_radius).abs() < 1e-12);
    assert_eq!(r.convergence.len(), 200);
    assert_eq!(r.evaluations, 40_100 * (r.restarts + 1));
    // The paper reports errors of up to 4.54 %: its answer is not as good
    // as the field preset's, and its verdict says so.
    for (name, err) in errors_percent(&r, &PumpingUnit::TABLE1) {
        assert!(err < 10.0, "{name} off by {err:.2} %");
    }
    assert_ne!(r.quality.verdict, Verdict::Good, "{:?}", r.quality.reasons);
}

#[test]
fn the_field_preset_is_better_than_the_paper_preset_on_the_papers_own_records() {
    for seed in 0..3 {
        let data = table1_cycle(Noise::REALISTIC, 100 + seed);
        let field = identify_quietly(&data, &IdentifyConfig::default().with_seed(seed)).unwrap();
        let paper = identify_quietly(&data, &IdentifyConfig::paper().with_seed(seed)).unwrap();
        let worst = |r| {
            errors_percent(r, &PumpingUnit::TABLE1)
                .iter()
                .map(|(_, e)| *e)
                .fold(0.0, f64::max)
        };
        assert!(worst(&field) < 0.5, "field {}", worst(&field));
        assert!(
            worst(&field) < worst(&paper),
            "field {} vs paper {}",
            worst(&field),
            worst(&paper)
        );
    }
}

#[test]
fn cepso_reaches_a_lower_mean_final_objective_than_pso_over_ten_seeded_runs() {
    // Run k identifies its own noisy cycle (noise seed k) with solver seed k,
    // so the mean is over measurement noise as well as over the swarm's
    // randomness: on any single cycle the two means are close and either can
    // win, because both have a heavy tail of runs stalled in the valley.
    let cycles: Vec<Measurements> = (0..10).map(|k| table1_cycle(Noise::REALISTIC, k)).collect();
    let mean = |algorithm: Algorithm| {
        let config = IdentifyConfig::paper()
            .with_algorithm(algorithm)
            .unwrap()
            .with_tolerance(None)
            .unwrap();
        let finals = cycles.iter().enumerate().map(|(k, data)| {
            identify_quietly(data, &config.clone().with_seed(k as u64))
                .unwrap()
                .objective_deg
        });
        finals.sum::<f64>() / 10.0
    };
    let cepso = mean(Algorithm::Cepso(Default::default()));
    let pso = mean(Algorithm::Pso(Pso::default()));
    eprintln!("mean final objective over 10 runs: CEPSO {cepso:.4} deg, PSO {pso:.4} deg");
    assert!(cepso < pso, "CEPSO {cepso} vs PSO {pso}");
}

#[test]
fn the_same_seed_gives_bit_identical_results_on_one_and_on_four_threads() {
    let (_, c) = field_record(units()[1], 42, true);
    let data = c.measurements(false).unwrap();
    // Two restarts are enough to cross restart boundaries; the paper's full
    // budget of ten on a record it cannot fit only repeats them.
    for config in [
        IdentifyConfig::default().with_seed(42),
        IdentifyConfig::paper()
            .with_seed(42)
            .with_max_restarts(2)
            .unwrap(),
    ] {
        let run_on = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| identify_quietly(&data, &config).unwrap())
        };
        let one = run_on(1);
        let four = run_on(4);
        assert_eq!(one, four, "{:?}", config.preset());
    }
}

#[test]
fn an_observer_sees_every_iteration_and_can_cancel_within_one() {
    let data = table1_cycle(Noise::default(), 0);
    for config in [IdentifyConfig::default(), IdentifyConfig::paper()] {
        let mut seen = Vec::new();
        let mut observer = |p: &IdentifyProgress| {
            seen.push((p.restart, p.iteration));
            if p.iteration == 5 {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        };
        let r = identify(&data, &config, &mut observer);
        assert_eq!(r, Err(IdentifyError::Cancelled));
        assert_eq!(seen, (1..=5).map(|i| (0, i)).collect::<Vec<_>>());
    }
}

#[test]
fn restarts_stop_at_the_budget_and_keep_the_best_run_when_delta_is_never_met() {
    let data = table1_cycle(Noise::REALISTIC, 5);
    let small = Algorithm::Cepso(
        Cepso::new()
            .with_population(10)
            .unwrap()
            .with_max_iterations(10)
            .unwrap(),
    );
    let config = IdentifyConfig::paper()
        .with_algorithm(small)
        .unwrap()
        .with_tolerance(Some(1e-9))
        .unwrap()
        .with_max_restarts(3)
        .unwrap();
    let r = identify_quietly(&data, &config).unwrap();
    assert!(!r.tolerance_met);
    assert_eq!(r.restarts, 3);
    assert_eq!(r.iterations, 40);
    let first_only = identify_quietly(&data, &config.clone().with_max_restarts(0).unwrap()).unwrap();
    assert!(r.objective_deg <= first_only.objective_deg);
    assert_eq!(r.convergence.last().copied(), Some(r.objective_deg));
    assert_ne!(r.quality.verdict, Verdict::Good);
}

#[test]
fn without_displacement_the_front_arm_is_absent_rather_than_guessed() {
    let c = Synthetic::table1().generate().unwrap();
    let data = Measurements::new(c.beam_angle_deg, c.crank_angle_deg, None, None, 1.12).unwrap();
    for config in [IdentifyConfig::default(), IdentifyConfig::paper()] {
        let r = identify_quietly(&data, &config).unwrap();
        assert!(r.front_arm.is_none());
        assert!(r.uncertainty.unwrap().front_arm.is_none());
    }
}

#[test]
fn given_stroke_flags_are_used_instead_of_detection() {
    let c = Synthetic::table1().generate().unwrap();
    let r = identify_quietly(&c.measurements(true).unwrap(), &IdentifyConfig::paper()).unwrap();
    assert!(!r.strokes_detected);
    let r = identify_quietly(&c.measurements(true).unwrap(), &IdentifyConfig::default()).unwrap();
    assert!(!r.strokes_detected);
    for (name, err) in errors_percent(&r, &PumpingUnit::TABLE1) {
        assert!(err < 0.01, "{name} off by {err:.3} %");
    }
}

#[test]
fn a_clean_record_is_good_and_a_shuffled_one_is_not() {
    let (_, c) = field_record(units()[0], 11, false);
    let clean = identify_quietly(&c.measurements(false).unwrap(), &IdentifyConfig::default()).unwrap();
    assert_eq!(
        clean.quality.verdict,
        Verdict::Good,
        "{:?}",
        clean.quality.reasons
    );
    assert!(clean.warnings.is_empty(), "{:?}", clean.warnings);
    let (_, noisy) = field_record(units()[0], 11, true);
    let mut crank = noisy.crank_angle_deg.clone();
    crank.shuffle(&mut rand_chacha::ChaCha8Rng::seed_from_u64(3));
    let shuffled = Measurements::new(
        noisy.beam_angle_deg.clone(),
        crank,
        Some(noisy.displacement_m.clone()),
        None,
        noisy.unit.linkage.crank_radius,
    )
    .unwrap();
    // The paper preset restarts to its budget on a record nothing fits;
    // two restarts judge it as well as ten.
    for config in [
        IdentifyConfig::default(),
        IdentifyConfig::paper().with_max_restarts(2).unwrap(),
    ] {
        let r = identify_quietly(&shuffled, &config).unwrap();
        assert_eq!(
            r.quality.verdict,
            Verdict::Poor,
            "{:?}: {:?}",
            config.preset(),
            r.quality.reasons
        );
        assert!(!r.warnings.is_empty());
    }
}

#[test]
fn a_crank_angle_interpolated_from_time_at_constant_speed_costs_accuracy_and_is_flagged() {
    // The crank speed varies by 5 % within the turn, but the crank angle is
    // taken as uniform in time: the error this makes is far beyond the
    // noise, and the verdict says the record does not fit.
    let unit = units()[0];
    let mut s = Synthetic::of(unit);
    s.noise = Noise::REALISTIC;
    s.speed_variation = 0.05;
    s.crank_angle_from_time = true;
    s.frame = CrankFrame::new(75.0, Rotation::Clockwise);
    let c = s.generate().unwrap();
    let r = identify_quietly(&c.measurements(false).unwrap(), &IdentifyConfig::default()).unwrap();
    let worst = errors_percent(&r, &unit)
        .iter()
        .map(|(_, e)| *e)
        .fold(0.0, f64::max);
    eprintln!(
        "crank angle from time, 5 % speed variation: worst length error {worst:.1} %, verdict {:?}",
        r.quality.verdict
    );
    assert!(worst > 2.0, "{worst}");
    assert_ne!(r.quality.verdict, Verdict::Good, "{:?}", r.quality.reasons);
}
