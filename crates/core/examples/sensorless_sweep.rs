//! The sensorless methods (`bpu_ssp_core::sensorless`) on seeded records of
//! units turned by an induction motor (`tests/common/drive.rs`: the Table 1
//! unit as Class I and a Mark II as Class III, alternating; 2 to 3 turns
//! of 511 samples a turn; beam 0.05 deg, displacement 5 mm, load 200 N,
//! switch jitter 2 ms): per method, how often the 95 % intervals hold the
//! true length over (record, length) pairs, and the worst and median
//! errors, by class; for the load method also the counterbalance moment it
//! implies against the simulated one (error, standard error, whether its
//! 95 % interval holds it) and the offset it implies when estimated.
//!
//! Run with `cargo run --release -p bpu-ssp-sweeps --example sensorless_sweep -- 300`
//! (`--from K` starts at record K; `--job` runs one job of 511 samples, for callgrind, with `--class-iii` on the Mark II, which elsewhere runs the Mark II's records alone, `--class-i` the Table 1 unit's; `--crb` prints each record's Cramer-Rao bounds per information set at
//! the load method's estimate instead, and `--crb-declared` adds the load
//! and switch's bound with parts of the drive declared ([`declared_bounds`]); `--offset` declares the
//! counterbalance's offset, 0 for the Class I unit and 180 deg for the Mark
//! II, as simulated; `--no-time` and `--no-load` leave a method out;
//! `--no-walk` leaves out the load method's walk along the valley;
//! `--diagnose SEED` prints one record's load fit and the profile cost
//! from it to the true lengths, then a free fit from the truth's profile;
//! `--quasi-static` simulates J = 500 kg m^2 and a drive efficiency of 1,
//! and fits without the lag and with one slope; `--noiseless` leaves the
//! record's noise out (beam angle 1e-4 deg, switch 10 us), so what is left
//! of an error is the model's; with `--diagnose`, the fit's model is also
//! run at the simulated truth's drive coefficients, lengths held, and its
//! speed and path compared with the simulated ones).

#[path = "../tests/common/mod.rs"]
mod common;

use bpu_ssp_core::identify::uncertainty::Z_95;
use bpu_ssp_core::sensorless::crb::{InformationSet, SensorNoise};
use bpu_ssp_core::sensorless::load::{from_load, LoadSettings};
use bpu_ssp_core::sensorless::time::{from_time, TimeSettings};
use bpu_ssp_core::sensorless::{JointEstimate, Record};
use common::drive::{drive_record, load_switch_record};

/// An implied quantity's estimates against the simulated truth: how many,
/// how many of their 95 % intervals hold it, their errors (%).
#[derive(Default)]
struct Implied {
    n: usize,
    held: usize,
    errors: Vec<f64>,
}

impl Implied {
    /// The estimate's error (%) against `truth`, and whether its 95 %
    /// interval holds it.
    fn add(&mut self, m: &bpu_ssp_core::sensorless::load::Estimate, truth: f64) -> (f64, bool) {
        let err = m.value - truth;
        let held = err.abs() <= Z_95 * m.std_error;
        self.n += 1;
        self.held += held as usize;
        self.errors.push(100.0 * err.abs() / truth);
        (100.0 * err / truth, held)
    }

    fn report(&mut self, name: &str, what: &str) {
        if self.n > 0 {
            self.errors.sort_by(f64::total_cmp);
            println!(
                "{name}: the implied {what}'s 95 % intervals hold {}/{} = {:.1} %, median error {:.2} %, worst {:.2} %",
                self.held,
                self.n,
                100.0 * self.held as f64 / self.n as f64,
                self.errors[self.n / 2],
                self.errors[self.n - 1]
            );
        }
    }
}

#[derive(Default)]
struct Tally {
    pairs: usize,
    held: usize,
    worst: Vec<f64>,
    failed: usize,
    /// The counterbalance's moment the load method implies.
    moment: Implied,
    /// The rotating inertia it implies.
    inertia: Implied,
}

impl Tally {
    /// The record's worst error (%) and how many of its four 95 %
    /// intervals hold the truth.
    fn add(&mut self, e: &JointEstimate, truth: &[f64; 5]) -> (f64, usize) {
        let f = e.linkage.to_vector();
        let mut worst = 0.0f64;
        let mut held = 0;
        for j in 0..4 {
            let err = f[j + 1] - truth[j + 1];
            self.pairs += 1;
            if err.abs() <= Z_95 * e.length_std_errors[j] {
                held += 1;
            }
            worst = worst.max(100.0 * err.abs() / truth[j + 1]);
        }
        self.held += held;
        self.worst.push(worst);
        (worst, held)
    }

