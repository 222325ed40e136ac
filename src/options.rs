//! Every job option, declared once in [`OPTIONS`]: its name, kind, bounds,
//! default, the presets and algorithms it applies to, its doc, and how it
//! reads and writes the core's [`Settings`]. The HTTP layer reads `options`
//! from JSON and from a CSV body's query by it and writes the OpenAPI
//! schema and query parameters from it (`http::options`); the stores keep
//! the settings as its options (`storage::record`); the bounds, the
//! applies-to check and the effective options are here. Adding an option is
//! one entry in the table (and the setting in the core).

use bpu_ssp_core::identify::config::{
    MAX_BOUND_M, MAX_BOUND_RATIO, MAX_RESTARTS, MAX_SUBSAMPLE, MAX_TOLERANCE_DEG, MIN_SUBSAMPLE,
};
use bpu_ssp_core::identify::{AlgorithmKind, FrontArmMethod, GlobalObjective, Preset, PsoSettings, Settings};
use bpu_ssp_core::optimize::{
    InertiaSchedule, Range, MAX_COEFFICIENT, MAX_ITERATIONS, MAX_POPULATION, MAX_VELOCITY_LIMIT,
    MIN_POPULATION,
};
use serde::{Serialize, Serializer};
use serde_json::{json, Map, Value as Json};

/// Largest seed accepted: 2^53 - 1, exact in a JavaScript number.
pub const MAX_SEED: u64 = (1 << 53) - 1;

/// The lower bound of a number.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Lower {
    /// The value may equal it.
    Inclusive(f64),
    /// The value must be above it.
    Exclusive(f64),
}

impl std::fmt::Display for Lower {
    /// The bound in words: "at least 0", "greater than 0".
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Lower::Inclusive(lo) => write!(f, "at least {lo}"),
            Lower::Exclusive(lo) => write!(f, "greater than {lo}"),
        }
    }
}

/// An option's value outside its bounds: the rule it breaks.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BoundError {
    /// A whole number above the largest of a range from 0.
    #[error("must be at most {max}, got {value}")]
    WholeAbove {
        /// The largest allowed.
        max: u64,
        /// The value given.
        value: u64,
    },
    /// A whole number outside `[min, max]`.
    #[error("must be between {min} and {max}, got {value}")]
    WholeOutside {
        /// The smallest allowed.
        min: u64,
        /// The largest allowed.
        max: u64,
        /// The value given.
        value: u64,
    },
    /// A number outside its bounds.
    #[error("must be {min} and at most {}, got {}", bpu_ssp_core::shown::shown(.max), bpu_ssp_core::shown::shown(.value))]
    Number {
        /// The lower bound.
        min: Lower,
        /// The largest allowed.
        max: f64,
        /// The value given.
        value: f64,
    },
    /// A pair with an end outside `[lo, hi]`.
    #[error("min and max must lie in [{lo}, {hi}], got [{min}, {max}]")]
    PairOutside {
        /// The smallest value of either.
        lo: f64,
        /// The largest value of either.
        hi: f64,
        /// The pair's `min`.
        min: f64,
        /// The pair's `max`.
        max: f64,
    },
    /// A pair whose `min` is not below its `max`.
    #[error("min must be less than max")]
    PairOrder,
}

/// What values an option takes.
#[derive(Debug, Clone, Copy)]
pub enum Kind {
    /// `true` or `false`.
    Bool,
    /// A whole number in `[min, max]`.
    Whole {
        /// Smallest.
        min: u64,
        /// Largest.
        max: u64,
    },
    /// A number above (or at) `min` and at most `max`.
    Number {
        /// The lower bound.
        min: Lower,
        /// The largest value.
        max: f64,
    },
    /// A `{min, max}` pair with `min < max`, both in `[lo, hi]`.
    Pair {
        /// Smallest value of either.
        lo: f64,
        /// Largest value of either.
        hi: f64,
    },
    /// One of `names`; `schema` gives the document's component for them,
    /// if there is one (otherwise the names are listed in place).
    Choice {
        /// The names, the default of a [`DefaultFrom::First`] option first.
        names: &'static [&'static str],
        /// The document's component schema of the names, by name.
        schema: Option<&'static str>,
    },
}

