//! Front arm length L_A from beam angle and polished-rod displacement
//! (paper eq 14 and section 2.2): `L_A = S_i / (theta_m - theta_i)` per
//! sample, leaving out the samples near BDC where the quotient is unstable,
//! then rejecting outliers by Chauvenet's criterion (the paper's "Shawnee
//! data selection criteria", ref 18) until nothing more is rejected, then
//! the mean.

/// Samples whose beam angle is within this fraction of the beam swing of
/// theta_m count as BDC points and are left out of eq 14: their
/// denominators are so small that displacement noise dominates.
pub const BDC_EXCLUSION_FRACTION: f64 = 0.05;

/// The front arm estimate and how it was reached.
#[derive(Debug, Clone, PartialEq)]
pub struct FrontArmEstimate {
    /// L_A (m): the mean of the samples kept.
    pub front_arm: f64,
    /// Samples left out as BDC points.
    pub bdc_excluded: usize,
    /// Samples rejected by Chauvenet's criterion.
    pub rejected: usize,
    /// Samples in the mean.
    pub used: usize,
}

/// Eq 14 with Chauvenet's criterion. `theta` is the beam angle per sample
/// (rad), `s` the displacement above BDC (m), `theta_bdc` = theta_m and
/// `theta_tdc` the beam angle at TDC (rad). `None` when fewer than three
/// samples remain after the BDC points are left out.
pub fn estimate(theta: &[f64], s: &[f64], theta_bdc: f64, theta_tdc: f64) -> Option<FrontArmEstimate> {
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
    Some(FrontArmEstimate {
        front_arm: mean(&values),
        bdc_excluded,
        rejected: before - values.len(),
        used: values.len(),
    })
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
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

    #[test]
    fn exact_data_gives_the_front_arm_and_leaves_out_bdc_points() {
        let theta_bdc = 0.39;
        let theta_tdc = -0.45;
        let theta: Vec<f64> = (0..100)
            .map(|i| theta_bdc - (theta_bdc - theta_tdc) * (i as f64 / 99.0))
            .collect();
        let s: Vec<f64> = theta.iter().map(|t| 3.64 * (theta_bdc - t)).collect();
        let e = estimate(&theta, &s, theta_bdc, theta_tdc).unwrap();
        assert!((e.front_arm - 3.64).abs() < 1e-12);
        assert!(e.bdc_excluded >= 5, "{e:?}");
        assert_eq!(e.used + e.bdc_excluded + e.rejected, 100);
    }

    #[test]
    fn no_estimate_when_every_sample_is_at_bdc() {
        assert!(estimate(&[0.3; 10], &[0.0; 10], 0.3, -0.4).is_none());
    }
}
