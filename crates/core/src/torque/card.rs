//! A dynamometer card as the torque analysis reads it: the polished-rod
//! load per sample against the crank angle in API Spec 11E's convention
//! (from 12 o'clock, in the direction of rotation), with time stamps if the
//! recorder gives them. The rules on it are checked here, once.
//!
//! A card is periodic in the crank angle, and the integrals of the analysis
//! (work, energy, the mean torque) are taken over whole turns: the path
//! from the first sample to the point one or more whole turns later. A
//! record of one turn whose last sample falls just short of the first one's
//! angle plus 360 deg (the usual card: n samples over one stroke) is closed
//! by the first sample, as the card's periodicity allows; a record of more
//! than a whole number of turns is cut where the last whole turn ends, the
//! load there interpolated between the samples either side.

use crate::identify::input::InputError;
use crate::model::angles::{wrap_360, wrap_pi};
use crate::shown::Shown;

/// Fewest samples of a card.
pub const MIN_CARD_SAMPLES: usize = 32;
/// Most samples of a card: 64 turns of 1,024 samples.
pub const MAX_CARD_SAMPLES: usize = 65_536;
/// Largest |polished-rod load| (N): 2 MN (450,000 lb), four times the
/// structure rating of the largest catalogued beam units, and beyond what
/// any sucker-rod string can carry. A value beyond it is a unit error (a
/// load in lb x 10, or in daN) or a corrupt sample.
pub const MAX_LOAD_N: f64 = 2.0e6;
/// Largest |crank-angle reading| (deg): readings are taken modulo 360, so
/// a counter that runs on past 360 is welcome.
pub const MAX_CRANK_READING_DEG: f64 = 1.0e6;
/// Largest step forward between consecutive readings (deg): a card with
/// fewer than 12 samples per turn does not resolve the torque.
pub const MAX_CRANK_STEP_DEG: f64 = 30.0;
/// Largest step backward between consecutive readings (deg): a sensor's
/// jitter, not a unit turning back.
pub const MAX_CRANK_STEP_BACK_DEG: f64 = 5.0;
/// Largest crank speed, declared or in the time stamps (strokes per
/// minute).
pub const MAX_STROKES_PER_MINUTE: f64 = 30.0;
/// Smallest crank speed, declared or in the time stamps (strokes per
/// minute).
pub const MIN_STROKES_PER_MINUTE: f64 = 0.1;
/// Largest |time stamp| (s): Unix time in seconds, as historians export
/// it (1.8e9 in 2027), is welcome up to the year 2286; beyond it the
/// stamps are milliseconds since 1970 or a corrupt sample. The analysis
/// takes only differences of the stamps, which keep their precision (a
/// double's step at 1e10 s is 2 microseconds).
pub const MAX_TIME_S: f64 = 1.0e10;

/// The field names of a card, as the API spells them.
pub const LOAD_FIELD: &str = "cycle.polished_rod_load_n";
/// See [`LOAD_FIELD`].
pub const CRANK_FIELD: &str = "cycle.crank_angle_deg";
/// See [`LOAD_FIELD`].
pub const TIME_FIELD: &str = "cycle.time_s";

/// A point of the whole-turn path: an unwrapped crank angle (deg) and the
/// two samples a value there is interpolated between, `v[lo] + t (v[hi] -
/// v[lo])`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathPoint {
    /// The crank angle, unwrapped from the first sample's (deg).
    pub angle_deg: f64,
    /// The sample before.
    pub lo: usize,
    /// The sample after.
    pub hi: usize,
    /// The fraction of the way from `lo` to `hi`.
    pub t: f64,
}

/// One validated card.
#[derive(Debug, Clone, PartialEq)]
pub struct Card {
    load_n: Vec<f64>,
    crank_angle_deg: Vec<f64>,
    unwrapped_deg: Vec<f64>,
    time_s: Option<Vec<f64>>,
    turns: usize,
    path: Vec<PathPoint>,
    closed: bool,
}

fn check_finite(field: &'static str, values: &[f64], max: f64, unit: &str) -> Result<(), InputError> {
    for (i, v) in values.iter().enumerate() {
        if !v.is_finite() {
            return Err(InputError::at(
                field,
                i,
                format!("must be a finite number, got {}", Shown(*v)),
            ));
        }
        if v.abs() > max {
            return Err(InputError::at(
                field,
                i,
                format!("must be between -{max} and {max} {unit}, got {}", Shown(*v)),
            ));
        }
    }
    Ok(())
}