/// A value of an option, typed by its [`Kind`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    /// Of [`Kind::Bool`].
    Bool(bool),
    /// Of [`Kind::Whole`].
    Whole(u64),
    /// Of [`Kind::Number`].
    Number(f64),
    /// Of [`Kind::Pair`].
    Pair(Range),
    /// Of [`Kind::Choice`].
    Name(&'static str),
}

impl Value {
    /// The value as the API writes it.
    pub fn to_json(self) -> Json {
        match self {
            Value::Bool(b) => Json::Bool(b),
            Value::Whole(n) => json!(n),
            Value::Number(x) => json!(x),
            Value::Pair(r) => json!({"min": r.min, "max": r.max}),
            Value::Name(n) => Json::String(n.into()),
        }
    }

    /// The value of `kind` that `json` writes, if it is one.
    pub fn of(kind: Kind, json: &Json) -> Option<Value> {
        Some(match kind {
            Kind::Bool => Value::Bool(json.as_bool()?),
            Kind::Whole { .. } => Value::Whole(json.as_u64()?),
            Kind::Number { .. } => Value::Number(json.as_f64()?),
            Kind::Pair { .. } => Value::Pair(Range {
                min: json.get("min")?.as_f64()?,
                max: json.get("max")?.as_f64()?,
            }),
            Kind::Choice { names, .. } => {
                Value::Name(names.iter().copied().find(|n| json.as_str() == Some(*n))?)
            }
        })
    }

    fn name(self) -> &'static str {
        match self {
            Value::Name(n) => n,
            _ => "",
        }
    }
}

/// Where an option's default comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DefaultFrom {
    /// The preset's (and algorithm's) settings.
    Settings,
    /// The first of its names (`preset`, `algorithm`, which choose the
    /// settings the others default to).
    First,
    /// Drawn at submission (the seed).
    Drawn,
}

/// One option.
#[derive(Debug, Clone, Copy)]
pub struct OptionSpec {
    /// Its name in `options` and in the query.
    pub name: &'static str,
    /// Its values.
    pub kind: Kind,
    /// What it is, for the document; the default, the bounds and what it
    /// applies to are added from the entry.
    pub doc: &'static str,
    /// The presets it applies to.
    pub presets: &'static [Preset],
    /// The algorithms it applies to.
    pub algorithms: &'static [AlgorithmKind],
    /// Said after "applies to ... only" when it is refused.
    pub why: &'static str,
    /// Where its default comes from.
    pub default: DefaultFrom,
    /// Its value in settings it applies to.
    pub get: fn(&Settings) -> Option<Value>,
    /// Puts a value (already of its kind and within its bounds) into
    /// settings it applies to.
    pub set: fn(&mut Settings, Value),
}

pub const BOTH_PRESETS: &[Preset] = &[Preset::Field, Preset::Paper];
pub const FIELD: &[Preset] = &[Preset::Field];
pub const PAPER: &[Preset] = &[Preset::Paper];
pub const BOTH_ALGORITHMS: &[AlgorithmKind] = &[AlgorithmKind::Cepso, AlgorithmKind::Pso];
pub const CEPSO: &[AlgorithmKind] = &[AlgorithmKind::Cepso];
pub const PSO: &[AlgorithmKind] = &[AlgorithmKind::Pso];

const CEPSO_ONLY: &str = "; \"pso\" clamps at the bounds and takes its coefficients from inertia_schedule";

/// The pair a pair option is given.
pub fn pair(v: Value) -> Range {
    match v {
        Value::Pair(r) => r,
        _ => unreachable!("a pair option is given a pair"),
    }
}

/// The number a whole option is given.
pub fn whole(v: Value) -> u64 {
    match v {
        Value::Whole(n) => n,
        _ => unreachable!("a whole option is given a whole number"),
    }
}

/// The number a number option is given.
pub fn number(v: Value) -> f64 {
    match v {
        Value::Number(x) => x,
        _ => unreachable!("a number option is given a number"),
    }
}

/// The flag a bool option is given.
pub fn flag(v: Value) -> bool {
    match v {
        Value::Bool(b) => b,
        _ => unreachable!("a bool option is given a bool"),
    }
}

