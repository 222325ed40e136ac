//! The five lengths of the four-bar linkage (paper section 2.1, Fig 1) and
//! the check that they make a working unit.

use std::fmt;
use std::ops::RangeInclusive;

use super::units;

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

/// The names of the five lengths, in the order of [`Linkage::to_vector`].
pub const LENGTH_NAMES: [&str; 5] = ["crank_radius", "link_length", "base_length", "height", "rear_arm"];

impl Linkage {
    /// The unit of the paper's Table 1 (its front arm, 3.640 m, is in
    /// [`PumpingUnit::TABLE1`]).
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

    /// Horizontal distance I from the beam pivot to the crank centre,
    /// `sqrt(P^2 - H^2)` (API 11E's I), 0 if `H >= P`.
    pub fn horizontal_offset(&self) -> f64 {
        let (p, h) = (self.base_length, self.height);
        (p * p - h * h).max(0.0).sqrt()
    }

    /// Checks that the linkage assembles and that the crank turns a full circle.
    ///
    /// With the base rod P as the frame, the crank R must be the shortest link
    /// and satisfy Grashof's condition strictly: `R + P < L + L_B`,
    /// `R + L < P + L_B` and `R + L_B < P + L`. These are exactly the conditions
    /// for the triangle O-A-B to close for every crank angle.
    pub fn check(&self) -> Result<(), GeometryError> {
        for (name, value) in LENGTH_NAMES.iter().zip(self.to_vector()) {
            if !value.is_finite() {
                return Err(GeometryError::NotFinite { parameter: name });
            }
        }
        for (name, value) in LENGTH_NAMES.iter().zip(self.to_vector()) {
            if *name != "height" && value <= 0.0 {
                return Err(GeometryError::NotPositive {
                    parameter: name,
                    value,
                });
            }
        }
        let (p, h) = (self.base_length, self.height);
        if h < 0.0 || h >= p {
            return Err(GeometryError::Height {
                height: h,
                base_length: p,
            });
        }
        for (rule, lhs, rhs) in self.grashof() {
            if lhs >= rhs {
                return Err(GeometryError::NotCrankRocker { rule, lhs, rhs });
            }
        }
        Ok(())
    }

    /// The three Grashof conditions `(rule, lhs, rhs)`, each holding when
    /// `lhs < rhs`.
    pub fn grashof(&self) -> [(&'static str, f64, f64); 3] {
        let Linkage {
            crank_radius: r,
            link_length: l,
            base_length: p,
            rear_arm: lb,
            ..
        } = *self;
        [
            (GRASHOF_RULES[0].0, r + p, l + lb),
            (GRASHOF_RULES[1].0, r + l, p + lb),
            (GRASHOF_RULES[2].0, r + lb, p + l),
        ]
    }

    /// How far the linkage is from working, in metres: 0 for a linkage that
    /// passes [`Linkage::check`], else the sum of the violations of the
    /// Grashof conditions and of `0 <= H < P`. Lets a search be steered back
    /// towards units that can exist.
    pub fn violation(&self) -> f64 {
        if self.to_vector().iter().any(|x| !x.is_finite()) {
            return f64::INFINITY;
        }
        let mut v: f64 = self
            .grashof()
            .iter()
            .map(|(_, lhs, rhs)| (lhs - rhs).max(0.0))
            .sum();
        v += (self.height - self.base_length).max(0.0) + (-self.height).max(0.0);
        for x in self.to_vector() {
            if x <= 0.0 {
                v += -x + 1.0;
            }
        }
        if v == 0.0 && self.check().is_err() {
            // Exactly on a boundary (e.g. H == P): not working, however little.
            v = f64::MIN_POSITIVE;
        }
        v
    }
}

/// The three Grashof conditions of [`Linkage::grashof`], in the paper's
/// symbols and in API 11E letters (R, P = L, K = P, C = L_B).
pub const GRASHOF_RULES: [(&str, &str); 3] = [
    ("R + P < L + L_B", "R + K < P + C"),
    ("R + L < P + L_B", "R + P < K + C"),
    ("R + L_B < P + L", "R + C < K + P"),
];

/// Shortest crank radius or other length (but H) of a unit given by its
/// dimensions (m): a tenth of the shortest crank of any real unit, and far
/// from where the model's squared lengths would underflow to zero and its
/// arithmetic give NaN.
pub const MIN_LENGTH_M: f64 = 0.01;
/// Largest crank radius of a unit given by its dimensions (m).
pub const MAX_CRANK_RADIUS_M: f64 = 10.0;
/// Largest other length of a unit given by its dimensions (m).
pub const MAX_LENGTH_M: f64 = 50.0;

/// A whole unit: the linkage and the front arm L_A (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PumpingUnit {
    /// R, L, P, H, L_B.
    pub linkage: Linkage,
    /// Front arm L_A, beam pivot to horsehead (m).
    pub front_arm: f64,
}