    fn report(&mut self, name: &str) {
        self.moment.report(name, "counterbalance moment");
        self.inertia.report(name, "rotary inertia");
        self.worst.sort_by(f64::total_cmp);
        let n = self.worst.len();
        if n == 0 {
            println!("{name}: no results ({} failed)", self.failed);
            return;
        }
        let over = self.worst.iter().filter(|w| **w > 1.5).count();
        println!(
            "{name}: {} records ({} failed), 95 % intervals hold {}/{} = {:.1} %, worst {:.2} %, median {:.3} %, over 1.5 %: {over}",
            n,
            self.failed,
            self.held,
            self.pairs,
            100.0 * self.held as f64 / self.pairs.max(1) as f64,
            self.worst[n - 1],
            self.worst[n / 2]
        );
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: u64 = args.iter().skip(1).find_map(|a| a.parse().ok()).unwrap_or(20);
    // `--from K` starts at record K (to split a sweep into runs).
    let from: u64 = args
        .iter()
        .position(|a| a == "--from")
        .and_then(|i| args.get(i + 1)?.parse().ok())
        .unwrap_or(0);
    let crb_declared = args.iter().any(|a| a == "--crb-declared");
    let crb = crb_declared || args.iter().any(|a| a == "--crb");
    let offset_known = args.iter().any(|a| a == "--offset");
    let skip_time = args.iter().any(|a| a == "--no-time");
    let skip_load = args.iter().any(|a| a == "--no-load");
    let quasi_static = args.iter().any(|a| a == "--quasi-static");
    let noiseless = args.iter().any(|a| a == "--noiseless");
    if args.iter().any(|a| a == "--job") {
        // One job of 511 samples (one turn) with the load and the switch,
        // for instruction counts under callgrind.
        // `--class-iii`: the Mark II's record 40,001 instead of the Table 1
        // unit's 40,000.
        let class_iii = args.iter().any(|a| a == "--class-iii");
        let mut r = if class_iii {
            drive_record(1, 40_001)
        } else {
            drive_record(0, 40_000)
        };
        r.synthetic.turns = 1.0;
        r.synthetic.samples = 511;
        let d = r.generate().expect("a record");
        let rec = load_switch_record(&d, r.synthetic.unit.linkage.crank_radius);
        let f = from_load(&rec, &LoadSettings::default()).expect("a fit");
        println!("lengths {:?}, {} starts", f.estimate.linkage, f.starts_tried);
        return;
    }
    let no_walk = args.iter().any(|a| a == "--no-walk");
    if let Some(seed) = args
        .iter()
        .position(|a| a == "--diagnose")
        .and_then(|i| args.get(i + 1)?.parse::<u64>().ok())
    {
        diagnose(seed, no_walk, offset_known, noiseless);
        return;
    }
    let mut load = [Tally::default(), Tally::default()];
    let mut time = [Tally::default(), Tally::default()];
    let mut time_claims = (0usize, 0usize);
    if crb {
        print!("record class var% ");
        for s in InformationSet::ALL {
            print!(" {:>22}", s.as_str());
        }
        println!("   (1.96 sd of the worst length, %; * = all pinned to 1.5 %)");
    }
    // `--class-iii` outside `--job`: the Mark II's records alone.
    // `--class-i`: the Table 1 unit's alone.
    let only_iii = args.iter().any(|a| a == "--class-iii");
    let only_i = args.iter().any(|a| a == "--class-i");
    for seed in from..from + n {
        let which = (seed % 2) as usize;
        if (only_iii && which == 0) || (only_i && which == 1) {
            continue;
        }
        let mut r = drive_record(which, 40_000 + seed);
        if noiseless {
            make_noiseless(&mut r);
        }
        if quasi_static {
            r.drive.inertia_kg_m2 = 500.0;
            r.drive.efficiency = 1.0;
        }
        let d = r.generate().expect("a record");
        let rec = load_switch_record(&d, r.synthetic.unit.linkage.crank_radius);
        let truth = r.synthetic.unit.linkage.to_vector();
        let class = if which == 0 { "I" } else { "III" };
        let settings = LoadSettings {
            // The simulated counterbalances' offsets: 0 for the Class I
            // unit, 180 deg for the Mark II.
            counterbalance_offset_deg: offset_known.then_some(simulated_offset_deg(which)),
            inertia: !quasi_static,
            valley_walks: if no_walk {
                0
            } else {
                LoadSettings::default().valley_walks
            },
            generating_slope: if quasi_static {
                1.0
            } else {
                LoadSettings::default().generating_slope
            },
            ..LoadSettings::default()
        };
        let lf = if skip_load {
            Err(bpu_ssp_core::sensorless::SensorlessError::NoStart)
        } else {
            from_load(&rec, &settings)
        };
        if crb {
            if let Ok(f) = &lf {
                let noise = SensorNoise::default();
                print!("{seed:>6} {class:>5} {:>4.1} ", 100.0 * d.speed_variation);
                for b in f.bounds(&noise).unwrap_or_default() {
                    let worst = b.relative.iter().fold(0.0f64, |m, v| m.max(*v));
                    let all = b.pinned.iter().all(|p| *p);
                    print!(" {:>21.2}{}", 100.0 * Z_95 * worst, if all { "*" } else { " " });
                }
                if crb_declared && !offset_known {
                    print!("  {}", declared_bounds(f, &noise));
                }
                println!();
            }
            continue;
        }
        match &lf {
            Ok(f) => {
                let (w, held) = load[which].add(&f.estimate, &truth);
                print!(
                    "{seed} {class} var {:.1} % load+switch worst {w:.2} % held {held}/4",
                    100.0 * d.speed_variation
                );
                if let Some(m) = &f.drive.counterbalance_moment_n_m {
                    let (e, held) = load[which].moment.add(m, r.load.counterbalance.max_moment_n_m());
                    print!(
                        ", M {e:+.2} % (se {:.2} %) held {held}",
                        100.0 * m.std_error / m.value.abs()
                    );
                }
                if let Some(j) = &f.drive.rotary_inertia_kg_m2 {
                    let (e, held) = load[which].inertia.add(j, r.drive.inertia_kg_m2);
                    print!(
                        ", J {e:+.1} % (se {:.1} % of the true J) held {held}",
                        100.0 * j.std_error / r.drive.inertia_kg_m2
                    );
                }
                if let Some(o) = &f.drive.counterbalance_offset_deg {
                    print!(", offset {:.1} +- {:.1} deg", o.value, o.std_error);
                }
            }
            Err(_) if skip_load => print!("{seed} {class}"),
            Err(e) => {
                load[which].failed += 1;
                print!("{seed} {class} load+switch failed: {e}");
            }
        }
        if skip_time {
            println!();
            continue;
        }
        let no_switch = Record {
            switch_times_s: None,
            polished_rod_load_n: None,
            ..rec
        };
        match from_time(&no_switch, &TimeSettings::default()) {
            Ok(t) => {
                let (w, held) = time[which].add(&t.estimate, &truth);
                let f = t.estimate.linkage.to_vector();
                let mut wrong = 0;
                for j in 0..4 {
                    if t.pinned[j] {
                        time_claims.0 += 1;
                        if (f[j + 1] - truth[j + 1]).abs() > 0.015 * truth[j + 1] {
                            time_claims.1 += 1;
                            wrong += 1;
                        }
                    }
                }
                println!(
                    "; time K {} worst {w:.2} % held {held}/4, not pinned {:?}, pinned and over 1.5 % off: {wrong}",
                    t.harmonics,
                    t.not_pinned()
                );
            }
            Err(e) => {
                time[which].failed += 1;
                println!("; time failed: {e}");
            }
        }
    }
    if !crb {
        load[0].report("load+switch, Class I");
        load[1].report("load+switch, Class III");
        time[0].report("time only, Class I");
        time[1].report("time only, Class III");
        println!(
            "time only: {} lengths claimed pinned, {} of them more than 1.5 % off",
            time_claims.0, time_claims.1
        );
    }
}

/// The load and switch's bound (1.96 sd of the worst length, %) at the
/// load method's estimate when parts of the drive are declared rather
/// than fitted: `M`, the counterbalance's moment and offset (c2 and c3
/// then follow c1 in the ratio the fit found: `c1 A W_ref` is the slip
/// per net torque, `c2, c3` the same slip times M's two components);
/// `slip`, the slip line's slope c1 and the lag's time constant (the
/// motor's nameplate, the drive ratio and J); and both. `bias` is the
/// worst length's shift (%) that a declared moment 1 % off the fitted one
/// brings, to first order: the least-squares answer to the residuals it
/// leaves. Only for the offset free, with the inertia.
fn declared_bounds(f: &bpu_ssp_core::sensorless::load::LoadFit, noise: &SensorNoise) -> String {
    use nalgebra::DMatrix;
    let x = &f.estimate.parameters;
    let mut joint = f.joint.clone();
    joint.sigma_theta = noise.beam_angle_deg.to_radians();
    let Some(lag) = joint.time_constant_index() else {
        return "no lag".into();
    };
    let Some((_, jac)) = joint.jacobian(x) else {
        return "no jacobian".into();
    };
    let (c1, c2, c3) = (6, 7, 8);
    // M declared: one column along c1 with c2, c3 in proportion.
    let mut tied = jac.clone();
    let along = jac.column(c1) + jac.column(c2) * (x[c2] / x[c1]) + jac.column(c3) * (x[c3] / x[c1]);
    tied.set_column(c1, &along);
    let keep_of = |fixed: &[usize]| -> Vec<usize> { (0..x.len()).filter(|i| !fixed.contains(i)).collect() };
    let sub =
        |j: &DMatrix<f64>, keep: &[usize]| DMatrix::from_fn(j.nrows(), keep.len(), |r, c| j[(r, keep[c])]);
    let worst_sd = |j: &DMatrix<f64>| -> Option<(DMatrix<f64>, f64)> {
        let cov = (j.transpose() * j).try_inverse()?;
        let w = (0..4)
            .map(|k| cov[(k, k)].max(0.0).sqrt() / x[k])
            .fold(0.0f64, f64::max);
        Some((cov, w))
    };
    let show = |v: Option<f64>| v.map_or("singular".to_string(), |w| format!("{:.2}", 100.0 * Z_95 * w));
    let none = worst_sd(&jac).map(|(_, w)| w);
    let m_keep = keep_of(&[c2, c3]);
    let m_jac = sub(&tied, &m_keep);
    let m = worst_sd(&m_jac);
    let slip = worst_sd(&sub(&jac, &keep_of(&[c1, lag]))).map(|(_, w)| w);
    let both = worst_sd(&sub(&jac, &keep_of(&[c1, c2, c3, lag]))).map(|(_, w)| w);
    let bias = m.as_ref().map(|(cov, _)| {
        let shift = jac.column(c2) * (0.01 * x[c2]) + jac.column(c3) * (0.01 * x[c3]);
        let b = cov * (m_jac.transpose() * shift);
        (0..4).map(|k| (b[k] / x[k]).abs()).fold(0.0f64, f64::max)
    });
    format!(
        "none {} M {} slip {} both {} bias per 1 % of M {}",
        show(none),
        show(m.map(|(_, w)| w)),
        show(slip),
        show(both),
        bias.map_or("-".into(), |b| format!("{:.2}", 100.0 * b))
    )
}

/// The counterbalance's offset the records of unit `which` are simulated
/// with (deg): 0 for the Class I unit, 180 for the Mark II.
fn simulated_offset_deg(which: usize) -> f64 {
    if which == 0 {
        0.0
    } else {
        180.0
    }
}

/// Leaves (almost all) the noise out of record `r`: what the fit then
/// misses is the model's.
fn make_noiseless(r: &mut bpu_ssp_core::drive::record::DriveRecord) {
    r.synthetic.noise.beam_angle_deg = 1e-4;
    r.synthetic.noise.displacement_m = 1e-5;
    r.load.load_noise_n = 0.0;
    r.switch_jitter_s = 1e-5;
}

/// The joint problem with some parameters held.
struct Held<'a> {
    joint: &'a bpu_ssp_core::sensorless::fit::Joint,
    full: Vec<f64>,
    held: Vec<usize>,
}

