//! Kinematic model of the beam pumping unit's four-bar linkage (paper section 2.1,
//! eqs 1-7 and the model of eq 10).
//!
//! Frame, as under the paper's Fig 1 and in `shared/notes/kinematics.md`: the
//! origin is the beam pivot O, +x points to the horsehead (the well), y points
//! up. The crank centre O1 lies behind and below O at `(-I, -H)` with
//! `I = sqrt(P^2 - H^2)`, so the base rod O-O1 makes `theta1 = asin(H / P)`
//! with the horizontal. The rear-arm end B is at `(-L_B cos theta, L_B sin theta)`.
//! The crank angle phi is measured from the BDC line O1-B1 (crank and link
//! collinear) in the direction that moves the crank pin away from the base rod,
//! so the angle at O1 between O1->O and O1->A is `phi0 + phi` (eq 4).
//!
//! The printed closed forms (8)-(10) contain transcription errors, so the
//! inverse is derived from eqs (1)-(6) through two triangles instead: O-O1-B
//! (giving the angle gamma at O1) and O1-A-B (giving delta). Then
//! `phi0 + phi = gamma + delta` on the up stroke (eq 5 rearranged) and
//! `2 pi + gamma - delta` on the down stroke (eq 6 rearranged).
//!
//! All angles in this module are radians and all lengths metres, unless a name
//! ends in `_deg`.

use std::f64::consts::{PI, TAU};
use std::fmt;

/// Which half of the crank turn a sample belongs to.
///
/// `Up` is the paper's up stroke: the crank going from BDC (phi = 0) to TDC,
/// the horsehead rising and theta decreasing. `Down` is the rest of the turn.
/// The branch is a property of the crank position, which is what the inverse
/// model needs; for a unit turning in the paper's direction it coincides with
/// the stroke seen in time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stroke {
    /// Crank from BDC to TDC (eq 5).
    Up,
    /// Crank from TDC back to BDC (eq 6).
    Down,
}

/// The five lengths that the identification determines, in metres: the
/// parameter vector `xi = [R, L, P, H, L_B]` of eq 11, in that order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Linkage {
    /// Crank radius R (m).
    pub crank_radius: f64,
    /// Link (pitman) length L (m).
    pub link_length: f64,
    /// Base rod length P, beam pivot to crank centre (m).
    pub base_length: f64,
    /// Height H, vertical distance from the beam pivot down to the crank centre (m).
    pub height: f64,
    /// Rear arm length L_B, beam pivot to the link pin (m).
    pub rear_arm: f64,
}

impl Linkage {
    /// The unit of the paper's Table 1 (the front arm, 3.640 m, is in
    /// [`crate::synthetic::TABLE1_FRONT_ARM`]).
    pub const TABLE1: Linkage = Linkage {
        crank_radius: 1.120,
        link_length: 3.400,
        base_length: 4.424,
        height: 3.470,
        rear_arm: 2.745,
    };

    /// Builds a linkage from the parameter vector `[R, L, P, H, L_B]` (eq 11).
    pub fn from_vector(x: [f64; 5]) -> Self {
        Linkage {
            crank_radius: x[0],
            link_length: x[1],
            base_length: x[2],
            height: x[3],
            rear_arm: x[4],
        }
    }

    /// The parameter vector `[R, L, P, H, L_B]` (eq 11).
    pub fn to_vector(&self) -> [f64; 5] {
        [
            self.crank_radius,
            self.link_length,
            self.base_length,
            self.height,
            self.rear_arm,
        ]
    }

    /// Every length multiplied by `k`, as in the scale correction of eq 15.
    pub fn scaled(&self, k: f64) -> Self {
        Linkage::from_vector(self.to_vector().map(|v| v * k))
    }

