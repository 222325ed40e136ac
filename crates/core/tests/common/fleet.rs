//! A mixed fleet of seeded field-like records, for the calibration of the
//! 95 % intervals (`tests/suite/fleet_coverage.rs`, `examples/fleet_sweep.rs`).
//!
//! Record `i` is of unit `i % 9` of [`fleet`] (the five Class I units of
//! [`super::units`], the Mark II's three crank holes and the Table 1
//! four-bar mirrored as Class III) and draws everything else from its seed
//! [`FIRST_SEED`]` + i`: the sensor zero, the rotation, the tilt
//! convention and the start phase; 0.9 to 10 turns and 90 to 5,000
//! samples (both log-uniform, at least 20 samples per turn); up to 15 %
//! speed variation split between two harmonics; a dropout of up to 0.4
//! turns where the record still covers the circle; up to 5 % spikes of 2
//! to 5 deg. Every record has realistic noise, sensors quantised to
//! 0.1 deg (beam) and 1 deg (crank), and displacement.

use super::{units, MARK_II};
use bpu_ssp_core::identify::uncertainty::interval_95;
use bpu_ssp_core::identify::{identify_quietly, Identification, IdentifyConfig, Measurements, Verdict};
use bpu_ssp_core::model::{CrankFrame, LeverClass, PumpingUnit, Rotation, TiltConvention};
use bpu_ssp_core::synthetic::{Imperfections, Noise, Spikes, Synthetic};
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use std::fmt::Write;

/// The lengths whose intervals are judged, in the order of
/// [`Found::value`].
pub const NAMES: [&str; 5] = ["L", "P", "H", "L_B", "L_A"];
/// Seed of record 0.
pub const FIRST_SEED: u64 = 70_000;
/// Records of the sweep unless told otherwise.
pub const RECORDS: usize = 300;

/// Shortest and longest record (turns).
pub const TURNS: (f64, f64) = (0.9, 10.0);
/// Fewest and most samples of a record (before the dropout).
pub const SAMPLES: (usize, usize) = (90, 5000);
/// Fewest samples per turn.
pub const MIN_SAMPLES_PER_TURN: f64 = 20.0;
/// Largest speed variation, both harmonics together.
pub const MAX_SPEED: f64 = 0.15;
/// Longest dropout (turns).
pub const MAX_DROPOUT_TURNS: f64 = 0.4;
/// Turns a record must keep beyond its dropout, so that it still covers
/// the circle.
pub const MIN_TURNS_KEPT: f64 = 1.05;
/// Most spikes, as a fraction of the samples.
pub const MAX_SPIKE_FRACTION: f64 = 0.05;
/// Quantisation steps of the beam-angle and crank-angle sensors (deg).
pub const QUANTUM_DEG: (f64, f64) = (0.1, 1.0);

/// A unit of the fleet.
#[derive(Debug, Clone, Copy)]
pub struct FleetUnit {
    /// A short name.
    pub name: &'static str,
    /// Its dimensions.
    pub unit: PumpingUnit,
    /// Its lever class.
    pub class: LeverClass,
}

/// Five Class I units and four Class III ones.
pub fn fleet() -> Vec<FleetUnit> {
    let conventional = units();
    let names = [
        "Table 1",
        "C-320D R 42",
        "field 136/118",
        "field 96/96",
        "C-320D R 32",
    ];
    let mut v: Vec<FleetUnit> = conventional
        .into_iter()
        .zip(names)
        .map(|(unit, name)| FleetUnit {
            name,
            unit,
            class: LeverClass::I,
        })
        .collect();
    for (hole, name) in ["Mark II R 63.56", "Mark II R 56.56", "Mark II R 49.56"]
        .into_iter()
        .enumerate()
    {
        v.push(FleetUnit {
            name,
            unit: MARK_II.unit(hole),
            class: LeverClass::III,
        });
    }
    v.push(FleetUnit {
        name: "Table 1 as III",
        unit: PumpingUnit::TABLE1,
        class: LeverClass::III,
    });
    v
}