impl Held<'_> {
    fn free(&self) -> Vec<usize> {
        (0..self.full.len()).filter(|i| !self.held.contains(i)).collect()
    }
    fn expand(&self, x: &[f64]) -> Vec<f64> {
        let mut v = self.full.clone();
        for (k, i) in self.free().into_iter().enumerate() {
            v[i] = x[k];
        }
        v
    }
}

impl bpu_ssp_core::optimize::lm::LeastSquares for Held<'_> {
    fn dim(&self) -> usize {
        self.free().len()
    }
    fn cost(&self, x: &[f64]) -> Option<f64> {
        bpu_ssp_core::optimize::lm::LeastSquares::cost(self.joint, &self.expand(x))
    }
    fn normal_equations(&self, x: &[f64]) -> Option<bpu_ssp_core::optimize::lm::NormalEquations> {
        let ne = bpu_ssp_core::optimize::lm::LeastSquares::normal_equations(self.joint, &self.expand(x))?;
        let f = self.free();
        let d = f.len();
        Some(bpu_ssp_core::optimize::lm::NormalEquations {
            cost: ne.cost,
            jtj: nalgebra::DMatrix::from_fn(d, d, |a, b| ne.jtj[(f[a], f[b])]),
            jtr: nalgebra::DVector::from_fn(d, |a, _| ne.jtr[f[a]]),
        })
    }
}

