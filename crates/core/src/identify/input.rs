//! The measured data of one record (paper section 2.3): beam tilt angle
//! theta, crank-angle readings, optional polished-rod displacement S,
//! optional stroke flags, the measured crank radius R_m and what the caller
//! knows of the crank-angle sensor's frame. Every rule on the input is
//! defined and checked here, once; the HTTP layer only converts into these
//! types.
//!
//! A record holds samples in time order and may start anywhere and cover
//! from about one turn to many: every turn adds information.

use crate::model::angles::wrap_360;
use crate::model::linkage::check_length;
use crate::model::units::{beam_radians_hint, crank_radians_hint, PLAUSIBLE_CRANK_RADIUS_M};
use crate::model::{Rotation, Stroke};
use crate::shown::Shown;

use super::lever::LeverSpec;

/// Fewest samples accepted in one record: enough for the stroke detector's
/// Fourier fit and for a meaningful fit of five parameters.
pub const MIN_SAMPLES: usize = 32;
/// Most samples accepted in one record: 32 turns of 511 samples.
pub const MAX_SAMPLES: usize = 16_384;
/// Largest accepted |beam angle| (deg). Real units swing within about +-30.
pub const MAX_BEAM_ANGLE_DEG: f64 = 80.0;
/// Largest accepted |crank-angle reading| (deg). Readings are taken modulo
/// 360, so a sensor that counts on past 360 (unwrapped) is welcome too.
pub const MAX_CRANK_READING_DEG: f64 = 1.0e6;
/// Largest accepted |displacement| (m).
pub const MAX_DISPLACEMENT_M: f64 = 50.0;
/// Range of an accepted measured crank radius (m): the same as a unit's.
pub use crate::model::linkage::{MAX_CRANK_RADIUS_M, MIN_LENGTH_M};
/// Largest gap (deg) allowed between consecutive crank angles around the
/// circle: the data must cover (nearly) a whole turn.
pub const MAX_CRANK_GAP_DEG: f64 = 45.0;
/// Smallest beam swing (deg) over the record.
pub const MIN_BEAM_SWING_DEG: f64 = 1.0;
/// Largest accepted uncertainty of R_m, as a fraction of R_m.
pub const MAX_CRANK_RADIUS_STD_FRACTION: f64 = 0.5;

/// A rejected input: the field (by its name in the service's JSON), the
/// sample index where one applies, the rule it broke and, where one
/// applies, the value that broke it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}{}: {rule}", index.map(|i| format!("[{i}]")).unwrap_or_default())]
pub struct InputError {
    /// Field name, e.g. `cycle.beam_angle_deg`.
    pub field: &'static str,
    /// Offending sample, if the rule applies to one.
    pub index: Option<usize>,
    /// The rule, in words, with the offending value.
    pub rule: String,
}

impl InputError {
    /// An error about a whole field.
    pub fn new(field: &'static str, rule: impl Into<String>) -> Self {
        InputError {
            field,
            index: None,
            rule: rule.into(),
        }
    }

    /// An error about one sample of a field.
    pub fn at(field: &'static str, index: usize, rule: impl Into<String>) -> Self {
        InputError {
            field,
            index: Some(index),
            rule: rule.into(),
        }
    }
}

/// What the caller declares about the crank-angle sensor. An absent value is
/// estimated from the data; a declared one is used as it is.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FrameSpec {
    /// The reading at BDC (deg), if known.
    pub bdc_reading_deg: Option<f64>,
    /// The direction readings increase in, if known.
    pub rotation: Option<Rotation>,
}

/// What a record's stroke flags mean.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum StrokeMeaning {
    /// The physical stroke: `up` while the polished rod rises, the unit
    /// turning the way its crank readings increase (as `/v1/kinematics`
    /// and API 11E count it).
    #[default]
    Physical,
    /// The paper's branch of eqs 5 and 6 (phi from 0 to TDC is `up`),
    /// which is the physical stroke of a Class I unit turning the paper's
    /// way only: what records of earlier builds hold.
    PaperBranch,
}

