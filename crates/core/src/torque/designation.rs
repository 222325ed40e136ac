//! API Spec 11E's designation of a pumping unit, such as `C-320D-256-120`:
//! four fields separated by dashes (Guo, Lyons and Ghalambor, *Petroleum
//! Production Engineering* (2007), p. 12/163):
//!
//! 1. the unit's type: C conventional, A air balanced, B beam balanced,
//!    M Mark II;
//! 2. the gear reducer's peak torque rating in thousands of in-lb, with D
//!    for a double-reduction reducer;
//! 3. the structure's rating, the largest polished-rod load, in hundreds of
//!    lb;
//! 4. the longest stroke, in inches.
//!
//! So C-320D-256-120 is a conventional unit with a 320,000 in-lb
//! double-reduction gearbox, a 25,600 lb structure and a 120 in stroke.

use std::fmt;
use std::str::FromStr;

use crate::identify::input::InputError;
use crate::model::{LeverClass, UnitType};

use super::units::{newton_metres, newtons, METRES_PER_INCH};

/// The field of the API that holds a designation.
pub const DESIGNATION_FIELD: &str = "api_designation";

/// Largest peak torque rating accepted (thousands of in-lb): well above the
/// largest catalogued gear reducers, so that a rating beyond it is a typing
/// error (a rating in in-lb rather than thousands, say).
pub const MAX_TORQUE_RATING_KIN_LB: f64 = 10_000.0;
/// Largest structure rating accepted (hundreds of lb): 100,000 lb.
pub const MAX_STRUCTURE_RATING_HLB: f64 = 1_000.0;
/// Longest stroke accepted (in): 50 ft.
pub const MAX_STROKE_IN: f64 = 600.0;

/// The field of a designation a rule is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DesignationPart {
    /// The designation as a whole (its count of fields).
    Whole,
    /// The first field: the unit type letter.
    UnitType,
    /// The second field: the peak torque rating and the reducer.
    PeakTorqueRating,
    /// The third field: the structure rating.
    StructureRating,
    /// The fourth field: the stroke.
    Stroke,
}

impl DesignationPart {
    /// The part in words, as an error names it.
    pub fn describe(self) -> &'static str {
        match self {
            DesignationPart::Whole => "the designation",
            DesignationPart::UnitType => "the unit type (first field)",
            DesignationPart::PeakTorqueRating => "the peak torque rating (second field)",
            DesignationPart::StructureRating => "the structure rating (third field)",
            DesignationPart::Stroke => "the stroke (fourth field)",
        }
    }
}

/// A designation that cannot be read: which part, the rule it breaks and
/// what was given.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{} {rule}, got {given:?} in {designation:?}", part.describe())]
pub struct DesignationError {
    /// The part that breaks the rule.
    pub part: DesignationPart,
    /// The rule, in words.
    pub rule: String,
    /// The offending part as given.
    pub given: String,
    /// The whole designation as given.
    pub designation: String,
}

impl From<DesignationError> for InputError {
    fn from(e: DesignationError) -> Self {
        InputError::new(DESIGNATION_FIELD, e.to_string())
    }
}

/// A validated API 11E designation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Designation {
    unit_type: UnitType,
    peak_torque_rating_kin_lb: f64,
    double_reduction: bool,
    structure_rating_hlb: f64,
    stroke_in: f64,
}

/// The letter of each type API 11E designates.
const LETTERS: [(char, UnitType); 4] = [
    ('C', UnitType::Conventional),
    ('A', UnitType::AirBalanced),
    ('B', UnitType::BeamBalanced),
    ('M', UnitType::MarkII),
];

/// Parses an unsigned decimal number of digits and at most one point:
/// no sign, exponent, `inf` or `NaN`, which `f64::from_str` would take.
fn plain_number(s: &str) -> Option<f64> {
    let digits = s.chars().filter(char::is_ascii_digit).count();
    let points = s.chars().filter(|c| *c == '.').count();
    if digits == 0 || points > 1 || digits + points != s.chars().count() {
        return None;
    }
    s.parse().ok()
}

