//! What changed on a well between two of its identifications: the
//! lengths (a crank pin moved to another hole, or the unit is not the one
//! it was), the crank-angle sensor's frame (re-mounted or replaced), the
//! tilt sensor's sign and the lever class, the counterbalance (weights
//! moved), the drive ratio (sheaves changed) and, since the well's first
//! job, the gear reducer's loading.
//!
//! Every numeric test compares the difference of two independent
//! estimates with the sum of their covariances, and calls it a change when
//! the tail probability of the statistic under "nothing moved" is below
//! [`SIGNIFICANCE`] (0.27 %, the two-sided tail of three standard errors):
//! - the lengths `x = [L, P, H, L_B]` (R is R_m in both, so it carries no
//!   information of its own): `chi^2 = d^T (C_1 + C_2)^-1 d` with
//!   `d = x_2 - x_1`, 4 degrees of freedom. The declared uncertainty of
//!   R_m scales both records' lengths alike (the same measurement of the
//!   same crank), so for an unchanged R_m its share
//!   (`x_i x_j sigma_R^2 / R^2`, [`crate::identify::uncertainty`]) is taken
//!   out of both covariances: it cannot make them differ.
//! - A crank pin moved to another hole with R_m left unchanged scales all
//!   four lengths by one factor `s = R_old / R_new` (every angle of the
//!   model is unchanged when all five lengths are scaled together, and
//!   the identification holds R at R_m). The one-factor model
//!   `x_2 = s x_1` is fitted by generalised least squares with the
//!   covariance `s^2 C_1 + C_2`; when its residual chi^2 (3 degrees of
//!   freedom) passes at the same significance, the change is explained by
//!   a crank radius of `R_m / s`, reported with its standard error (from
//!   that of `s` and the declared one of R_m) and 95 % interval.
//! - The crank-angle reading at the horsehead's bottom: `z = d / sqrt(se_1^2
//!   + se_2^2)`, `d` wrapped to (-180, 180] deg, two-sided.
//! - The counterbalance fitted from motor power: M and tau, each by its
//!   standard error (which holds the identified lengths' share), their
//!   squares summed, 2 degrees of freedom.
//! - The counterbalance's moment that the `load` method implies (a crank
//!   angle found from the polished-rod load,
//!   [`crate::sensorless::load::Counterbalance`]): `z = d / sqrt(se_1^2 +
//!   se_2^2)` beyond [`crate::sensorless::load::DECLARED_MOMENT_Z`] rather
//!   than at [`SIGNIFICANCE`], since its errors have longer tails than a
//!   normal's (docs/crank-angle.md).
//! - The drive ratio that the motor's speed or power measured (motor
//!   turns per crank turn over the beam angle's period or the switch's
//!   firings): `z = d / sqrt(se_1^2 + se_2^2)`, two-sided, and more than
//!   [`DRIVE_RATIO_FRACTION`] apart, since the belts' slip moves it a
//!   little with the load while a sheave of another size moves it more.
//! - The gearbox loading (% of the rating) against the well's first job:
//!   one-sided (only growth is reported), `z = d / sqrt(se_1^2 + se_2^2)`
//!   with the loading's standard error that of the larger extreme.
//!
//! The rotation, the tilt sign and the lever class are discrete: a change
//! of one estimated (or declared) in both records is reported as found,
//! without a tail probability.
//!
//! Under "nothing moved", each numeric kind is a false alarm with
//! probability [`SIGNIFICANCE`] if the intervals are right; the tests hold
//! that on repeat records of unchanged simulated units.

use nalgebra::{Matrix4, Vector4};

use crate::identify::{Identification, Quality, Source, Verdict};
use crate::model::Rotation;
use crate::torque::peak::Extreme;
use crate::torque::TorqueAnalysis;
use crate::unit_library::chi_square_tail;

/// The tail probability below which a difference is a change: 0.27 %, the
/// two-sided tail of three standard errors of a normal variable.
pub const SIGNIFICANCE: f64 = 0.0027;

/// The two-sided 95 % quantile of the standard normal distribution, for
/// the intervals reported.
const Z_95: f64 = crate::identify::uncertainty::Z_95;