    /// Checks that the linkage assembles and that the crank turns a full circle.
    ///
    /// With the base rod P as the frame, the crank R must be the shortest link
    /// and satisfy Grashof's condition strictly: `R + P < L + L_B`,
    /// `R + L < P + L_B` and `R + L_B < P + L`. These are exactly the conditions
    /// for the triangle O-A-B to close for every crank angle.
    pub fn check(&self) -> Result<(), GeometryError> {
        let names = ["crank_radius", "link_length", "base_length", "height", "rear_arm"];
        for (name, value) in names.iter().zip(self.to_vector()) {
            if !value.is_finite() {
                return Err(GeometryError::NotFinite { parameter: name });
            }
        }
        for (name, value) in names.iter().zip(self.to_vector()) {
            if *name != "height" && value <= 0.0 {
                return Err(GeometryError::NotPositive {
                    parameter: name,
                    value,
                });
            }
        }
        let Linkage {
            crank_radius: r,
            link_length: l,
            base_length: p,
            height: h,
            rear_arm: lb,
        } = *self;
        if h < 0.0 || h >= p {
            return Err(GeometryError::Height {
                height: h,
                base_length: p,
            });
        }
        let rules = [
            ("R + P < L + L_B", r + p, l + lb),
            ("R + L < P + L_B", r + l, p + lb),
            ("R + L_B < P + L", r + lb, p + l),
        ];
        for (rule, lhs, rhs) in rules {
            if lhs >= rhs {
                return Err(GeometryError::NotCrankRocker { rule, lhs, rhs });
            }
        }
        Ok(())
    }
}

/// Why a set of lengths is not a working pumping unit.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeometryError {
    /// A length is NaN or infinite.
    #[error("{parameter} must be a finite number")]
    NotFinite {
        /// The offending parameter.
        parameter: &'static str,
    },
    /// A length that must be positive is zero or negative.
    #[error("{parameter} must be greater than 0 m, got {value} m")]
    NotPositive {
        /// The offending parameter.
        parameter: &'static str,
        /// Its value (m).
        value: f64,
    },
    /// The crank centre must lie below the pivot: `0 <= H < P`.
    #[error("height must satisfy 0 <= H < P (base_length), got H = {height} m, P = {base_length} m")]
    Height {
        /// H (m).
        height: f64,
        /// P (m).
        base_length: f64,
    },
    /// A Grashof condition fails: the linkage does not assemble at some crank
    /// angle, so the crank cannot turn a full circle.
    #[error("the crank cannot turn a full circle: requires {rule}, but {lhs:.4} m >= {rhs:.4} m")]
    NotCrankRocker {
        /// The violated condition, in the paper's symbols.
        rule: &'static str,
        /// Left-hand side (m).
        lhs: f64,
        /// Right-hand side (m).
        rhs: f64,
    },
}

/// Eq 12: restricts the argument of `acos`/`asin` to [-1, 1]. NaN (from a
/// zero-length side in a degenerate candidate) maps to -1 so that the
/// objective stays finite and deterministic.
#[inline(always)]
pub fn clamp_unit(x: f64) -> f64 {
    if x >= 1.0 {
        1.0
    } else if x > -1.0 {
        x
    } else {
        -1.0
    }
}

/// Wraps an angle difference into (-pi, pi], so that 359 deg vs 1 deg is 2 deg.
#[inline(always)]
pub fn wrap_pi(x: f64) -> f64 {
    let y = x - TAU * (x / TAU).round();
    if y <= -PI {
        y + TAU
    } else {
        y
    }
}

/// [`wrap_pi`] for an angle already within (-3 pi, 3 pi], by conditional
/// steps of 2 pi instead of a division and a rounding (which is a library
/// call on baseline x86-64): the objective's inner loop.
#[inline(always)]
pub fn wrap_pi_near(x: f64) -> f64 {
    let mut y = x;
    if y > PI {
        y -= TAU;
    }
    if y > PI {
        y -= TAU;
    }
    if y <= -PI {
        y += TAU;
    }
    if y <= -PI {
        y += TAU;
    }
    y
}

/// Reduces an angle to [0, 2 pi).
#[inline]
pub fn wrap_tau(x: f64) -> f64 {
    let y = x.rem_euclid(TAU);
    if y >= TAU {
        0.0
    } else {
        y
    }
}

/// The inverse model of eq 10 (beam angle and stroke to crank angle) for any
/// parameter vector, valid or not, with every inverse-trig argument clamped by
/// eq 12. This is what the objective evaluates ~40,000 times per
/// identification, so everything that does not depend on the sample is
/// computed once here.
#[derive(Debug, Clone, Copy)]
pub struct InverseModel {
    r2_minus_l2: f64,
    inv_two_r: f64,
    p2_minus_lb2: f64,
    inv_two_p: f64,
    p2_plus_lb2: f64,
    two_p_lb: f64,
    cos_theta1: f64,
    sin_theta1: f64,
    phi0: f64,
}

