//! The identification objective of eqs 11 and 13: the mean absolute
//! difference between measured and modelled crank angle over the cycle, in
//! degrees, with each difference wrapped into (-180, 180] so that 359 deg
//! against 1 deg counts as 2 deg.

use crate::kinematics::{wrap_pi, wrap_pi_near, InverseModel, Linkage, Stroke};
use crate::optimize::CostFunction;

/// Eq 11 for one cycle, as a cost over `xi = [R, L, P, H, L_B]`.
///
/// Samples are regrouped by stroke and the beam angle's sine and cosine are
/// precomputed, so one evaluation costs one square root and two `acos` per
/// sample and no branch on the stroke.
#[derive(Debug, Clone)]
pub struct CrankAngleObjective {
    up: Samples,
    down: Samples,
    n: f64,
}

#[derive(Debug, Clone, Default)]
struct Samples {
    cos_theta: Vec<f64>,
    sin_theta: Vec<f64>,
    phi_ref: Vec<f64>,
}

impl Samples {
    fn sum_abs_error(&self, model: &InverseModel, stroke: Stroke) -> f64 {
        let mut sum = 0.0;
        for ((c, s), p) in self.cos_theta.iter().zip(&self.sin_theta).zip(&self.phi_ref) {
            // p in [0, 2 pi], the model's angle in [-pi, 3 pi].
            sum += wrap_pi_near(p - model.crank_angle_unreduced_cs(*c, *s, stroke)).abs();
        }
        sum
    }
}

impl CrankAngleObjective {
    /// Builds the objective from beam angles and measured crank angles (deg)
    /// and the stroke of each sample. The slices must have equal length.
    pub fn new(beam_angle_deg: &[f64], crank_angle_deg: &[f64], stroke: &[Stroke]) -> Self {
        assert!(beam_angle_deg.len() == crank_angle_deg.len() && stroke.len() == beam_angle_deg.len());
        let mut up = Samples::default();
        let mut down = Samples::default();
        for ((t, p), s) in beam_angle_deg.iter().zip(crank_angle_deg).zip(stroke) {
            let group = match s {
                Stroke::Up => &mut up,
                Stroke::Down => &mut down,
            };
            let (sin, cos) = t.to_radians().sin_cos();
            group.cos_theta.push(cos);
            group.sin_theta.push(sin);
            group.phi_ref.push(p.to_radians());
        }
        CrankAngleObjective {
            up,
            down,
            n: beam_angle_deg.len() as f64,
        }
    }

    /// f(xi) of eq 11 in degrees for a linkage.
    pub fn evaluate(&self, linkage: &Linkage) -> f64 {
        let model = InverseModel::new(linkage);
        let sum = self.up.sum_abs_error(&model, Stroke::Up) + self.down.sum_abs_error(&model, Stroke::Down);
        (sum / self.n).to_degrees()
    }

    /// Signed, wrapped residuals `phi_ref - phi` (rad) for a linkage, up
    /// samples first, then down samples (the order is fixed for a given
    /// objective, which is all a least-squares fit needs).
    pub fn residuals(&self, linkage: &Linkage, out: &mut [f64]) {
        let model = InverseModel::new(linkage);
        let mut k = 0;
        for (group, stroke) in [(&self.up, Stroke::Up), (&self.down, Stroke::Down)] {
            for ((c, s), p) in group.cos_theta.iter().zip(&group.sin_theta).zip(&group.phi_ref) {
                out[k] = wrap_pi(p - model.crank_angle_cs(*c, *s, stroke));
                k += 1;
            }
        }
    }

    /// Number of samples n.
    pub fn len(&self) -> usize {
        self.n as usize
    }

    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.n == 0.0
    }
}

impl CostFunction for CrankAngleObjective {
    fn dim(&self) -> usize {
        5
    }

    fn cost(&self, x: &[f64]) -> f64 {
        self.evaluate(&Linkage::from_vector([x[0], x[1], x[2], x[3], x[4]]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::Kinematics;

    fn table1_cycle(n: usize) -> (Vec<f64>, Vec<f64>, Vec<Stroke>) {
        let k = Kinematics::new(Linkage::TABLE1).unwrap();
        let phi: Vec<f64> = (0..n)
            .map(|i| std::f64::consts::TAU * i as f64 / n as f64)
            .collect();
        (
            phi.iter().map(|p| k.beam_angle(*p).to_degrees()).collect(),
            phi.iter().map(|p| p.to_degrees()).collect(),
            phi.iter().map(|p| k.stroke_at(*p)).collect(),
        )
    }

    #[test]
    fn the_true_linkage_has_zero_objective_and_a_wrong_one_does_not() {
        let (t, p, s) = table1_cycle(511);
        let f = CrankAngleObjective::new(&t, &p, &s);
        assert!(f.evaluate(&Linkage::TABLE1) < 1e-9);
        let mut off = Linkage::TABLE1;
        off.link_length *= 1.05;
        assert!(f.evaluate(&off) > 0.1);
    }

    #[test]
    fn scaling_every_length_leaves_the_objective_unchanged() {
        let (t, p, s) = table1_cycle(128);
        let f = CrankAngleObjective::new(&t, &p, &s);
        let mut off = Linkage::TABLE1;
        off.height *= 0.97;
        let a = f.evaluate(&off);
        let b = f.evaluate(&off.scaled(2.5));
        assert!((a - b).abs() < 1e-9, "{a} vs {b}");
    }

    #[test]
    fn errors_are_wrapped_so_359_against_1_degree_counts_2_degrees() {
        // A single up sample at BDC: the model gives phi = 0; measured 358 deg.
        let k = Kinematics::new(Linkage::TABLE1).unwrap();
        let theta = k.theta_bdc().to_degrees();
        let f = CrankAngleObjective::new(&[theta], &[358.0], &[Stroke::Up]);
        assert!((f.evaluate(&Linkage::TABLE1) - 2.0).abs() < 1e-3);
    }

    #[test]
    fn degenerate_vectors_have_finite_cost() {
        let (t, p, s) = table1_cycle(64);
        let f = CrankAngleObjective::new(&t, &p, &s);
        assert!(f.cost(&[0.0; 5]).is_finite());
        assert!(f.cost(&[10.0; 5]).is_finite());
    }
}