/// The entries of a list of options, each written as
/// `name, kind, doc, presets, algorithms, why, default, get, set`.
macro_rules! options {
    ($({$name:literal, $kind:expr, $doc:literal, $presets:expr, $algorithms:expr, $why:expr,
        $default:expr, $get:expr, $set:expr $(,)?}),* $(,)?) => {
        &[$(OptionSpec {
            name: $name,
            kind: $kind,
            doc: $doc,
            presets: $presets,
            algorithms: $algorithms,
            why: $why,
            default: $default,
            get: $get,
            set: $set,
        }),*]
    };
}

/// Every option of a job, in the order the API writes them.
pub static OPTIONS: &[OptionSpec] = options![
    {"preset", Kind::Choice { names: &["field", "paper"], schema: Some("PresetName") },
        "The procedure.",
        BOTH_PRESETS, BOTH_ALGORITHMS, "", DefaultFrom::First,
        |s| Some(Value::Name(s.preset.as_str())), |_, _| {}},
    {"algorithm", Kind::Choice { names: &["cepso", "pso"], schema: Some("AlgorithmName") },
        "Optimiser of the global stage.",
        BOTH_PRESETS, BOTH_ALGORITHMS, "", DefaultFrom::First,
        |s| Some(Value::Name(s.algorithm.as_str())), |_, _| {}},
    {"population", Kind::Whole { min: MIN_POPULATION as u64, max: MAX_POPULATION as u64 },
        "Swarm size m (the paper's Table 2: 100).",
        BOTH_PRESETS, BOTH_ALGORITHMS, "", DefaultFrom::Settings,
        |s| Some(Value::Whole(s.population as u64)), |s, v| s.population = whole(v) as usize},
    {"max_iterations", Kind::Whole { min: 1, max: MAX_ITERATIONS as u64 },
        "Iterations per run t_max (the paper's Table 2: 200).",
        BOTH_PRESETS, BOTH_ALGORITHMS, "", DefaultFrom::Settings,
        |s| Some(Value::Whole(s.max_iterations as u64)), |s, v| s.max_iterations = whole(v) as usize},
    {"tolerance_deg", Kind::Number { min: Lower::Exclusive(0.0), max: MAX_TOLERANCE_DEG },
        "Delta (deg): a fresh run is started while the best objective (eq 11) is above it and \
         restarts remain.",
        PAPER, BOTH_ALGORITHMS,
        " (the field preset restarts while no run finds a linkage that follows the data as \
         closely as a smooth curve does)",
        DefaultFrom::Settings,
        |s| s.tolerance_deg.map(Value::Number), |s, v| s.tolerance_deg = Some(number(v))},
    {"max_restarts", Kind::Whole { min: 0, max: MAX_RESTARTS as u64 },
        "Restarts allowed after the first run.",
        BOTH_PRESETS, BOTH_ALGORITHMS, "", DefaultFrom::Settings,
        |s| Some(Value::Whole(s.max_restarts as u64)), |s, v| s.max_restarts = whole(v) as usize},
    {"bounds_m", Kind::Pair { lo: 0.0, hi: MAX_BOUND_M },
        "Search box of eq 13 for all five lengths (m).",
        PAPER, BOTH_ALGORITHMS, " (the field preset searches multiples of R_m: bounds_ratio)",
        DefaultFrom::Settings,
        |s| Some(Value::Pair(Range { min: s.bounds.0, max: s.bounds.1 })),
        |s, v| s.bounds = (pair(v).min, pair(v).max)},
    {"bounds_ratio", Kind::Pair { lo: 1.0, hi: MAX_BOUND_RATIO },
        "L, P and L_B searched in [min, max] x R_m and H in [0, max] x R_m.",
        FIELD, BOTH_ALGORITHMS, "", DefaultFrom::Settings,
        |s| Some(Value::Pair(Range { min: s.bounds.0, max: s.bounds.1 })),
        |s, v| s.bounds = (pair(v).min, pair(v).max)},
    {"velocity_limit", Kind::Number { min: Lower::Exclusive(0.0), max: MAX_VELOCITY_LIMIT },
        "v_max: velocities are kept in [-v_max, v_max] per iteration, in metres for the paper \
         preset and as a fraction of each coordinate's range for the field preset (at most 1).",
        BOTH_PRESETS, BOTH_ALGORITHMS, "", DefaultFrom::Settings,
        |s| Some(Value::Number(s.velocity_limit)), |s, v| s.velocity_limit = number(v)},
    {"inertia", Kind::Pair { lo: 0.0, hi: MAX_COEFFICIENT },
        "w_min and w_max of eq 18.",
        BOTH_PRESETS, CEPSO, CEPSO_ONLY, DefaultFrom::Settings,
        |s| s.cepso.map(|c| Value::Pair(c.inertia)),
        |s, v| if let Some(c) = s.cepso.as_mut() { c.inertia = pair(v) }},
    {"cognitive", Kind::Pair { lo: 0.0, hi: MAX_COEFFICIENT },
        "c1_min and c1_max of eq 19.",
        BOTH_PRESETS, CEPSO, CEPSO_ONLY, DefaultFrom::Settings,
        |s| s.cepso.map(|c| Value::Pair(c.cognitive)),
        |s, v| if let Some(c) = s.cepso.as_mut() { c.cognitive = pair(v) }},
    {"social", Kind::Pair { lo: 0.0, hi: MAX_COEFFICIENT },
        "c2_min and c2_max of eq 20.",
        BOTH_PRESETS, CEPSO, CEPSO_ONLY, DefaultFrom::Settings,
        |s| s.cepso.map(|c| Value::Pair(c.social)),
        |s, v| if let Some(c) = s.cepso.as_mut() { c.social = pair(v) }},
    {"opposition", Kind::Bool,
        "Opposition-based learning (eq 21).",
        BOTH_PRESETS, CEPSO, CEPSO_ONLY, DefaultFrom::Settings,
        |s| s.cepso.map(|c| Value::Bool(c.opposition)),
        |s, v| if let Some(c) = s.cepso.as_mut() { c.opposition = flag(v) }},
    {"boundary_rebound", Kind::Bool,
        "Boundary rebound of positions and velocities (eqs 22-23) instead of clamping.",
        BOTH_PRESETS, CEPSO, CEPSO_ONLY, DefaultFrom::Settings,
        |s| s.cepso.map(|c| Value::Bool(c.boundary_rebound)),
        |s, v| if let Some(c) = s.cepso.as_mut() { c.boundary_rebound = flag(v) }},
    {"inertia_schedule", Kind::Choice { names: &["constriction", "linear_decreasing"], schema: None },
        "Traditional PSO's coefficients: `constriction` is Clerc and Kennedy's constant \
         w = 0.7298 with c1 = c2 = 1.49618; `linear_decreasing` is Shi and Eberhart's w falling \
         linearly from 0.9 at the first iteration to 0.4 at the last, with c1 = c2 = 2 (see \
         docs/pso-baselines.md).",
        BOTH_PRESETS, PSO, "; CEPSO's schedules are inertia, cognitive and social",
        DefaultFrom::Settings,
        |s| s.pso.map(|p| Value::Name(match p.inertia {
            InertiaSchedule::Constant(_) => "constriction",
            InertiaSchedule::Linear { .. } => "linear_decreasing",
        })),
        |s, v| if let Some(p) = s.pso.as_mut() {
            *p = match v.name() {
                "linear_decreasing" => PsoSettings::shi_eberhart(),
                _ => PsoSettings::constriction(),
            }
        }},
    {"refine", Kind::Bool,
        "The robust weighted beam-angle fit after the global stage. Without it the answer is \
         the global stage's, accurate to a few per cent.",
        FIELD, BOTH_ALGORITHMS, "", DefaultFrom::Settings,
        |s| Some(Value::Bool(s.refine)), |s, v| s.refine = flag(v)},
    {"subsample", Kind::Whole { min: MIN_SUBSAMPLE as u64, max: MAX_SUBSAMPLE as u64 },
        "Samples of the global stage, spread evenly in crank angle.",
        FIELD, BOTH_ALGORITHMS, "", DefaultFrom::Settings,
        |s| s.subsample.map(|n| Value::Whole(n as u64)), |s, v| s.subsample = Some(whole(v) as usize)},
    {"global_objective", Kind::Choice { names: &["beam_angle", "crank_angle"], schema: Some("GlobalObjectiveName") },
        "What the global stage minimises.",
        FIELD, BOTH_ALGORITHMS, "", DefaultFrom::Settings,
        |s| Some(Value::Name(s.global_objective.as_str())),
        |s, v| s.global_objective = GlobalObjective::parse(v.name()).unwrap_or(s.global_objective)},
    {"front_arm_method", Kind::Choice { names: &["least_squares", "chauvenet"], schema: Some("FrontArmMethodName") },
        "How L_A is estimated.",
        BOTH_PRESETS, BOTH_ALGORITHMS, "", DefaultFrom::Settings,
        |s| Some(Value::Name(s.front_arm_method.as_str())),
        |s, v| s.front_arm_method = FrontArmMethod::parse(v.name()).unwrap_or(s.front_arm_method)},
    {"seed", Kind::Whole { min: 0, max: MAX_SEED },
        "Seed of every random draw. When absent the service draws one (below 2^53, so that \
         JavaScript clients keep it exactly) and reports it here.",
        BOTH_PRESETS, BOTH_ALGORITHMS, "", DefaultFrom::Drawn,
        |s| Some(Value::Whole(s.seed)), |s, v| s.seed = whole(v)},
];