impl InverseModel {
    /// Precomputes the sample-independent terms for `linkage`.
    pub fn new(linkage: &Linkage) -> Self {
        let Linkage {
            crank_radius: r,
            link_length: l,
            base_length: p,
            height: h,
            rear_arm: lb,
        } = *linkage;
        // theta1 = asin(H / P) (eq 12 clamps the argument); only its sine and
        // cosine are needed, which avoids two trig calls per sample.
        let sin_theta1 = clamp_unit(h / p);
        let cos_theta1 = (1.0 - sin_theta1 * sin_theta1).max(0.0).sqrt();
        let rl = r + l;
        let phi0 = clamp_unit((p * p + rl * rl - lb * lb) / (2.0 * p * rl)).acos();
        InverseModel {
            r2_minus_l2: r * r - l * l,
            inv_two_r: 1.0 / (2.0 * r),
            p2_minus_lb2: p * p - lb * lb,
            inv_two_p: 1.0 / (2.0 * p),
            p2_plus_lb2: p * p + lb * lb,
            two_p_lb: 2.0 * p * lb,
            cos_theta1,
            sin_theta1,
            phi0,
        }
    }

    /// phi0 of eq 4: the angle at O1 between the base rod and the BDC line (rad).
    pub fn phi0(&self) -> f64 {
        self.phi0
    }

    /// Crank angle phi in [0, 2 pi) for a beam angle given by its cosine and
    /// sine (precomputed per sample by the caller).
    #[inline(always)]
    pub fn crank_angle_cs(&self, cos_theta: f64, sin_theta: f64, stroke: Stroke) -> f64 {
        wrap_tau(self.crank_angle_unreduced_cs(cos_theta, sin_theta, stroke))
    }

    /// The same angle before the reduction to [0, 2 pi): within
    /// [-pi, 3 pi]. The objective wraps differences anyway, and `rem_euclid`
    /// would cost as much as one of the two `acos`.
    #[inline(always)]
    pub fn crank_angle_unreduced_cs(&self, cos_theta: f64, sin_theta: f64, stroke: Stroke) -> f64 {
        // cos(theta + theta1), eq 2.
        let c = cos_theta * self.cos_theta1 - sin_theta * self.sin_theta1;
        let q2 = (self.p2_plus_lb2 - self.two_p_lb * c).max(0.0);
        // One division per sample instead of two.
        let inv_q = 1.0 / q2.sqrt();
        // Triangle O-O1-B: angle at O1 between O1->O and O1->B.
        let gamma = clamp_unit((self.p2_minus_lb2 + q2) * self.inv_two_p * inv_q).acos();
        // Triangle O1-A-B: angle at O1 between O1->B and O1->A (eq 1).
        let delta = clamp_unit((self.r2_minus_l2 + q2) * self.inv_two_r * inv_q).acos();
        match stroke {
            Stroke::Up => gamma + delta - self.phi0,
            Stroke::Down => TAU + gamma - delta - self.phi0,
        }
    }

    /// Crank angle phi in [0, 2 pi) for beam angle `theta` (rad) (eq 10).
    pub fn crank_angle(&self, theta: f64, stroke: Stroke) -> f64 {
        self.crank_angle_cs(theta.cos(), theta.sin(), stroke)
    }
}

/// Forward and inverse kinematics of a checked linkage.
#[derive(Debug, Clone, Copy)]
pub struct Kinematics {
    linkage: Linkage,
    inverse: InverseModel,
    theta1: f64,
    horizontal_offset: f64,
}

impl Kinematics {
    /// Checks the linkage (see [`Linkage::check`]) and precomputes its constants.
    pub fn new(linkage: Linkage) -> Result<Self, GeometryError> {
        linkage.check()?;
        let p = linkage.base_length;
        let h = linkage.height;
        Ok(Kinematics {
            linkage,
            inverse: InverseModel::new(&linkage),
            theta1: (h / p).asin(),
            horizontal_offset: (p * p - h * h).sqrt(),
        })
    }

    /// The linkage these kinematics describe.
    pub fn linkage(&self) -> &Linkage {
        &self.linkage
    }

    /// theta1 = asin(H / P): the base rod's angle below the horizontal (rad).
    pub fn theta1(&self) -> f64 {
        self.theta1
    }

    /// phi0 of eq 4 (rad).
    pub fn phi0(&self) -> f64 {
        self.inverse.phi0
    }

