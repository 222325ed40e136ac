//! The net torque on the gear reducer per sample, in API Spec 11E's
//! convention (see the module's documentation for the picture):
//!
//! ```text
//! T_net(theta) = TF(theta) (W - SU) - M sin(theta + tau)   [+ T_inertia]
//! ```
//!
//! with theta the API crank angle (from 12 o'clock, in the direction of
//! rotation), TF the torque factor of [`UnitMotion::torque_factor`], W the
//! polished-rod load, SU the structural unbalance, M the counterbalance's
//! maximum moment and tau its offset: the counterweights' centre of gravity
//! lies at theta + tau, ahead of the crank pin by tau in the direction of
//! rotation when tau > 0.

use crate::identify::input::InputError;
use crate::model::{
    CrankAngleReference, CrankFrame, Kinematics, LeverClass, Linkage, PumpingUnit, Rotation, UnitMotion,
};
use crate::shown::Shown;

use super::card::{Card, MAX_LOAD_N};

/// Largest counterbalance moment accepted (N m): 2 MN m, far beyond the
/// 412 kN m (3,648,000 in-lb) of the largest catalogued gear reducers.
pub const MAX_MOMENT_N_M: f64 = 2.0e6;

/// The crank angles (deg) of API 11E's torque-factor tables: every 15 deg.
pub const TABLE_STEP_DEG: f64 = 15.0;

/// A unit as the torque analysis sees it: its dimensions, lever class and
/// rotation (seen with the well on the right), and its structural
/// unbalance.
#[derive(Debug, Clone, Copy)]
pub struct TorqueUnit {
    unit: PumpingUnit,
    class: LeverClass,
    rotation: Rotation,
    structural_unbalance_n: f64,
    motion: UnitMotion,
    api_frame: CrankFrame,
}

/// The API name of a unit's dimension.
fn ssp_field(name: Option<&str>) -> &'static str {
    match name {
        Some("crank_radius_m") => "ssp.crank_radius_m",
        Some("link_length_m") => "ssp.link_length_m",
        Some("base_length_m") => "ssp.base_length_m",
        Some("height_m") => "ssp.height_m",
        Some("rear_arm_m") => "ssp.rear_arm_m",
        Some("front_arm_m") => "ssp.front_arm_m",
        _ => "ssp",
    }
}

impl TorqueUnit {
    /// Checks the unit's dimensions ([`PumpingUnit::new`]) and its
    /// structural unbalance (finite, within +-[`MAX_LOAD_N`]).
    pub fn new(
        unit: PumpingUnit,
        class: LeverClass,
        rotation: Rotation,
        structural_unbalance_n: f64,
    ) -> Result<Self, InputError> {
        let unit = PumpingUnit::new(unit.linkage, unit.front_arm)
            .map_err(|e| InputError::new(ssp_field(e.field()), e.to_string()))?;
        if !(structural_unbalance_n.is_finite() && structural_unbalance_n.abs() <= MAX_LOAD_N) {
            return Err(InputError::new(
                "structural_unbalance_n",
                format!(
                    "must be a finite number between -{MAX_LOAD_N} and {MAX_LOAD_N} N, got {}",
                    Shown(structural_unbalance_n)
                ),
            ));
        }
        let kinematics = Kinematics::new(unit.linkage).map_err(|e| InputError::new("ssp", e.to_string()))?;
        let motion = UnitMotion::new(kinematics, unit.front_arm, class, rotation);
        Ok(TorqueUnit {
            unit,
            class,
            rotation,
            structural_unbalance_n,
            motion,
            api_frame: motion.crank_frame(CrankAngleReference::TwelveOClock),
        })
    }

    /// The dimensions.
    pub fn unit(&self) -> &PumpingUnit {
        &self.unit
    }

    /// The lever class.
    pub fn class(&self) -> LeverClass {
        self.class
    }

    /// The rotation, seen with the well on the right.
    pub fn rotation(&self) -> Rotation {
        self.rotation
    }

    /// The structural unbalance SU (N): the force at the polished rod that
    /// holds the beam level with the pitmans disconnected, positive when
    /// the horsehead side is heavier.
    pub fn structural_unbalance_n(&self) -> f64 {
        self.structural_unbalance_n
    }

    /// The unit's motion, the one implementation of the class conventions.
    pub fn motion(&self) -> &UnitMotion {
        &self.motion
    }

    /// The front arm L_A = API 11E's A (m).
    pub fn front_arm_m(&self) -> f64 {
        self.unit.front_arm
    }