impl StrokeMeaning {
    /// The name the stores keep.
    pub fn as_str(self) -> &'static str {
        match self {
            StrokeMeaning::Physical => "physical",
            StrokeMeaning::PaperBranch => "paper_branch",
        }
    }

    /// Parses [`StrokeMeaning::as_str`].
    pub fn parse(s: &str) -> Option<Self> {
        [StrokeMeaning::Physical, StrokeMeaning::PaperBranch]
            .into_iter()
            .find(|m| m.as_str() == s)
    }
}

/// One validated record of measurements.
#[derive(Debug, Clone, PartialEq)]
pub struct Measurements {
    beam_angle_deg: Vec<f64>,
    crank_angle_deg: Vec<f64>,
    displacement_m: Option<Vec<f64>>,
    stroke: Option<Vec<Stroke>>,
    stroke_meaning: StrokeMeaning,
    crank_radius_m: f64,
    crank_radius_std_m: f64,
    frame: FrameSpec,
    lever: LeverSpec,
}

fn check_samples(
    field: &'static str,
    values: &[f64],
    n: usize,
    range: (f64, f64),
    unit: &str,
) -> Result<(), InputError> {
    if values.len() != n {
        return Err(InputError::new(
            field,
            format!(
                "must have as many samples as cycle.beam_angle_deg ({n}), got {}",
                values.len()
            ),
        ));
    }
    for (i, v) in values.iter().enumerate() {
        if !v.is_finite() {
            return Err(InputError::at(field, i, "must be a finite number"));
        }
        if *v < range.0 || *v > range.1 {
            return Err(InputError::at(
                field,
                i,
                format!(
                    "must be between {} and {} {unit}, got {}",
                    range.0,
                    range.1,
                    Shown(*v)
                ),
            ));
        }
    }
    Ok(())
}

/// Checks a measured crank radius (m): within [`MIN_LENGTH_M`,
/// `MAX_CRANK_RADIUS_M`], the range of a unit's crank given by its
/// dimensions.
pub fn check_crank_radius(field: &'static str, r: f64) -> Result<f64, InputError> {
    check_length(r, MAX_CRANK_RADIUS_M, &PLAUSIBLE_CRANK_RADIUS_M)
        .map_err(|e| InputError::new(field, e.to_string()))?;
    Ok(r)
}

