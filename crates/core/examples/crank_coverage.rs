//! The coverage of the lengths' 95 % intervals for records without a crank
//! sensor, by method, through the service's procedure
//! (`tests/common/no_sensor.rs`): drive-simulated records of the Table 1
//! unit (Class I) and the Mark II (Class III), every rotation and tilt, 2
//! to 3 turns, the crank's speed varying 3 % to 15 % within the turn; beam
//! 0.05 deg, displacement 5 mm, motor speed 0.2 %, power 2 % of its
//! largest, load 200 N. The switch is sent; the zero comes from the field
//! preset either way.
//!
//! Per method it prints the (record, length) pairs whose 95 % interval
//! holds the true length, the worst length error and error in standard
//! errors, the records over 1.5 %, and the identification's own verdicts
//! (the service makes every `time` record `poor`). For `time` it also
//! counts the pairs that intervals carrying the crank speed's variation
//! would hold (`no_sensor::time_widened`: the constant-speed covariance
//! widened by the K = 2 Cramer-Rao bound, then also by the shift to the
//! K = 2 fit) and their half-widths, which is why the service reports the
//! `time` lengths as not determined instead. With `--torque` it runs
//! the torque analysis of the unit identified (J and the efficiency
//! fitted from motor power) and counts the records whose energy identity
//! holds within 0.5 %, and whose counterbalance interval holds the true
//! moment. For the motor's methods it counts the drive ratios whose 95 %
//! interval holds the true one, and their worst error.
//!
//! `cargo run --release -p bpu-ssp-sweeps --example crank_coverage -- 300`
//! (`--torque` for the energy identity; `--quiet` without a line a record;
//! `--from K` to skip the first K records; `--turns T` for records of T
//! turns instead of 2 to 3, such as a controller's one-stroke card, and
//! `--per-turn S` for S samples a turn instead of 511).

#[path = "../tests/common/mod.rs"]
mod common;

use bpu_ssp_core::crank_reading::Method;
use bpu_ssp_core::identify::Verdict;
use common::drive::drive_record;
use common::drive::drive_units;
use common::no_sensor::{
    drive_ratio_error, energy_misfit, run, sweep_records_of, time_widened, torque, RecordShape, METHODS,
};