    /// The paper's phi (rad) of an API crank angle (deg).
    pub fn paper_angle(&self, crank_angle_deg: f64) -> f64 {
        self.api_frame.to_paper(crank_angle_deg)
    }

    /// API 11E's torque factor (m per rad) at the API crank angle: exactly
    /// [`UnitMotion::torque_factor`] there, positive while the rod rises.
    pub fn torque_factor(&self, crank_angle_deg: f64) -> f64 {
        self.motion.torque_factor(self.paper_angle(crank_angle_deg))
    }

    /// The polished rod's position above the bottom of its stroke (m) at
    /// the API crank angle.
    pub fn position(&self, crank_angle_deg: f64) -> f64 {
        let k = self.motion.kinematics();
        self.motion
            .displacement(k.beam_angle(self.paper_angle(crank_angle_deg)))
    }

    /// dTF/dtheta (m per rad^2) at the API crank angle, by a central
    /// difference of the torque factor over +-1e-4 rad.
    pub fn torque_factor_rate(&self, crank_angle_deg: f64) -> f64 {
        let h = 1e-4_f64;
        let hd = h.to_degrees();
        (self.torque_factor(crank_angle_deg + hd) - self.torque_factor(crank_angle_deg - hd)) / (2.0 * h)
    }

    /// The same unit with another structural unbalance (N).
    pub fn with_structural_unbalance(&self, structural_unbalance_n: f64) -> Result<Self, InputError> {
        TorqueUnit::new(self.unit, self.class, self.rotation, structural_unbalance_n)
    }

    /// The lengths whose uncertainty the analysis carries,
    /// `[L, P, H, L_B, L_A]` (m): the crank radius is the measured R_m.
    pub fn lengths(&self) -> [f64; 5] {
        let l = &self.unit.linkage;
        [
            l.link_length,
            l.base_length,
            l.height,
            l.rear_arm,
            self.unit.front_arm,
        ]
    }

    /// The same unit with the lengths `[L, P, H, L_B, L_A]`, or `None` if
    /// they do not make a working unit.
    pub fn with_lengths(&self, x: [f64; 5]) -> Option<Self> {
        let linkage = Linkage {
            crank_radius: self.unit.linkage.crank_radius,
            link_length: x[0],
            base_length: x[1],
            height: x[2],
            rear_arm: x[3],
        };
        TorqueUnit::new(
            PumpingUnit {
                linkage,
                front_arm: x[4],
            },
            self.class,
            self.rotation,
            self.structural_unbalance_n,
        )
        .ok()
    }
}

/// The crank counterbalance: its maximum moment M (N m), the gravity
/// torque of the cranks and counterweights when their centre of gravity is
/// level with the crankshaft, and its offset tau (deg), positive when that
/// centre of gravity leads the crank pin in the direction of rotation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Counterbalance {
    max_moment_n_m: f64,
    offset_deg: f64,
}

impl Counterbalance {
    /// Checks M in [0, `MAX_MOMENT_N_M`] and tau in [-180, 180] deg.
    pub fn new(max_moment_n_m: f64, offset_deg: f64) -> Result<Self, InputError> {
        if !(max_moment_n_m.is_finite() && (0.0..=MAX_MOMENT_N_M).contains(&max_moment_n_m)) {
            return Err(InputError::new(
                "counterbalance.max_moment_n_m",
                format!(
                    "must be between 0 and {MAX_MOMENT_N_M} N m, got {}",
                    Shown(max_moment_n_m)
                ),
            ));
        }
        if !(offset_deg.is_finite() && (-180.0..=180.0).contains(&offset_deg)) {
            return Err(InputError::new(
                "counterbalance.offset_deg",
                format!("must be between -180 and 180 deg, got {}", Shown(offset_deg)),
            ));
        }
        Ok(Counterbalance {
            max_moment_n_m,
            offset_deg,
        })
    }

    /// The counterbalance whose torque is `-(a sin theta + b cos theta)`:
    /// `M = hypot(a, b)`, `tau = atan2(b, a)`, since `M sin(theta + tau) =
    /// M cos(tau) sin(theta) + M sin(tau) cos(theta)`.
    pub fn from_components(a: f64, b: f64) -> Result<Self, InputError> {
        Counterbalance::new(a.hypot(b), b.atan2(a).to_degrees())
    }

    /// M (N m).
    pub fn max_moment_n_m(&self) -> f64 {
        self.max_moment_n_m
    }

    /// tau (deg).
    pub fn offset_deg(&self) -> f64 {
        self.offset_deg
    }

