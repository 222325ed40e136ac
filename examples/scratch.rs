use bpu_ssp::identify::*;
use bpu_ssp::synthetic::*;
use std::time::Instant;
fn main() {
    for noisy in [false, true] {
        for seed in 0..4u64 {
            let mut s = Synthetic::table1();
            if noisy {
                s.noise = Noise {
                    beam_angle_deg: 0.05,
                    crank_angle_deg: 0.2,
                    displacement_m: 0.005,
                };
                s.seed = seed;
            }
            let c = s.generate().unwrap();
            let m = c.measurements(false).unwrap();
            let cfg = IdentifyConfig::default().with_seed(seed);
            let t = Instant::now();
            let r = identify_quietly(&m, &cfg).unwrap();
            let l = r.linkage;
            let t1 = bpu_ssp::kinematics::Linkage::TABLE1;
            let e = |a: f64, b: f64| 100.0 * (a - b) / b;
            println!("noisy={noisy} seed={seed} f={:.4} restarts={} L {:.2}% P {:.2}% H {:.2}% LB {:.2}% LA {:.2}% {:?} {:.2}s",
                r.objective_deg, r.restarts, e(l.link_length, t1.link_length), e(l.base_length, t1.base_length), e(l.height, t1.height), e(l.rear_arm, t1.rear_arm),
                e(r.front_arm.as_ref().unwrap().front_arm, 3.64), r.raw, t.elapsed().as_secs_f64());
        }
    }
}
