//! Units, field-like records and the Cramer-Rao bound shared by the
//! accuracy tests.

#![allow(dead_code)]

pub mod declarations;
pub mod drive;
pub mod fleet;
pub mod no_sensor;

use bpu_ssp_core::identify::Identification;
use bpu_ssp_core::model::kinematics::theta_at_q;
use bpu_ssp_core::model::{CrankFrame, ForwardModel, Linkage, PumpingUnit, Rotation};
use bpu_ssp_core::synthetic::{Noise, Spikes, Synthetic, SyntheticCycle};
use nalgebra::{DMatrix, Matrix2};
use rand::{Rng, SeedableRng};

const INCH: f64 = 0.0254;

/// A unit from its API 11E letters (inches): A, C, I, K, P, R.
pub fn api_unit(a: f64, c: f64, i: f64, k: f64, p: f64, r: f64) -> PumpingUnit {
    PumpingUnit {
        linkage: Linkage {
            crank_radius: r * INCH,
            link_length: p * INCH,
            base_length: k * INCH,
            height: (k * k - i * i).sqrt() * INCH,
            rear_arm: c * INCH,
        },
        front_arm: a * INCH,
    }
}

/// Five conventional units: the paper's Table 1; a C-320D-256-120 on its
/// longest and on a shorter crank hole (geometry as quoted from a
/// manufacturer's catalogue: A 155, C 111.06, I 111.02, H - G 135.99, P
/// 132.01, R 42.01 or 32 in); and two units of a field database (A 136,
/// C 118, I 125.63, K 188.25, P 142.63, R 50; A 96, C 96, I 95, K 130.17,
/// P 113, R 27).
pub fn units() -> Vec<PumpingUnit> {
    let k320 = (111.02f64.powi(2) + 135.99f64.powi(2)).sqrt();
    vec![
        PumpingUnit::TABLE1,
        api_unit(155.0, 111.06, 111.02, k320, 132.01, 42.01),
        api_unit(136.0, 118.0, 125.63, 188.25, 142.63, 50.0),
        api_unit(96.0, 96.0, 95.0, 130.17, 113.0, 27.0),
        api_unit(155.0, 111.06, 111.02, k320, 132.01, 32.0),
    ]
}

/// A Lufkin Mark II M-912D-365-168 (Unitorque) by its API 11E letters
/// (in): A 334, C 270, I 202.56, P 193.5, H 295.13 and G 112.13 (so H - G
/// 183.00), and crank holes R 63.56, 56.56 and 49.56 in for strokes of
/// 168, 149 and 130 in. Source: the unit file `M-912D-365-168.json` of
/// the public repository mhunkeler/AIB-DIGITAL-TWIN (commit dbb6f1a), which
/// cites Lufkin's pumping-unit catalogue and its Mark II Unitorque
/// brochure. (No air-balanced unit's letters were found published; an
/// air-balanced unit is the same Class III four-bar.)
pub const MARK_II: MarkII = MarkII {
    a: 334.0,
    c: 270.0,
    i: 202.56,
    h_minus_g: 295.13 - 112.13,
    p: 193.5,
    holes: [(63.56, 168.0), (56.56, 149.0), (49.56, 130.0)],
};

/// A Class III unit's API 11E letters (in) and its crank holes.
pub struct MarkII {
    pub a: f64,
    pub c: f64,
    pub i: f64,
    pub h_minus_g: f64,
    pub p: f64,
    /// (R, stroke) of each crank hole (in).
    pub holes: [(f64, f64); 3],
}

impl MarkII {
    /// The unit on crank hole `hole` (0 the longest stroke).
    pub fn unit(&self, hole: usize) -> PumpingUnit {
        let k = self.i.hypot(self.h_minus_g);
        api_unit(self.a, self.c, self.i, k, self.p, self.holes[hole].0)
    }
}

/// A field-like record of `unit`: a random sensor zero, a random rotation,
/// a random start, 1 to 3 turns of 511 samples each, up to 8 % speed
/// variation and, if `noisy`, realistic noise and five beam-angle spikes of
/// 2 to 5 deg. Everything is drawn from `seed`.
pub fn field_record(unit: PumpingUnit, seed: u64, noisy: bool) -> (Synthetic, SyntheticCycle) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut s = Synthetic::of(unit);
    s.frame = random_frame(&mut rng);
    s.start_phase_deg = rng.random_range(0.0..360.0);
    s.turns = rng.random_range(1.0..3.0);
    s.samples = (511.0 * s.turns).round() as usize;
    s.speed_variation = rng.random_range(0.0..0.08);
    if noisy {
        s.noise = Noise::REALISTIC;
        s.spikes = Spikes {
            count: 5,
            size_deg: (2.0, 5.0),
        };
    }
    s.seed = seed;
    let c = s.generate().expect("valid settings");
    (s, c)
}

/// A sensor frame with its zero anywhere and either rotation.
pub fn random_frame(rng: &mut impl Rng) -> CrankFrame {
    let rotation = if rng.random::<bool>() {
        Rotation::Clockwise
    } else {
        Rotation::Counterclockwise
    };
    CrankFrame::new(rng.random_range(0.0..360.0), rotation)
}