/// One identification of a well as the comparison sees it.
#[derive(Debug, Clone, Copy)]
pub struct Snapshot<'a> {
    /// The identification.
    pub identification: &'a Identification,
    /// The torque analysis of its load channel, if it had one.
    pub torque: Option<&'a TorqueAnalysis>,
    /// Whether the crank angle was measured (not found from the motor's
    /// speed or power, or from time): a crank angle found from another
    /// channel starts at an arbitrary reading per record, so its frame
    /// says nothing of the sensor's mounting, and its lengths carry
    /// errors of another kind.
    pub crank_measured: bool,
    /// The counterbalance's maximum moment (N m) and its standard error
    /// that the `load` method's fit implies, when the crank angle was
    /// found by it.
    pub implied_moment_n_m: Option<(f64, f64)>,
    /// The drive ratio (motor turns per crank turn) and its standard error
    /// that the record measured, when its crank angle was found from the
    /// motor's speed or power with the ratio not declared.
    pub drive_ratio: Option<(f64, f64)>,
}

impl Snapshot<'_> {
    /// Whether the lengths were identified with their covariance: the
    /// least an earlier record needs to be compared with.
    pub fn lengths_identified(&self) -> bool {
        self.identification
            .uncertainty
            .as_ref()
            .is_some_and(|u| u.is_finite() && u.length_covariance.is_some())
    }

    /// Whether the record can take part in a comparison: its lengths
    /// identified with their covariance, and its verdict not `poor` (whose
    /// lengths are not to be used, and whose intervals need not hold them:
    /// a crank angle taken at constant speed puts the lengths far outside
    /// theirs).
    pub fn usable(&self) -> bool {
        self.lengths_identified() && self.identification.quality.verdict != Verdict::Poor
    }

    /// Whether `earlier` can be compared with this one: both
    /// [`Snapshot::usable`], both crank angles of the same class
    /// (measured, or found from another channel).
    pub fn comparable_with(&self, earlier: &Snapshot) -> bool {
        self.usable() && earlier.usable() && self.crank_measured == earlier.crank_measured
    }
}

/// What kind of change.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ChangeKind {
    /// The lengths moved beyond their combined uncertainty.
    Geometry,
    /// The crank-angle reading at the horsehead's bottom, or the rotation,
    /// moved.
    CrankFrame,
    /// The tilt sensor's sign flipped.
    TiltSign,
    /// The lever class changed.
    LeverClass,
    /// The counterbalance's moment or offset moved.
    Counterbalance,
    /// The drive ratio the motor's channel measured moved.
    DriveRatio,
    /// The gearbox loading grew since the well's first job.
    Loading,
}

impl ChangeKind {
    /// The name used in the API.
    pub fn as_str(self) -> &'static str {
        match self {
            ChangeKind::Geometry => "geometry",
            ChangeKind::CrankFrame => "crank_frame",
            ChangeKind::TiltSign => "tilt_sign",
            ChangeKind::LeverClass => "lever_class",
            ChangeKind::Counterbalance => "counterbalance",
            ChangeKind::DriveRatio => "drive_ratio",
            ChangeKind::Loading => "loading",
        }
    }

    /// Parses [`ChangeKind::as_str`].
    pub fn parse(s: &str) -> Option<Self> {
        [
            ChangeKind::Geometry,
            ChangeKind::CrankFrame,
            ChangeKind::TiltSign,
            ChangeKind::LeverClass,
            ChangeKind::Counterbalance,
            ChangeKind::DriveRatio,
            ChangeKind::Loading,
        ]
        .into_iter()
        .find(|k| k.as_str() == s)
    }

    /// Whether a change of this kind makes the verdict at least
    /// questionable: the lengths or the class the result reports are not
    /// the ones of the unit's earlier records, so one of them is wrong.
    pub fn questions_the_result(self) -> bool {
        matches!(self, ChangeKind::Geometry | ChangeKind::LeverClass)
    }
}

/// One quantity that moved (or took part in a test that found a change).
#[derive(Debug, Clone, PartialEq)]
pub struct Moved {
    /// Its name in the API (`link_length_m`, `bdc_reading_deg`, ...).
    pub name: &'static str,
    /// The earlier record's value (for a discrete quantity, 1 or -1, or
    /// the class number).
    pub before: f64,
    /// This record's value.
    pub after: f64,
    /// `after - before` (angles wrapped to (-180, 180] deg).
    pub difference: f64,
    /// The difference's standard error, `sqrt(se_1^2 + se_2^2)`; absent
    /// for a discrete quantity.
    pub std_error: Option<f64>,
    /// The difference in standard errors; absent for a discrete quantity
    /// or a zero standard error.
    pub std_errors: Option<f64>,
}