/// One record's settings as drawn, before generation.
#[derive(Debug, Clone)]
pub struct Record {
    /// Position in the sweep.
    pub index: usize,
    /// Its seed (also the identification's).
    pub seed: u64,
    /// The unit.
    pub unit: FleetUnit,
    /// The generator's settings (with the dropout actually used).
    pub synthetic: Synthetic,
    /// Whether a drawn dropout was left out because the record would not
    /// have covered the circle without it.
    pub dropout_cut: bool,
}

fn log_uniform(rng: &mut impl Rng, lo: f64, hi: f64) -> f64 {
    if hi <= lo {
        return lo;
    }
    rng.random_range(lo.ln()..hi.ln()).exp()
}

/// Draws record `index` of the sweep.
pub fn record(index: usize) -> Record {
    let fleet = fleet();
    let unit = fleet[index % fleet.len()];
    let seed = FIRST_SEED + index as u64;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let rotation = Rotation::BOTH[rng.random_range(0..2)];
    let mut s = Synthetic::of(unit.unit);
    s.class = unit.class;
    s.tilt = TiltConvention::BOTH[rng.random_range(0..2)];
    s.frame = CrankFrame::new(rng.random_range(0.0..360.0), rotation);
    s.start_phase_deg = rng.random_range(0.0..360.0);
    s.turns = log_uniform(&mut rng, TURNS.0, TURNS.1);
    let fewest = (SAMPLES.0 as f64).max((MIN_SAMPLES_PER_TURN * s.turns).ceil());
    s.samples = log_uniform(&mut rng, fewest, SAMPLES.1 as f64).round() as usize;
    let speed = rng.random_range(0.0..MAX_SPEED);
    let first: f64 = rng.random_range(0.0..1.0);
    s.speed_variation = speed * first;
    s.imperfections = Imperfections {
        second_harmonic: (speed - s.speed_variation).max(0.0),
        quantum_deg: QUANTUM_DEG,
        dropout: None,
    };
    let dropout = rng
        .random_range(0.0..MAX_DROPOUT_TURNS)
        .min(s.turns - MIN_TURNS_KEPT);
    let dropout_at = rng.random_range(0.0..1.0);
    if dropout >= 0.01 {
        s.imperfections.dropout = Some((dropout_at, dropout));
    }
    s.noise = Noise::REALISTIC;
    let max_spikes = (MAX_SPIKE_FRACTION * s.samples as f64).floor() as usize;
    s.spikes = Spikes {
        count: rng.random_range(0..=max_spikes),
        size_deg: (2.0, 5.0),
    };
    s.seed = seed;
    // Even with the turns to spare, a dropout can take the only samples
    // of some crank angles (where the record does not overlap itself):
    // such a record would be refused, so it goes without the dropout.
    let dropout_cut = s.imperfections.dropout.is_some() && measurements(&s).is_err();
    if dropout_cut {
        s.imperfections.dropout = None;
    }
    Record {
        index,
        seed,
        unit,
        synthetic: s,
        dropout_cut,
    }
}

/// The record's measurements, with displacement and no stroke flags.
pub fn measurements(s: &Synthetic) -> Result<Measurements, String> {
    let c = s.generate().map_err(|e| e.to_string())?;
    c.measurements(false).map_err(|e| e.to_string())
}

/// What the identification found, next to the truth.
#[derive(Debug, Clone)]
pub struct Found {
    /// The verdict.
    pub verdict: Verdict,
    /// The lever class found.
    pub class: Option<LeverClass>,
    /// `theta = beam_sign * tilt` as found.
    pub beam_sign: f64,
    /// L, P, H, L_B, L_A (m); L_A NaN when not estimated.
    pub value: [f64; 5],
    /// Their standard errors (m), if reported.
    pub std_error: Option<[f64; 5]>,
    /// Samples left out as outliers.
    pub outliers: usize,
    /// The estimated noise (deg): beam angle, crank angle.
    pub noise_deg: Option<(f64, f64)>,
    /// The verdict's reasons.
    pub reasons: Vec<String>,
}