impl Measurements {
    /// Validates one record. Rules: `MIN_SAMPLES..=MAX_SAMPLES` samples, all
    /// arrays the same length, every value finite; beam angle within
    /// +-`MAX_BEAM_ANGLE_DEG` and swinging at least `MIN_BEAM_SWING_DEG`;
    /// crank-angle readings within +-`MAX_CRANK_READING_DEG` (taken modulo
    /// 360) covering the turn with no gap over `MAX_CRANK_GAP_DEG`;
    /// displacement within +-`MAX_DISPLACEMENT_M`; stroke flags, if given,
    /// containing both strokes; crank radius in [`MIN_LENGTH_M`,
    /// `MAX_CRANK_RADIUS_M`] m.
    pub fn new(
        beam_angle_deg: Vec<f64>,
        crank_angle_deg: Vec<f64>,
        displacement_m: Option<Vec<f64>>,
        stroke: Option<Vec<Stroke>>,
        crank_radius_m: f64,
    ) -> Result<Self, InputError> {
        check_crank_radius("crank_radius_m", crank_radius_m)?;
        let n = beam_angle_deg.len();
        if !(MIN_SAMPLES..=MAX_SAMPLES).contains(&n) {
            return Err(InputError::new(
                "cycle.beam_angle_deg",
                format!("must have between {MIN_SAMPLES} and {MAX_SAMPLES} samples, got {n}"),
            ));
        }
        let b = MAX_BEAM_ANGLE_DEG;
        check_samples("cycle.beam_angle_deg", &beam_angle_deg, n, (-b, b), "deg")?;
        let c = MAX_CRANK_READING_DEG;
        check_samples("cycle.crank_angle_deg", &crank_angle_deg, n, (-c, c), "deg")?;
        if let Some(s) = &displacement_m {
            let d = MAX_DISPLACEMENT_M;
            // A polished rod's stroke is under 10 m (366 in, API Spec
            // 11E's longest), so beyond the bound the figures are inches
            // or millimetres.
            check_samples(
                "cycle.displacement_m",
                s,
                n,
                (-d, d),
                "m (send metres, not inches or millimetres)",
            )?;
        }
        if let Some(flags) = &stroke {
            if flags.len() != n {
                return Err(InputError::new(
                    "cycle.stroke",
                    format!(
                        "must have as many samples as cycle.beam_angle_deg ({n}), got {}",
                        flags.len()
                    ),
                ));
            }
            if !flags.contains(&Stroke::Up) || !flags.contains(&Stroke::Down) {
                return Err(InputError::new(
                    "cycle.stroke",
                    "must contain both \"up\" and \"down\" samples",
                ));
            }
        }
        let (lo, hi) = extremes(&beam_angle_deg);
        if hi - lo < MIN_BEAM_SWING_DEG {
            // A beam in radians swings less than a degree's worth of numbers:
            // then that, not a misplaced sensor, is the likelier cause.
            let why = match beam_radians_hint(lo, hi) {
                Some(hint) => format!("; {hint}"),
                None => ": too flat to identify a unit (is the inclinometer on the beam?)".into(),
            };
            return Err(InputError::new(
                "cycle.beam_angle_deg",
                format!(
                    "must swing by at least {MIN_BEAM_SWING_DEG} deg over the record, got {:.3} deg{why}",
                    hi - lo
                ),
            ));
        }
        // The extremes as sent: readings in radians within [-pi, pi] are
        // only recognisable before they are taken modulo 360.
        let (crank_lo, crank_hi) = extremes(&crank_angle_deg);
        let crank_angle_deg: Vec<f64> = crank_angle_deg.into_iter().map(wrap_360).collect();
        let gap = largest_circular_gap_deg(&crank_angle_deg);
        if gap > MAX_CRANK_GAP_DEG {
            let hint = crank_radians_hint(crank_lo, crank_hi).map(|h| format!("; {h}"));
            return Err(InputError::new(
                "cycle.crank_angle_deg",
                format!(
                    "must cover a whole crank turn: the largest gap between samples is {gap:.1} deg, \
                     at most {MAX_CRANK_GAP_DEG} deg is allowed (a record of at least 0.9 turns is needed){}",
                    hint.unwrap_or_default()
                ),
            ));
        }
        Ok(Measurements {
            beam_angle_deg,
            crank_angle_deg,
            displacement_m,
            stroke,
            stroke_meaning: StrokeMeaning::Physical,
            crank_radius_m,
            crank_radius_std_m: 0.0,
            frame: FrameSpec::default(),
            lever: LeverSpec::default(),
        })
    }

    /// Declares the standard uncertainty of R_m (m), at least 0 and at most
    /// `MAX_CRANK_RADIUS_STD_FRACTION` of R_m; it is propagated into every
    /// length through the scale of eq 15.
    pub fn with_crank_radius_std(mut self, std_m: f64) -> Result<Self, InputError> {
        let max = MAX_CRANK_RADIUS_STD_FRACTION * self.crank_radius_m;
        if !(std_m.is_finite() && (0.0..=max).contains(&std_m)) {
            return Err(InputError::new(
                "crank_radius_std_m",
                format!(
                    "must be at least 0 and at most {MAX_CRANK_RADIUS_STD_FRACTION} x crank_radius_m \
                     ({max} m), got {}",
                    Shown(std_m)
                ),
            ));
        }
        self.crank_radius_std_m = std_m;
        Ok(self)
    }

    /// Declares what is known of the sensor's frame.
    pub fn with_frame(mut self, frame: FrameSpec) -> Result<Self, InputError> {
        if let Some(r) = frame.bdc_reading_deg {
            let c = MAX_CRANK_READING_DEG;
            if !(r.is_finite() && (-c..=c).contains(&r)) {
                return Err(InputError::new(
                    "cycle.crank_angle_at_bdc_deg",
                    format!(
                        "must be a finite number between {} and {c} deg, got {}",
                        -c,
                        Shown(r)
                    ),
                ));
            }
        }
        self.frame = FrameSpec {
            bdc_reading_deg: frame.bdc_reading_deg.map(wrap_360),
            rotation: frame.rotation,
        };
        Ok(self)
    }