impl Moved {
    /// Every name a moved quantity has, for reading one back.
    pub const NAMES: [&'static str; 12] = [
        "link_length_m",
        "base_length_m",
        "height_m",
        "rear_arm_m",
        "bdc_reading_deg",
        "rotation",
        "beam_sign",
        "lever_class",
        "max_moment_n_m",
        "offset_deg",
        "drive_ratio",
        "loading_percent",
    ];

    /// The name of [`Moved::NAMES`] equal to `s`.
    pub fn name_of(s: &str) -> Option<&'static str> {
        Self::NAMES.into_iter().find(|n| *n == s)
    }
}

/// The crank radius that explains lengths moved together by one factor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CrankRadiusFinding {
    /// The factor `s` of `x_2 = s x_1`.
    pub scale: f64,
    /// Its standard error.
    pub scale_std_error: f64,
    /// The residual chi^2 of the one-factor model (3 degrees of freedom).
    pub residual_chi_square: f64,
    /// Its tail probability.
    pub residual_p_value: f64,
    /// The declared crank radius R_m (m) of this record.
    pub declared_m: f64,
    /// `R_m / s` (m): the crank radius that explains the change.
    pub crank_radius_m: f64,
    /// Its standard error (m).
    pub std_error_m: f64,
    /// Its 95 % interval (m).
    pub interval_95_m: (f64, f64),
}

/// One change.
#[derive(Debug, Clone, PartialEq)]
pub struct Change {
    /// Its kind.
    pub kind: ChangeKind,
    /// What moved, by how much.
    pub moved: Vec<Moved>,
    /// The test statistic (chi^2, or z for one quantity); absent for a
    /// discrete change.
    pub statistic: Option<f64>,
    /// Its degrees of freedom.
    pub degrees_of_freedom: Option<usize>,
    /// The tail probability under "nothing moved", below
    /// [`SIGNIFICANCE`]; absent for a discrete change.
    pub p_value: Option<f64>,
    /// For a geometry change that one factor explains, the crank radius
    /// that would.
    pub crank_radius: Option<CrankRadiusFinding>,
    /// What it means and what to check in the field.
    pub check: String,
}

/// The changes between `earlier`, the well's last comparable job, and
/// `current`; the loading against `first`, the well's first comparable job
/// (the caller passes none when `earlier` is the first). Empty when
/// nothing changed; the caller checks [`Snapshot::comparable_with`] first.
pub fn compare(earlier: &Snapshot, current: &Snapshot, first: Option<&Snapshot>) -> Vec<Change> {
    let mut changes = Vec::new();
    let (a, b) = (earlier.identification, current.identification);
    let class_changed = match (a.lever.class, b.lever.class) {
        (Some(ca), Some(cb)) if ca != cb => {
            changes.push(Change {
                kind: ChangeKind::LeverClass,
                moved: vec![discrete("lever_class", class_number(ca), class_number(cb))],
                statistic: None,
                degrees_of_freedom: None,
                p_value: None,
                crank_radius: None,
                check: format!(
                    "The lever class was Class {} and is now Class {}: a unit does not change its class, so one \
                     of the two records is of another unit or was read the wrong way. Check the well's identifier \
                     and declare the class (unit_class) if it is known.",
                    ca.as_str(),
                    cb.as_str()
                ),
            });
            true
        }
        _ => false,
    };
    if a.lever.beam_sign != b.lever.beam_sign && known(a.lever.tilt_source) && known(b.lever.tilt_source) {
        changes.push(Change {
            kind: ChangeKind::TiltSign,
            moved: vec![discrete("beam_sign", a.lever.beam_sign, b.lever.beam_sign)],
            statistic: None,
            degrees_of_freedom: None,
            p_value: None,
            crank_radius: None,
            check: "The tilt sensor's sign flipped: it reads the beam the other way round than before. Check \
                    whether the inclinometer was re-mounted, turned, or replaced by one of the other convention; declare the sign (cycle.beam_angle_positive) if it is known."
                .into(),
        });
    }
    changes.extend(geometry(earlier, current));
    if earlier.crank_measured && current.crank_measured && !class_changed {
        changes.extend(crank_frame(a, b));
    }
    if let (Some(ta), Some(tb)) = (earlier.torque, current.torque) {
        changes.extend(counterbalance(ta, tb));
    }
    if let (Some(ma), Some(mb)) = (earlier.implied_moment_n_m, current.implied_moment_n_m) {
        changes.extend(implied_counterbalance(ma, mb));
    }
    if let (Some(na), Some(nb)) = (earlier.drive_ratio, current.drive_ratio) {
        changes.extend(drive_ratio(na, nb));
    }
    if let (Some(f), Some(tb)) = (first.and_then(|f| f.torque), current.torque) {
        changes.extend(loading(f, tb));
    }
    changes
}