    /// The inverse model (eq 10) of this linkage.
    pub fn inverse(&self) -> &InverseModel {
        &self.inverse
    }

    /// Inverse kinematics (eq 10): crank angle in [0, 2 pi) from beam angle (rad).
    pub fn crank_angle(&self, theta: f64, stroke: Stroke) -> f64 {
        self.inverse.crank_angle(theta, stroke)
    }

    /// Crank pin A for crank angle `phi` (rad), and its derivative dA/dphi.
    fn crank_pin(&self, phi: f64) -> ([f64; 2], [f64; 2]) {
        let r = self.linkage.crank_radius;
        let psi = self.theta1 + self.inverse.phi0 + phi;
        let (s, c) = psi.sin_cos();
        (
            [-self.horizontal_offset + r * c, -self.linkage.height + r * s],
            [-r * s, r * c],
        )
    }

    /// Forward kinematics: beam angle theta (rad) for crank angle `phi` (rad).
    ///
    /// B is the intersection of the circle of radius L_B about O with the
    /// circle of radius L about the crank pin A, on the branch the unit is
    /// assembled in (B clockwise of A as seen from O). The branch never changes
    /// during a turn because a checked linkage never reaches a toggle of the
    /// link and the beam.
    pub fn beam_angle(&self, phi: f64) -> f64 {
        let ([ax, ay], _) = self.crank_pin(phi);
        let lb = self.linkage.rear_arm;
        let l = self.linkage.link_length;
        let j2 = ax * ax + ay * ay;
        let j = j2.sqrt();
        let angle_a = ay.atan2(ax);
        let beta = clamp_unit((lb * lb + j2 - l * l) / (2.0 * lb * j)).acos();
        wrap_pi(PI - (angle_a - beta))
    }

    /// dtheta/dphi at crank angle `phi` (dimensionless), from differentiating
    /// the link-length constraint `|B - A| = L`.
    pub fn beam_rate(&self, phi: f64) -> f64 {
        let theta = self.beam_angle(phi);
        let ([ax, ay], [dax, day]) = self.crank_pin(phi);
        let lb = self.linkage.rear_arm;
        let (s, c) = theta.sin_cos();
        let (bx, by) = (-lb * c, lb * s);
        let (dbx, dby) = (lb * s, lb * c);
        let (ux, uy) = (bx - ax, by - ay);
        (ux * dax + uy * day) / (ux * dbx + uy * dby)
    }

    /// Beam angle at BDC (rad): the rear arm's highest position, where
    /// `|O1 B| = R + L`.
    pub fn theta_bdc(&self) -> f64 {
        self.theta_at_q(self.linkage.link_length + self.linkage.crank_radius)
    }

    /// Beam angle at TDC (rad): the rear arm's lowest position, where
    /// `|O1 B| = L - R`.
    pub fn theta_tdc(&self) -> f64 {
        self.theta_at_q(self.linkage.link_length - self.linkage.crank_radius)
    }

    fn theta_at_q(&self, q: f64) -> f64 {
        theta_at_q(&self.linkage, q)
    }

    /// Crank angle of TDC (rad), between 0 and 2 pi.
    pub fn tdc_crank_angle(&self) -> f64 {
        let Linkage {
            crank_radius: r,
            link_length: l,
            base_length: p,
            rear_arm: lb,
            ..
        } = self.linkage;
        let q = l - r;
        let gamma = clamp_unit((p * p + q * q - lb * lb) / (2.0 * p * q)).acos();
        gamma + PI - self.inverse.phi0
    }

    /// Which stroke a crank angle (rad) lies on.
    pub fn stroke_at(&self, phi: f64) -> Stroke {
        if wrap_tau(phi) < self.tdc_crank_angle() {
            Stroke::Up
        } else {
            Stroke::Down
        }
    }

    /// Polished-rod displacement above BDC, `S = L_A (theta_BDC - theta)` (m),
    /// eq 14 read forwards.
    pub fn displacement(&self, theta: f64, front_arm: f64) -> f64 {
        front_arm * (self.theta_bdc() - theta)
    }

    /// Torque factor dS/dphi (m per radian of crank) at crank angle `phi`.
    pub fn torque_factor(&self, phi: f64, front_arm: f64) -> f64 {
        -front_arm * self.beam_rate(phi)
    }