/// One record of the sweep and its identification.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The record.
    pub record: Record,
    /// Samples after the dropout.
    pub samples: usize,
    /// L, P, H, L_B, L_A (m) of the unit.
    pub truth: [f64; 5],
    /// The identification, or why there is none.
    pub found: Result<Found, String>,
}

impl Outcome {
    /// The unit's class.
    pub fn class(&self) -> LeverClass {
        self.record.unit.class
    }

    /// Turns the record covers.
    pub fn turns(&self) -> f64 {
        self.record.synthetic.turns
    }

    /// Samples per turn.
    pub fn samples_per_turn(&self) -> f64 {
        self.record.synthetic.samples as f64 / self.record.synthetic.turns
    }

    /// The standard errors, if the job reported them all (L_A included).
    pub fn std_error(&self) -> Option<[f64; 5]> {
        let f = self.found.as_ref().ok()?;
        f.std_error.filter(|se| se.iter().all(|v| v.is_finite()))
    }

    /// Whether the 95 % interval of length `j` holds the truth; `None`
    /// without an interval.
    pub fn covered(&self, j: usize) -> Option<bool> {
        let se = self.std_error()?;
        let f = self.found.as_ref().ok()?;
        let (lo, hi) = interval_95(f.value[j], se[j]);
        Some(lo <= self.truth[j] && self.truth[j] <= hi)
    }

    /// Error of length `j` in standard errors.
    pub fn z(&self, j: usize) -> Option<f64> {
        let se = self.std_error()?;
        let f = self.found.as_ref().ok()?;
        Some((f.value[j] - self.truth[j]) / se[j])
    }

    /// Relative error of length `j` (%).
    pub fn error_percent(&self, j: usize) -> Option<f64> {
        let f = self.found.as_ref().ok()?;
        let e = 100.0 * (f.value[j] - self.truth[j]).abs() / self.truth[j];
        e.is_finite().then_some(e)
    }

    /// Whether the class came out as the truth.
    pub fn class_right(&self) -> bool {
        self.found.as_ref().is_ok_and(|f| f.class == Some(self.class()))
    }

    /// Whether the tilt's sign came out as the truth.
    pub fn sign_right(&self) -> bool {
        let want = self.record.synthetic.tilt.beam_sign(self.class());
        self.found.as_ref().is_ok_and(|f| f.beam_sign == want)
    }
}

/// Identifies a record with the field preset, seeded by the record.
pub fn identify(record: &Record) -> Result<Identification, String> {
    let m = measurements(&record.synthetic)?;
    identify_quietly(&m, &IdentifyConfig::default().with_seed(record.seed)).map_err(|e| e.to_string())
}

/// Generates and identifies record `index`.
pub fn run(index: usize) -> Outcome {
    let record = record(index);
    let s = &record.synthetic;
    let u = record.unit.unit;
    let l = u.linkage;
    let truth = [l.link_length, l.base_length, l.height, l.rear_arm, u.front_arm];
    let samples = measurements(s).map_or(0, |m| m.len());
    let found = identify(&record).map(|r| {
        let x = r.linkage.to_vector();
        let la = r.front_arm.as_ref();
        Found {
            verdict: r.quality.verdict,
            class: r.lever.class,
            beam_sign: r.lever.beam_sign,
            value: [x[1], x[2], x[3], x[4], la.map_or(f64::NAN, |f| f.front_arm)],
            std_error: r.uncertainty.map(|un| {
                [
                    un.lengths[1],
                    un.lengths[2],
                    un.lengths[3],
                    un.lengths[4],
                    un.front_arm.unwrap_or(f64::NAN),
                ]
            }),
            outliers: r.outliers.len(),
            noise_deg: r.noise.map(|n| (n.beam_angle_deg, n.crank_angle_deg)),
            reasons: r.quality.reasons.clone(),
        }
    });
    Outcome {
        record,
        samples,
        truth,
        found,
    }
}

/// Records `0..n` identified on every core, in order.
pub fn sweep(n: usize) -> Vec<Outcome> {
    (0..n).into_par_iter().map(run).collect()
}