    /// `(M cos tau, M sin tau)`: the coefficients of sin(theta) and
    /// cos(theta) in the counterbalance's moment.
    pub fn components(&self) -> (f64, f64) {
        let t = self.offset_deg.to_radians();
        (self.max_moment_n_m * t.cos(), self.max_moment_n_m * t.sin())
    }

    /// The same offset with another moment.
    pub fn with_moment(&self, max_moment_n_m: f64) -> Self {
        Counterbalance {
            max_moment_n_m,
            offset_deg: self.offset_deg,
        }
    }

    /// The counterbalance's term of the net torque at the API crank angle
    /// (N m): `-M sin(theta + tau)`, negative where the counterweights'
    /// weight helps the crank turn.
    pub fn torque_n_m(&self, crank_angle_deg: f64) -> f64 {
        -self.max_moment_n_m * (crank_angle_deg + self.offset_deg).to_radians().sin()
    }
}

/// The torque at one crank angle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueSample {
    /// API crank angle (deg), in [0, 360).
    pub crank_angle_deg: f64,
    /// The polished-rod load (N).
    pub polished_rod_load_n: f64,
    /// API 11E's torque factor (m per rad).
    pub torque_factor_m: f64,
    /// `TF (W - SU)` (N m).
    pub rod_torque_n_m: f64,
    /// `-M sin(theta + tau)` (N m).
    pub counterbalance_torque_n_m: f64,
    /// The articulating-inertia term (N m), when a declared articulating
    /// inertia and time stamps give it; `None` when it is omitted.
    pub articulating_inertia_torque_n_m: Option<f64>,
    /// The rotary-inertia term `J epsilon` (N m), when time stamps and a
    /// declared or fitted J give it; `None` when it is omitted.
    pub rotary_inertia_torque_n_m: Option<f64>,
    /// Their sum (N m): positive when the gear reducer drives the crank in
    /// its direction of rotation.
    pub net_torque_n_m: f64,
}

/// The torque at one crank angle from its parts.
pub fn torque_at(
    unit: &TorqueUnit,
    counterbalance: &Counterbalance,
    crank_angle_deg: f64,
    load_n: f64,
    inertia_n_m: Option<f64>,
) -> TorqueSample {
    let tf = unit.torque_factor(crank_angle_deg);
    let rod = tf * (load_n - unit.structural_unbalance_n());
    let cb = counterbalance.torque_n_m(crank_angle_deg);
    TorqueSample {
        crank_angle_deg,
        polished_rod_load_n: load_n,
        torque_factor_m: tf,
        rod_torque_n_m: rod,
        counterbalance_torque_n_m: cb,
        articulating_inertia_torque_n_m: inertia_n_m,
        rotary_inertia_torque_n_m: None,
        net_torque_n_m: rod + cb + inertia_n_m.unwrap_or(0.0),
    }
}

/// Adds the rotary-inertia torque `J epsilon` of each sample (`per_sample`,
/// N m) to the samples' net torque, and to the table's, interpolated as
/// its loads are: the motor's torque at the crank is `T_net + J epsilon`
/// (the crank's equation of motion, as the drive simulator integrates it).
pub fn add_rotary_torque(
    card: &Card,
    samples: &mut [TorqueSample],
    table: &mut [TorqueSample],
    per_sample: &[f64],
) {
    for (s, v) in samples.iter_mut().zip(per_sample) {
        s.rotary_inertia_torque_n_m = Some(*v);
        s.net_torque_n_m += v;
    }
    let at = channels_at_angles(card, &[per_sample], TABLE_STEP_DEG);
    for (s, (_, v)) in table.iter_mut().zip(at) {
        s.rotary_inertia_torque_n_m = Some(v[0]);
        s.net_torque_n_m += v[0];
    }
}

/// The net torque at every sample of the card; `inertia` is the
/// articulating-inertia term per sample, if given.
pub fn net_torque(
    unit: &TorqueUnit,
    card: &Card,
    counterbalance: &Counterbalance,
    inertia: Option<&[f64]>,
) -> Vec<TorqueSample> {
    card.crank_angle_deg()
        .iter()
        .zip(card.load_n())
        .enumerate()
        .map(|(i, (a, w))| torque_at(unit, counterbalance, *a, *w, inertia.map(|v| v[i])))
        .collect()
}

