//! The torque analysis of an identified unit: the unit, its crank angles in
//! API Spec 11E's frame and the covariance of its lengths, from an
//! [`Identification`], so that a record's load channel gives the gearbox
//! torque of the geometry identified from the same record, with the
//! geometry's uncertainty carried into the peak.

use crate::identify::{Identification, InputError};
use crate::model::{CrankAngleReference, PumpingUnit};

use super::net::TorqueUnit;
use super::peak::LengthCovariance;

/// Why an identification gives no unit to analyse.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NotAnalysable {
    /// Without displacement the front arm, and so the torque factor's
    /// scale, is unknown.
    #[error(
        "the torque needs the front arm L_A, which only the displacement channel (cycle.displacement_m) gives: \
         the record has none"
    )]
    NoFrontArm,
    /// The lever class could not be told from the record, and the two
    /// classes' torque factors differ in sign over most of the turn.
    #[error(
        "the torque needs the lever class, which the record could not decide: declare unit_class (and \
         cycle.beam_angle_positive)"
    )]
    ClassUndetermined,
    /// The identified lengths make no working unit.
    #[error("the identified unit cannot be analysed: {0}")]
    Unit(String),
    /// The identified lengths are too uncertain for the torque to have an
    /// uncertainty: a figure came out infinite or undefined.
    #[error(
        "the identified lengths are too uncertain to give the torque's {0} (it is not finite); see the \
         identification's verdict and standard errors"
    )]
    TooUncertain(&'static str),
    /// The card of the identified unit breaks a rule of the analysis.
    #[error("{}{}: {}", .0.field, .0.index.map(|i| format!("[{i}]")).unwrap_or_default(), .0.rule)]
    Input(InputError),
}

/// The identified unit with its structural unbalance (N), in the named
/// rotation of the record (seen with the well on the right).
pub fn identified_unit(
    id: &Identification,
    structural_unbalance_n: f64,
) -> Result<TorqueUnit, NotAnalysable> {
    let front_arm = id.front_arm.as_ref().ok_or(NotAnalysable::NoFrontArm)?.front_arm;
    let class = id.lever.class.ok_or(NotAnalysable::ClassUndetermined)?;
    let unit = PumpingUnit::new(id.linkage, front_arm).map_err(|e| {
        let field = e.field().map(|f| format!("{f} ")).unwrap_or_default();
        NotAnalysable::Unit(format!("{field}{}", e.without_hint()))
    })?;
    TorqueUnit::new(unit, class, id.unit_frame().rotation, structural_unbalance_n)
        .map_err(|e: InputError| NotAnalysable::Unit(e.rule))
}

/// The record's crank readings (deg) as API 11E crank angles of `unit` (from
/// 12 o'clock in the direction of rotation), continued over turns: each
/// step is the reading's step taken to (-180, 180] deg and counted in the
/// direction of rotation, so that a record of several turns stays one
/// path.
pub fn api_crank_angles(id: &Identification, unit: &TorqueUnit, readings_deg: &[f64]) -> Vec<f64> {
    let api = unit.motion().crank_frame(CrankAngleReference::TwelveOClock);
    let mut out: Vec<f64> = Vec::with_capacity(readings_deg.len());
    for &r in readings_deg {
        let a = api.to_reading(id.frame.to_paper(r));
        let next = match out.last() {
            None => a,
            Some(&prev) => prev + (a - prev + 180.0).rem_euclid(360.0) - 180.0,
        };
        out.push(next);
    }
    out
}

