//! What the noise alone gives the torque analysis' energy identity (the
//! motor's work through the fitted efficiency against the static net
//! torque's work and the change of `J w^2 / 2` over the record,
//! `no_sensor::energy_misfit`), to tell the identity's misses from an
//! error of the analysis.
//!
//! Without a crank sensor (the default): each record of
//! `no_sensor::sweep_records` is made again without the power meter's
//! noise, its unit identified once from the motor's speed, and `K` draws
//! of that noise (2 % of the largest |power|, white, as the simulator
//! draws it) added back; the torque analysis runs on each draw. Per record
//! it prints the misfit of the sweep's own record, the rms misfit over the
//! draws and the share of draws at 0.5 % or over; at the end, how many
//! records the meter's noise alone is expected to put at 0.5 % or over
//! (the sum of those shares) against how many the sweep's records put
//! there.
//!
//! With `--measured`: the measured crank angle's records of
//! `examples/rotary_sweep.rs` (`common::drive::drive_outcome`, the
//! encoder's angle with 0.2 deg of noise), with the misfit recomputed with
//! the record's two ends made exact: the encoder's noise at the first and
//! the last samples taken out of the net torque's work (its trapezoid
//! rule's end terms), the simulator's crank speeds at the first and last
//! samples in the kinetic term, and both.
//!
//! Per record it also prints the efficiency fitted on the record (the
//! simulator's, motor times drive, beside it), its standard error with the
//! prior and without, and the efficiency's scatter over the draws.
//!
//! `cargo run --release -p bpu-ssp-sweeps --example energy_noise -- 300 10`
//! (records, draws a record; `--quiet` without a line a record; `--only
//! 40079,40189` those records alone);
//! `cargo run --release -p bpu-ssp-sweeps --example energy_noise -- 120 --measured`.

#[path = "../tests/common/mod.rs"]
mod common;

use bpu_ssp_core::crank_reading::Method;
use bpu_ssp_core::torque::{analyse, crank_motion, Card};
use common::drive::drive_record;
use common::no_sensor::{energy_misfit, run, sweep_records, tilt_of, torque, SweepRecord};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let numbers: Vec<usize> = args.iter().skip(1).filter_map(|a| a.parse().ok()).collect();
    let n = numbers.first().copied().unwrap_or(300);
    let quiet = args.iter().any(|a| a == "--quiet");
    let only: Vec<u64> = args
        .iter()
        .position(|a| a == "--only")
        .and_then(|i| args.get(i + 1))
        .map(|s| s.split(',').filter_map(|v| v.parse().ok()).collect())
        .unwrap_or_default();
    if args.iter().any(|a| a == "--measured") {
        measured(n);
    } else {
        without_sensor(n, numbers.get(1).copied().unwrap_or(10), quiet, &only);
    }
}

fn without_sensor(n: usize, draws: usize, quiet: bool, only: &[u64]) {
    let (mut expected, mut observed, mut records) = (0.0, 0, 0);
    for r in sweep_records(n) {
        let (seed, which) = (r.seed, r.which);
        if !only.is_empty() && !only.contains(&seed) {
            continue;
        }
        let Some(analysis) = run(&r, Method::MotorSpeed).and_then(|o| torque(&r.cycle, &o)) else {
            continue;
        };
        let Some(own) = energy_misfit(&r.cycle, &analysis) else {
            continue;
        };
        let efficiency = analysis
            .analysis
            .counterbalance
            .fit
            .as_ref()
            .map(|f| f.efficiency)
            .expect("a fit from motor power");
        let mut rec = drive_record(which, seed);
        rec.synthetic.tilt = tilt_of(seed);
        let fraction = rec.load.power_noise_fraction;
        rec.load.power_noise_fraction = 0.0;
        let Ok(cycle) = rec.generate() else { continue };
        let clean = SweepRecord { seed, which, cycle };
        let Some(o) = run(&clean, Method::MotorSpeed) else {
            continue;
        };
        let power = clean.cycle.motor_power_w.clone();
        let largest = power.iter().fold(0.0f64, |m, p| m.max(p.abs()));
        let noise = Normal::new(0.0, fraction * largest).expect("a finite standard deviation");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x00e0_e0e0);
        let (misfits, etas): (Vec<f64>, Vec<f64>) = (0..draws)
            .filter_map(|_| {
                let mut d = clean.cycle.clone();
                d.motor_power_w = power.iter().map(|p| p + noise.sample(&mut rng)).collect();
                let a = torque(&d, &o)?;
                let eta = a.analysis.counterbalance.fit.as_ref()?.efficiency.efficiency;
                Some((energy_misfit(&d, &a)?, eta))
            })
            .unzip();
        if misfits.is_empty() {
            continue;
        }
        let rms = (misfits.iter().map(|e| e * e).sum::<f64>() / misfits.len() as f64).sqrt();
        let share = misfits.iter().filter(|e| **e >= 0.005).count() as f64 / misfits.len() as f64;
        records += 1;
        expected += share;
        observed += (own >= 0.005) as usize;
        if !quiet {
            let mean = etas.iter().sum::<f64>() / etas.len() as f64;
            let scatter = (etas.iter().map(|e| (e - mean).powi(2)).sum::<f64>()
                / (etas.len().max(2) - 1) as f64)
                .sqrt();
            println!(
                "{seed}: the record's misfit {own:.2e}, efficiency {:.4} (simulated {:.4}) +- {:.4} ({:.4} without the prior); \
                 over {} draws of the power meter's noise misfit rms {rms:.2e}, at 0.5 % or over {:.0} %, efficiency's scatter {scatter:.4}",
                efficiency.efficiency,
                rec.drive.efficiency * clean.cycle.drive.motor.efficiency,
                efficiency.std_error.unwrap_or(f64::NAN),
                efficiency.data_std_error.unwrap_or(f64::NAN),
                misfits.len(),
                100.0 * share
            );
        }
    }
    println!(
        "{records} records, motor speed: at 0.5 % or over {observed}; the power meter's noise alone ({draws} draws a record) puts {expected:.1} there"
    );
}