/// The values of per-sample channels at the API crank angles
/// `0, step, 2 step, ...` below 360 deg, each interpolated linearly in
/// crank angle between the two samples either side of it along the
/// whole-turn path and averaged over the turns (a crossing backwards, from
/// a crank-angle sensor's jitter, counts against one forwards).
pub fn channels_at_angles(card: &Card, channels: &[&[f64]], step_deg: f64) -> Vec<(f64, Vec<f64>)> {
    let count = (360.0 / step_deg).round() as usize;
    let mut sums = vec![vec![0.0; channels.len()]; count];
    let mut weights = vec![0.0; count];
    for w in card.path().windows(2) {
        let (a, b) = (w[0].angle_deg, w[1].angle_deg);
        let (lo, hi, sign) = if b >= a { (a, b, 1.0) } else { (b, a, -1.0) };
        if hi == lo {
            continue;
        }
        // Table angles k step + 360 m in [lo, hi).
        let first = (lo / step_deg).ceil() as i64;
        let mut k = first;
        while (k as f64) * step_deg < hi {
            let angle = k as f64 * step_deg;
            let t = (angle - a) / (b - a);
            let slot = (k.rem_euclid(count as i64)) as usize;
            for (c, values) in channels.iter().enumerate() {
                let va = card.at(&w[0], values);
                let vb = card.at(&w[1], values);
                sums[slot][c] += sign * (va + t * (vb - va));
            }
            weights[slot] += sign;
            k += 1;
        }
    }
    (0..count)
        .map(|k| {
            let w = weights[k];
            (k as f64 * step_deg, sums[k].iter().map(|s| s / w).collect())
        })
        .collect()
}

