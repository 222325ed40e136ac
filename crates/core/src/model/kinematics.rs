//! Kinematic model of the beam pumping unit's four-bar linkage (paper section
//! 2.1, eqs 1-7 and the model of eq 10), forward and inverse.
//!
//! Frame, as under the paper's Fig 1 (see `docs/model.md`): the origin is the
//! beam pivot O, +x points to the horsehead (the well), y points up. The
//! crank centre O1 lies behind and below O at `(-I, -H)` with
//! `I = sqrt(P^2 - H^2)`, so the base rod O-O1 makes `theta1 = asin(H / P)`
//! with the horizontal. The rear-arm end B is at `(-L_B cos theta, L_B sin
//! theta)`. The crank angle phi is measured from the BDC line O1-B1 (crank
//! and link collinear) counterclockwise as seen with the well on the right,
//! which moves the crank pin away from the base rod, so the angle at O1
//! between O1->O and O1->A is `phi0 + phi` (eq 4).
//!
//! The printed closed forms (8)-(10) contain transcription errors, so the
//! inverse is derived from eqs (1)-(6) through two triangles instead: O-O1-B
//! (giving the angle gamma at O1) and O1-A-B (giving delta). Then
//! `phi0 + phi = gamma + delta` on the up stroke (eq 5 rearranged) and
//! `2 pi + gamma - delta` on the down stroke (eq 6 rearranged).
//!
//! All angles in this module are radians and all lengths metres, unless a
//! name ends in `_deg`.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use super::angles::{clamp_unit, wrap_tau};
use super::frame::Rotation;
use super::linkage::{GeometryError, Linkage};

/// Which half of the crank turn a sample belongs to.
///
/// `Up` is the paper's up stroke: the crank going from BDC (phi = 0) to TDC,
/// the horsehead rising and theta decreasing. `Down` is the rest of the turn.
/// The branch is a property of the crank position, which is what the inverse
/// model needs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stroke {
    /// Crank from BDC to TDC (eq 5).
    Up,
    /// Crank from TDC back to BDC (eq 6).
    Down,
}

impl Stroke {
    /// The other half of the turn.
    pub fn opposite(self) -> Self {
        match self {
            Stroke::Up => Stroke::Down,
            Stroke::Down => Stroke::Up,
        }
    }

    /// The stroke that a crank position on this branch of the paper's
    /// counterclockwise turn is on for a unit turning `rotation`, and,
    /// since the map is its own inverse, the paper's branch of a unit's
    /// stroke. A unit turning clockwise passes the positions of the paper's
    /// down stroke (phi from TDC to 2 pi) while its rod rises.
    pub fn turning(self, rotation: Rotation) -> Self {
        match rotation {
            Rotation::Counterclockwise => self,
            Rotation::Clockwise => self.opposite(),
        }
    }

    /// The name used in the API: `up` or `down`.
    pub fn as_str(self) -> &'static str {
        match self {
            Stroke::Up => "up",
            Stroke::Down => "down",
        }
    }
}

/// The inverse model of eq 10 (beam angle and stroke to crank angle) for any
/// parameter vector, valid or not, with every inverse-trig argument clamped by
/// eq 12. This is what the crank-angle objective evaluates thousands of
/// times per identification, so everything that does not depend on the
/// sample is computed once here.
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

