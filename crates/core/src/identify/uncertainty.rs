//! Standard errors and 95 % intervals of the identified lengths and of the
//! crank zero, from the Fisher information at the solution (the covariance
//! of the beam-angle fit, [`super::beam_fit::BeamFit::covariance`]), scaled
//! by the noise estimated from the residuals, plus the uncertainty of the
//! measured crank radius carried through the scale of eq 15.
//!
//! Every angle of the model is unchanged when all five lengths are scaled
//! together, so a fit at R = R_m gives lengths proportional to R_m:
//! `d x_j / d R_m = x_j / R_m`. A standard uncertainty `sigma_R` of R_m
//! therefore adds `(x_j sigma_R / R_m)^2` to the variance of every length
//! it scales (and nothing to the front arm, which the displacement fixes in
//! metres, or to the crank zero).

use crate::model::kinematics::theta_at_q;
use crate::model::lever::bottom_crank_angle;
use crate::model::{Kinematics, LeverClass, Linkage};

use super::beam_fit::BeamFit;

/// The two-sided 95 % quantile of the standard normal distribution.
pub const Z_95: f64 = 1.959_963_984_540_054;

/// Standard errors of an identification.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Uncertainty {
    /// Of `[R, L, P, H, L_B]` (m); R's is the declared uncertainty of R_m.
    pub lengths: [f64; 5],
    /// Of the horizontal offset `I = sqrt(P^2 - H^2)` (m), API 11E's I,
    /// from the covariance of P and H (they are strongly correlated, so
    /// their standard errors alone would misstate it); `None` for a result
    /// that was kept without it.
    pub horizontal_offset: Option<f64>,
    /// Of the front arm L_A (m), if estimated.
    pub front_arm: Option<f64>,
    /// Of the crank-angle reading at BDC (deg); 0 when it was declared.
    pub bdc_reading_deg: f64,
    /// The covariance of `[L, P, H, L_B]` (m^2) that the standard errors
    /// above come from ([`length_covariance`]): what a quantity computed
    /// from several lengths needs (the torque factor, the net torque's
    /// peak), as their strong correlation makes the standard errors alone
    /// misstate it. `None` for a result kept by a build before it was.
    pub length_covariance: Option<[[f64; 4]; 4]>,
}

impl Uncertainty {
    /// Whether every standard error is a number: a singular information
    /// matrix (data that do not determine the dimensions) gives NaN or
    /// infinite ones, which a result must not report as if they were.
    pub fn is_finite(&self) -> bool {
        self.lengths.iter().all(|v| v.is_finite())
            && self.horizontal_offset.is_none_or(f64::is_finite)
            && self.front_arm.is_none_or(f64::is_finite)
            && self.bdc_reading_deg.is_finite()
    }
}

/// A 95 % interval `[value - 1.96 se, value + 1.96 se]`.
pub fn interval_95(value: f64, std_error: f64) -> (f64, f64) {
    (value - Z_95 * std_error, value + Z_95 * std_error)
}

/// Covariance of `[L, P, H, L_B]` (m^2) with the R_m uncertainty added.
pub fn length_covariance(fit: &BeamFit, crank_radius_std: f64) -> [[f64; 4]; 4] {
    let l = fit.linkage;
    let r = l.crank_radius;
    let x = [l.link_length, l.base_length, l.height, l.rear_arm];
    std::array::from_fn(|i| {
        std::array::from_fn(|j| {
            fit.covariance[i][j] + x[i] * x[j] * crank_radius_std * crank_radius_std / (r * r)
        })
    })
}

/// The variance (m^2) of the horizontal offset `I = sqrt(P^2 - H^2)` of
/// `linkage`, given `cov`, the covariance of `[L, P, H, L_B]`
/// ([`length_covariance`]), to first order: with `dI/dP = P / I` and
/// `dI/dH = -H / I`,
/// `var I = (P^2 var P - 2 P H cov(P, H) + H^2 var H) / I^2`.
pub fn horizontal_offset_variance(linkage: &Linkage, cov: &[[f64; 4]; 4]) -> f64 {
    let (p, h) = (linkage.base_length, linkage.height);
    let i2 = p * p - h * h;
    (p * p * cov[1][1] - 2.0 * p * h * cov[1][2] + h * h * cov[2][2]) / i2
}

/// The gradient of `f` in `[L, P, H, L_B]` at `linkage`, by central
/// differences.
fn length_gradient(linkage: &Linkage, f: impl Fn(&Linkage) -> f64) -> [f64; 4] {
    let base = linkage.to_vector();
    std::array::from_fn(|j| {
        let h = 1e-6 * base[j + 1].abs().max(1e-3);
        let mut plus = base;
        let mut minus = base;
        plus[j + 1] += h;
        minus[j + 1] -= h;
        (f(&Linkage::from_vector(plus)) - f(&Linkage::from_vector(minus))) / (2.0 * h)
    })
}