impl Designation {
    /// Reads a designation such as `C-320D-256-120` (letters in either case,
    /// spaces around the fields ignored).
    pub fn parse(designation: &str) -> Result<Self, DesignationError> {
        let error = |part, rule: &str, given: &str| DesignationError {
            part,
            rule: rule.into(),
            given: given.into(),
            designation: designation.into(),
        };
        let fields: Vec<&str> = designation.split('-').map(str::trim).collect();
        if fields.len() != 4 {
            return Err(error(
                DesignationPart::Whole,
                "must have four fields separated by dashes, type-torque-structure-stroke such as \
                 C-320D-256-120",
                &format!("{} field(s)", fields.len()),
            ));
        }
        let letter = fields[0].to_ascii_uppercase();
        let unit_type = LETTERS
            .iter()
            .find(|(l, _)| letter.len() == 1 && letter.starts_with(*l))
            .map(|(_, t)| *t)
            .ok_or_else(|| {
                error(
                    DesignationPart::UnitType,
                    "must be one letter: C (conventional), A (air balanced), B (beam balanced) or M \
                     (Mark II)",
                    fields[0],
                )
            })?;
        let torque = fields[1].to_ascii_uppercase();
        let (number, double_reduction) = match torque.strip_suffix('D') {
            Some(n) => (n, true),
            None => (torque.as_str(), false),
        };
        let peak_torque_rating_kin_lb = plain_number(number)
            .filter(|v| *v > 0.0 && *v <= MAX_TORQUE_RATING_KIN_LB)
            .ok_or_else(|| {
                error(
                    DesignationPart::PeakTorqueRating,
                    &format!(
                        "must be a number of thousands of in-lb, above 0 and at most \
                         {MAX_TORQUE_RATING_KIN_LB}, optionally followed by D for a double-reduction \
                         gear reducer"
                    ),
                    fields[1],
                )
            })?;
        let structure_rating_hlb = plain_number(fields[2])
            .filter(|v| *v > 0.0 && *v <= MAX_STRUCTURE_RATING_HLB)
            .ok_or_else(|| {
                error(
                    DesignationPart::StructureRating,
                    &format!(
                        "must be a number of hundreds of lb (the largest polished-rod load), above 0 \
                         and at most {MAX_STRUCTURE_RATING_HLB}"
                    ),
                    fields[2],
                )
            })?;
        let stroke_in = plain_number(fields[3])
            .filter(|v| *v > 0.0 && *v <= MAX_STROKE_IN)
            .ok_or_else(|| {
                error(
                    DesignationPart::Stroke,
                    &format!("must be a number of inches, above 0 and at most {MAX_STROKE_IN}"),
                    fields[3],
                )
            })?;
        Ok(Designation {
            unit_type,
            peak_torque_rating_kin_lb,
            double_reduction,
            structure_rating_hlb,
            stroke_in,
        })
    }

    /// The unit type of the first field.
    pub fn unit_type(&self) -> UnitType {
        self.unit_type
    }

    /// The lever class of the unit type: I for C and B, III for A and M.
    pub fn class(&self) -> LeverClass {
        self.unit_type.class()
    }

    /// The gear reducer's peak torque rating (in-lb).
    pub fn peak_torque_rating_in_lb(&self) -> f64 {
        1_000.0 * self.peak_torque_rating_kin_lb
    }

    /// The gear reducer's peak torque rating (N m).
    pub fn peak_torque_rating_n_m(&self) -> f64 {
        newton_metres(self.peak_torque_rating_in_lb())
    }

    /// Whether the gear reducer is double reduction (the D).
    pub fn double_reduction(&self) -> bool {
        self.double_reduction
    }

    /// The structure rating, the largest polished-rod load (lb).
    pub fn structure_rating_lb(&self) -> f64 {
        100.0 * self.structure_rating_hlb
    }

    /// The structure rating (N).
    pub fn structure_rating_n(&self) -> f64 {
        newtons(self.structure_rating_lb())
    }

    /// The longest stroke (in).
    pub fn stroke_in(&self) -> f64 {
        self.stroke_in
    }

    /// The longest stroke (m).
    pub fn stroke_m(&self) -> f64 {
        self.stroke_in * METRES_PER_INCH
    }
}

impl FromStr for Designation {
    type Err = DesignationError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Designation::parse(s)
    }
}