fn profile(
    joint: &bpu_ssp_core::sensorless::fit::Joint,
    x: &[f64],
    held: &[usize],
    at: &[f64],
) -> Option<(f64, Vec<f64>)> {
    let mut full = x.to_vec();
    for (i, v) in held.iter().zip(at) {
        full[*i] = *v;
    }
    let h = Held {
        joint,
        full,
        held: held.to_vec(),
    };
    let x0: Vec<f64> = h.free().iter().map(|i| h.full[*i]).collect();
    let lm = bpu_ssp_core::optimize::lm::LevenbergMarquardt::new()
        .with_max_iterations(200)
        .ok()?;
    let r = lm.minimize(&h, &x0)?;
    Some((r.cost, h.expand(&r.x)))
}

/// d per sample at x (torque model, offset free).
fn d_per_sample(joint: &bpu_ssp_core::sensorless::fit::Joint, x: &[f64]) -> Vec<f64> {
    let tr = joint.trajectory(x).unwrap();
    let l = bpu_ssp_core::model::Linkage {
        crank_radius: joint.crank_radius,
        link_length: x[0],
        base_length: x[1],
        height: x[2],
        rear_arm: x[3],
    };
    let fm = bpu_ssp_core::model::ForwardModel::new(&l);
    let load = joint.load.as_ref().unwrap();
    tr.phi
        .iter()
        .zip(load)
        .map(|(p, w)| {
            let b = fm.beam_angle_with_gradient(*p);
            x[6] * b.rate * w + x[7] * p.sin() + x[8] * p.cos()
        })
        .collect()
}