impl Card {
    /// Validates a card. Rules: `MIN_CARD_SAMPLES..=MAX_CARD_SAMPLES`
    /// samples, every channel the same length; loads finite and within
    /// +-[`MAX_LOAD_N`]; crank angles finite, within
    /// +-[`MAX_CRANK_READING_DEG`], increasing in the direction of rotation
    /// by at most [`MAX_CRANK_STEP_DEG`] per sample (jitter back of up to
    /// [`MAX_CRANK_STEP_BACK_DEG`] allowed) and covering at least one whole
    /// turn; time stamps, if given, finite, strictly increasing and at a
    /// pumping unit's pace (0.1 to 30 strokes a minute).
    pub fn new(
        polished_rod_load_n: Vec<f64>,
        crank_angle_deg: Vec<f64>,
        time_s: Option<Vec<f64>>,
    ) -> Result<Self, InputError> {
        check_channels(&polished_rod_load_n, &crank_angle_deg, time_s.as_deref())?;
        let unwrapped_deg = unwrap_readings(&crank_angle_deg)?;
        let turns = whole_turns(&unwrapped_deg)?;
        if let Some(t) = &time_s {
            check_pace(&unwrapped_deg, t)?;
        }
        let (path, closed) = turn_path(&unwrapped_deg, turns);
        Ok(Card {
            load_n: polished_rod_load_n,
            crank_angle_deg: crank_angle_deg.iter().map(|v| wrap_360(*v)).collect(),
            unwrapped_deg,
            time_s,
            turns,
            path,
            closed,
        })
    }

    /// Samples.
    pub fn len(&self) -> usize {
        self.load_n.len()
    }

    /// Never: a card has at least [`MIN_CARD_SAMPLES`].
    pub fn is_empty(&self) -> bool {
        self.load_n.is_empty()
    }

    /// Polished-rod load per sample (N).
    pub fn load_n(&self) -> &[f64] {
        &self.load_n
    }

    /// API crank angle per sample, reduced to [0, 360) (deg).
    pub fn crank_angle_deg(&self) -> &[f64] {
        &self.crank_angle_deg
    }

    /// The crank angle unwrapped from the first reading (deg): it grows by
    /// 360 per turn.
    pub fn unwrapped_deg(&self) -> &[f64] {
        &self.unwrapped_deg
    }

    /// Time stamps (s), if given.
    pub fn time_s(&self) -> Option<&[f64]> {
        self.time_s.as_deref()
    }

    /// Whole turns the path covers.
    pub fn turns(&self) -> usize {
        self.turns
    }

    /// Whether the path is closed by the first sample (the record ends
    /// short of a whole turn by less than a step and a half) rather than
    /// cut inside the record.
    pub fn closed_by_first_sample(&self) -> bool {
        self.closed
    }

    /// The whole-turn path.
    pub fn path(&self) -> &[PathPoint] {
        &self.path
    }

    /// The value of a per-sample channel at a path point.
    pub fn at(&self, p: &PathPoint, values: &[f64]) -> f64 {
        values[p.lo] + p.t * (values[p.hi] - values[p.lo])
    }

    /// The integral over the whole-turn path of `f` (per sample) against
    /// `g` (a function of the path point), by the trapezoidal rule.
    pub fn integrate(&self, f: &[f64], g: impl Fn(&PathPoint) -> f64) -> f64 {
        self.path
            .windows(2)
            .map(|w| 0.5 * (self.at(&w[0], f) + self.at(&w[1], f)) * (g(&w[1]) - g(&w[0])))
            .sum()
    }

    /// The time (s) at the path's end, from the time stamps: interpolated
    /// where the path is cut inside the record, extrapolated by the last
    /// step's rate where the first sample closes it.
    pub fn path_end_time_s(&self) -> Option<f64> {
        let t = self.time_s.as_ref()?;
        let end = self.path.last()?;
        if !self.closed {
            return Some(self.at(end, t));
        }
        let n = t.len();
        let (u, dt) = (
            self.unwrapped_deg[n - 1] - self.unwrapped_deg[n - 2],
            t[n - 1] - t[n - 2],
        );
        let rate = if u > 0.0 { dt / u } else { 0.0 };
        Some(t[n - 1] + (end.angle_deg - self.unwrapped_deg[n - 1]) * rate)
    }

