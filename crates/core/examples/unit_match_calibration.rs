//! How the unit match's distance is distributed for the true unit: field
//! records of the paper's Table 1 unit (as [`field_record`]-like draws)
//! matched against a library holding that unit exactly; prints the mean
//! chi-square per degree of freedom and the share within 3 standard
//! errors. `cargo run --release -p bpu-ssp-sweeps --example unit_match_calibration`

use bpu_ssp_core::identify::{identify_quietly, IdentifyConfig};
use bpu_ssp_core::model::{CrankFrame, PumpingUnit, Rotation};
use bpu_ssp_core::synthetic::{Noise, Synthetic};
use bpu_ssp_core::unit_library::UnitLibrary;
use rand::{Rng, SeedableRng};

fn main() {
    let l = PumpingUnit::TABLE1.linkage;
    let inch = |m: f64| m / 0.0254;
    let csv = format!(
        "designation,class,A,C,I,K,P,R1\nTABLE-1,I,{},{},{},{},{},{}\n",
        inch(3.64),
        inch(l.rear_arm),
        inch(l.horizontal_offset()),
        inch(l.base_length),
        inch(l.link_length),
        inch(l.crank_radius)
    );
    let library = UnitLibrary::from_csv(&csv).unwrap();
    let n = 60;
    let (mut sum, mut within, mut dof) = (0.0, 0, 0);
    for seed in 0..n {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut s = Synthetic::of(PumpingUnit::TABLE1);
        let rotation = if rng.random::<bool>() {
            Rotation::Clockwise
        } else {
            Rotation::Counterclockwise
        };
        s.frame = CrankFrame::new(rng.random_range(0.0..360.0), rotation);
        s.start_phase_deg = rng.random_range(0.0..360.0);
        s.turns = rng.random_range(1.0..3.0);
        s.samples = (511.0 * s.turns).round() as usize;
        s.speed_variation = rng.random_range(0.0..0.08);
        s.noise = Noise::REALISTIC;
        s.seed = seed;
        let c = s.generate().unwrap();
        let id = identify_quietly(
            &c.measurements(false).unwrap(),
            &IdentifyConfig::default().with_seed(seed),
        )
        .unwrap();
        let m = library.match_identification(&id, None).unwrap();
        let best = &m.candidates[0];
        sum += best.chi_square;
        dof = best.degrees_of_freedom;
        within += usize::from(best.distance_se <= 3.0);
        println!(
            "seed {seed}: chi2 {:.2} ({} dof), {:.2} se",
            best.chi_square, dof, best.distance_se
        );
    }
    println!(
        "mean chi2 / dof = {:.2} over {n} records; within 3 se: {within}/{n}",
        sum / n as f64 / dof as f64
    );
}