fn diagnose(seed: u64, no_walk: bool, offset_known: bool, noiseless: bool) {
    use bpu_ssp_core::optimize::lm::LeastSquares;
    let which = (seed % 2) as usize;
    let mut r = drive_record(which, 40_000 + seed);
    if noiseless {
        make_noiseless(&mut r);
    }
    let d = r.generate().expect("a record");
    let rec = load_switch_record(&d, r.synthetic.unit.linkage.crank_radius);
    let truth = r.synthetic.unit.linkage.to_vector();
    let settings = LoadSettings {
        counterbalance_offset_deg: offset_known.then_some(simulated_offset_deg(which)),
        valley_walks: if no_walk {
            0
        } else {
            LoadSettings::default().valley_walks
        },
        ..LoadSettings::default()
    };
    let f = from_load(&rec, &settings).expect("a fit");
    let j = &f.joint;
    let x = &f.estimate.parameters;
    let c = j.cost(x).unwrap();
    let m = j.theta.len() + j.marks.len();
    println!(
        "seed {seed} n {} dim {} cost {c:.3} chi2/dof {:.3} starts {}",
        m,
        x.len(),
        2.0 * c / (m - x.len()) as f64,
        f.starts_tried
    );
    for k in 0..4 {
        let se = f.estimate.length_std_errors[k];
        println!(
            "  len {k}: fit {:.4} true {:.4} err {:.3} % = {:.2} se (se {:.3} %)",
            x[k],
            truth[k + 1],
            100.0 * (x[k] - truth[k + 1]) / truth[k + 1],
            (x[k] - truth[k + 1]) / se,
            100.0 * se / truth[k + 1]
        );
    }
    println!("  drive {:?}", &x[5..]);
    {
        // The truth's parameter vector, in the declared model.
        let dr = &r.drive;
        let rpm = std::f64::consts::TAU / 60.0;
        let k = dr.efficiency * dr.ratio * dr.ratio * dr.motor.rated_torque_n_m()
            / (dr.motor.rated_slip() * dr.motor.synchronous_rpm * rpm);
        let w0 = dr.synchronous_crank_speed();
        let tau_d = dr.time_constant_s() / dr.efficiency.powi(2);
        let m = r.load.counterbalance.max_moment_n_m();
        let c1 = r.synthetic.unit.front_arm * f.drive.reference_load_n / (k * w0);
        let phase = d.cycle.true_crank_angle_deg[0].to_radians();
        let mut best = None::<(f64, Vec<f64>)>;
        for s1 in [-1.0, 1.0] {
            for ph in [
                phase,
                phase + std::f64::consts::TAU,
                phase - std::f64::consts::TAU,
            ] {
                let mut xt = x.clone();
                xt[..4].copy_from_slice(&truth[1..5]);
                xt[4] = ph;
                xt[5] = w0;
                xt[6] = s1 * c1;
                xt[7] = m / (k * w0);
                xt[8] = tau_d;
                let c0 = j.cost(&xt);
                if let Some((pc, px)) = profile(
                    j,
                    &xt,
                    &[0, 1, 2, 3, 5, 8],
                    &[truth[1], truth[2], truth[3], truth[4], w0, tau_d],
                ) {
                    println!("  truth s1 {s1} phase {ph:.3}: cost {c0:?}, profile (lengths, w0, tau held) {pc:.3}, free {:?}", &px[4..]);
                    if best.as_ref().is_none_or(|b| pc < b.0) {
                        best = Some((pc, px));
                    }
                }
            }
        }
        if let Some((_, px)) = &best {
            let tr = j.trajectory(px).unwrap();
            let n = tr.speed.len();
            let mut worst_w = 0.0f64;
            let mut worst_p = 0.0f64;
            let p0 = d.cycle.true_crank_angle_deg[0].to_radians();
            let mut unwrapped = p0;
            let mut prev = p0;
            for i in 0..n {
                let pt = d.cycle.true_crank_angle_deg[i].to_radians();
                let mut dp = pt - prev;
                while dp > std::f64::consts::PI {
                    dp -= std::f64::consts::TAU;
                }
                while dp < -std::f64::consts::PI {
                    dp += std::f64::consts::TAU;
                }
                unwrapped += dp;
                prev = pt;
                worst_w = worst_w.max((tr.speed[i] / d.crank_speed_rad_s[i] - 1.0).abs());
                worst_p = worst_p.max((tr.phi[i] - unwrapped - (px[4] - p0)).abs());
                if i % 64 == 0 {
                    println!(
                        "    i {i} w model/true {:.5} dphi {:.5} deg",
                        tr.speed[i] / d.crank_speed_rad_s[i],
                        (tr.phi[i] - unwrapped).to_degrees()
                    );
                }
            }
            println!(
                "  model at profiled truth: worst speed ratio {worst_w:.2e}, worst phase drift {:.4} deg",
                worst_p.to_degrees()
            );
        }
        println!(
            "  truth x: w0 {w0:.5} c1 {c1:.4} c {:.4} tau {tau_d:.4}",
            m / (k * w0)
        );
    }
    // The path from the fit to the truth, the rest re-optimised.
    let mut prev = x.clone();
    let steps: usize = std::env::var("STEPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(32);
    for s in 0..=steps {
        let t = s as f64 / steps as f64;
        let at: Vec<f64> = (0..4).map(|k| x[k] + t * (truth[k + 1] - x[k])).collect();
        match profile(j, &prev, &[0, 1, 2, 3], &at) {
            Some((pc, px)) => {
                let d0 = d_per_sample(j, &prev);
                let d1 = d_per_sample(j, &px);
                let flips = d0
                    .iter()
                    .zip(&d1)
                    .filter(|(a, b)| a.signum() != b.signum())
                    .count();
                let pos = d1.iter().filter(|v| **v > 0.0).count();
                if s % (steps / 8).max(1) == 0 {
                    println!("  t {t:.3}: profile cost {pc:.3} (+{:.3}), 2 dcost {:.2}, d>0 on {pos}, flips from previous {flips}, tau {:.4} (with a switch)", pc - c, 2.0 * (pc - c), px[px.len() - 3]);
                }
                prev = px;
            }
            None => println!("  t {t:.3}: profile failed"),
        }
    }
    // Full re-fit from the truth's profile point: does it return to the fit?
    if let Some(xx) = j.solve(&prev, 400) {
        let cc = j.cost(&xx).unwrap();
        println!(
            "  refit from truth profile: cost {cc:.3} ({:+.3}), drive {:.4?} lengths err % {:?}",
            cc - c,
            &xx[5..],
            (0..4)
                .map(|k| format!("{:.3}", 100.0 * (xx[k] - truth[k + 1]) / truth[k + 1]))
                .collect::<Vec<_>>()
        );
    }
}