    /// The standard deviation of the load channel's noise (N), estimated
    /// from the residual of a local linear fit: each sample against the
    /// straight line through its two neighbours in crank angle. For white
    /// noise of variance sigma^2 the residual `d_i = W_i - (b W_(i-1) + a
    /// W_(i+1))` has variance `sigma^2 (1 + a^2 + b^2)`; the card's own
    /// curvature adds `(delta^2 / 2) W''`, negligible at the hundreds of
    /// samples per turn of a dynamometer. The median of `|d_i| / sqrt(1 +
    /// a^2 + b^2)` times 1.4826 (the normal's ratio of standard deviation to
    /// median absolute deviation) is robust to the few samples where the
    /// valves open and close and the card has a corner.
    pub fn load_noise_n(&self) -> f64 {
        let (u, w) = (&self.unwrapped_deg, &self.load_n);
        let mut r: Vec<f64> = (1..w.len() - 1)
            .filter_map(|i| {
                let span = u[i + 1] - u[i - 1];
                if span <= 0.0 || u[i] <= u[i - 1] || u[i + 1] <= u[i] {
                    return None;
                }
                let a = (u[i] - u[i - 1]) / span;
                let b = 1.0 - a;
                let d = w[i] - (b * w[i - 1] + a * w[i + 1]);
                Some(d.abs() / (1.0 + a * a + b * b).sqrt())
            })
            .collect();
        if r.is_empty() {
            return 0.0;
        }
        r.sort_by(f64::total_cmp);
        1.482_602_218_505_602 * r[r.len() / 2]
    }
}

/// The channels' lengths, ranges and the time stamps' order (see
/// [`Card::new`]).
fn check_channels(load_n: &[f64], crank_angle_deg: &[f64], time_s: Option<&[f64]>) -> Result<(), InputError> {
    let n = crank_angle_deg.len();
    if !(MIN_CARD_SAMPLES..=MAX_CARD_SAMPLES).contains(&n) {
        return Err(InputError::new(
            CRANK_FIELD,
            format!("must have between {MIN_CARD_SAMPLES} and {MAX_CARD_SAMPLES} samples, got {n}"),
        ));
    }
    if load_n.len() != n {
        return Err(InputError::new(
            LOAD_FIELD,
            format!(
                "must have as many samples as {CRANK_FIELD} ({n}), got {}",
                load_n.len()
            ),
        ));
    }
    check_finite(CRANK_FIELD, crank_angle_deg, MAX_CRANK_READING_DEG, "deg")?;
    check_finite(LOAD_FIELD, load_n, MAX_LOAD_N, "N (2 MN, beyond any rod string)")?;
    if let Some(t) = time_s {
        if t.len() != n {
            return Err(InputError::new(
                TIME_FIELD,
                format!(
                    "must have as many samples as {CRANK_FIELD} ({n}), got {}",
                    t.len()
                ),
            ));
        }
        check_finite(TIME_FIELD, t, MAX_TIME_S, "s")?;
        if let Some(i) = (1..n).find(|&i| t[i] <= t[i - 1]) {
            return Err(InputError::at(
                TIME_FIELD,
                i,
                format!(
                    "must increase strictly, got {} after {}",
                    Shown(t[i]),
                    Shown(t[i - 1])
                ),
            ));
        }
    }
    Ok(())
}

/// The time stamps against the pace of a pumping unit: the crank's mean
/// speed over the record, its unwrapped readings' span over the times'
/// ([`off_pace`]). Time stamps in milliseconds would leave the rotary
/// inertia term (J times the crank's acceleration) a millionth of its
/// size, in minutes 3,600 times it.
fn check_pace(unwrapped_deg: &[f64], time_s: &[f64]) -> Result<(), InputError> {
    let n = time_s.len();
    let turns = (unwrapped_deg[n - 1] - unwrapped_deg[0]) / 360.0;
    let spm = turns / (time_s[n - 1] - time_s[0]) * 60.0;
    match off_pace(spm, "the crank angle") {
        Some(rule) => Err(InputError::new(TIME_FIELD, rule)),
        None => Ok(()),
    }
}