    /// Stroke length `L_A (theta_BDC - theta_TDC)` (m).
    pub fn stroke_length(&self, front_arm: f64) -> f64 {
        front_arm * (self.theta_bdc() - self.theta_tdc())
    }
}

/// Beam angle (rad) at which `|O1 B| = q`, from eq 2, clamped by eq 12. Used
/// for the dead centres; it does not require a checked linkage.
pub fn theta_at_q(linkage: &Linkage, q: f64) -> f64 {
    let p = linkage.base_length;
    let lb = linkage.rear_arm;
    let theta1 = clamp_unit(linkage.height / p).asin();
    clamp_unit((p * p + lb * lb - q * q) / (2.0 * p * lb)).acos() - theta1
}

impl fmt::Display for Linkage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "R = {:.4} m, L = {:.4} m, P = {:.4} m, H = {:.4} m, L_B = {:.4} m",
            self.crank_radius, self.link_length, self.base_length, self.height, self.rear_arm
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table1() -> Kinematics {
        Kinematics::new(Linkage::TABLE1).unwrap()
    }

    const FRONT_ARM: f64 = 3.640;

    #[test]
    fn table1_constants_match_the_notes() {
        let k = table1();
        assert!((k.theta1().to_degrees() - 51.6613).abs() < 1e-3);
        assert!((k.phi0().to_degrees() - 35.7257).abs() < 1e-3);
        assert!((k.tdc_crank_angle().to_degrees() - 175.5864).abs() < 1e-3);
        assert!((k.theta_bdc().to_degrees() - 22.3833).abs() < 1e-3);
        assert!((k.theta_tdc().to_degrees() - -26.0881).abs() < 1e-3);
        assert!((k.stroke_length(FRONT_ARM) - 3.0794).abs() < 1e-4);
    }

    #[test]
    fn table1_reference_table_is_reproduced() {
        let k = table1();
        // phi, theta, S, dS/dphi from shared/notes/kinematics.md.
        let rows = [
            (0.0, 22.3833, 0.0000, 0.0000),
            (30.0, 18.2837, 0.2604, 0.9311),
            (60.0, 8.2122, 0.9003, 1.4429),
            (90.0, -4.4059, 1.7019, 1.5539),
            (120.0, -16.2762, 2.4560, 1.2553),
            (150.0, -24.0610, 2.9506, 0.5945),
            (180.0, -26.0335, 3.0759, -0.0893),
            (240.0, -16.4425, 2.4666, -1.0179),
            (300.0, 6.3019, 1.0217, -1.5860),
            (330.0, 17.8279, 0.2894, -1.0737),
        ];
        for (phi_deg, theta_deg, s, tf) in rows {
            let phi = f64::to_radians(phi_deg);
            let theta = k.beam_angle(phi);
            assert!(
                (theta.to_degrees() - theta_deg).abs() < 1e-3,
                "theta at phi = {phi_deg}: {} vs {theta_deg}",
                theta.to_degrees()
            );
            assert!(
                (k.displacement(theta, FRONT_ARM) - s).abs() < 1e-4,
                "S at {phi_deg}"
            );
            assert!(
                (k.torque_factor(phi, FRONT_ARM) - tf).abs() < 1e-4,
                "TF at {phi_deg}"
            );
        }
    }

    #[test]
    fn inverse_returns_the_reference_crank_angles() {
        let k = table1();
        for phi_deg in [10.0, 30.0, 60.0, 90.0, 120.0, 150.0, 180.0, 240.0, 300.0, 330.0] {
            let phi = f64::to_radians(phi_deg);
            let back = k.crank_angle(k.beam_angle(phi), k.stroke_at(phi));
            assert!(wrap_pi(back - phi).abs() < 1e-9, "phi = {phi_deg}");
        }
    }

    #[test]
    fn clamping_maps_out_of_domain_and_nan_arguments_into_the_unit_interval() {
        assert_eq!(clamp_unit(1.5), 1.0);
        assert_eq!(clamp_unit(-7.0), -1.0);
        assert_eq!(clamp_unit(0.25), 0.25);
        assert_eq!(clamp_unit(f64::NAN), -1.0);
    }

    #[test]
    fn degenerate_parameter_vectors_give_finite_crank_angles() {
        for x in [[0.0; 5], [10.0, 0.0, 0.0, 10.0, 0.0], [1.0, 1.0, 1.0, 5.0, 9.0]] {
            let m = InverseModel::new(&Linkage::from_vector(x));
            for theta in [-0.5, 0.0, 0.4] {
                assert!(m.crank_angle(theta, Stroke::Up).is_finite());
                assert!(m.crank_angle(theta, Stroke::Down).is_finite());
            }
        }
    }

    #[test]
    fn the_fast_wrap_agrees_with_the_general_one_over_its_range() {
        for i in -3000..=3000 {
            let x = 3.0 * PI * f64::from(i) / 3000.0 * 0.9999;
            assert!((wrap_pi_near(x) - wrap_pi(x)).abs() < 1e-12, "{x}");
        }
    }

    #[test]
    fn wrapped_difference_of_359_and_1_degree_is_2_degrees() {
        let d = wrap_pi(f64::to_radians(359.0) - f64::to_radians(1.0));
        assert!((d.to_degrees() + 2.0).abs() < 1e-12);
        assert!((wrap_pi(PI) - PI).abs() < 1e-15);
        assert!((wrap_pi(-PI) - PI).abs() < 1e-15);
    }

    #[test]
    fn geometry_check_names_the_violated_condition() {
        let mut bad = Linkage::TABLE1;
        bad.crank_radius = 3.0;
        let err = bad.check().unwrap_err();
        assert!(matches!(err, GeometryError::NotCrankRocker { .. }), "{err}");
        assert!(err.to_string().contains("R + "), "{err}");

        let mut bad = Linkage::TABLE1;
        bad.height = 5.0;
        assert!(matches!(bad.check(), Err(GeometryError::Height { .. })));

        let mut bad = Linkage::TABLE1;
        bad.link_length = -1.0;
        assert!(matches!(
            bad.check(),
            Err(GeometryError::NotPositive {
                parameter: "link_length",
                ..
            })
        ));
        let mut bad = Linkage::TABLE1;
        bad.rear_arm = f64::NAN;
        assert!(matches!(bad.check(), Err(GeometryError::NotFinite { .. })));
    }

    mod round_trip {
        use super::super::*;
        use proptest::prelude::*;

        fn valid_linkage() -> impl Strategy<Value = Linkage> {
            // Proportions around those of conventional units; invalid draws are
            // filtered by the geometry check itself.
            (0.3f64..2.0, 1.5f64..3.0, 1.2f64..2.5, 0.3f64..0.95, 0.5f64..1.2).prop_filter_map(
                "not a crank-rocker",
                |(r, l_over_r, p_over_l, h_over_p, lb_over_p)| {
                    let l = r * l_over_r;
                    let p = l * p_over_l;
                    let linkage = Linkage {
                        crank_radius: r,
                        link_length: l,
                        base_length: p,
                        height: p * h_over_p,
                        rear_arm: p * lb_over_p,
                    };
                    linkage.check().ok().map(|_| linkage)
                },
            )
        }

        proptest! {
            // Fixed seed and no persistence: the same 256 geometries on every
            // run and machine, so the test cannot flicker.
            #![proptest_config(ProptestConfig {
                cases: 256,
                rng_seed: proptest::test_runner::RngSeed::Fixed(0x5eed_0bb5),
                failure_persistence: None,
                ..ProptestConfig::default()
            })]
            #[test]
            fn forward_then_inverse_returns_the_crank_angle_over_a_full_cycle(linkage in valid_linkage()) {
                let k = Kinematics::new(linkage).unwrap();
                let tdc = k.tdc_crank_angle();
                for i in 0..720 {
                    let phi = TAU * f64::from(i) / 720.0;
                    let theta = k.beam_angle(phi);
                    let back = k.crank_angle(theta, k.stroke_at(phi));
                    // At a dead centre theta is stationary (dtheta/dphi = 0),
                    // so a rounding error of ~1e-14 rad in theta moves phi by
                    // ~1e-14 / |dtheta/dphi|: within 1e-3 rad of BDC or TDC
                    // the inverse is ill-conditioned by nature and held to
                    // 1e-6 rad; everywhere else to 1e-9 rad.
                    let near_dead_centre = wrap_pi(phi - tdc).abs() < 1e-3 || wrap_pi(phi).abs() < 1e-3;
                    let tolerance = if near_dead_centre { 1e-6 } else { 1e-9 };
                    prop_assert!(wrap_pi(back - phi).abs() < tolerance,
                        "{linkage}: phi = {phi}, back = {back}");
                }
            }
        }
    }
}