impl OptionSpec {
    /// Whether the option applies to `preset` with `algorithm`.
    pub fn applies(&self, preset: Preset, algorithm: AlgorithmKind) -> bool {
        self.presets.contains(&preset) && self.algorithms.contains(&algorithm)
    }

    /// Why it is refused with `preset` and `algorithm` (which it does not
    /// apply to).
    pub fn refusal(&self, preset: Preset) -> OptionRule {
        let names = |n: Vec<&str>| {
            n.iter()
                .map(|n| format!("{n:?}"))
                .collect::<Vec<_>>()
                .join(" or ")
        };
        let only = if !self.presets.contains(&preset) {
            let p = names(self.presets.iter().map(|p| p.as_str()).collect());
            format!("preset {p}")
        } else {
            let a = names(self.algorithms.iter().map(|a| a.as_str()).collect());
            format!("algorithm {a}")
        };
        OptionRule::NotHere { only, why: self.why }
    }

    /// Checks `v` against the option's bounds; the rule it breaks, in words.
    pub fn check(&self, v: Value) -> Result<(), BoundError> {
        match (self.kind, v) {
            (Kind::Whole { min, max }, Value::Whole(n)) if n < min || n > max => Err(if min == 0 {
                BoundError::WholeAbove { max, value: n }
            } else {
                BoundError::WholeOutside { min, max, value: n }
            }),
            (Kind::Number { min, max }, Value::Number(x)) => {
                let above = match min {
                    Lower::Inclusive(lo) => x >= lo,
                    Lower::Exclusive(lo) => x > lo,
                };
                if above && x <= max {
                    Ok(())
                } else {
                    Err(BoundError::Number { min, max, value: x })
                }
            }
            (Kind::Pair { lo, hi }, Value::Pair(r)) => {
                let inside = |x: f64| (lo..=hi).contains(&x);
                if !(inside(r.min) && inside(r.max)) {
                    Err(BoundError::PairOutside {
                        lo,
                        hi,
                        min: r.min,
                        max: r.max,
                    })
                } else if r.min >= r.max {
                    Err(BoundError::PairOrder)
                } else {
                    Ok(())
                }
            }
            _ => Ok(()),
        }
    }