/// Makes the verdict of `quality` at least questionable for each change
/// that questions the result ([`ChangeKind::questions_the_result`]),
/// with its reason; returns the reasons added.
pub fn grade(quality: &mut Quality, changes: &[Change]) -> Vec<String> {
    let mut added = Vec::new();
    for c in changes.iter().filter(|c| c.kind.questions_the_result()) {
        let reason = format!(
            "The well's {} changed since its last job: {}",
            match c.kind {
                ChangeKind::Geometry => "lengths",
                _ => "lever class",
            },
            c.check
        );
        quality.flag(Verdict::Questionable, reason.clone());
        added.push(reason);
    }
    added
}

fn known(s: Source) -> bool {
    s != Source::Undetermined
}

fn class_number(c: crate::model::LeverClass) -> f64 {
    match c {
        crate::model::LeverClass::I => 1.0,
        crate::model::LeverClass::III => 3.0,
    }
}

fn discrete(name: &'static str, before: f64, after: f64) -> Moved {
    Moved {
        name,
        before,
        after,
        difference: after - before,
        std_error: None,
        std_errors: None,
    }
}

fn numeric(name: &'static str, before: f64, after: f64, difference: f64, std_error: f64) -> Moved {
    Moved {
        name,
        before,
        after,
        difference,
        std_error: Some(std_error),
        std_errors: (std_error > 0.0).then(|| difference / std_error),
    }
}

/// The two-sided tail probability of a standard normal `z`.
fn two_sided(z: f64) -> f64 {
    libm::erfc(z.abs() / std::f64::consts::SQRT_2)
}

/// `d` wrapped to (-180, 180] deg.
fn wrap_deg(d: f64) -> f64 {
    let w = d.rem_euclid(360.0);
    if w > 180.0 {
        w - 360.0
    } else {
        w
    }
}

const LENGTH_NAMES: [&str; 4] = ["link_length_m", "base_length_m", "height_m", "rear_arm_m"];

/// `[L, P, H, L_B]` and their covariance, without the declared R_m's
/// share when `without_r` (see the module documentation).
fn lengths(id: &Identification, without_r: bool) -> Option<(Vector4<f64>, Matrix4<f64>)> {
    let u = id.uncertainty.as_ref()?;
    let cov = u.length_covariance?;
    let l = &id.linkage;
    let x = Vector4::new(l.link_length, l.base_length, l.height, l.rear_arm);
    let r = l.crank_radius;
    let sr = if without_r { u.lengths[0] } else { 0.0 };
    let c = Matrix4::from_fn(|i, j| cov[i][j] - x[i] * x[j] * sr * sr / (r * r));
    Some((x, c))
}

/// The chi^2 of the lengths' difference (4 degrees of freedom) and the
/// parts it is computed from: `x_1`, `C_1`, `x_2`, `C_2`.
type LengthTest = (f64, Vector4<f64>, Matrix4<f64>, Vector4<f64>, Matrix4<f64>);

fn length_test(earlier: &Snapshot, current: &Snapshot) -> Option<LengthTest> {
    let (a, b) = (earlier.identification, current.identification);
    let (ra, rb) = (a.linkage.crank_radius, b.linkage.crank_radius);
    let sr = |id: &Identification| id.uncertainty.as_ref().map_or(0.0, |u| u.lengths[0]);
    // The same declared R_m and uncertainty: the same measurement.
    let same_r = ra == rb && sr(a) == sr(b);
    let (x1, c1) = lengths(a, same_r)?;
    let (x2, c2) = lengths(b, same_r)?;
    let d = x2 - x1;
    let chol = (c1 + c2).cholesky()?;
    let chi2 = d.dot(&chol.solve(&d));
    chi2.is_finite().then_some((chi2, x1, c1, x2, c2))
}

/// The chi^2 of the difference of the lengths `[L, P, H, L_B]` of two
/// records (4 degrees of freedom; see the module documentation), whether
/// or not it makes a change: under "nothing moved" its mean is 4.
pub fn length_chi_square(earlier: &Snapshot, current: &Snapshot) -> Option<f64> {
    length_test(earlier, current).map(|t| t.0)
}