/// The covariance of `[L, P, H, L_B, L_A]` (m^2) of an identification: the
/// four-bar's from the beam-angle fit (the crank radius's uncertainty in
/// it), and the front arm's variance. The front arm is estimated from the
/// displacement after the fit, from the beam's swing, and its covariance
/// with the four-bar is taken as zero: its standard error is dominated by
/// the displacement sensor's noise. `None` when the identification has no
/// covariance (a result read back from a store) or no front arm.
pub fn length_covariance(id: &Identification) -> Option<LengthCovariance> {
    let u = id.uncertainty.as_ref()?;
    let four_bar = u.length_covariance?;
    let front_arm = u.front_arm?;
    let mut m = [[0.0; 5]; 5];
    for (i, row) in four_bar.iter().enumerate() {
        m[i][..4].copy_from_slice(row);
    }
    m[4][4] = front_arm * front_arm;
    LengthCovariance::new(m).ok()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::identify::{identify, IdentifyConfig};
    use crate::model::{CrankFrame, LeverClass, PumpingUnit, Rotation};
    use crate::optimize::NoObserver;
    use crate::synthetic::{Noise, Synthetic};

    fn identified(class: LeverClass, frame: CrankFrame, unit: PumpingUnit) -> (Identification, Vec<f64>) {
        let mut synthetic = Synthetic::of(unit);
        synthetic.class = class;
        synthetic.frame = frame;
        synthetic.noise = Noise::REALISTIC;
        synthetic.turns = 2.0;
        synthetic.samples = 1022;
        let cycle = synthetic.generate().unwrap();
        let m = cycle.measurements(false).unwrap();
        let id = identify(&m, &IdentifyConfig::default(), &mut NoObserver).unwrap();
        (id, cycle.crank_angle_deg.clone())
    }

    #[test]
    fn the_readings_of_a_noisy_record_become_the_true_units_api_crank_angles_within_a_degree() {
        let unit = PumpingUnit::TABLE1;
        for rotation in [Rotation::Clockwise, Rotation::Counterclockwise] {
            let frame = CrankFrame::new(40.0, rotation);
            let (id, readings) = identified(LeverClass::I, frame, unit);
            let identified = identified_unit(&id, 0.0).unwrap();
            let api = api_crank_angles(&id, &identified, &readings);
            // The truth: the same readings through the true unit's frames.
            let named = LeverClass::I.named_rotation(rotation);
            let truth = TorqueUnit::new(unit, LeverClass::I, named, 0.0).unwrap();
            let true_api = truth.motion().crank_frame(CrankAngleReference::TwelveOClock);
            for (k, (&r, &a)) in readings.iter().zip(&api).enumerate() {
                let t = true_api.to_reading(frame.to_paper(r));
                let d = (a - t + 180.0).rem_euclid(360.0) - 180.0;
                assert!(d.abs() < 1.0, "{rotation:?} sample {k}: {a} against {t}");
            }
            // One path over both turns, in the direction of rotation.
            let span = api.last().unwrap() - api.first().unwrap();
            assert!(span > 700.0 && span < 730.0, "{span}");
            assert!(length_covariance(&id).is_some());
        }
    }

    #[test]
    fn a_record_without_displacement_has_no_unit_to_analyse() {
        let frame = CrankFrame::new(0.0, Rotation::Counterclockwise);
        let (mut id, _) = identified(LeverClass::I, frame, PumpingUnit::TABLE1);
        let mut undecided = id.clone();
        undecided.lever.class = None;
        assert_eq!(
            identified_unit(&undecided, 0.0).unwrap_err(),
            NotAnalysable::ClassUndetermined
        );
        id.front_arm = None;
        assert_eq!(identified_unit(&id, 0.0).unwrap_err(), NotAnalysable::NoFrontArm);
    }

    #[test]
    fn an_identified_length_beyond_any_unit_is_named_without_asking_whether_the_user_sent_inches() {
        // A fit driven to its search box's edge by a wrong drive ratio
        // found a 62.4 m link: the user sent no lengths to correct.
        let frame = CrankFrame::new(0.0, Rotation::Counterclockwise);
        let (mut id, _) = identified(LeverClass::I, frame, PumpingUnit::TABLE1);
        id.linkage.link_length = 62.439;
        let NotAnalysable::Unit(why) = identified_unit(&id, 0.0).unwrap_err() else {
            panic!("not a unit's rule");
        };
        assert!(
            why.starts_with("link_length_m must be at least 0.01 m and at most 50 m"),
            "{why}"
        );
        assert!(!why.contains("inches"), "{why}");
        // H's own rule drops its hint too.
        id.linkage.link_length = PumpingUnit::TABLE1.linkage.link_length;
        id.linkage.height = 136.6;
        let NotAnalysable::Unit(why) = identified_unit(&id, 0.0).unwrap_err() else {
            panic!("not a unit's rule");
        };
        assert!(why.starts_with("height_m must be between 0 and 50 m"), "{why}");
        assert!(!why.contains("looks like"), "{why}");
    }
}
