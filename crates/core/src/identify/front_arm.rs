//! Front arm length L_A from beam angle and polished-rod displacement.
//!
//! Two estimators, both of eq 14 read as `S_i = L_A (theta_m - theta_i)`
//! with theta_m the identified unit's beam angle at BDC:
//! - [`FrontArmMethod::Chauvenet`], the paper's (section 2.2): the quotient
//!   per sample, leaving out the samples near BDC where it is unstable, then
//!   rejecting outliers by Chauvenet's criterion (the paper's "Shawnee data
//!   selection criteria", ref 18) until nothing more is rejected, then the
//!   mean;
//! - [`FrontArmMethod::LeastSquares`]: the slope through the origin of S
//!   against `theta_m - theta` over every sample, robust to spikes (samples
//!   more than four standard deviations off are left out). A quotient near
//!   BDC divides noise by almost nothing, while the slope weighs each sample
//!   by its lever `theta_m - theta_i`, which is what makes it efficient;
//!   measured over seeded noisy cycles it has the smaller error
//!   (`tests/suite/accuracy.rs`), so the field pipeline uses it.

/// Samples whose beam angle is within this fraction of the beam swing of
/// theta_m count as BDC points and are left out of eq 14's quotients:
/// their denominators are so small that displacement noise dominates.
pub const BDC_EXCLUSION_FRACTION: f64 = 0.05;
/// Residuals beyond this many standard deviations are outliers of the
/// least-squares estimate.
const OUTLIER_Z: f64 = 4.0;

/// How L_A is estimated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrontArmMethod {
    /// Eq 14 per sample, Chauvenet's criterion, mean (the paper's).
    Chauvenet,
    /// Robust least-squares slope over all samples.
    LeastSquares,
}

impl FrontArmMethod {
    /// The name used in the API.
    pub fn as_str(self) -> &'static str {
        match self {
            FrontArmMethod::Chauvenet => "chauvenet",
            FrontArmMethod::LeastSquares => "least_squares",
        }
    }

    /// Parses [`FrontArmMethod::as_str`].
    pub fn parse(s: &str) -> Option<Self> {
        [FrontArmMethod::Chauvenet, FrontArmMethod::LeastSquares]
            .into_iter()
            .find(|v| v.as_str() == s)
    }
}

