//! A number as an error message shows it back to its sender.
//!
//! Rust's `Display` for `f64` writes every digit of its shortest exact
//! form, so a value such as `1e300` comes back as three hundred digits.
//! Messages show such values in exponent form instead, as the sender most
//! likely wrote them; values of everyday size are shown as `Display` does.

use std::fmt;

/// `f64` shown in a message: plain between 1e-6 and 1e15 (and 0), in
/// exponent form beyond.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shown(pub f64);

impl fmt::Display for Shown {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let a = self.0.abs();
        if !self.0.is_finite() || a == 0.0 || (1e-6..1e15).contains(&a) {
            write!(f, "{}", self.0)
        } else {
            write!(f, "{:e}", self.0)
        }
    }
}

/// [`Shown`] of a field borrowed in an error's format arguments.
pub fn shown(v: &f64) -> Shown {
    Shown(*v)
}

#[cfg(test)]
mod tests {
    use super::Shown;

    #[test]
    fn values_of_everyday_size_are_shown_as_written_and_extreme_ones_in_exponent_form() {
        let cases = [
            (0.0, "0"),
            (-3.25, "-3.25"),
            (1150.0, "1150"),
            (0.000_002, "0.000002"),
            (123_456_789_012.0, "123456789012"),
            (1e300, "1e300"),
            (-1.5e308, "-1.5e308"),
            (2.5e-9, "2.5e-9"),
            (f64::INFINITY, "inf"),
        ];
        for (v, want) in cases {
            assert_eq!(Shown(v).to_string(), want, "{v:e}");
        }
    }
}