    /// Declares what is known of the unit's type and of the tilt sensor's
    /// sign.
    pub fn with_lever(mut self, lever: LeverSpec) -> Self {
        self.lever = lever;
        self
    }

    /// What the caller declared about the unit's class and the tilt sign.
    pub fn lever(&self) -> LeverSpec {
        self.lever
    }

    /// Number of samples n.
    pub fn len(&self) -> usize {
        self.beam_angle_deg.len()
    }

    /// Always false: a validated record has at least `MIN_SAMPLES` samples.
    pub fn is_empty(&self) -> bool {
        self.beam_angle_deg.is_empty()
    }

    /// Beam tilt per sample as sent (deg): the paper's theta up to the
    /// sign of [`super::lever`].
    pub fn beam_angle_deg(&self) -> &[f64] {
        &self.beam_angle_deg
    }

    /// Crank-angle reading per sample, reduced to [0, 360) (deg).
    pub fn crank_angle_deg(&self) -> &[f64] {
        &self.crank_angle_deg
    }

    /// Polished-rod displacement above BDC per sample (m), if measured.
    pub fn displacement_m(&self) -> Option<&[f64]> {
        self.displacement_m.as_deref()
    }

    /// Stroke flags per sample, if the caller gave them, in the meaning of
    /// [`Measurements::stroke_meaning`].
    pub fn stroke(&self) -> Option<&[Stroke]> {
        self.stroke.as_deref()
    }

    /// What the stroke flags mean: the physical stroke unless declared
    /// otherwise (records of earlier builds hold the paper's branches).
    pub fn stroke_meaning(&self) -> StrokeMeaning {
        self.stroke_meaning
    }

    /// The same record with the crank-angle readings `crank_angle_deg`
    /// (a reconstructed reading, [`crate::crank_reading`]), checked by the
    /// same rules as [`Measurements::new`]'s; the declarations kept.
    pub fn with_crank_angle(self, crank_angle_deg: Vec<f64>) -> Result<Self, InputError> {
        let checked = Measurements::new(
            self.beam_angle_deg.clone(),
            crank_angle_deg,
            self.displacement_m.clone(),
            self.stroke.clone(),
            self.crank_radius_m,
        )?;
        Ok(Measurements {
            crank_angle_deg: checked.crank_angle_deg,
            ..self
        })
    }

    /// The same record with stroke flags of `meaning`.
    pub fn with_stroke_meaning(self, meaning: StrokeMeaning) -> Self {
        Measurements {
            stroke_meaning: meaning,
            ..self
        }
    }

    /// Measured crank radius R_m (m).
    pub fn crank_radius_m(&self) -> f64 {
        self.crank_radius_m
    }

    /// Standard uncertainty of R_m (m), 0 unless declared.
    pub fn crank_radius_std_m(&self) -> f64 {
        self.crank_radius_std_m
    }

    /// What the caller declared about the sensor's frame.
    pub fn frame(&self) -> FrameSpec {
        self.frame
    }

    /// Beam swing, max - min (deg).
    pub fn beam_swing_deg(&self) -> f64 {
        let (lo, hi) = extremes(&self.beam_angle_deg);
        hi - lo
    }

    /// A warning when the beam angles, accepted as degrees, read as
    /// radians: a swing from `MIN_BEAM_SWING_DEG` up to 1.2 within +-pi/2
    /// passes the rules but is no working unit's (a record that swings
    /// less is refused with the same hint).
    pub fn radians_warning(&self) -> Option<String> {
        let (lo, hi) = extremes(&self.beam_angle_deg);
        beam_radians_hint(lo, hi).map(|hint| format!("In cycle.beam_angle_deg, {hint}."))
    }

    /// Turns the record covers, from the crank-angle readings' progress in
    /// time (each step taken the short way round), as a positive number.
    pub fn turns(&self) -> f64 {
        self.progress_deg().abs() / 360.0
    }