fn geometry(earlier: &Snapshot, current: &Snapshot) -> Option<Change> {
    let (a, b) = (earlier.identification, current.identification);
    let (ra, rb) = (a.linkage.crank_radius, b.linkage.crank_radius);
    let sr = |id: &Identification| id.uncertainty.as_ref().map_or(0.0, |u| u.lengths[0]);
    let (chi2, x1, c1, x2, c2) = length_test(earlier, current)?;
    let p = chi_square_tail(chi2, 4);
    if p >= SIGNIFICANCE {
        return None;
    }
    let d = x2 - x1;
    let c = c1 + c2;
    let moved = (0..4)
        .map(|i| numeric(LENGTH_NAMES[i], x1[i], x2[i], d[i], c[(i, i)].max(0.0).sqrt()))
        .collect();
    let finding = one_factor(&x1, &c1, &x2, &c2).map(|(s, se_s, r2)| {
        let declared = rb;
        let radius = declared / s;
        let se = ((sr(b) / s).powi(2) + (declared * se_s / (s * s)).powi(2)).sqrt();
        CrankRadiusFinding {
            scale: s,
            scale_std_error: se_s,
            residual_chi_square: r2,
            residual_p_value: chi_square_tail(r2, 3),
            declared_m: declared,
            crank_radius_m: radius,
            std_error_m: se,
            interval_95_m: (radius - Z_95 * se, radius + Z_95 * se),
        }
    });
    let r_note = if ra != rb {
        format!(" The declared crank radius changed too, from {ra:.3} m to {rb:.3} m.")
    } else {
        String::new()
    };
    let check = match &finding {
        Some(f) => format!(
            "The lengths moved together by a factor of {:.4} (+- {:.4}): what the identification gives when the \
             declared crank radius ({:.3} m) no longer matches the crank. Was the crank pin moved to another \
             hole? A crank radius of {:.3} m (95 % interval {:.3} to {:.3} m) explains the change: check the \
             hole the pin is in and declare its radius as crank_radius_m.{r_note}",
            f.scale, f.scale_std_error, f.declared_m, f.crank_radius_m, f.interval_95_m.0, f.interval_95_m.1
        ),
        None => format!(
            "The lengths moved beyond their uncertainty (chi^2 {chi2:.1} on 4 degrees of freedom), and not by one \
             factor as a moved crank pin would move them. Check that the record is of this well's unit, that \
             the sensors are the ones the earlier jobs had and are mounted as then, and whether the unit was \
             rebuilt or replaced.{r_note}"
        ),
    };
    Some(Change {
        kind: ChangeKind::Geometry,
        moved,
        statistic: Some(chi2),
        degrees_of_freedom: Some(4),
        p_value: Some(p),
        crank_radius: finding,
        check,
    })
}

/// The one-factor model `x_2 = s x_1` by generalised least squares with
/// the covariance `s^2 C_1 + C_2` (iterated, as it depends on s): `s`, its
/// standard error and the residual chi^2, if the model fits at
/// [`SIGNIFICANCE`] and `s` differs from 1 at it too.
fn one_factor(
    x1: &Vector4<f64>,
    c1: &Matrix4<f64>,
    x2: &Vector4<f64>,
    c2: &Matrix4<f64>,
) -> Option<(f64, f64, f64)> {
    let mut s = x1.dot(x2) / x1.dot(x1);
    let mut se = f64::NAN;
    let mut residual = f64::NAN;
    for _ in 0..5 {
        let chol = (c1 * (s * s) + c2).cholesky()?;
        let wx1 = chol.solve(x1);
        let info = x1.dot(&wx1);
        s = wx1.dot(x2) / info;
        se = info.recip().sqrt();
        let r = x2 - x1 * s;
        residual = r.dot(&chol.solve(&r));
    }
    let fits = residual.is_finite() && chi_square_tail(residual, 3) >= SIGNIFICANCE;
    let moved = two_sided((s - 1.0) / se) < SIGNIFICANCE;
    (fits && moved && s > 0.0).then_some((s, se, residual))
}