/// phi0 of eq 4 (rad): `acos((P^2 + (R + L)^2 - L_B^2) / (2 P (R + L)))`,
/// clamped by eq 12.
fn phi0_of(linkage: &Linkage) -> f64 {
    let p = linkage.base_length;
    let rl = linkage.crank_radius + linkage.link_length;
    let lb = linkage.rear_arm;
    clamp_unit((p * p + rl * rl - lb * lb) / (2.0 * p * rl)).acos()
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
        InverseModel {
            r2_minus_l2: r * r - l * l,
            inv_two_r: 1.0 / (2.0 * r),
            p2_minus_lb2: p * p - lb * lb,
            inv_two_p: 1.0 / (2.0 * p),
            p2_plus_lb2: p * p + lb * lb,
            two_p_lb: 2.0 * p * lb,
            cos_theta1,
            sin_theta1,
            phi0: phi0_of(linkage),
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

/// The beam angle at one crank angle with its derivatives: what the
/// beam-angle fit needs per sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamAngle {
    /// theta (rad).
    pub theta: f64,
    /// dtheta/dphi (dimensionless).
    pub rate: f64,
    /// dtheta/d[R, L, P, H, L_B] (rad per m), at fixed crank angle phi.
    pub gradient: [f64; 5],
}

/// The forward model (crank angle to beam angle) for any parameter vector,
/// with the sample-independent terms precomputed. For a linkage that does
/// not assemble the clamping of eq 12 keeps the values finite but
/// meaningless; callers check the linkage first.
///
/// B is the intersection of the circle of radius L_B about O with the circle
/// of radius L about the crank pin A, on the branch the unit is assembled in
/// (B clockwise of A as seen from O). The branch never changes during a turn
/// because a working linkage never reaches a toggle of the link and the beam.
#[derive(Debug, Clone, Copy)]
pub struct ForwardModel {
    linkage: Linkage,
    horizontal_offset: f64,
    /// theta1 + phi0: the crank pin's polar angle about O1 at BDC.
    base_angle: f64,
    /// Its sine and cosine, which turn the pin's angle back into the
    /// crank angle's (angle subtraction).
    base_sin_cos: (f64, f64),
    theta1: f64,
    phi0: f64,
    /// d phi0 / d[R, L, P, L_B].
    dphi0: [f64; 4],
}

impl ForwardModel {
    /// Precomputes the sample-independent terms for `linkage`.
    pub fn new(linkage: &Linkage) -> Self {
        let Linkage {
            crank_radius: r,
            link_length: l,
            base_length: p,
            height: h,
            rear_arm: lb,
        } = *linkage;
        let theta1 = clamp_unit(h / p).asin();
        let phi0 = phi0_of(linkage);
        // phi0 = acos(c), c = (P^2 + M^2 - L_B^2) / (2 P M), M = R + L.
        let m = r + l;
        let inv_sin = -1.0 / phi0.sin();
        let dc_dm = (m * m - p * p + lb * lb) / (2.0 * p * m * m);
        let dc_dp = (p * p - m * m + lb * lb) / (2.0 * p * p * m);
        let dc_dlb = -lb / (p * m);
        ForwardModel {
            linkage: *linkage,
            horizontal_offset: linkage.horizontal_offset(),
            base_angle: theta1 + phi0,
            base_sin_cos: (theta1 + phi0).sin_cos(),
            theta1,
            phi0,
            dphi0: [
                inv_sin * dc_dm,
                inv_sin * dc_dm,
                inv_sin * dc_dp,
                inv_sin * dc_dlb,
            ],
        }
    }

    /// theta1 = asin(H / P) (rad).
    pub fn theta1(&self) -> f64 {
        self.theta1
    }

    /// phi0 of eq 4 (rad).
    pub fn phi0(&self) -> f64 {
        self.phi0
    }

    /// The rear-arm end B `(bx, by)`, the crank pin A `(ax, ay)` and the
    /// sine and cosine of the crank pin's polar angle about O1, for crank
    /// angle `phi`. B is the intersection of the circle of radius L_B about
    /// O with the circle of radius L about A, `B = k A + h rot(A, -90 deg)`
    /// with `k = (L_B^2 - L^2 + |A|^2) / (2 |A|^2)` and
    /// `h = sqrt(L_B^2 / |A|^2 - k^2)` (clamped at 0 where the circles do not
    /// meet, as eq 12 clamps): no inverse trigonometry at all.
    #[inline(always)]
    pub fn rear_arm_end(&self, phi: f64) -> ([f64; 2], [f64; 2], f64, f64) {
        let (s, c) = (self.base_angle + phi).sin_cos();
        self.rear_arm_end_at_pin(s, c)
    }

    /// The crank pin's polar angle about O1 at BDC, `theta1 + phi0` (rad):
    /// at crank angle phi the pin is at this plus phi.
    pub fn pin_angle_at_bdc(&self) -> f64 {
        self.base_angle
    }

    /// [`ForwardModel::rear_arm_end`] from the sine and cosine of the crank
    /// pin's polar angle about O1 (`pin_angle_at_bdc() + phi`): where the
    /// crank angles are data, their sines and cosines are computed once
    /// and turned by the angle addition formulas for each linkage, which
    /// saves a `sin_cos` per sample and evaluation.
    #[inline(always)]
    pub fn rear_arm_end_at_pin(&self, s: f64, c: f64) -> ([f64; 2], [f64; 2], f64, f64) {
        let Linkage {
            crank_radius: r,
            link_length: l,
            height: h,
            rear_arm: lb,
            ..
        } = self.linkage;
        let ax = -self.horizontal_offset + r * c;
        let ay = -h + r * s;
        let inv_j2 = 1.0 / (ax * ax + ay * ay);
        let k = 0.5 * (lb * lb - l * l) * inv_j2 + 0.5;
        let hh = (lb * lb * inv_j2 - k * k).max(0.0).sqrt();
        ([k * ax + hh * ay, k * ay - hh * ax], [ax, ay], s, c)
    }

    /// Beam angle theta (rad) at crank angle `phi` (rad), in (-pi, pi].
    #[inline]
    pub fn beam_angle(&self, phi: f64) -> f64 {
        let ([bx, by], _, _, _) = self.rear_arm_end(phi);
        by.atan2(-bx)
    }

    /// Beam angle, dtheta/dphi and the gradient in the five lengths at crank
    /// angle `phi`, by implicit differentiation of the link-length
    /// constraint `F = |B(theta) - A|^2 - L^2 = 0`:
    /// `dtheta/dx = -(dF/dx) / (dF/dtheta)`.
    #[inline]
    pub fn beam_angle_with_gradient(&self, phi: f64) -> BeamAngle {
        let (s, c) = (self.base_angle + phi).sin_cos();
        self.beam_angle_with_gradient_at_pin(s, c)
    }

    /// [`ForwardModel::beam_angle_with_gradient`] and `(sin phi, cos phi)`
    /// from one `sin_cos`, the pin's: a model whose speed or torque terms
    /// are harmonics of the crank angle (the drive's counterbalance torque,
    /// a speed series) needs both at every sample of a trajectory.
    #[inline]
    pub fn beam_angle_with_gradient_and_crank(&self, phi: f64) -> (BeamAngle, (f64, f64)) {
        let (s, c) = (self.base_angle + phi).sin_cos();
        let (sb, cb) = self.base_sin_cos;
        (
            self.beam_angle_with_gradient_at_pin(s, c),
            (s * cb - c * sb, c * cb + s * sb),
        )
    }

    /// [`ForwardModel::beam_angle_with_gradient`] from the sine and cosine
    /// of the crank pin's polar angle (see
    /// [`ForwardModel::rear_arm_end_at_pin`]).
    #[inline]
    pub fn beam_angle_with_gradient_at_pin(&self, s: f64, c: f64) -> BeamAngle {
        let ([cos_theta, sin_theta], rate, gradient) = self.beam_direction_with_gradient_at_pin(s, c);
        BeamAngle {
            theta: sin_theta.atan2(cos_theta),
            rate,
            gradient,
        }
    }

    /// The beam's direction `L_B (cos theta, sin theta)`, dtheta/dphi and
    /// the gradient of theta in the five lengths, from the sine and cosine
    /// of the crank pin's polar angle: what a fit needs whose residuals
    /// compare directions (theta itself costs an `atan2`).
    #[inline]
    pub fn beam_direction_with_gradient_at_pin(&self, s: f64, c: f64) -> ([f64; 2], f64, [f64; 5]) {
        let Linkage {
            crank_radius: r,
            link_length: l,
            base_length: p,
            height: h,
            rear_arm: lb,
        } = self.linkage;
        let ([bx, by], [ax, ay], s, c) = self.rear_arm_end_at_pin(s, c);
        let (st, ct) = (by / lb, -bx / lb);
        let (ux, uy) = (bx - ax, by - ay);
        // dF/dtheta / 2 = u . B'(theta), B' = L_B (sin theta, cos theta).
        let f_theta = lb * (ux * st + uy * ct);
        let inv = -1.0 / f_theta;
        // The crank pin's tangent R (-sin psi, cos psi): dA/dpsi.
        let (tx, ty) = (-r * s, r * c);
        let u_dot_t = ux * tx + uy * ty;
        let i = self.horizontal_offset;
        let [dphi0_dr, dphi0_dl, dphi0_dp, dphi0_dlb] = self.dphi0;
        // dA/dR = (cos psi, sin psi) + tangent * dphi0/dR.
        let f_r = -(ux * c + uy * s) - u_dot_t * dphi0_dr;
        let f_l = -u_dot_t * dphi0_dl - l;
        // O1 = (-I, -H): dO1/dP = (-P/I, 0), dO1/dH = (H/I, -1);
        // dtheta1/dP = -H/(P I), dtheta1/dH = 1/I.
        let f_p = -(ux * (-p / i)) - u_dot_t * (-h / (p * i) + dphi0_dp);
        let f_h = -(ux * (h / i) - uy) - u_dot_t / i;
        // dB/dL_B = (-cos theta, sin theta) at fixed theta.
        let f_lb = (-ux * ct + uy * st) - u_dot_t * dphi0_dlb;
        (
            [-bx, by],
            -u_dot_t * inv,
            [f_r * inv, f_l * inv, f_p * inv, f_h * inv, f_lb * inv],
        )
    }
}

/// Forward and inverse kinematics of a checked linkage.
#[derive(Debug, Clone, Copy)]
pub struct Kinematics {
    linkage: Linkage,
    inverse: InverseModel,
    forward: ForwardModel,
}

impl Kinematics {
    /// Checks the linkage (see [`Linkage::check`]) and precomputes its constants.
    pub fn new(linkage: Linkage) -> Result<Self, GeometryError> {
        linkage.check()?;
        Ok(Kinematics {
            linkage,
            inverse: InverseModel::new(&linkage),
            forward: ForwardModel::new(&linkage),
        })
    }

    /// The linkage these kinematics describe.
    pub fn linkage(&self) -> &Linkage {
        &self.linkage
    }

    /// theta1 = asin(H / P): the base rod's angle below the horizontal (rad).
    pub fn theta1(&self) -> f64 {
        self.forward.theta1
    }

    /// phi0 of eq 4 (rad).
    pub fn phi0(&self) -> f64 {
        self.inverse.phi0
    }

    /// The inverse model (eq 10) of this linkage.
    pub fn inverse(&self) -> &InverseModel {
        &self.inverse
    }

    /// The forward model of this linkage.
    pub fn forward(&self) -> &ForwardModel {
        &self.forward
    }

    /// Inverse kinematics (eq 10): crank angle in [0, 2 pi) from beam angle (rad).
    pub fn crank_angle(&self, theta: f64, stroke: Stroke) -> f64 {
        self.inverse.crank_angle(theta, stroke)
    }

    /// Forward kinematics: beam angle theta (rad) for crank angle `phi` (rad).
    pub fn beam_angle(&self, phi: f64) -> f64 {
        self.forward.beam_angle(phi)
    }

    /// dtheta/dphi at crank angle `phi` (dimensionless).
    pub fn beam_rate(&self, phi: f64) -> f64 {
        self.forward.beam_angle_with_gradient(phi).rate
    }

    /// d2theta/dphi2 at crank angle `phi` (per radian), by a central
    /// difference of the analytic rate (accurate to about 1e-8).
    pub fn beam_acceleration(&self, phi: f64) -> f64 {
        let h = 1e-4;
        (self.beam_rate(phi + h) - self.beam_rate(phi - h)) / (2.0 * h)
    }

    /// Beam angle at BDC (rad): the rear arm's highest position, where
    /// `|O1 B| = R + L`.
    pub fn theta_bdc(&self) -> f64 {
        theta_at_q(
            &self.linkage,
            self.linkage.link_length + self.linkage.crank_radius,
        )
    }

    /// Beam angle at TDC (rad): the rear arm's lowest position, where
    /// `|O1 B| = L - R`.
    pub fn theta_tdc(&self) -> f64 {
        theta_at_q(
            &self.linkage,
            self.linkage.link_length - self.linkage.crank_radius,
        )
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

    /// The paper's phi (rad) at which the crank points straight up: the
    /// crank pin's polar angle about O1 is `theta1 + phi0 + phi` (eq 4 with
    /// the base rod's slope), so 12 o'clock is `pi / 2 - theta1 - phi0`.
    pub fn twelve_oclock_crank_angle(&self) -> f64 {
        wrap_tau(FRAC_PI_2 - self.theta1() - self.phi0())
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::angles::wrap_pi;
    use crate::model::lever::{LeverClass, UnitMotion};

    fn table1() -> Kinematics {
        Kinematics::new(Linkage::TABLE1).unwrap()
    }

    fn table1_unit() -> UnitMotion {
        UnitMotion::new(table1(), FRONT_ARM, LeverClass::I, Rotation::Counterclockwise)
    }

    const FRONT_ARM: f64 = 3.640;

    #[test]
    fn table1_constants_match_the_reference_values() {
        let k = table1();
        assert!((k.theta1().to_degrees() - 51.6613).abs() < 1e-3);
        assert!((k.phi0().to_degrees() - 35.7257).abs() < 1e-3);
        assert!((k.tdc_crank_angle().to_degrees() - 175.5864).abs() < 1e-3);
        assert!((k.theta_bdc().to_degrees() - 22.3833).abs() < 1e-3);
        assert!((k.theta_tdc().to_degrees() - -26.0881).abs() < 1e-3);
        assert!((table1_unit().stroke_length() - 3.0794).abs() < 1e-4);
    }

    #[test]
    fn table1_reference_table_is_reproduced() {
        let k = table1();
        let unit = table1_unit();
        // phi, theta, S, dS/dphi from docs/model.md.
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
            assert!((unit.displacement(theta) - s).abs() < 1e-4, "S at {phi_deg}");
            assert!((unit.torque_factor(phi) - tf).abs() < 1e-4, "TF at {phi_deg}");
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
    fn the_analytic_gradient_matches_central_differences() {
        let base = Linkage::TABLE1;
        let f = ForwardModel::new(&base);
        for phi_deg in [0.0, 37.0, 95.0, 176.0, 250.0, 333.0] {
            let phi = f64::to_radians(phi_deg);
            let g = f.beam_angle_with_gradient(phi);
            assert_eq!(g.theta, f.beam_angle(phi));
            let h = 1e-6;
            let rate = (f.beam_angle(phi + h) - f.beam_angle(phi - h)) / (2.0 * h);
            assert!(
                (g.rate - rate).abs() < 1e-7,
                "rate at {phi_deg}: {} vs {rate}",
                g.rate
            );
            for j in 0..5 {
                let mut plus = base.to_vector();
                let mut minus = base.to_vector();
                plus[j] += h;
                minus[j] -= h;
                let fp = ForwardModel::new(&Linkage::from_vector(plus)).beam_angle(phi);
                let fm = ForwardModel::new(&Linkage::from_vector(minus)).beam_angle(phi);
                let numeric = (fp - fm) / (2.0 * h);
                assert!(
                    (g.gradient[j] - numeric).abs() < 1e-6,
                    "d theta / d x{j} at {phi_deg}: {} vs {numeric}",
                    g.gradient[j]
                );
            }
        }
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

    mod round_trip {
        use super::super::*;
        use crate::model::angles::wrap_pi;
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