/// Coverage of each length over some records.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coverage {
    /// Records with intervals.
    pub records: usize,
    /// Of them, those whose interval holds the truth, per length.
    pub held: [usize; 5],
    /// RMS of the error in standard errors, per length (1 if calibrated).
    pub rms_z: [f64; 5],
}

impl Coverage {
    /// Over `outcomes`.
    pub fn of<'a>(outcomes: impl IntoIterator<Item = &'a Outcome>) -> Self {
        let mut c = Coverage {
            records: 0,
            held: [0; 5],
            rms_z: [0.0; 5],
        };
        for o in outcomes {
            if o.std_error().is_none() {
                continue;
            }
            c.records += 1;
            for j in 0..5 {
                c.held[j] += usize::from(o.covered(j) == Some(true));
                c.rms_z[j] += o.z(j).map_or(0.0, |z| z * z);
            }
        }
        for z in &mut c.rms_z {
            *z = (*z / c.records.max(1) as f64).sqrt();
        }
        c
    }

    /// The fraction held, per length.
    pub fn fraction(&self) -> [f64; 5] {
        std::array::from_fn(|j| self.held[j] as f64 / self.records.max(1) as f64)
    }
}

/// What went wrong over a sweep: counts, with the records' indices.
#[derive(Debug, Clone, Default)]
pub struct Failures {
    /// No identification at all (refused or failed).
    pub errors: Vec<(usize, String)>,
    /// Identified, but without every standard error.
    pub no_uncertainty: Vec<usize>,
    /// A verdict other than good.
    pub not_good: Vec<(usize, Verdict)>,
    /// The class not found, or wrong.
    pub wrong_class: Vec<usize>,
    /// The tilt's sign wrong.
    pub wrong_sign: Vec<usize>,
    /// Drawn dropouts left out to keep the circle covered.
    pub dropouts_cut: Vec<usize>,
    /// Some length off by more than [`GROSS_Z`] standard errors: not the
    /// noise (the intervals' tails) but a wrong answer; with its verdict.
    pub gross: Vec<(usize, Verdict)>,
}

/// An error of more standard errors than this is a wrong answer, not noise
/// (a calibrated Gaussian error exceeds it once in 1.7 million).
pub const GROSS_Z: f64 = 5.0;

impl Failures {
    /// Over `outcomes`.
    pub fn of(outcomes: &[Outcome]) -> Self {
        let mut f = Failures::default();
        for o in outcomes {
            let i = o.record.index;
            if o.record.dropout_cut {
                f.dropouts_cut.push(i);
            }
            match &o.found {
                Err(e) => {
                    f.errors.push((i, e.clone()));
                    continue;
                }
                Ok(found) => {
                    if found.verdict != Verdict::Good {
                        f.not_good.push((i, found.verdict));
                    }
                    if (0..5).any(|j| o.z(j).is_some_and(|z| z.abs() > GROSS_Z)) {
                        f.gross.push((i, found.verdict));
                    }
                }
            }
            if o.std_error().is_none() {
                f.no_uncertainty.push(i);
            }
            if !o.class_right() {
                f.wrong_class.push(i);
            }
            if !o.sign_right() {
                f.wrong_sign.push(i);
            }
        }
        f
    }
}

/// A named group of records for a table row.
pub type Group<'a> = (String, Box<dyn Fn(&Outcome) -> bool + 'a>);

fn coverage_table(out: &mut String, title: &str, outcomes: &[Outcome], groups: Vec<Group>) {
    let _ = writeln!(out, "{title}");
    let _ = write!(out, "  {:<22} {:>7}", "", "records");
    for n in NAMES {
        let _ = write!(out, " {n:>6}");
    }
    let _ = write!(out, "   RMS z:");
    for n in NAMES {
        let _ = write!(out, " {n:>5}");
    }
    let _ = writeln!(out);
    for (name, pick) in groups {
        let c = Coverage::of(outcomes.iter().filter(|o| pick(o)));
        let _ = write!(out, "  {name:<22} {:>7}", c.records);
        for f in c.fraction() {
            let _ = write!(out, " {:>5.1}%", 100.0 * f);
        }
        let _ = write!(out, "        ");
        for z in c.rms_z {
            let _ = write!(out, " {z:>5.2}");
        }
        let _ = writeln!(out);
    }
}