impl fmt::Display for Designation {
    /// The designation as API 11E writes it, e.g. `C-320D-256-120`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let letter = LETTERS
            .iter()
            .find(|(_, t)| *t == self.unit_type)
            .map(|(l, _)| *l)
            .ok_or(fmt::Error)?;
        write!(
            f,
            "{letter}-{}{}-{}-{}",
            self.peak_torque_rating_kin_lb,
            if self.double_reduction { "D" } else { "" },
            self.structure_rating_hlb,
            self.stroke_in
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::torque::units::{NEWTONS_PER_POUND, NEWTON_METRES_PER_INCH_POUND};

    #[test]
    fn real_designations_read_as_their_type_class_and_ratings_in_oilfield_units_and_si() {
        // C-320D-256-120: the conventional unit of SLB's catalogue quoted in
        // tests/suite/api11e.rs; M-912D-365-168: Lufkin's Mark II of
        // tests/common (the AIB-DIGITAL-TWIN unit file); A-640D-365-168: an
        // air-balanced unit of the same structure and stroke.
        let cases = [
            (
                "C-320D-256-120",
                UnitType::Conventional,
                LeverClass::I,
                320_000.0,
                25_600.0,
                120.0,
            ),
            (
                "M-912D-365-168",
                UnitType::MarkII,
                LeverClass::III,
                912_000.0,
                36_500.0,
                168.0,
            ),
            (
                "A-640D-365-168",
                UnitType::AirBalanced,
                LeverClass::III,
                640_000.0,
                36_500.0,
                168.0,
            ),
        ];
        for (text, unit_type, class, torque_in_lb, structure_lb, stroke_in) in cases {
            let d = Designation::parse(text).unwrap();
            assert_eq!(d.unit_type(), unit_type, "{text}");
            assert_eq!(d.class(), class, "{text}");
            assert!(d.double_reduction());
            assert_eq!(d.peak_torque_rating_in_lb(), torque_in_lb);
            assert_eq!(d.structure_rating_lb(), structure_lb);
            assert_eq!(d.stroke_in(), stroke_in);
            assert!((d.peak_torque_rating_n_m() - torque_in_lb * NEWTON_METRES_PER_INCH_POUND).abs() < 1e-6);
            assert!((d.structure_rating_n() - structure_lb * NEWTONS_PER_POUND).abs() < 1e-9);
            assert!((d.stroke_m() - stroke_in * 0.0254).abs() < 1e-12);
            assert_eq!(d.to_string(), text);
            assert_eq!(text.parse::<Designation>().unwrap(), d);
        }
        // 320,000 in-lb is 36.155 kN m; 25,600 lb is 113.874 kN.
        let c320 = Designation::parse("C-320D-256-120").unwrap();
        assert!((c320.peak_torque_rating_n_m() - 36_155.145).abs() < 1e-3);
        assert!((c320.structure_rating_n() - 113_874.47).abs() < 1e-2);
        // A single-reduction reducer has no D; lower case and spaces are read.
        let b = Designation::parse(" b-57-89-42 ").unwrap();
        assert_eq!(b.unit_type(), UnitType::BeamBalanced);
        assert!(!b.double_reduction());
        assert_eq!(b.to_string(), "B-57-89-42");
    }

    #[test]
    fn unreadable_designations_name_the_part_that_is_wrong() {
        let cases = [
            ("C-320D-256", DesignationPart::Whole, "four fields"),
            ("C-320D-256-120-7", DesignationPart::Whole, "four fields"),
            ("X-320D-256-120", DesignationPart::UnitType, "C (conventional)"),
            ("RM-912D-427-192", DesignationPart::UnitType, "one letter"),
            (
                "C-P57D-76-54",
                DesignationPart::PeakTorqueRating,
                "thousands of in-lb",
            ),
            (
                "C-320000D-256-120",
                DesignationPart::PeakTorqueRating,
                "at most 10000",
            ),
            ("C-D-256-120", DesignationPart::PeakTorqueRating, "a number"),
            ("C-320D-0-120", DesignationPart::StructureRating, "above 0"),
            (
                "C-320D-2.5e2-120",
                DesignationPart::StructureRating,
                "hundreds of lb",
            ),
            ("C-320D-256-NaN", DesignationPart::Stroke, "inches"),
            ("C-320D-256--120", DesignationPart::Whole, "four fields"),
        ];
        for (text, part, words) in cases {
            let e = Designation::parse(text).unwrap_err();
            assert_eq!(e.part, part, "{text}: {e}");
            let message = e.to_string();
            assert!(message.contains(words), "{text}: {message}");
            assert!(message.contains(part.describe()), "{text}: {message}");
            assert!(message.contains(&format!("{text:?}")), "{text}: {message}");
            let input: InputError = e.into();
            assert_eq!(input.field, DESIGNATION_FIELD);
        }
        let e = Designation::parse("X-320D-256-120").unwrap_err();
        assert_eq!(e.given, "X");
    }
}