fn measured(n: usize) {
    let (mut count, mut seed) = (0, 70_000u64);
    let mut over = [0usize; 4];
    while count < n {
        seed += 1;
        let which = (seed % 2) as usize;
        let rec = drive_record(which, seed);
        let Ok(d) = rec.generate() else { continue };
        if !(0.03..=0.15).contains(&d.speed_variation) {
            continue;
        }
        // The card of `common::drive::drive_outcome_of`: the same noise draws.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let noise = Normal::new(0.0, 0.2).expect("a finite standard deviation");
        let angles: Vec<f64> = d
            .api_crank_angle_deg
            .iter()
            .map(|a| (a + noise.sample(&mut rng)).rem_euclid(360.0))
            .collect();
        let Ok(card) = Card::new(d.polished_rod_load_n.clone(), angles, Some(d.time_s.clone())) else {
            continue;
        };
        let Ok(a) = analyse(&common::drive::motor_power_input(&d, card.clone())) else {
            continue;
        };
        let (Some(fit), Some(rotary), Some(motion)) = (&a.counterbalance.fit, &a.rotary, crank_motion(&card))
        else {
            continue;
        };
        count += 1;
        let (eta, j) = (fit.efficiency.efficiency, rotary.inertia_kg_m2);
        let motor = common::drive::motor_work_j(&d, eta);
        let net = common::drive::static_net_work_j(&a, &card);
        let stat: Vec<f64> = a
            .samples
            .iter()
            .map(|s| s.net_torque_n_m - s.rotary_inertia_torque_n_m.unwrap_or(0.0))
            .collect();
        let m = stat.len();
        // The trapezoid rule's end terms carry the encoder's noise at the
        // first and last samples, `(T_0 + T_1) / 2 n_0` and `(T_m-2 +
        // T_m-1) / 2 n_m-1`.
        let wrap = |x: f64| (x + 540.0).rem_euclid(360.0) - 180.0;
        let error = |i: usize| wrap(card.crank_angle_deg()[i] - d.api_crank_angle_deg[i]).to_radians();
        let ends = 0.5 * (stat[m - 1] + stat[m - 2]) * error(m - 1) - 0.5 * (stat[0] + stat[1]) * error(0);
        let kinetic = |w: &[f64]| 0.5 * j * (w[w.len() - 1].powi(2) - w[0].powi(2));
        let (smoothed, exact) = (kinetic(&motion.speed_rad_s), kinetic(&d.crank_speed_rad_s));
        for (k, (work, kin)) in [
            (net, smoothed),
            (net - ends, smoothed),
            (net, exact),
            (net - ends, exact),
        ]
        .iter()
        .enumerate()
        {
            over[k] += ((motor - work - kin).abs() / motor.abs() >= 0.005) as usize;
        }
    }
    println!(
        "{count} measured-angle records at 0.5 % or over: {} as analysed; {} with the encoder's noise at the ends out of the \
         net torque's work; {} with the exact end speeds in the kinetic term; {} with both",
        over[0], over[1], over[2], over[3]
    );
}