/// Relative errors (%) of L, P, H, L_B and, if estimated, L_A.
pub fn errors_percent(found: &Identification, truth: &PumpingUnit) -> Vec<(&'static str, f64)> {
    let t = truth.linkage.to_vector();
    let f = found.linkage.to_vector();
    let mut v: Vec<(&'static str, f64)> = ["L", "P", "H", "L_B"]
        .iter()
        .enumerate()
        .map(|(j, name)| (*name, 100.0 * (f[j + 1] - t[j + 1]).abs() / t[j + 1]))
        .collect();
    if let Some(la) = &found.front_arm {
        v.push((
            "L_A",
            100.0 * (la.front_arm - truth.front_arm).abs() / truth.front_arm,
        ));
    }
    v
}

/// The Cramer-Rao bound (standard deviations, m) of `[L, P, H, L_B, L_A]`
/// for a record made by `s`, with R known: the Fisher information of the
/// beam-angle and displacement channels at the truth, with the crank-angle
/// noise entering both (linearised), the offset a nuisance parameter, and
/// the spiked samples left out.
pub fn cramer_rao(s: &Synthetic, c: &SyntheticCycle) -> [f64; 5] {
    let linkage = s.unit.linkage;
    let la = s.unit.front_arm;
    let model = ForwardModel::new(&linkage);
    let sign = s.frame.rotation.sign();
    // S = hs L_A (theta - theta_b), theta_b the beam angle at the
    // horsehead's bottom; the record holds theta times the tilt's sign.
    let hs = s.class.horsehead_sign();
    let tilt = s.tilt.beam_sign(s.class);
    let q_bottom = |l: &Linkage| l.link_length - hs * l.crank_radius;
    let st = s.noise.beam_angle_deg.to_radians();
    let sp = s.noise.crank_angle_deg.to_radians();
    let ss = s.noise.displacement_m;
    let theta_bdc = |v: [f64; 5]| {
        let l = Linkage::from_vector(v);
        theta_at_q(&l, q_bottom(&l))
    };
    let base = linkage.to_vector();
    let dbdc: [f64; 4] = std::array::from_fn(|j| {
        let h = 1e-6;
        let (mut a, mut b) = (base, base);
        a[j + 1] += h;
        b[j + 1] -= h;
        (theta_bdc(a) - theta_bdc(b)) / (2.0 * h)
    });
    let tb = theta_bdc(base);
    // Parameters: L, P, H, L_B, offset, L_A.
    let mut info = DMatrix::<f64>::zeros(6, 6);
    let clean = |i: usize| {
        let model_theta = model
            .beam_angle(c.true_crank_angle_deg[i].to_radians())
            .to_degrees();
        (tilt * c.beam_angle_deg[i] - model_theta).abs() < 1.0
    };
    for i in 0..c.beam_angle_deg.len() {
        if !clean(i) {
            continue;
        }
        let b = model.beam_angle_with_gradient(c.true_crank_angle_deg[i].to_radians());
        let g = b.rate;
        let mut jt = [0.0; 6];
        let mut js = [0.0; 6];
        for j in 0..4 {
            jt[j] = b.gradient[j + 1];
            js[j] = hs * la * (b.gradient[j + 1] - dbdc[j]);
        }
        jt[4] = -sign * g;
        js[4] = -hs * la * sign * g;
        js[5] = hs * (b.theta - tb);
        // Residuals e_theta - g e_phi and e_S - hs L_A g e_phi share e_phi.
        let cov = Matrix2::new(
            st * st + g * g * sp * sp,
            hs * la * g * g * sp * sp,
            hs * la * g * g * sp * sp,
            ss * ss + la * la * g * g * sp * sp,
        );
        let w = cov.try_inverse().expect("positive definite");
        for p in 0..6 {
            for q in 0..6 {
                let a = [jt[p], js[p]];
                let bq = [jt[q], js[q]];
                let mut v = 0.0;
                for r in 0..2 {
                    for t in 0..2 {
                        v += a[r] * w[(r, t)] * bq[t];
                    }
                }
                info[(p, q)] += v;
            }
        }
    }
    let inv = info.try_inverse().expect("identifiable");
    [
        inv[(0, 0)].sqrt(),
        inv[(1, 1)].sqrt(),
        inv[(2, 2)].sqrt(),
        inv[(3, 3)].sqrt(),
        inv[(5, 5)].sqrt(),
    ]
}

/// [`bpu_ssp_core::torque::load_channels`] of `cycle` under `model`, the
/// rod string simulated once for all the records of one unit, rotation,
/// well and speed (most of a record's cost; the suite's torque records
/// come from a few of them).
pub fn shared_load_channels(
    cycle: &SyntheticCycle,
    model: &bpu_ssp_core::torque::LoadModel,
    seed: u64,
) -> Result<bpu_ssp_core::torque::LoadChannels, bpu_ssp_core::identify::InputError> {
    use bpu_ssp_core::torque::{load_channels_on, net::TorqueUnit, LoadCurve};
    use std::sync::Mutex;
    static CURVES: Mutex<Vec<LoadCurve>> = Mutex::new(Vec::new());
    let rotation = cycle.class.named_rotation(cycle.frame.rotation);
    let unit = TorqueUnit::new(cycle.unit, cycle.class, rotation, model.structural_unbalance_n)?;
    let known = {
        let curves = CURVES.lock().expect("no test panicked holding it");
        curves.iter().find(|c| c.is_of(&unit, model)).cloned()
    };
    let curve = match known {
        Some(c) => c,
        // Made outside the lock, so that other records' threads go on.
        None => {
            let c = LoadCurve::new(&unit, model)?;
            CURVES
                .lock()
                .expect("no test panicked holding it")
                .push(c.clone());
            c
        }
    };
    load_channels_on(cycle, model, &curve, seed)
}