/// `g^T C g` over the first `g.len()` parameters of the fit's covariance.
fn quadratic_form(g: &[f64], covariance: &[[f64; 5]; 5]) -> f64 {
    let mut v = 0.0;
    for (i, gi) in g.iter().enumerate() {
        for (j, gj) in g.iter().enumerate() {
            v += gi * gj * covariance[i][j];
        }
    }
    v
}

/// The variance (rad^2) of the beam angle with the horsehead at the bottom
/// (theta_m of eq 14: the largest for Class I, the smallest for Class III),
/// from the fit's covariance, by central differences of the dead-centre
/// formula.
pub fn theta_bottom_variance(fit: &BeamFit, class: LeverClass) -> f64 {
    let g = length_gradient(&fit.linkage, |l| {
        let q = match class {
            LeverClass::I => l.link_length + l.crank_radius,
            LeverClass::III => l.link_length - l.crank_radius,
        };
        theta_at_q(l, q)
    });
    quadratic_form(&g, &fit.covariance).max(0.0)
}

/// The standard error (deg) of the crank-angle reading with the horsehead
/// at the bottom. For Class I that is the fitted offset itself (the
/// paper's phi = 0); for Class III it is the offset plus the paper's TDC
/// angle, which depends on the lengths, so their covariance with the
/// offset enters. 0 when the offset was declared.
pub fn bdc_reading_std_deg(fit: &BeamFit, class: LeverClass) -> f64 {
    if !fit.offset_free {
        return 0.0;
    }
    let s = fit.frame.rotation.sign();
    let dphi = length_gradient(&fit.linkage, |l| {
        Kinematics::new(*l).map_or(f64::NAN, |k| bottom_crank_angle(&k, class))
    });
    // reading = offset + s phi_bottom(x).
    let g = [s * dphi[0], s * dphi[1], s * dphi[2], s * dphi[3], 1.0];
    let v = quadratic_form(&g, &fit.covariance);
    if v.is_finite() {
        v.max(0.0).sqrt().to_degrees()
    } else {
        f64::INFINITY
    }
}

/// The standard errors of a fit's lengths and crank zero, with `crank_radius_std`
/// (m) the declared uncertainty of R_m and `front_arm_std` that of L_A,
/// for a unit of `class`.
pub fn uncertainty(
    fit: &BeamFit,
    crank_radius_std: f64,
    front_arm_std: Option<f64>,
    class: LeverClass,
) -> Uncertainty {
    let cov = length_covariance(fit, crank_radius_std);
    let se = |v: f64| {
        if v.is_finite() {
            v.max(0.0).sqrt()
        } else {
            f64::INFINITY
        }
    };
    Uncertainty {
        lengths: [
            crank_radius_std,
            se(cov[0][0]),
            se(cov[1][1]),
            se(cov[2][2]),
            se(cov[3][3]),
        ],
        horizontal_offset: Some(se(horizontal_offset_variance(&fit.linkage, &cov))),
        front_arm: front_arm_std,
        bdc_reading_deg: bdc_reading_std_deg(fit, class),
        length_covariance: Some(cov),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    /// A covariance of `[L, P, H, L_B]` with standard errors 8, 6, 8 and
    /// 1 mm and P and H correlated by `rho`.
    fn covariance(rho: f64) -> [[f64; 4]; 4] {
        let sd = [0.008, 0.006, 0.008, 0.001];
        std::array::from_fn(|i| {
            std::array::from_fn(|j| {
                let r = if i == j {
                    1.0
                } else if (i, j) == (1, 2) || (i, j) == (2, 1) {
                    rho
                } else {
                    0.0
                };
                r * sd[i] * sd[j]
            })
        })
    }

    #[test]
    fn the_standard_error_of_i_agrees_with_sampling_p_and_h_with_their_correlation() {
        let l = Linkage::TABLE1;
        for rho in [0.95, 0.0, -0.5] {
            let cov = covariance(rho);
            let se = horizontal_offset_variance(&l, &cov).sqrt();
            // Draw (P, H) with this covariance by its Cholesky factor and
            // measure the spread of sqrt(P^2 - H^2).
            let (sp, sh) = (cov[1][1].sqrt(), cov[2][2].sqrt());
            let mut rng = ChaCha8Rng::seed_from_u64(11);
            let n = 200_000;
            let draws: Vec<f64> = (0..n)
                .map(|_| {
                    let z1: f64 = StandardNormal.sample(&mut rng);
                    let z2: f64 = StandardNormal.sample(&mut rng);
                    let p = l.base_length + sp * z1;
                    let h = l.height + sh * (rho * z1 + (1.0 - rho * rho).sqrt() * z2);
                    (p * p - h * h).sqrt()
                })
                .collect();
            let mean = draws.iter().sum::<f64>() / n as f64;
            let sd = (draws.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
            assert!((se / sd - 1.0).abs() < 0.02, "rho = {rho}: {se} vs {sd} sampled");
        }
        // Ignoring the correlation would be wrong by a factor of several.
        let with = horizontal_offset_variance(&l, &covariance(0.95)).sqrt();
        let without = horizontal_offset_variance(&l, &covariance(0.0)).sqrt();
        assert!(without > 2.5 * with, "{with} vs {without}");
    }
}
