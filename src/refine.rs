//! Local refinement of a swarm result: a Levenberg-Marquardt least-squares
//! fit of the crank-angle residuals of eq 11 over `[L, P, H, L_B]` with R
//! held fixed.
//!
//! This stage is not in the paper. The paper's CEPSO stops at `f <= Delta`
//! with Delta = 1 deg and reports errors of up to 4.54 %; measured here, a
//! Table 2 run ends at f = 0.2-0.7 deg with L, P and H off by 2-10 %, because
//! besides the exact scale invariance the objective has a long, nearly flat
//! valley in which the swarm stalls. A gradient method finishes that valley
//! in a few iterations. R is fixed because of the scale invariance (the
//! problem is singular in all five lengths); eq 15 sets the scale afterwards.
//!
//! The refined point replaces the swarm's only if it lowers eq 11, so the
//! result is never worse than the paper's method by the paper's own measure.

use crate::kinematics::Linkage;
use crate::objective::CrankAngleObjective;
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{Dyn, OMatrix, OVector, Owned, U4};

struct Fit<'a> {
    objective: &'a CrankAngleObjective,
    crank_radius: f64,
    params: OVector<f64, U4>,
}

impl Fit<'_> {
    fn linkage(&self, p: &OVector<f64, U4>) -> Linkage {
        Linkage::from_vector([self.crank_radius, p[0], p[1], p[2], p[3]])
    }

    fn residuals_at(&self, p: &OVector<f64, U4>) -> OVector<f64, Dyn> {
        let mut r = OVector::<f64, Dyn>::zeros(self.objective.len());
        self.objective.residuals(&self.linkage(p), r.as_mut_slice());
        r
    }
}

impl LeastSquaresProblem<f64, Dyn, U4> for Fit<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, U4>;
    type ParameterStorage = Owned<f64, U4>;

    fn set_params(&mut self, x: &OVector<f64, U4>) {
        self.params = *x;
    }

    fn params(&self) -> OVector<f64, U4> {
        self.params
    }

    fn residuals(&self) -> Option<OVector<f64, Dyn>> {
        Some(self.residuals_at(&self.params))
    }

    fn jacobian(&self) -> Option<OMatrix<f64, Dyn, U4>> {
        // Central differences: the analytic derivative of eq 10 through two
        // clamped acos is long and buys nothing at four parameters.
        let n = self.objective.len();
        let mut jac = OMatrix::<f64, Dyn, U4>::zeros(n);
        for j in 0..4 {
            let h = 1e-7 * self.params[j].abs().max(1e-3);
            let mut plus = self.params;
            let mut minus = self.params;
            plus[j] += h;
            minus[j] -= h;
            let rp = self.residuals_at(&plus);
            let rm = self.residuals_at(&minus);
            for i in 0..n {
                jac[(i, j)] = (rp[i] - rm[i]) / (2.0 * h);
            }
        }
        Some(jac)
    }
}

/// Refines `start` (R kept) and returns the refined linkage and its eq 11
/// value (deg) if that is lower than `start_cost`; otherwise `None`.
pub fn refine(objective: &CrankAngleObjective, start: &Linkage, start_cost: f64) -> Option<(Linkage, f64)> {
    let v = start.to_vector();
    let fit = Fit {
        objective,
        crank_radius: v[0],
        params: OVector::<f64, U4>::new(v[1], v[2], v[3], v[4]),
    };
    let (fit, _report) = LevenbergMarquardt::new().with_patience(50).minimize(fit);
    let refined = fit.linkage(&fit.params);
    if !refined.to_vector().iter().all(|x| x.is_finite()) {
        return None;
    }
    let cost = objective.evaluate(&refined);
    (cost < start_cost).then_some((refined, cost))
}