    /// Whether the readings decrease over time (the sensor counts against
    /// its stated direction), judged by the sign of the total progress.
    pub fn readings_decrease(&self) -> bool {
        self.progress_deg() < 0.0
    }

    /// The crank-angle readings' total progress in time (deg), each step
    /// taken the short way round.
    fn progress_deg(&self) -> f64 {
        self.crank_angle_deg
            .windows(2)
            .map(|w| {
                let d = wrap_360(w[1] - w[0]);
                if d > 180.0 {
                    d - 360.0
                } else {
                    d
                }
            })
            .sum()
    }
}

/// The smallest and the largest value.
fn extremes(values: &[f64]) -> (f64, f64) {
    values
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(*v), hi.max(*v))
        })
}

/// Largest gap (deg) between angles sorted around the circle.
fn largest_circular_gap_deg(angles: &[f64]) -> f64 {
    let mut a: Vec<f64> = angles.iter().map(|v| wrap_360(*v)).collect();
    a.sort_by(f64::total_cmp);
    let wrap = a[0] + 360.0 - a[a.len() - 1];
    a.windows(2).map(|w| w[1] - w[0]).fold(wrap, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn circle(n: usize) -> (Vec<f64>, Vec<f64>) {
        let phi: Vec<f64> = (0..n).map(|i| 360.0 * i as f64 / n as f64).collect();
        let theta = phi.iter().map(|p| 20.0 * f64::to_radians(*p).cos()).collect();
        (theta, phi)
    }

    #[test]
    fn a_complete_cycle_is_accepted() {
        let (t, p) = circle(64);
        assert_eq!(Measurements::new(t, p, None, None, 1.0).unwrap().len(), 64);
    }

    #[test]
    fn each_rule_names_its_field() {
        let (t, p) = circle(64);
        let e = Measurements::new(t.clone(), p.clone(), None, None, 0.0).unwrap_err();
        assert_eq!(e.field, "crank_radius_m");
        // A radius whose search box would underflow the model's arithmetic.
        let e = Measurements::new(t.clone(), p.clone(), None, None, 4e-299).unwrap_err();
        assert_eq!(e.field, "crank_radius_m");
        assert!(e.rule.contains("at least 0.01 m"), "{e}");
        assert!(Measurements::new(t.clone(), p.clone(), None, None, MIN_LENGTH_M).is_ok());
        let e = Measurements::new(t[..10].to_vec(), p[..10].to_vec(), None, None, 1.0).unwrap_err();
        assert_eq!(e.field, "cycle.beam_angle_deg");
        let e = Measurements::new(t.clone(), p[..63].to_vec(), None, None, 1.0).unwrap_err();
        assert_eq!(e.field, "cycle.crank_angle_deg");
        let mut bad = p.clone();
        bad[5] = 2e6;
        let e = Measurements::new(t.clone(), bad, None, None, 1.0).unwrap_err();
        assert_eq!((e.field, e.index), ("cycle.crank_angle_deg", Some(5)));
        let mut bad = t.clone();
        bad[7] = f64::NAN;
        let e = Measurements::new(bad, p.clone(), None, None, 1.0).unwrap_err();
        assert_eq!((e.field, e.index), ("cycle.beam_angle_deg", Some(7)));
        let e = Measurements::new(t.clone(), p.clone(), Some(vec![0.0; 3]), None, 1.0).unwrap_err();
        assert_eq!(e.field, "cycle.displacement_m");
        let e = Measurements::new(t.clone(), p.clone(), None, Some(vec![Stroke::Up; 64]), 1.0).unwrap_err();
        assert_eq!(e.field, "cycle.stroke");
        let e = Measurements::new(vec![1.0; 64], p.clone(), None, None, 1.0).unwrap_err();
        assert!(e.rule.contains("swing"), "{e}");
        let ok = Measurements::new(t.clone(), p.clone(), None, None, 1.0).unwrap();
        let e = ok.clone().with_crank_radius_std(0.6).unwrap_err();
        assert_eq!(e.field, "crank_radius_std_m");
        let e = ok
            .with_frame(FrameSpec {
                bdc_reading_deg: Some(f64::INFINITY),
                rotation: None,
            })
            .unwrap_err();
        assert_eq!(e.field, "cycle.crank_angle_at_bdc_deg");
    }

    #[test]
    fn a_beam_angle_in_radians_is_refused_with_a_hint_or_accepted_with_a_warning() {
        let (t, p) = circle(64);
        // 20 deg of amplitude sent as radians: a swing of 0.70, under 1.
        let radians: Vec<f64> = t.iter().map(|v| v.to_radians()).collect();
        let e = Measurements::new(radians, p.clone(), None, None, 1.0).unwrap_err();
        assert_eq!(e.field, "cycle.beam_angle_deg");
        assert!(
            e.rule.contains("are they radians (40.0 deg)? send degrees"),
            "{e}"
        );
        assert!(!e.rule.contains("inclinometer"), "{e}");
        // A flat record in degrees keeps the sensor's hint.
        let flat: Vec<f64> = t.iter().map(|v| 5.0 + v / 100.0).collect();
        let e = Measurements::new(flat, p.clone(), None, None, 1.0).unwrap_err();
        assert!(
            e.rule.contains("inclinometer") && !e.rule.contains("radians"),
            "{e}"
        );
        // 32 deg of amplitude as radians swings 1.12: accepted, with a warning.
        let wide: Vec<f64> = t.iter().map(|v| (1.6 * v).to_radians()).collect();
        let m = Measurements::new(wide, p.clone(), None, None, 1.0).unwrap();
        let w = m.radians_warning().expect("a warning");
        assert!(
            w.starts_with("In cycle.beam_angle_deg, the readings lie within [-0.56, 0.56]"),
            "{w}"
        );
        assert!(w.ends_with("are they radians (64.0 deg)? send degrees."), "{w}");
        assert_eq!(
            Measurements::new(t, p, None, None, 1.0)
                .unwrap()
                .radians_warning(),
            None
        );
    }

    #[test]
    fn crank_angles_in_radians_fail_the_gap_rule_with_a_hint() {
        let (t, p) = circle(64);
        for (readings, range) in [
            (
                p.iter().map(|v| v.to_radians()).collect::<Vec<f64>>(),
                "[0, 6.28]",
            ),
            (
                p.iter().map(|v| (v - 180.0).to_radians()).collect(),
                "[-3.14, 3.14]",
            ),
        ] {
            let e = Measurements::new(t.clone(), readings, None, None, 1.0).unwrap_err();
            assert_eq!(e.field, "cycle.crank_angle_deg");
            assert!(e.rule.contains("must cover a whole crank turn"), "{e}");
            let hint = format!("the readings lie within {range}: are they radians? send degrees");
            assert!(e.rule.ends_with(&hint), "{e}");
        }
        // Half a turn of degrees is only a gap.
        let half: Vec<f64> = p.iter().map(|v| v / 2.0).collect();
        let e = Measurements::new(t, half, None, None, 1.0).unwrap_err();
        assert!(!e.rule.contains("radians"), "{e}");
    }

    #[test]
    fn half_a_turn_of_crank_angles_is_rejected_as_a_gap() {
        let phi: Vec<f64> = (0..64).map(|i| 180.0 * i as f64 / 63.0).collect();
        let theta: Vec<f64> = phi.iter().map(|p| f64::to_radians(*p).cos()).collect();
        let e = Measurements::new(theta, phi, None, None, 1.0).unwrap_err();
        assert!(e.rule.contains("gap"), "{e}");
    }

    #[test]
    fn unwrapped_readings_of_several_turns_are_reduced_and_counted() {
        let n = 300;
        let phi: Vec<f64> = (0..n)
            .map(|i| -200.0 + 3.0 * 360.0 * i as f64 / n as f64)
            .collect();
        let theta: Vec<f64> = phi.iter().map(|p| 20.0 * f64::to_radians(*p).cos()).collect();
        let m = Measurements::new(theta, phi, None, None, 1.0).unwrap();
        assert!(m.crank_angle_deg().iter().all(|p| (0.0..360.0).contains(p)));
        assert!((m.turns() - 3.0 * (n - 1) as f64 / n as f64).abs() < 1e-9);
        assert!(!m.readings_decrease());
    }
}
