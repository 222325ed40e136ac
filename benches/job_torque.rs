//! Criterion benchmark of what a job computes with and without its load
//! channel: the same noisy Table 1 record of two turns (720 samples,
//! readings 40 deg off, rotation unknown), identified with the same seed,
//! once alone and once with the polished-rod load, time stamps and motor
//! power of the rod-string model, whose torque analysis (the counterbalance
//! estimated from the power, with the identified lengths' share of its
//! error) follows the identification. It backs the times docs/api.md
//! quotes ("Gearbox torque from the same record").
//!
//! Run with `cargo bench --features bench --bench job_torque`; it ends by
//! printing the two medians of its own timing loop and their ratio.

use std::ops::ControlFlow;
use std::time::Instant;

use bpu_ssp::jobs::model::JobInput;
use bpu_ssp::jobs::runner::compute;
use bpu_ssp_core::identify::{IdentifyConfig, IdentifyProgress};
use bpu_ssp_core::model::{CrankFrame, Rotation};
use bpu_ssp_core::synthetic::{Noise, Synthetic};
use bpu_ssp_core::torque::{load_channels, LoadChannelsRecord, LoadModel, RecordTorque, UnitData};
use criterion::{black_box, criterion_group, criterion_main, Criterion};

fn inputs() -> (JobInput, JobInput) {
    let mut s = Synthetic::table1();
    s.samples = 720;
    s.turns = 2.0;
    s.noise = Noise::REALISTIC;
    s.frame = CrankFrame::new(40.0, Rotation::Clockwise);
    s.seed = 3;
    let cycle = s.generate().unwrap();
    let model = LoadModel::example(60_000.0, 4.0).unwrap();
    let l = load_channels(&cycle, &model, 3).unwrap();
    let measurements = cycle.measurements(false).unwrap();
    let torque = RecordTorque::new(
        measurements.len(),
        LoadChannelsRecord {
            polished_rod_load_n: l.polished_rod_load_n,
            time_s: Some(l.time_s),
            motor_power_w: Some(l.motor_power_w),
        },
        UnitData {
            gearbox_rating_n_m: Some(120_000.0),
            motor_efficiency: Some(0.9),
            ..UnitData::default()
        },
    )
    .unwrap();
    let without = JobInput::new(measurements.clone());
    let with = JobInput {
        measurements,
        torque: Some(torque),
        crank: None,
        crank_unused: Vec::new(),
        time_s: None,
    };
    (without, with)
}

fn run(input: &JobInput, config: &IdentifyConfig) {
    let mut go = |_: &IdentifyProgress| ControlFlow::Continue(());
    let library = bpu_ssp_core::unit_library::UnitLibrary::built_in();
    let computed = compute(input, config, &library, &mut go).unwrap();
    black_box(computed.torque);
}

fn job(c: &mut Criterion) {
    let (without, with) = inputs();
    let config = IdentifyConfig::default().with_seed(7);
    let mut group = c.benchmark_group("job, n = 720 over two turns");
    group.sample_size(20);
    group.bench_function("identification only", |b| b.iter(|| run(&without, &config)));
    group.bench_function("with load and motor power", |b| b.iter(|| run(&with, &config)));
    group.finish();

    // The ratio the claim is about, from medians of alternating runs.
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for _ in 0..15 {
        let t = Instant::now();
        run(&without, &config);
        a.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        run(&with, &config);
        b.push(t.elapsed().as_secs_f64());
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (ma, mb) = (median(&mut a), median(&mut b));
    println!(
        "job with load and motor power / without: {:.3} ({:.1} ms against {:.1} ms, medians of 15 alternating runs)",
        mb / ma,
        1e3 * mb,
        1e3 * ma
    );
}

criterion_group!(benches, job);
criterion_main!(benches);