fn crank_frame(a: &Identification, b: &Identification) -> Vec<Change> {
    let (fa, fb) = (a.unit_frame(), b.unit_frame());
    let se = |id: &Identification| id.uncertainty.as_ref().map_or(0.0, |u| u.bdc_reading_deg);
    let mut out = Vec::new();
    if fa.rotation != fb.rotation && a.rotation_estimated == b.rotation_estimated {
        let sign = |r: Rotation| if r == Rotation::Clockwise { 1.0 } else { -1.0 };
        out.push(Change {
            kind: ChangeKind::CrankFrame,
            moved: vec![discrete("rotation", sign(fa.rotation), sign(fb.rotation))],
            statistic: None,
            degrees_of_freedom: None,
            p_value: None,
            crank_radius: None,
            check: format!(
                "The crank-angle readings now increase {} (seen with the well on the right), {} before: the \
                 crank-angle sensor was re-mounted the other way round or replaced, or the motor now turns the \
                 crank the other way. Check the sensor's mounting and the unit's direction of rotation.",
                fb.rotation.as_str(),
                fa.rotation.as_str()
            ),
        });
        return out;
    }
    let total = se(a).hypot(se(b));
    if !(total > 0.0 && total.is_finite()) {
        // Both declared: the caller's statement, not a finding.
        return out;
    }
    let d = wrap_deg(fb.bdc_reading_deg - fa.bdc_reading_deg);
    let z = d / total;
    let p = two_sided(z);
    if p < SIGNIFICANCE {
        out.push(Change {
            kind: ChangeKind::CrankFrame,
            moved: vec![numeric("bdc_reading_deg", fa.bdc_reading_deg, fb.bdc_reading_deg, d, total)],
            statistic: Some(z),
            degrees_of_freedom: Some(1),
            p_value: Some(p),
            crank_radius: None,
            check: format!(
                "The crank-angle reading at the horsehead's bottom moved by {d:.1} deg (from {:.1} to {:.1} deg, \
                 {:.1} standard errors): the crank-angle sensor was re-mounted, slipped on its shaft, or was \
                 replaced. Check its mounting; declare the new reading (cycle.crank_angle_at_bdc_deg) if it \
                 stays.",
                fa.bdc_reading_deg,
                fb.bdc_reading_deg,
                z.abs()
            ),
        });
    }
    out
}

/// M, tau and their standard errors, of a counterbalance fitted from
/// motor power. The standard errors carry the identified lengths' share
/// (the delta method of [`crate::torque::analyse_record`]), which the
/// fit's covariance of `(M cos tau, M sin tau)` does not, and which
/// dominates on a long record; so M and tau are tested each by its own
/// standard error, their squares summed (2 degrees of freedom).
fn fitted_counterbalance(t: &TorqueAnalysis) -> Option<(f64, f64, f64, f64)> {
    let f = t.counterbalance.fit.as_ref()?;
    Some((
        f.counterbalance.max_moment_n_m(),
        f.counterbalance.offset_deg(),
        f.std_error_moment_n_m,
        f.std_error_offset_deg,
    ))
}

fn counterbalance(a: &TorqueAnalysis, b: &TorqueAnalysis) -> Option<Change> {
    let (ma, ta, sma, sta) = fitted_counterbalance(a)?;
    let (mb, tb, smb, stb) = fitted_counterbalance(b)?;
    let (se_m, se_t) = (sma.hypot(smb), sta.hypot(stb));
    if !(se_m > 0.0 && se_t > 0.0) {
        return None;
    }
    let chi2 = ((mb - ma) / se_m).powi(2) + (wrap_deg(tb - ta) / se_t).powi(2);
    let p = chi_square_tail(chi2, 2);
    if !(chi2.is_finite() && p < SIGNIFICANCE) {
        return None;
    }
    let dm = mb - ma;
    let dt = wrap_deg(tb - ta);
    Some(Change {
        kind: ChangeKind::Counterbalance,
        moved: vec![
            numeric("max_moment_n_m", ma, mb, dm, se_m),
            numeric("offset_deg", ta, tb, dt, se_t),
        ],
        statistic: Some(chi2),
        degrees_of_freedom: Some(2),
        p_value: Some(p),
        crank_radius: None,
        check: format!(
            "The counterbalance fitted from the motor's power moved: its moment by {dm:.0} N m ({:.1} %), its \
             offset by {dt:.1} deg. Were the counterweights moved, added or removed? Check their positions on \
             the cranks against the last record; if they were not touched, check the motor's power channel and \
             the drive.",
            100.0 * dm / ma
        ),
    })
}

/// The counterbalance's moment the `load` method implied, `(M, se)` before
/// and after: a change beyond
/// [`crate::sensorless::load::DECLARED_MOMENT_Z`] standard errors of the
/// difference and [`crate::sensorless::load::DECLARED_MOMENT_FRACTION`] of
/// the moment ([`crate::sensorless::load::moments_apart`]). Its p-value is
/// the normal tail's, which its long tails make an underestimate; the
/// threshold allows for them.
fn implied_counterbalance((ma, sa): (f64, f64), (mb, sb): (f64, f64)) -> Option<Change> {
    let se = sa.hypot(sb);
    let dm = mb - ma;
    let z = dm / se;
    if !(se > 0.0 && crate::sensorless::load::moments_apart(mb, ma, se)) {
        return None;
    }
    Some(Change {
        kind: ChangeKind::Counterbalance,
        moved: vec![numeric("max_moment_n_m", ma, mb, dm, se)],
        statistic: Some(z * z),
        degrees_of_freedom: Some(1),
        p_value: Some(chi_square_tail(z * z, 1)),
        crank_radius: None,
        check: format!(
            "The counterbalance the polished-rod load implies moved: its moment by {dm:.0} N m ({:.1} %). Were \
             the counterweights moved, added or removed? Check their positions on the cranks against the last \
             record and update the declared counterbalance; if they were not touched, check the load cell.",
            100.0 * dm / ma
        ),
    })
}