/// The torque every [`TABLE_STEP_DEG`] deg, as API 11E tabulates torque
/// factors: the load (and the inertia term, if given) at each angle
/// interpolated from the card as [`channels_at_angles`] does, and the
/// torque factor computed at the angle itself.
pub fn torque_table(
    unit: &TorqueUnit,
    card: &Card,
    counterbalance: &Counterbalance,
    inertia: Option<&[f64]>,
) -> Vec<TorqueSample> {
    let mut channels: Vec<&[f64]> = vec![card.load_n()];
    if let Some(v) = inertia {
        channels.push(v);
    }
    channels_at_angles(card, &channels, TABLE_STEP_DEG)
        .into_iter()
        .map(|(angle, v)| torque_at(unit, counterbalance, angle, v[0], inertia.map(|_| v[1])))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::api11e::metres;

    fn table1(class: LeverClass, rotation: Rotation) -> TorqueUnit {
        TorqueUnit::new(PumpingUnit::TABLE1, class, rotation, 1_500.0).unwrap()
    }

    #[test]
    fn the_torque_factor_is_unit_motions_at_the_papers_angle_of_the_api_angle_in_both_classes() {
        for class in LeverClass::BOTH {
            for rotation in Rotation::BOTH {
                let u = table1(class, rotation);
                let m = u.motion();
                let frame = m.crank_frame(CrankAngleReference::TwelveOClock);
                for i in 0..72 {
                    let api = 5.0 * i as f64;
                    let phi = frame.to_paper(api);
                    assert_eq!(
                        u.torque_factor(api),
                        m.torque_factor(phi),
                        "{class:?} {rotation:?} {api}"
                    );
                    let sample = torque_at(&u, &Counterbalance::new(0.0, 0.0).unwrap(), api, 10_000.0, None);
                    assert_eq!(sample.torque_factor_m, m.torque_factor(phi));
                }
            }
        }
    }

    /// The API drawing of a crank with the well on the right: the crank pin
    /// at `theta` from 12 o'clock in the direction of rotation, and a
    /// weight's centre of gravity at `theta + tau`. Returns the gravity
    /// torque (N m) of a weight `w` (N) at radius `r` (m) about the
    /// crankshaft, counted in the direction of rotation, from the cross
    /// product r x F: a formulation apart from the formula under test.
    fn gravity_torque(theta_deg: f64, tau_deg: f64, w: f64, r: f64, rotation: Rotation) -> f64 {
        // Clockwise, seen with the well on the right, moves 12 o'clock
        // toward 3 o'clock (+x, the well's side).
        let side = match rotation {
            Rotation::Clockwise => 1.0,
            Rotation::Counterclockwise => -1.0,
        };
        let psi = (theta_deg + tau_deg).to_radians();
        let (x, y) = (side * r * psi.sin(), r * psi.cos());
        let (fx, fy) = (0.0, -w);
        // z of r x F, counterclockwise positive; then in the direction of
        // rotation.
        (x * fy - y * fx) * rotation.sign()
    }

    #[test]
    fn a_phased_crank_puts_the_counterweights_largest_help_at_90_deg_minus_tau_in_both_rotations() {
        let (w, r) = (50_000.0, 1.2);
        for rotation in Rotation::BOTH {
            for tau in [0.0, 17.0, -24.0, 150.0] {
                let cb = Counterbalance::new(w * r, tau).unwrap();
                let mut best = (f64::INFINITY, 0.0);
                for i in 0..3600 {
                    let theta = 0.1 * i as f64;
                    // The net-torque term is the torque the weight does not
                    // leave for the gearbox: minus its gravity torque.
                    let term = cb.torque_n_m(theta);
                    let g = gravity_torque(theta, tau, w, r, rotation);
                    assert!(
                        (term + g).abs() < 1e-6 * w * r,
                        "{rotation:?} tau {tau} theta {theta}: {term} vs {g}"
                    );
                    if term < best.0 {
                        best = (term, theta);
                    }
                }
                let expected = (90.0 - tau).rem_euclid(360.0);
                assert!(
                    (best.1 - expected).abs() < 0.11,
                    "{rotation:?} tau {tau}: at {}",
                    best.1
                );
                assert!((best.0 + w * r).abs() < 1e-6 * w * r);
            }
        }
    }

    #[test]
    fn the_counterbalance_components_give_back_its_moment_and_offset() {
        for (m, tau) in [(80_000.0, 0.0), (80_000.0, -24.0), (5.0, 179.0)] {
            let cb = Counterbalance::new(m, tau).unwrap();
            let (a, b) = cb.components();
            let back = Counterbalance::from_components(a, b).unwrap();
            assert!((back.max_moment_n_m() - m).abs() < 1e-9 * m);
            assert!((back.offset_deg() - tau).abs() < 1e-9);
            for theta in [0.0, 33.0, 250.0] {
                let r = f64::to_radians(theta);
                assert!((cb.torque_n_m(theta) + a * r.sin() + b * r.cos()).abs() < 1e-9 * m);
            }
        }
        let e = Counterbalance::new(-1.0, 0.0).unwrap_err();
        assert_eq!(e.field, "counterbalance.max_moment_n_m");
        let e = Counterbalance::new(1.0, 400.0).unwrap_err();
        assert_eq!(e.field, "counterbalance.offset_deg");
    }

    #[test]
    fn the_table_gives_the_cards_load_at_every_15_deg_and_the_torque_factor_at_the_angle() {
        // A load linear in the crank angle within each step is interpolated
        // exactly; the samples start off the table's angles.
        let u = table1(LeverClass::I, Rotation::Clockwise);
        let n = 500;
        let angles: Vec<f64> = (0..n).map(|i| 3.3 + 360.0 * i as f64 / n as f64).collect();
        let load = |a: f64| 40_000.0 + 9_000.0 * (a.to_radians()).sin();
        let loads: Vec<f64> = angles.iter().map(|a| load(*a)).collect();
        let card = Card::new(loads, angles, None).unwrap();
        let cb = Counterbalance::new(60_000.0, 10.0).unwrap();
        let table = torque_table(&u, &card, &cb, None);
        assert_eq!(table.len(), 24);
        for (k, row) in table.iter().enumerate() {
            assert_eq!(row.crank_angle_deg, 15.0 * k as f64);
            // Linear interpolation of a sine over 0.72 deg.
            assert!(
                (row.polished_rod_load_n - load(row.crank_angle_deg)).abs() < 1.0,
                "{row:?}"
            );
            assert_eq!(row.torque_factor_m, u.torque_factor(row.crank_angle_deg));
            let want = row.torque_factor_m * (row.polished_rod_load_n - 1_500.0)
                + cb.torque_n_m(row.crank_angle_deg);
            assert!((row.net_torque_n_m - want).abs() < 1e-9 * want.abs().max(1.0));
        }
    }

    #[test]
    fn the_position_rises_by_the_torque_factor_times_the_crank_angle() {
        for class in LeverClass::BOTH {
            let u = table1(class, Rotation::Counterclockwise);
            let h = 0.01;
            for i in 0..36 {
                let a = 10.0 * i as f64 + 1.0;
                let ds = (u.position(a + h) - u.position(a - h)) / (2.0 * h.to_radians());
                assert!((ds - u.torque_factor(a)).abs() < 1e-6, "{class:?} {a}");
            }
            let stroke = u.motion().stroke_length();
            let top = (0..3600).map(|i| u.position(0.1 * i as f64)).fold(0.0, f64::max);
            assert!(
                (top - stroke).abs() < 1e-4 && stroke > metres(100.0),
                "{top} {stroke}"
            );
        }
    }
}