#[derive(Default)]
struct Tally {
    records: usize,
    pairs: usize,
    held: usize,
    held_without_ratio: usize,
    worst_percent: f64,
    worst_z: f64,
    over: usize,
    over_3_se: usize,
    good: usize,
    questionable: usize,
    /// Records a job would make `good` (`MethodOutcome::job_good`), and of
    /// them those with a length more than 1.5 % off.
    served_good: (usize, usize),
    energy: (usize, usize, f64),
    moment: (usize, usize, f64),
    class_held: [(usize, usize); 2],
    /// Of `time`: pairs held by the widened intervals (the bound's, with
    /// the shift), their relative half-widths, records without them.
    widened_held: [usize; 2],
    widened_width: [Vec<f64>; 2],
    widened_missing: usize,
    /// Of the motor's methods: the drive ratios found, those whose 95 %
    /// interval holds the true one, and the worst relative error.
    ratio: (usize, usize, f64),
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.iter().skip(1).find_map(|a| a.parse().ok()).unwrap_or(300);
    let from: usize = args
        .iter()
        .position(|a| a == "--from")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    let shape = RecordShape::from_args(&args);
    let with_torque = args.iter().any(|a| a == "--torque");
    let quiet = args.iter().any(|a| a == "--quiet");
    let mut tally: Vec<Tally> = METHODS.iter().map(|_| Tally::default()).collect();
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    if !quiet {
        println!(
            "seed   unit var%  method       worst%  worst_z  z_no_N  verdict       held  energy   M err%"
        );
    }
    for r in sweep_records_of(from + n, shape).skip(from) {
        lo = lo.min(r.cycle.speed_variation);
        hi = hi.max(r.cycle.speed_variation);
        for (k, method) in METHODS.iter().enumerate() {
            let t = &mut tally[k];
            t.records += 1;
            let Some(o) = run(&r, *method) else {
                println!("{} {method:?}: no identification", r.seed);
                t.pairs += 4;
                continue;
            };
            let held = o.held();
            let h = held.iter().filter(|h| **h).count();
            t.pairs += 4;
            t.held += h;
            t.held_without_ratio += o.z_without_ratio.iter().filter(|z| **z <= 1.959_964).count();
            t.class_held[r.which].0 += h;
            t.class_held[r.which].1 += 4;
            t.worst_percent = t.worst_percent.max(o.worst_percent());
            t.worst_z = t.worst_z.max(o.worst_z());
            t.over += (o.worst_percent() > 1.5) as usize;
            t.over_3_se += (o.worst_z() > 3.0) as usize;
            t.good += (o.verdict() == Verdict::Good) as usize;
            t.questionable += (o.verdict() == Verdict::Questionable) as usize;
            if o.job_good() {
                t.served_good.0 += 1;
                t.served_good.1 += (o.worst_percent() > 1.5) as usize;
            }
            if let Some((error, held)) = drive_ratio_error(&r, &o) {
                t.ratio.0 += 1;
                t.ratio.1 += held as usize;
                t.ratio.2 = t.ratio.2.max(error);
            }
            if *method == Method::Time {
                match time_widened(&r, &o) {
                    Some(w) => {
                        let truth = drive_units()[r.which].1.linkage.to_vector();
                        let f = o.identification.linkage.to_vector();
                        for j in 0..4 {
                            let e = (f[j + 1] - truth[j + 1]).abs();
                            for (k, half) in
                                [w.crb_half_width_m, w.with_shift_half_width_m].iter().enumerate()
                            {
                                t.widened_held[k] += (e <= half[j]) as usize;
                                t.widened_width[k].push(half[j] / truth[j + 1]);
                            }
                        }
                    }
                    None => t.widened_missing += 1,
                }
            }
            let mut energy = None;
            let mut moment = None;
            if with_torque && *method != Method::Time {
                if let Some(a) = torque(&r.cycle, &o) {
                    energy = energy_misfit(&r.cycle, &a);
                    if let Some(fit) = &a.analysis.counterbalance.fit {
                        let truth = drive_record(r.which, r.seed).load.counterbalance.max_moment_n_m();
                        let m = fit.counterbalance.max_moment_n_m();
                        let inside = fit.interval_moment_n_m.0 <= truth && truth <= fit.interval_moment_n_m.1;
                        moment = Some((m / truth - 1.0, inside));
                    }
                }
                t.energy.1 += 1;
                t.moment.1 += 1;
                if let Some(e) = energy {
                    t.energy.0 += (e < 0.005) as usize;
                    t.energy.2 = t.energy.2.max(e);
                }
                if let Some((e, inside)) = moment {
                    t.moment.0 += inside as usize;
                    t.moment.2 = t.moment.2.max(e.abs());
                }
            }
            if !quiet {
                println!(
                    "{} {} {:5.2}  {:<12} {:7.3} {:8.2} {:7.2}  {:<12} {h}/4  {}  {}",
                    r.seed,
                    if r.which == 0 { "I  " } else { "III" },
                    100.0 * r.cycle.speed_variation,
                    method.as_str(),
                    o.worst_percent(),
                    o.worst_z(),
                    o.z_without_ratio.iter().copied().fold(0.0, f64::max),
                    format!("{:?}", o.verdict()),
                    energy.map_or("-".into(), |e| format!("{e:.2e}")),
                    moment.map_or("-".into(), |(e, inside)| format!(
                        "{:+.3}{}",
                        100.0 * e,
                        if inside { "" } else { " out" }
                    )),
                );
            }
        }
    }
    println!(
        "speed varying {:.1} to {:.1} % within the turn",
        100.0 * lo,
        100.0 * hi
    );
    for (method, t) in METHODS.iter().zip(&tally) {
        println!(
            "{}: {} records; 95 % intervals hold {} / {} = {:.1} % (Class I {}/{}, Class III {}/{}; {} without N's \
             share); worst error {:.3} %, {:.2} standard errors; {} records over 1.5 %, {} over 3 standard errors; \
             verdicts good {}, questionable {}; a job's good {} ({} of them over 1.5 %)",
            method.as_str(),
            t.records,
            t.held,
            t.pairs,
            100.0 * t.held as f64 / t.pairs as f64,
            t.class_held[0].0,
            t.class_held[0].1,
            t.class_held[1].0,
            t.class_held[1].1,
            t.held_without_ratio,
            t.worst_percent,
            t.worst_z,
            t.over,
            t.over_3_se,
            t.good,
            t.questionable,
            t.served_good.0,
            t.served_good.1
        );
        if t.ratio.0 > 0 {
            println!(
                "  drive ratio: {} found, its 95 % interval holds the true one on {}, worst error {:.3} %",
                t.ratio.0,
                t.ratio.1,
                100.0 * t.ratio.2
            );
        }
        for (k, name) in [
            "the K = 2 bound",
            "the K = 2 bound and the shift to the K = 2 fit",
        ]
        .iter()
        .enumerate()
        {
            let mut w = t.widened_width[k].clone();
            if w.is_empty() {
                continue;
            }
            w.sort_by(f64::total_cmp);
            let q = |p: f64| 100.0 * w[((w.len() - 1) as f64 * p).round() as usize];
            println!(
                "  widened by {name}: intervals hold {} / {} = {:.1} % ({} records without a start); relative \
                 half-widths: 10th percentile {:.1} %, median {:.1} %, 90th percentile {:.1} %, {} of {} over 100 %",
                t.widened_held[k],
                w.len(),
                100.0 * t.widened_held[k] as f64 / w.len() as f64,
                t.widened_missing,
                q(0.1),
                q(0.5),
                q(0.9),
                w.iter().filter(|v| **v > 1.0).count(),
                w.len()
            );
        }
        if t.energy.1 > 0 {
            println!(
                "  torque: energy identity within 0.5 % on {} of {} (worst {:.2e}); M's 95 % interval holds the \
                 true moment on {} (worst M error {:.3} %)",
                t.energy.0,
                t.energy.1,
                t.energy.2,
                t.moment.0,
                100.0 * t.moment.2
            );
        }
    }
}