/// The least relative change of the drive ratio that is reported: the
/// belts' slip, which the ratio measured over the crank's turns includes,
/// moves it with the load by a fraction of this, while the next size of a
/// motor's sheave (half an inch on a sheave of 6 to 16 inches) moves it by
/// 3 % to 8 %.
pub const DRIVE_RATIO_FRACTION: f64 = 0.02;

fn drive_ratio((na, sa): (f64, f64), (nb, sb): (f64, f64)) -> Option<Change> {
    let se = sa.hypot(sb);
    let d = nb - na;
    let z = d / se;
    let p = two_sided(z);
    let material = d.abs() > DRIVE_RATIO_FRACTION * na;
    (se > 0.0 && p < SIGNIFICANCE && material).then(|| Change {
        kind: ChangeKind::DriveRatio,
        moved: vec![numeric("drive_ratio", na, nb, d, se)],
        statistic: Some(z),
        degrees_of_freedom: Some(1),
        p_value: Some(p),
        crank_radius: None,
        check: format!(
            "The drive ratio was {na:.2} motor turns per crank turn and is now {nb:.2} ({:+.1} %): the sheaves, \
             the belts or the gear reducer were changed, which changes the strokes per minute at the same \
             motor speed. Check the sheaves' sizes against the well's records of them.",
            100.0 * d / na
        ),
    })
}

/// The loading (%) and its standard error: that of the larger extreme.
/// With `quadratic`, each extreme as the quadratic over +-10 deg measured
/// it, where a corner's fit replaced it (`torque::peak::Corner`).
fn loading_of(t: &TorqueAnalysis, quadratic: bool) -> Option<(f64, f64)> {
    let l = t.loading.as_ref()?;
    if !(l.rating_n_m > 0.0 && l.loading_percent.is_finite()) {
        return None;
    }
    let measure = |e: &Extreme| match (&e.corner, quadratic) {
        (Some(c), true) => (c.quadratic_n_m, c.quadratic_std_error_n_m),
        _ => (e.net_torque_n_m, e.std_error_n_m),
    };
    let ((peak, peak_se), (minimum, minimum_se)) = (measure(&t.peak), measure(&t.minimum));
    let (larger, se) = if peak >= -minimum {
        (peak, peak_se)
    } else {
        (-minimum, minimum_se)
    };
    let (percent, se) = (100.0 * larger / l.rating_n_m, 100.0 * se / l.rating_n_m);
    (percent.is_finite() && se.is_finite()).then_some((percent, se))
}