/// The rule broken by time stamps in which `what` runs at `spm` strokes a
/// minute, outside [`MIN_STROKES_PER_MINUTE`] to [`MAX_STROKES_PER_MINUTE`]
/// (the range a declared `strokes_per_minute` has), naming milliseconds or
/// minutes when the times read in them give a pumping unit's pace; `None`
/// within it.
pub fn off_pace(spm: f64, what: &str) -> Option<String> {
    let within = |spm: f64| (MIN_STROKES_PER_MINUTE..=MAX_STROKES_PER_MINUTE).contains(&spm);
    if within(spm) {
        return None;
    }
    let hint = [(1e-3, "milliseconds"), (60.0, "minutes")]
        .into_iter()
        .find(|(scale, _)| within(spm / scale))
        .map(|(scale, unit)| {
            format!(
                " (in {unit}, {:.3} strokes a minute: write them in seconds)",
                spm / scale
            )
        })
        .unwrap_or_default();
    Some(format!(
        "must run at a pumping unit's pace, {MIN_STROKES_PER_MINUTE} to {MAX_STROKES_PER_MINUTE} strokes a minute: \
         {what} gives {spm:.4} strokes a minute in them{hint}"
    ))
}

/// The readings as one path in the direction of rotation (deg), each step
/// within [`MAX_CRANK_STEP_DEG`] forward and [`MAX_CRANK_STEP_BACK_DEG`]
/// back.
fn unwrap_readings(crank_angle_deg: &[f64]) -> Result<Vec<f64>, InputError> {
    let n = crank_angle_deg.len();
    let mut unwrapped_deg = Vec::with_capacity(n);
    unwrapped_deg.push(crank_angle_deg[0]);
    for i in 1..n {
        let step = wrap_pi((crank_angle_deg[i] - crank_angle_deg[i - 1]).to_radians()).to_degrees();
        if step > MAX_CRANK_STEP_DEG {
            return Err(InputError::at(
                CRANK_FIELD,
                i,
                format!(
                    "must advance by at most {MAX_CRANK_STEP_DEG} deg per sample, got {step:.3} deg \
                     (from {} to {})",
                    crank_angle_deg[i - 1],
                    crank_angle_deg[i]
                ),
            ));
        }
        if step < -MAX_CRANK_STEP_BACK_DEG {
            return Err(InputError::at(
                CRANK_FIELD,
                i,
                format!(
                    "must increase in the direction of rotation (API 11E counts from 12 o'clock in \
                     the direction of rotation), got a step of {step:.3} deg (from {} to {})",
                    crank_angle_deg[i - 1],
                    crank_angle_deg[i]
                ),
            ));
        }
        unwrapped_deg.push(unwrapped_deg[i - 1] + step);
    }
    Ok(unwrapped_deg)
}

/// The whole turns the unwrapped readings cover, at least one.
fn whole_turns(unwrapped_deg: &[f64]) -> Result<usize, InputError> {
    let n = unwrapped_deg.len();
    let span = unwrapped_deg[n - 1] - unwrapped_deg[0];
    let mut steps: Vec<f64> = unwrapped_deg.windows(2).map(|w| w[1] - w[0]).collect();
    steps.sort_by(f64::total_cmp);
    let median_step = steps[steps.len() / 2].max(0.0);
    // A one-turn card ends one step short of 360 deg: it covers the turn
    // when the first sample closes it, so half a step of slack more
    // than the closing step itself.
    let turns = ((span + 1.5 * median_step) / 360.0 + 1e-9).floor();
    if turns < 1.0 {
        return Err(InputError::new(
            CRANK_FIELD,
            format!(
                "must cover at least one whole turn, got {span:.1} deg from the first sample to the \
                 last"
            ),
        ));
    }
    Ok(turns as usize)
}