fn group<'a>(name: impl Into<String>, pick: impl Fn(&Outcome) -> bool + 'a) -> Group<'a> {
    (name.into(), Box::new(pick))
}

/// The tables of a sweep: coverage per length, per class, per record
/// length, per imperfection, per verdict and per unit; the worst errors;
/// the failures.
pub fn report(outcomes: &[Outcome]) -> String {
    let mut out = String::new();
    let n = outcomes.len();
    let _ = writeln!(
        out,
        "{n} records (seeds {FIRST_SEED}..{}), 95 % intervals value +- 1.96 se holding the truth; \
         RMS z = RMS of (value - truth) / se, 1 if calibrated",
        FIRST_SEED + n as u64
    );
    coverage_table(
        &mut out,
        "Coverage per length",
        outcomes,
        vec![group("all", |_| true)],
    );
    coverage_table(
        &mut out,
        "Per class",
        outcomes,
        vec![
            group("Class I", |o| o.class() == LeverClass::I),
            group("Class III", |o| o.class() == LeverClass::III),
        ],
    );
    coverage_table(
        &mut out,
        "Per record length (turns)",
        outcomes,
        vec![
            group("turns < 2", |o| o.turns() < 2.0),
            group("2 <= turns < 5", |o| (2.0..5.0).contains(&o.turns())),
            group("turns >= 5", |o| o.turns() >= 5.0),
        ],
    );
    coverage_table(
        &mut out,
        "Per record length (samples)",
        outcomes,
        vec![
            group("samples < 300", |o| o.record.synthetic.samples < 300),
            group("300 <= samples < 1500", |o| {
                (300..1500).contains(&o.record.synthetic.samples)
            }),
            group("samples >= 1500", |o| o.record.synthetic.samples >= 1500),
        ],
    );
    coverage_table(
        &mut out,
        "Per samples per turn",
        outcomes,
        vec![
            group("< 100 per turn", |o| o.samples_per_turn() < 100.0),
            group("100 to 500 per turn", |o| {
                (100.0..500.0).contains(&o.samples_per_turn())
            }),
            group(">= 500 per turn", |o| o.samples_per_turn() >= 500.0),
        ],
    );
    coverage_table(
        &mut out,
        "Per imperfection",
        outcomes,
        vec![
            group("dropout", |o| o.record.synthetic.imperfections.dropout.is_some()),
            group("no dropout", |o| {
                o.record.synthetic.imperfections.dropout.is_none()
            }),
            group("speed variation < 7.5 %", |o| {
                let s = &o.record.synthetic;
                s.speed_variation + s.imperfections.second_harmonic < 0.075
            }),
            group("speed variation >= 7.5 %", |o| {
                let s = &o.record.synthetic;
                s.speed_variation + s.imperfections.second_harmonic >= 0.075
            }),
            group("spikes < 2.5 %", |o| {
                let s = &o.record.synthetic;
                (s.spikes.count as f64) < 0.025 * s.samples as f64
            }),
            group("spikes >= 2.5 %", |o| {
                let s = &o.record.synthetic;
                (s.spikes.count as f64) >= 0.025 * s.samples as f64
            }),
        ],
    );
    let verdict = |o: &Outcome| o.found.as_ref().ok().map(|f| f.verdict);
    coverage_table(
        &mut out,
        "Per verdict",
        outcomes,
        vec![
            group("good", move |o| verdict(o) == Some(Verdict::Good)),
            group("questionable", move |o| verdict(o) == Some(Verdict::Questionable)),
            group("poor", move |o| verdict(o) == Some(Verdict::Poor)),
        ],
    );
    let fleet = fleet();
    coverage_table(
        &mut out,
        "Per unit",
        outcomes,
        fleet
            .iter()
            .map(|u| {
                let name = u.name;
                group(name, move |o: &Outcome| o.record.unit.name == name)
            })
            .collect(),
    );
    let _ = writeln!(
        out,
        "Worst error per length (% of the length; record; in standard errors)"
    );
    for (j, name) in NAMES.iter().enumerate() {
        let worst = outcomes
            .iter()
            .filter_map(|o| o.error_percent(j).map(|e| (e, o)))
            .max_by(|a, b| a.0.total_cmp(&b.0));
        let worst_z = outcomes
            .iter()
            .filter_map(|o| o.z(j).map(|z| (z.abs(), o.record.index)))
            .max_by(|a, b| a.0.total_cmp(&b.0));
        if let (Some((e, o)), Some((z, zi))) = (worst, worst_z) {
            let _ = writeln!(
                out,
                "  {name:<4} {e:.3} % (record {}, {}, {:.2} turns, {} samples, {}); largest |z| {z:.2} (record {zi})",
                o.record.index,
                o.record.unit.name,
                o.turns(),
                o.record.synthetic.samples,
                o.z(j).map_or("no interval".into(), |z| format!("z {z:+.2}"))
            );
        }
    }
    let f = Failures::of(outcomes);
    let list = |v: &[usize]| {
        let shown: Vec<String> = v.iter().take(12).map(|i| i.to_string()).collect();
        if v.len() > 12 {
            format!("{} ...", shown.join(" "))
        } else {
            shown.join(" ")
        }
    };
    let _ = writeln!(out, "Failures");
    let _ = writeln!(out, "  not identified:        {}", f.errors.len());
    for (i, e) in f.errors.iter().take(5) {
        let _ = writeln!(out, "    record {i}: {e}");
    }
    let _ = writeln!(
        out,
        "  without uncertainty:   {} {}",
        f.no_uncertainty.len(),
        list(&f.no_uncertainty)
    );
    let not_good: Vec<usize> = f.not_good.iter().map(|(i, _)| *i).collect();
    let poor = f.not_good.iter().filter(|(_, v)| *v == Verdict::Poor).count();
    let _ = writeln!(
        out,
        "  verdict not good:      {} ({} questionable, {poor} poor) {}",
        f.not_good.len(),
        f.not_good.len() - poor,
        list(&not_good)
    );
    // The reasons, each counted once per record, by the rule that gave it.
    let mut reasons: Vec<(String, usize)> = Vec::new();
    for o in outcomes {
        let Ok(found) = &o.found else { continue };
        for r in &found.reasons {
            let rule = rule_of(r);
            match reasons.iter_mut().find(|(k, _)| *k == rule) {
                Some((_, count)) => *count += 1,
                None => reasons.push((rule, 1)),
            }
        }
    }
    reasons.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    for (rule, count) in reasons {
        let _ = writeln!(out, "    {count:>4} x {rule}");
    }
    let _ = writeln!(
        out,
        "  an error over {GROSS_Z} standard errors: {} {}",
        f.gross.len(),
        f.gross
            .iter()
            .take(12)
            .map(|(i, v)| format!("{i} ({})", v.as_str()))
            .collect::<Vec<_>>()
            .join(" ")
    );
    let _ = writeln!(
        out,
        "  wrong class:           {} {}",
        f.wrong_class.len(),
        list(&f.wrong_class)
    );
    let _ = writeln!(
        out,
        "  wrong sign:            {} {}",
        f.wrong_sign.len(),
        list(&f.wrong_sign)
    );
    let _ = writeln!(
        out,
        "  dropouts left out to keep the circle covered: {} of {} drawn",
        f.dropouts_cut.len(),
        outcomes
            .iter()
            .filter(|o| o.record.dropout_cut || o.record.synthetic.imperfections.dropout.is_some())
            .count()
    );
    out
}

/// A verdict's reason with its numbers left out, to count by rule.
fn rule_of(reason: &str) -> String {
    let words: Vec<&str> = reason
        .split_whitespace()
        .map(|w| {
            if w.chars().any(|c| c.is_ascii_digit()) {
                "#"
            } else {
                w
            }
        })
        .take(10)
        .collect();
    words.join(" ")
}
