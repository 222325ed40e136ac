//! Accuracy, reproducibility and procedure tests of the identification core
//! on generated cycles of the paper's Table 1 unit (n = 511), with fixed seeds.

use bpu_ssp::identify::{identify, identify_quietly, Algorithm, IdentifyConfig, IdentifyProgress};
use bpu_ssp::input::Measurements;
use bpu_ssp::kinematics::Linkage;
use bpu_ssp::optimize::{Pso, SwarmConfig, Termination};
use bpu_ssp::synthetic::{Noise, Synthetic, TABLE1_FRONT_ARM};
use std::ops::ControlFlow;

const REALISTIC_NOISE: Noise = Noise::REALISTIC;

fn table1_cycle(noise: Noise, seed: u64) -> Measurements {
    let mut s = Synthetic::table1();
    s.noise = noise;
    s.seed = seed;
    s.generate().unwrap().measurements(false).unwrap()
}

fn relative_errors_percent(found: &Linkage) -> [(&'static str, f64); 4] {
    let t = Linkage::TABLE1;
    let e = |a: f64, b: f64| 100.0 * (a - b).abs() / b;
    [
        ("L", e(found.link_length, t.link_length)),
        ("P", e(found.base_length, t.base_length)),
        ("H", e(found.height, t.height)),
        ("L_B", e(found.rear_arm, t.rear_arm)),
    ]
}

fn front_arm_error_percent(r: &bpu_ssp::identify::Identification) -> f64 {
    let la = r.front_arm.as_ref().expect("displacement was given").front_arm;
    100.0 * (la - TABLE1_FRONT_ARM).abs() / TABLE1_FRONT_ARM
}

#[test]
fn noise_free_cycles_are_identified_within_one_percent_and_the_front_arm_within_half_a_percent() {
    for seed in 0..3 {
        let r = identify_quietly(
            &table1_cycle(Noise::default(), 0),
            &IdentifyConfig::default().with_seed(seed),
        )
        .unwrap();
        assert!(r.tolerance_met);
        assert_eq!(r.linkage.crank_radius, Linkage::TABLE1.crank_radius);
        for (name, err) in relative_errors_percent(&r.linkage) {
            assert!(err < 1.0, "seed {seed}: {name} off by {err:.3} %");
        }
        let la = front_arm_error_percent(&r);
        assert!(la < 0.5, "seed {seed}: L_A off by {la:.3} %");
    }
}

#[test]
fn realistic_sensor_noise_still_gives_every_length_within_two_percent() {
    for seed in 0..3 {
        let r = identify_quietly(
            &table1_cycle(REALISTIC_NOISE, 100 + seed),
            &IdentifyConfig::default().with_seed(seed),
        )
        .unwrap();
        assert!(r.strokes_detected);
        for (name, err) in relative_errors_percent(&r.linkage) {
            assert!(err < 2.0, "seed {seed}: {name} off by {err:.3} %");
        }
        let la = front_arm_error_percent(&r);
        assert!(la < 2.0, "seed {seed}: L_A off by {la:.3} %");
    }
}

#[test]
fn the_papers_method_alone_meets_its_delta_of_one_degree() {
    // CEPSO at Table 2 without the least-squares refinement: what the paper
    // reports (errors of a few percent) rather than what the service delivers.
    let r = identify_quietly(
        &table1_cycle(REALISTIC_NOISE, 7),
        &IdentifyConfig::default().with_refine(false).with_seed(7),
    )
    .unwrap();
    assert!(
        r.tolerance_met && r.objective_deg <= 1.0,
        "f = {}",
        r.objective_deg
    );
    assert!(!r.refined);
    assert_eq!(r.convergence.len(), 200);
}

#[test]
fn cepso_reaches_a_lower_mean_final_objective_than_pso_over_ten_seeded_runs() {
    // Run k identifies its own noisy cycle (noise seed k) with solver seed k,
    // so the mean is over measurement noise as well as over the swarm's
    // randomness: on any single cycle the two means are close and either can
    // win, because both have a heavy tail of runs stalled in the valley.
    let cycles: Vec<Measurements> = (0..10).map(|k| table1_cycle(REALISTIC_NOISE, k)).collect();
    let mean = |algorithm: Algorithm| {
        let config = IdentifyConfig::default()
            .with_algorithm(algorithm)
            .with_tolerance(None)
            .unwrap()
            .with_refine(false);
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
    let data = table1_cycle(REALISTIC_NOISE, 3);
    let config = IdentifyConfig::default().with_seed(42);
    let run_on = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| identify_quietly(&data, &config).unwrap())
    };
    let one = run_on(1);
    let four = run_on(4);
    assert_eq!(one, four);
    let other_seed = identify_quietly(&data, &config.clone().with_seed(43)).unwrap();
    assert_ne!(one.raw, other_seed.raw);
}

#[test]
fn an_observer_sees_every_iteration_and_can_cancel_within_one() {
    let data = table1_cycle(Noise::default(), 0);
    let mut seen = Vec::new();
    let mut observer = |p: &IdentifyProgress| {
        seen.push((p.restart, p.iteration));
        if p.iteration == 5 {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    };
    let r = identify(&data, &IdentifyConfig::default(), &mut observer).unwrap();
    assert_eq!(r.termination, Termination::Cancelled);
    assert_eq!(r.iterations, 5);
    assert_eq!(seen, (1..=5).map(|i| (0, i)).collect::<Vec<_>>());
}

#[test]
fn restarts_stop_at_the_budget_and_keep_the_best_run_when_delta_is_never_met() {
    let data = table1_cycle(REALISTIC_NOISE, 5);
    let small = Algorithm::Cepso(
        bpu_ssp::optimize::Cepso::new()
            .with_population(10)
            .unwrap()
            .with_max_iterations(10)
            .unwrap(),
    );
    let config = IdentifyConfig::default()
        .with_algorithm(small)
        .with_refine(false)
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
}

#[test]
fn without_displacement_the_front_arm_is_absent_rather_than_guessed() {
    let c = Synthetic::table1().generate().unwrap();
    let data = Measurements::new(c.beam_angle_deg, c.crank_angle_deg, None, None, 1.12).unwrap();
    let r = identify_quietly(&data, &IdentifyConfig::default()).unwrap();
    assert!(r.front_arm.is_none());
}

#[test]
fn given_stroke_flags_are_used_instead_of_detection() {
    let c = Synthetic::table1().generate().unwrap();
    let r = identify_quietly(&c.measurements(true).unwrap(), &IdentifyConfig::default()).unwrap();
    assert!(!r.strokes_detected);
    for (name, err) in relative_errors_percent(&r.linkage) {
        assert!(err < 1.0, "{name} off by {err:.3} %");
    }
}

#[test]
fn a_cycle_that_starts_mid_stroke_with_uneven_speed_is_identified() {
    let mut s = Synthetic::table1();
    s.start_phase_deg = 210.0;
    s.speed_variation = 0.3;
    s.turns = 1.03;
    s.noise = REALISTIC_NOISE;
    let data = s.generate().unwrap().measurements(false).unwrap();
    let r = identify_quietly(&data, &IdentifyConfig::default()).unwrap();
    for (name, err) in relative_errors_percent(&r.linkage) {
        assert!(err < 2.0, "{name} off by {err:.3} %");
    }
}
