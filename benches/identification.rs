//! Criterion benchmarks: one evaluation of the objective (eq 11) at n = 511,
//! and one full identification of the Table 1 unit at paper defaults.
//!
//! Run with `cargo bench --bench identification`.

use bpu_ssp::identify::{identify_quietly, IdentifyConfig};
use bpu_ssp::kinematics::Linkage;
use bpu_ssp::objective::CrankAngleObjective;
use bpu_ssp::optimize::CostFunction;
use bpu_ssp::stroke;
use bpu_ssp::synthetic::{Noise, Synthetic};
use criterion::{black_box, criterion_group, criterion_main, Criterion};

fn noisy_table1() -> Synthetic {
    let mut s = Synthetic::table1();
    s.noise = Noise::REALISTIC;
    s.seed = 1;
    s
}

fn objective(c: &mut Criterion) {
    let cycle = noisy_table1().generate().unwrap();
    let (flags, _, _) = stroke::detect(&cycle.beam_angle_deg, &cycle.crank_angle_deg).unwrap();
    let f = CrankAngleObjective::new(&cycle.beam_angle_deg, &cycle.crank_angle_deg, &flags);
    let x = Linkage::TABLE1.scaled(1.7).to_vector();
    c.bench_function("objective eq 11, n = 511", |b| b.iter(|| f.cost(black_box(&x))));
}

fn identification(c: &mut Criterion) {
    let data = noisy_table1().generate().unwrap().measurements(false).unwrap();
    let mut group = c.benchmark_group("identification");
    group.sample_size(10);
    group.bench_function("Table 1, n = 511, paper defaults + refinement", |b| {
        b.iter(|| identify_quietly(black_box(&data), &IdentifyConfig::default()).unwrap())
    });
    group.bench_function("Table 1, n = 511, paper defaults, CEPSO only", |b| {
        let config = IdentifyConfig::default().with_refine(false);
        b.iter(|| identify_quietly(black_box(&data), &config).unwrap())
    });
    group.finish();
}

criterion_group!(benches, objective, identification);
criterion_main!(benches);
