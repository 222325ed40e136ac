//! Stroke detection: which samples lie on the up stroke (BDC to TDC), when
//! the caller gives no flags. Needed because the inverse model of eq 10 has
//! one branch per stroke (eqs 5 and 6).
//!
//! The beam angle is a smooth periodic function of the crank angle, so a
//! low-order Fourier series in the measured crank angle fits it well even
//! with sensor noise. The fitted curve's maximum is BDC (the rear arm at its
//! highest) and its minimum TDC; a sample is on the up stroke when its crank
//! angle lies between them in the direction of increasing phi. Working in
//! crank angle rather than in time makes the result independent of where the
//! record starts and of whether it covers slightly more or less than a turn.

use crate::kinematics::Stroke;
use nalgebra::{DMatrix, DVector};
use std::f64::consts::TAU;

/// Harmonics in the fit: the four-bar's theta(phi) is captured to well under
/// 0.01 deg by four, and more would start to fit noise.
const HARMONICS: usize = 4;
/// Grid on which the fitted curve's extremes are located.
const GRID: usize = 3600;

/// Up/down flags per sample from beam angle and measured crank angle (deg),
/// and the crank angles (deg) where the fit puts BDC and TDC. Returns `None`
/// if the fit is degenerate (crank angles not spread around the circle).
pub fn detect(beam_angle_deg: &[f64], crank_angle_deg: &[f64]) -> Option<(Vec<Stroke>, f64, f64)> {
    let n = beam_angle_deg.len();
    let k = 2 * HARMONICS + 1;
    if n < 2 * k || crank_angle_deg.len() != n {
        return None;
    }
    let phi: Vec<f64> = crank_angle_deg.iter().map(|p| p.to_radians()).collect();
    let basis = |p: f64, row: &mut [f64]| {
        row[0] = 1.0;
        for h in 1..=HARMONICS {
            let (s, c) = (h as f64 * p).sin_cos();
            row[2 * h - 1] = c;
            row[2 * h] = s;
        }
    };
    let mut a = DMatrix::<f64>::zeros(n, k);
    let mut row = vec![0.0; k];
    for (i, p) in phi.iter().enumerate() {
        basis(*p, &mut row);
        for (j, v) in row.iter().enumerate() {
            a[(i, j)] = *v;
        }
    }
    let b = DVector::from_column_slice(beam_angle_deg);
    let coef = (a.transpose() * &a).cholesky()?.solve(&(a.transpose() * b));
    let mut best_max = (f64::NEG_INFINITY, 0.0);
    let mut best_min = (f64::INFINITY, 0.0);
    for g in 0..GRID {
        let p = TAU * g as f64 / GRID as f64;
        basis(p, &mut row);
        let y: f64 = row.iter().zip(coef.iter()).map(|(r, c)| r * c).sum();
        if y > best_max.0 {
            best_max = (y, p);
        }
        if y < best_min.0 {
            best_min = (y, p);
        }
    }
    let bdc = best_max.1;
    let up_span = (best_min.1 - bdc).rem_euclid(TAU);
    let flags = phi
        .iter()
        .map(|p| {
            if (p - bdc).rem_euclid(TAU) < up_span {
                Stroke::Up
            } else {
                Stroke::Down
            }
        })
        .collect();
    Some((flags, bdc.to_degrees(), best_min.1.to_degrees()))
}