/// The front arm estimate and how it was reached.
#[derive(Debug, Clone, PartialEq)]
pub struct FrontArmEstimate {
    /// L_A (m).
    pub front_arm: f64,
    /// Its standard error (m), from the scatter of the samples used (and,
    /// for the least-squares slope, the uncertainty of theta_m).
    pub std_error: f64,
    /// The estimator.
    pub method: FrontArmMethod,
    /// Samples left out as BDC points (eq 14) or left out beforehand.
    pub bdc_excluded: usize,
    /// Samples rejected as outliers.
    pub rejected: usize,
    /// Samples used.
    pub used: usize,
    /// Standard deviation of the displacement residuals (m).
    pub residual_std_m: f64,
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// Eq 14 with Chauvenet's criterion. `theta` is the beam angle per sample
/// (rad), `s` the displacement above BDC (m), `theta_bdc` = theta_m and
/// `theta_tdc` the beam angle at TDC (rad). `None` when fewer than three
/// samples remain after the BDC points are left out.
pub fn chauvenet_estimate(
    theta: &[f64],
    s: &[f64],
    theta_bdc: f64,
    theta_tdc: f64,
) -> Option<FrontArmEstimate> {
    let min_drop = BDC_EXCLUSION_FRACTION * (theta_bdc - theta_tdc).abs();
    let mut values = Vec::with_capacity(theta.len());
    for (t, s) in theta.iter().zip(s) {
        let drop = theta_bdc - t;
        if drop > min_drop {
            values.push(s / drop);
        }
    }
    let bdc_excluded = theta.len() - values.len();
    let before = values.len();
    chauvenet(&mut values);
    if values.len() < 3 {
        return None;
    }
    let m = mean(&values);
    let sd = (values.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (values.len() - 1) as f64).sqrt();
    Some(FrontArmEstimate {
        front_arm: m,
        std_error: sd / (values.len() as f64).sqrt(),
        method: FrontArmMethod::Chauvenet,
        bdc_excluded,
        rejected: before - values.len(),
        used: values.len(),
        residual_std_m: sd,
    })
}

/// The robust least-squares slope of `s` against `theta_bdc - theta` over
/// the samples where `keep` holds (the beam fit's inliers), with
/// `theta_bdc_var` the variance of theta_m (rad^2) for the standard error.
/// `None` with fewer than three samples or no lever.
pub fn least_squares_estimate(
    theta: &[f64],
    s: &[f64],
    keep: &[bool],
    theta_bdc: f64,
    theta_bdc_var: f64,
) -> Option<FrontArmEstimate> {
    let n = theta.len();
    let mut used: Vec<bool> = keep.to_vec();
    let excluded = used.iter().filter(|k| !**k).count();
    let mut slope = 0.0;
    let mut sd = 0.0;
    for _ in 0..10 {
        let (mut sxy, mut sxx, mut count) = (0.0, 0.0, 0usize);
        for i in 0..n {
            if used[i] {
                let x = theta_bdc - theta[i];
                sxy += x * s[i];
                sxx += x * x;
                count += 1;
            }
        }
        if count < 3 || sxx <= 0.0 {
            return None;
        }
        slope = sxy / sxx;
        let ss: f64 = (0..n)
            .filter(|i| used[*i])
            .map(|i| {
                let r = s[i] - slope * (theta_bdc - theta[i]);
                r * r
            })
            .sum();
        sd = (ss / (count - 1) as f64).sqrt();
        let next: Vec<bool> = (0..n)
            .map(|i| keep[i] && (s[i] - slope * (theta_bdc - theta[i])).abs() <= OUTLIER_Z * sd.max(1e-12))
            .collect();
        if next == used {
            break;
        }
        used = next;
    }
    let (mut sxx, mut sx, mut sy, mut count) = (0.0, 0.0, 0.0, 0usize);
    for i in 0..n {
        if used[i] {
            let x = theta_bdc - theta[i];
            sxx += x * x;
            sx += x;
            sy += s[i];
            count += 1;
        }
    }
    // d slope / d theta_m = (sum S - 2 slope sum x) / sum x^2.
    let d_bdc = (sy - 2.0 * slope * sx) / sxx;
    let var = sd * sd / sxx + d_bdc * d_bdc * theta_bdc_var;
    Some(FrontArmEstimate {
        front_arm: slope,
        std_error: var.sqrt(),
        method: FrontArmMethod::LeastSquares,
        bdc_excluded: excluded,
        rejected: n - excluded - count,
        used: count,
        residual_std_m: sd,
    })
}

/// Chauvenet's criterion, repeated until nothing more is rejected: a value
/// goes when `N * P(|Z| >= |z|) < 0.5`, with `P` the two-sided normal tail,
/// `z` its distance from the mean in sample standard deviations and `N` the
/// count at that pass. Stops early rather than go below three values.
pub fn chauvenet(values: &mut Vec<f64>) {
    while values.len() >= 3 {
        let n = values.len() as f64;
        let m = mean(values);
        let sd = (values.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1.0)).sqrt();
        if sd <= 0.0 || !sd.is_finite() {
            return;
        }
        let keep = |v: &f64| n * libm::erfc((v - m).abs() / (sd * std::f64::consts::SQRT_2)) >= 0.5;
        let kept: Vec<f64> = values.iter().copied().filter(keep).collect();
        if kept.len() == values.len() || kept.len() < 3 {
            return;
        }
        *values = kept;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chauvenet_rejects_a_gross_outlier_and_keeps_ordinary_scatter() {
        let mut v: Vec<f64> = (0..50).map(|i| 3.64 + 0.001 * ((i % 7) as f64 - 3.0)).collect();
        v.push(9.0);
        chauvenet(&mut v);
        assert_eq!(v.len(), 50);
        assert!(v.iter().all(|x| (*x - 3.64).abs() < 0.01));
    }

    #[test]
    fn chauvenet_keeps_everything_when_nothing_stands_out() {
        let mut v = vec![1.0, 2.0, 3.0, 4.0];
        chauvenet(&mut v);
        assert_eq!(v.len(), 4);
    }

    fn sweep() -> (Vec<f64>, Vec<f64>, f64, f64) {
        let theta_bdc = 0.39;
        let theta_tdc = -0.45;
        let theta: Vec<f64> = (0..100)
            .map(|i| theta_bdc - (theta_bdc - theta_tdc) * (i as f64 / 99.0))
            .collect();
        let s: Vec<f64> = theta.iter().map(|t| 3.64 * (theta_bdc - t)).collect();
        (theta, s, theta_bdc, theta_tdc)
    }

    #[test]
    fn exact_data_gives_the_front_arm_and_leaves_out_bdc_points() {
        let (theta, s, theta_bdc, theta_tdc) = sweep();
        let e = chauvenet_estimate(&theta, &s, theta_bdc, theta_tdc).unwrap();
        assert!((e.front_arm - 3.64).abs() < 1e-12);
        assert!(e.bdc_excluded >= 5, "{e:?}");
        assert_eq!(e.used + e.bdc_excluded + e.rejected, 100);
    }

    #[test]
    fn the_least_squares_slope_is_exact_on_exact_data_and_ignores_a_spike() {
        let (theta, mut s, theta_bdc, _) = sweep();
        let keep = vec![true; theta.len()];
        let e = least_squares_estimate(&theta, &s, &keep, theta_bdc, 0.0).unwrap();
        assert!((e.front_arm - 3.64).abs() < 1e-12);
        for (i, v) in s.iter_mut().enumerate() {
            *v += 1e-3 * ((i * 7919) % 13) as f64 / 13.0 - 0.5e-3;
        }
        s[40] += 0.5;
        let e = least_squares_estimate(&theta, &s, &keep, theta_bdc, 0.0).unwrap();
        assert_eq!(e.rejected, 1, "{e:?}");
        assert!((e.front_arm - 3.64).abs() < 1e-3, "{e:?}");
    }

    #[test]
    fn no_estimate_when_every_sample_is_at_bdc() {
        assert!(chauvenet_estimate(&[0.3; 10], &[0.0; 10], 0.3, -0.4).is_none());
        assert!(least_squares_estimate(&[0.3; 10], &[0.0; 10], &[true; 10], 0.3, 0.0).is_none());
    }
}