fn loading(first: &TorqueAnalysis, current: &TorqueAnalysis) -> Option<Change> {
    // A net torque with the rotary inertia's term and one without are
    // different quantities: a first job analysed before its record's J was
    // known (declared, fitted, or implied by the load method) would read
    // the term as growth.
    if first.rotary.is_some() != current.rotary.is_some() {
        return None;
    }
    // A corner that one record's noise hid and the other's did not would
    // read as a change of the estimator: such a pair is compared as the
    // quadratic measured both.
    let corners = |t: &TorqueAnalysis| (t.peak.corner.is_some(), t.minimum.corner.is_some());
    let quadratic = corners(first) != corners(current);
    let (la, sa) = loading_of(first, quadratic)?;
    let (lb, sb) = loading_of(current, quadratic)?;
    let total = sa.hypot(sb);
    if total <= 0.0 {
        return None;
    }
    let d = lb - la;
    let z = d / total;
    // One-sided: only growth is reported.
    let p = 0.5 * libm::erfc(z / std::f64::consts::SQRT_2);
    (p < SIGNIFICANCE).then(|| Change {
        kind: ChangeKind::Loading,
        moved: vec![numeric("loading_percent", la, lb, d, total)],
        statistic: Some(z),
        degrees_of_freedom: Some(1),
        p_value: Some(p),
        crank_radius: None,
        check: format!(
            "The gear reducer's loading grew from {la:.0} % to {lb:.0} % of its rating since the well's first \
             job ({z:.1} standard errors). Check the counterbalance (the ideal one is in the torque result), the \
             fluid level and the pump's fillage, and whether the stroke or the speed was changed."
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_implied_moment_is_a_change_only_beyond_six_standard_errors_of_the_difference() {
        // se of the difference 500 hypot 500 = 707 N m: 6 of them 4243.
        assert!(implied_counterbalance((50_000.0, 500.0), (54_000.0, 500.0)).is_none());
        let c = implied_counterbalance((50_000.0, 500.0), (54_500.0, 500.0)).expect("a change");
        assert_eq!(c.kind, ChangeKind::Counterbalance);
        let m = &c.moved[0];
        assert_eq!(
            (m.name, m.before, m.after),
            ("max_moment_n_m", 50_000.0, 54_500.0)
        );
        assert!((m.std_errors.unwrap() - 4_500.0 / 500f64.hypot(500.0)).abs() < 1e-12);
        assert!(c.check.contains("9.0 %"), "{}", c.check);
        assert!(implied_counterbalance((50_000.0, 0.0), (60_000.0, 0.0)).is_none());
    }

    #[test]
    fn an_implied_moment_within_one_percent_is_no_change_however_small_its_standard_errors() {
        // 0.9 % apart at 90 standard errors: the precision of a record of
        // little noise, not moved counterweights.
        assert!(implied_counterbalance((50_000.0, 3.5), (50_450.0, 3.5)).is_none());
        assert!(implied_counterbalance((50_000.0, 3.5), (50_550.0, 3.5)).is_some());
    }

    #[test]
    fn a_drive_ratio_is_a_change_beyond_three_standard_errors_and_two_percent() {
        // A motor sheave of 10 in replaced by one of 10.5 in: 5 % fewer
        // motor turns a crank turn.
        let c = drive_ratio((166.3, 0.01), (158.4, 0.012)).expect("a change");
        assert_eq!(c.kind, ChangeKind::DriveRatio);
        let m = &c.moved[0];
        assert_eq!((m.name, m.before, m.after), ("drive_ratio", 166.3, 158.4));
        assert!(c.check.contains("-4.8 %"), "{}", c.check);
        assert!(c.p_value.unwrap() < SIGNIFICANCE);
        // 1.5 % at hundreds of standard errors: the belts' slip.
        assert!(drive_ratio((166.3, 0.01), (168.8, 0.01)).is_none());
        // 5 % within the noise of two poorly pinned ratios.
        assert!(drive_ratio((166.3, 4.0), (158.0, 4.0)).is_none());
        assert!(drive_ratio((166.3, 0.0), (158.0, 0.0)).is_none());
    }

    #[test]
    fn an_angle_difference_is_wrapped_to_the_half_turn_either_side() {
        assert_eq!(wrap_deg(350.0), -10.0);
        assert_eq!(wrap_deg(-350.0), 10.0);
        assert_eq!(wrap_deg(180.0), 180.0);
        assert_eq!(wrap_deg(30.0), 30.0);
    }

    #[test]
    fn every_name_a_change_gives_can_be_read_back() {
        let src = include_str!("changes.rs");
        let (code, _) = src.split_at(src.find("#[cfg(test)]").unwrap());
        let quoted = code
            .split("discrete(\"")
            .skip(1)
            .chain(code.split("numeric(\"").skip(1));
        for q in quoted {
            let name = &q[..q.find('"').unwrap()];
            assert_eq!(Moved::name_of(name), Some(name), "{name}");
        }
        for n in LENGTH_NAMES {
            assert_eq!(Moved::name_of(n), Some(n));
        }
    }

    #[test]
    fn three_standard_errors_are_the_significance() {
        assert!((two_sided(3.0) - SIGNIFICANCE).abs() < 1e-5);
    }

    #[test]
    fn one_factor_fits_lengths_scaled_together_and_not_lengths_moved_apart() {
        let x1 = Vector4::new(3.4, 4.424, 3.47, 2.745);
        let c = Matrix4::from_diagonal(&Vector4::repeat(1e-6));
        let scaled = x1 * 1.1;
        let (s, _, r) = one_factor(&x1, &c, &scaled, &c).unwrap();
        assert!((s - 1.1).abs() < 1e-9 && r < 1e-9, "{s} {r}");
        let mut apart = x1;
        apart[1] += 0.1;
        assert!(one_factor(&x1, &c, &apart, &c).is_none());
    }
}