/// A unit's dimensions that break a rule. [`UnitError::field`] names the
/// dimension by its name in the API (e.g. `link_length_m`), or none for a
/// rule on several; the message is the rule, with the offending values.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UnitError {
    /// A length (R, L, P, L_B or L_A) shorter than any unit's or longer
    /// than the longest allowed.
    #[error("{length}")]
    LengthOutOfRange {
        /// The dimension, e.g. `rear_arm_m`.
        field: &'static str,
        /// The length and the range it is outside.
        length: LengthOutOfRange,
    },
    /// The height H negative or longer than the longest allowed.
    #[error(
        "must be between 0 and {max} m, got {shown}{hint}",
        max = MAX_LENGTH_M,
        shown = crate::shown::shown(.height_m),
        hint = .hint.as_deref().unwrap_or_default()
    )]
    HeightOutOfRange {
        /// H (m).
        height_m: f64,
        /// The unit it was plausibly given in, as a clause of the message.
        hint: Option<String>,
    },
    /// The lengths, each within its range, are not a working unit: the
    /// crank centre not below the pivot, or a crank that cannot turn a full
    /// circle ([`Linkage::check`]).
    #[error(transparent)]
    NotAWorkingUnit(#[from] GeometryError),
}

impl UnitError {
    /// The dimension that breaks the rule, by its name in the API; `None`
    /// for a rule on several.
    pub fn field(&self) -> Option<&'static str> {
        match self {
            UnitError::LengthOutOfRange { field, .. } => Some(field),
            UnitError::HeightOutOfRange { .. } | UnitError::NotAWorkingUnit(GeometryError::Height { .. }) => {
                Some("height_m")
            }
            UnitError::NotAWorkingUnit(_) => None,
        }
    }

    /// The same rule without the unit a length was plausibly given in: for
    /// lengths the service found rather than was sent, where "looks like
    /// inches" would blame the user for the fit's result.
    pub fn without_hint(mut self) -> Self {
        match &mut self {
            UnitError::LengthOutOfRange { length, .. } => length.hint = None,
            UnitError::HeightOutOfRange { hint, .. } => *hint = None,
            UnitError::NotAWorkingUnit(_) => {}
        }
        self
    }
}

impl PumpingUnit {
    /// The paper's Table 1 unit.
    pub const TABLE1: PumpingUnit = PumpingUnit {
        linkage: Linkage::TABLE1,
        front_arm: 3.640,
    };

    /// Checks every dimension's range (R in [`MIN_LENGTH_M`,
    /// `MAX_CRANK_RADIUS_M`], the other lengths in [`MIN_LENGTH_M`,
    /// `MAX_LENGTH_M`], H in [0, `MAX_LENGTH_M`]) and
    /// that the linkage works ([`Linkage::check`]).
    pub fn new(linkage: Linkage, front_arm: f64) -> Result<Self, UnitError> {
        let l = &linkage;
        let (crank, length) = (&units::PLAUSIBLE_CRANK_RADIUS_M, &units::PLAUSIBLE_LENGTH_M);
        for (field, value, max, plausible) in [
            ("crank_radius_m", l.crank_radius, MAX_CRANK_RADIUS_M, crank),
            ("link_length_m", l.link_length, MAX_LENGTH_M, length),
            ("base_length_m", l.base_length, MAX_LENGTH_M, length),
            ("rear_arm_m", l.rear_arm, MAX_LENGTH_M, length),
            ("front_arm_m", front_arm, MAX_LENGTH_M, length),
        ] {
            check_length(value, max, plausible)
                .map_err(|e| UnitError::LengthOutOfRange { field, length: e })?;
        }
        if !(l.height >= 0.0 && l.height <= MAX_LENGTH_M) {
            let hint = (l.height > MAX_LENGTH_M)
                .then(|| units::unit_hint(l.height, length))
                .flatten();
            return Err(UnitError::HeightOutOfRange {
                height_m: l.height,
                hint,
            });
        }
        linkage.check()?;
        Ok(PumpingUnit { linkage, front_arm })
    }
}