    /// Its default in each preset and algorithm it applies to.
    fn defaults(&self) -> Vec<(Preset, AlgorithmKind, Value)> {
        let mut out = Vec::new();
        for &p in self.presets {
            for &a in self.algorithms {
                let value = match (self.default, self.kind) {
                    (DefaultFrom::First, Kind::Choice { names, .. }) => Some(Value::Name(names[0])),
                    (DefaultFrom::Settings, _) => (self.get)(&Settings::defaults(p, a)),
                    _ => None,
                };
                out.extend(value.map(|v| (p, a, v)));
            }
        }
        out
    }

    /// Its default when one value serves everywhere it applies.
    pub fn single_default(&self) -> Option<Value> {
        let d = self.defaults();
        let first = d.first()?.2;
        d.iter().all(|(_, _, v)| *v == first).then_some(first)
    }

    /// The description the document gives it.
    pub fn description(&self) -> String {
        let mut only = Vec::new();
        let names = |n: Vec<&str>| {
            n.iter()
                .map(|n| format!("`{n}`"))
                .collect::<Vec<_>>()
                .join(" or ")
        };
        if self.presets.len() < BOTH_PRESETS.len() {
            only.push(format!(
                "preset {}",
                names(self.presets.iter().map(|p| p.as_str()).collect())
            ));
        }
        if self.algorithms.len() < BOTH_ALGORITHMS.len() {
            only.push(format!(
                "algorithm {}",
                names(self.algorithms.iter().map(|a| a.as_str()).collect())
            ));
        }
        let mut text = self.doc.to_string();
        if !only.is_empty() {
            text.push_str(&format!(" Only with {}.", only.join(" and ")));
        }
        let shown = |v: Value| match v {
            Value::Pair(r) => format!("[{}, {}]", r.min, r.max),
            Value::Name(n) => format!("`{n}`"),
            other => other.to_json().to_string(),
        };
        if self.default != DefaultFrom::Drawn {
            match self.single_default() {
                Some(v) => text.push_str(&format!(" Default {}.", shown(v))),
                None => {
                    // Keyed by preset, and by algorithm too where that differs.
                    let d = self.defaults();
                    let by_preset = |p: Preset| d.iter().filter(move |(q, _, _)| *q == p);
                    let mut parts = Vec::new();
                    for &p in self.presets {
                        let mine: Vec<_> = by_preset(p).collect();
                        if mine.iter().all(|(_, _, v)| *v == mine[0].2) {
                            parts.push(format!("{} {}", p.as_str(), shown(mine[0].2)));
                        } else {
                            for (_, a, v) in mine {
                                parts.push(format!("{} with {} {}", p.as_str(), a.as_str(), shown(*v)));
                            }
                        }
                    }
                    text.push_str(&format!(" Default: {}.", parts.join(", ")));
                }
            }
        }
        text
    }
}