/// The path over `turns` whole turns from the first sample, ending where
/// it closes: between two samples, on one, or (`closed`) on the first
/// sample again, one or more turns on.
fn turn_path(unwrapped_deg: &[f64], turns: usize) -> (Vec<PathPoint>, bool) {
    let n = unwrapped_deg.len();
    let end = unwrapped_deg[0] + 360.0 * turns as f64;
    let mut path = Vec::with_capacity(n + 1);
    for i in 0..n {
        if unwrapped_deg[i] >= end {
            if i > 0 && unwrapped_deg[i] > end {
                let (a, b) = (unwrapped_deg[i - 1], unwrapped_deg[i]);
                path.push(PathPoint {
                    angle_deg: end,
                    lo: i - 1,
                    hi: i,
                    t: (end - a) / (b - a),
                });
            } else {
                path.push(PathPoint {
                    angle_deg: end,
                    lo: i,
                    hi: i,
                    t: 0.0,
                });
            }
            return (path, false);
        }
        path.push(PathPoint {
            angle_deg: unwrapped_deg[i],
            lo: i,
            hi: i,
            t: 0.0,
        });
    }
    // The first sample, one or more turns on.
    path.push(PathPoint {
        angle_deg: end,
        lo: 0,
        hi: 0,
        t: 0.0,
    });
    (path, true)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    fn one_turn(n: usize, start: f64) -> Vec<f64> {
        (0..n).map(|i| start + 360.0 * i as f64 / n as f64).collect()
    }

    #[test]
    fn a_one_turn_card_is_closed_by_its_first_sample_and_a_longer_one_is_cut_at_its_last_whole_turn() {
        let card = Card::new(vec![1.0; 360], one_turn(360, 350.0), None).unwrap();
        assert_eq!(card.turns(), 1);
        assert!(card.closed_by_first_sample());
        let path = card.path();
        assert_eq!(path.len(), 361);
        assert!((path[360].angle_deg - 710.0).abs() < 1e-9);
        // 2.5 turns: two whole turns, the end interpolated between samples.
        let angles: Vec<f64> = (0..250).map(|i| 10.0 + 3.6 * i as f64 + 1.0).collect();
        let loads: Vec<f64> = (0..250).map(|i| i as f64).collect();
        let card = Card::new(loads.clone(), angles, None).unwrap();
        assert_eq!(card.turns(), 2);
        assert!(!card.closed_by_first_sample());
        let end = card.path().last().unwrap();
        assert!((end.angle_deg - (11.0 + 720.0)).abs() < 1e-9);
        assert!((card.at(end, &loads) - 200.0).abs() < 1e-9, "{end:?}");
        // The integral of d(angle) over the path is the whole turns.
        let turns = card.integrate(&vec![1.0; 250], |p| p.angle_deg) / 360.0;
        assert!((turns - 2.0).abs() < 1e-12);
    }

    #[test]
    fn a_card_of_fewer_than_one_turn_or_turning_back_is_refused_at_its_sample() {
        let short: Vec<f64> = (0..100).map(|i| 3.0 * i as f64).collect();
        let e = Card::new(vec![0.0; 100], short, None).unwrap_err();
        assert_eq!(e.field, CRANK_FIELD);
        assert!(e.rule.contains("at least one whole turn"), "{e}");
        let mut back = one_turn(100, 0.0);
        back[40] = back[39] - 20.0;
        let e = Card::new(vec![0.0; 100], back, None).unwrap_err();
        assert_eq!((e.field, e.index), (CRANK_FIELD, Some(40)));
        assert!(e.rule.contains("direction of rotation"), "{e}");
        let e = Card::new(vec![0.0; 100], one_turn(100, 0.0), Some(vec![1.0; 100])).unwrap_err();
        assert_eq!((e.field, e.index), (TIME_FIELD, Some(1)));
    }

    #[test]
    fn the_load_noise_is_found_from_the_card_within_ten_percent_despite_its_corners() {
        // A card-like load: a smooth swing plus steps where the valves act.
        let n = 2000;
        let angles = one_turn(n, 0.0);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let noise = Normal::new(0.0, 400.0).unwrap();
        let loads: Vec<f64> = angles
            .iter()
            .map(|a| {
                let r = a.to_radians();
                let step = if (20.0..190.0).contains(a) { 15_000.0 } else { 0.0 };
                40_000.0 + 5_000.0 * r.sin() + 2_000.0 * (3.0 * r).cos() + step + noise.sample(&mut rng)
            })
            .collect();
        let card = Card::new(loads, angles, None).unwrap();
        let sigma = card.load_noise_n();
        assert!((sigma / 400.0 - 1.0).abs() < 0.1, "{sigma}");
    }
}