/// A length given in metres outside `[MIN_LENGTH_M, max]`: the rule it
/// breaks, with the value and, when it is too long, the unit it was
/// plausibly given in.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "must be at least {min} m and at most {max} m, got {shown}{hint}",
    min = MIN_LENGTH_M,
    shown = crate::shown::shown(.value),
    hint = .hint.as_deref().unwrap_or_default()
)]
pub struct LengthOutOfRange {
    /// The length given (m).
    pub value: f64,
    /// The largest length allowed (m).
    pub max: f64,
    /// The unit it was plausibly given in, as a clause of the message.
    pub hint: Option<String>,
}

/// Checks one length given in metres against [`MIN_LENGTH_M`] and `max`;
/// the rule broken, with the value (and the unit it was plausibly given in
/// when it is too long), otherwise.
pub fn check_length(value: f64, max: f64, plausible: &RangeInclusive<f64>) -> Result<(), LengthOutOfRange> {
    if value >= MIN_LENGTH_M && value <= max {
        return Ok(());
    }
    let hint = if value > max {
        units::unit_hint(value, plausible)
    } else {
        None
    };
    Err(LengthOutOfRange { value, max, hint })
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
    #[error("{parameter} must be greater than 0 m, got {} m", crate::shown::shown(.value))]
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

    #[test]
    fn a_unit_scaled_down_below_a_centimetre_is_refused_before_the_model_underflows() {
        let l = Linkage::TABLE1;
        // Each length alone, and the whole unit scaled to where the squares
        // of its lengths underflow: every one is named with the floor.
        for (field, tiny) in [
            (
                "crank_radius_m",
                Linkage {
                    crank_radius: 4e-299,
                    ..l
                },
            ),
            (
                "link_length_m",
                Linkage {
                    link_length: 0.009,
                    ..l
                },
            ),
            (
                "base_length_m",
                Linkage {
                    base_length: 1e-200,
                    ..l
                },
            ),
            ("rear_arm_m", Linkage { rear_arm: 0.0, ..l }),
            ("crank_radius_m", l.scaled(1e-299)),
        ] {
            let e = PumpingUnit::new(tiny, 3.64).unwrap_err();
            assert_eq!(e.field(), Some(field));
            assert!(matches!(e, UnitError::LengthOutOfRange { .. }), "{e:?}");
            assert!(
                e.to_string().starts_with("must be at least 0.01 m and at most"),
                "{e}"
            );
        }
        let e = PumpingUnit::new(l, 1e-300).unwrap_err();
        assert_eq!(e.field(), Some("front_arm_m"));
        // The floor itself is a unit's length, and a small unit (a laboratory
        // model at a tenth of Table 1) is accepted.
        assert!(PumpingUnit::new(l.scaled(0.1), 0.364).is_ok());
        assert!(check_length(MIN_LENGTH_M, MAX_LENGTH_M, &units::PLAUSIBLE_LENGTH_M).is_ok());
    }

    #[test]
    fn the_violation_is_zero_exactly_for_working_units() {
        assert_eq!(Linkage::TABLE1.violation(), 0.0);
        let mut bad = Linkage::TABLE1;
        bad.crank_radius = 3.0;
        assert!(bad.violation() > 0.0);
        let mut bad = Linkage::TABLE1;
        bad.height = bad.base_length;
        assert!(bad.violation() > 0.0);
        let mut bad = Linkage::TABLE1;
        bad.rear_arm = f64::NAN;
        assert_eq!(bad.violation(), f64::INFINITY);
    }
}