/// An option that cannot be used, by name, and the rule it breaks.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {rule}")]
pub struct OptionError {
    /// The option's name (in `options`).
    pub field: String,
    /// The rule.
    pub rule: OptionRule,
}

/// The rule an option breaks, worded as the API says it after the
/// option's name.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OptionRule {
    /// No option of [`OPTIONS`] has the name (a record of a later build,
    /// or of an option since retired).
    #[error("is not an option of this version")]
    Unknown,
    /// The value is not of the option's kind.
    #[error("cannot be {0}")]
    WrongKind(Json),
    /// The option does not apply to the preset or the algorithm chosen.
    #[error("applies to {only} only{why}")]
    NotHere {
        /// What it applies to: `preset "field"`, `algorithm "pso"`.
        only: String,
        /// Why, as a clause of the message (from the declaration).
        why: &'static str,
    },
    /// The value is outside the option's bounds.
    #[error(transparent)]
    Bound(#[from] BoundError),
    /// A drawn option (the seed) absent from a stored job.
    #[error("is missing")]
    Missing,
}

/// An [`OptionError`].
pub fn error(field: &str, rule: OptionRule) -> OptionError {
    OptionError {
        field: field.to_string(),
        rule,
    }
}

/// The `options` object: the given options by name, each value in the
/// API's JSON. Read from JSON by `http::options::OptionsSeed` over
/// [`OPTIONS`], which refuses unknown names and values of the wrong kind;
/// the bounds and what applies where are checked by [`resolve`].
#[derive(Debug, Clone, PartialEq, std::default::Default)]
pub struct JobOptions(pub(crate) Vec<(String, Json)>);

impl JobOptions {
    /// Options from `(name, value)` entries, as they come.
    pub fn from_entries(entries: Vec<(String, Json)>) -> Self {
        JobOptions(entries)
    }

    /// The entries.
    pub fn entries(&self) -> &[(String, Json)] {
        &self.0
    }

    /// The value of `name`, if given.
    pub fn get(&self, name: &str) -> Option<&Json> {
        self.0.iter().find(|(n, _)| n == name).map(|(_, v)| v)
    }

    /// Gives `name` the value `value`.
    pub fn set(&mut self, name: &str, value: Json) {
        match self.0.iter_mut().find(|(n, _)| n == name) {
            Some(entry) => entry.1 = value,
            None => self.0.push((name.to_string(), value)),
        }
    }

    /// The options as a JSON object.
    pub fn to_map(&self) -> Map<String, Json> {
        self.0.iter().cloned().collect()
    }
}

impl Serialize for JobOptions {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_map(self.0.iter().map(|(k, v)| (k, Written(v))))
    }
}

/// A value written as the API always has: a pair `min` first (a JSON map
/// here sorts its keys), so that a request's canonical form, which its
/// fingerprint digests, is the one earlier builds wrote.
struct Written<'a>(&'a Json);

impl Serialize for Written<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct Pair<'a> {
            min: &'a Json,
            max: &'a Json,
        }
        match self.0 {
            Json::Object(o) if o.len() == 2 && o.contains_key("min") && o.contains_key("max") => Pair {
                min: &o["min"],
                max: &o["max"],
            }
            .serialize(s),
            other => other.serialize(s),
        }
    }
}

/// Whether [`resolve`] draws the options of [`DefaultFrom::Drawn`] when they
/// are absent (at submission) or refuses their absence (a stored job).
#[derive(Debug, Clone, Copy)]
pub enum Draw {
    /// Draw them.
    Fresh(fn() -> u64),
    /// They must be given.
    Never,
}

/// The settings `o` asks for: the defaults of its preset and algorithm
/// with the given options over them, each checked to apply there and to
/// be within its bounds. The core's own rules (those between options, the
/// field preset's velocity limit) are checked when the settings become a
/// configuration.
pub fn resolve(specs: &[OptionSpec], o: &JobOptions, draw: Draw) -> Result<Settings, OptionError> {
    let mut given = Vec::new();
    for (name, json) in o.entries() {
        let spec = specs
            .iter()
            .find(|s| s.name == name)
            .ok_or_else(|| error(name, OptionRule::Unknown))?;
        let value =
            Value::of(spec.kind, json).ok_or_else(|| error(name, OptionRule::WrongKind(json.clone())))?;
        given.push((spec, value));
    }
    let chosen = |name: &str| given.iter().find(|(s, _)| s.name == name).map(|(_, v)| v.name());
    let preset = chosen("preset").and_then(Preset::parse).unwrap_or(Preset::Field);
    let algorithm = chosen("algorithm")
        .and_then(AlgorithmKind::parse)
        .unwrap_or(AlgorithmKind::Cepso);
    for (spec, _) in &given {
        if !spec.applies(preset, algorithm) {
            return Err(error(spec.name, spec.refusal(preset)));
        }
    }
    let mut s = Settings::defaults(preset, algorithm);
    for spec in specs {
        match given.iter().find(|(g, _)| g.name == spec.name) {
            Some((_, v)) => {
                spec.check(*v).map_err(|rule| error(spec.name, rule.into()))?;
                (spec.set)(&mut s, *v);
            }
            None if spec.default == DefaultFrom::Drawn && spec.applies(preset, algorithm) => match draw {
                Draw::Fresh(f) => (spec.set)(&mut s, Value::Whole(f())),
                Draw::Never => return Err(error(spec.name, OptionRule::Missing)),
            },
            None => {}
        }
    }
    Ok(s)
}

/// The options as `s` runs them: every option that applies, in the
/// table's order.
pub fn effective(specs: &[OptionSpec], s: &Settings) -> JobOptions {
    JobOptions(
        specs
            .iter()
            .filter(|spec| spec.applies(s.preset, s.algorithm))
            .filter_map(|spec| Some((spec.name.to_string(), (spec.get)(s)?.to_json())))
            .collect(),
    )
}
