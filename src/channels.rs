//! The channels a record may carry beyond the beam and crank angles,
//! declared once in [`CHANNELS`], as [`crate::options::OPTIONS`] declares
//! the options: each entry's name, unit, alternative unit, bounds, whether
//! it has a value per sample, its CSV column, what it needs and what uses
//! it. From the table follow the cycle's JSON fields (`Cycle` of `POST
//! /v1/jobs` and `/v1/simulate`'s answer, `TorqueCycle` of `POST
//! /v1/torque`), the CSV columns, the OpenAPI document's properties with
//! their bounds and descriptions, the rules checked here ([`check`]) and
//! the stored record's named channels (`storage::record`). The numeric
//! core takes its channels as [`LoadChannelsRecord`]; [`load_channels`]
//! and [`Channels::from_load`] are the one place that maps names to it.
//!
//! See docs/channels.md for what a new channel touches.

use std::cell::Cell;

use bpu_ssp_core::crank_reading::MAX_MOTOR_RPM;
use bpu_ssp_core::torque::card::{MAX_LOAD_N, MAX_TIME_S};
use bpu_ssp_core::torque::counterbalance::MAX_POWER_W;
use bpu_ssp_core::torque::units::{newtons, pounds};
use bpu_ssp_core::torque::LoadChannelsRecord;

/// How a channel's values relate to the samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sampling {
    /// One value per sample of the record.
    PerSample,
    /// Times of events (s, from the record's first time stamp), as many as
    /// happened: a once-per-turn switch's firings. In CSV a 0/1 column
    /// marks the samples where one happened ([`Csv::Marks`]).
    Events,
}

/// How a channel is written in a CSV record.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Csv {
    /// A column of numbers under the channel's name (and one under its
    /// alternative unit's). `only_with`: channels beside one of whose
    /// columns this one's is read, and otherwise ignored as a time stamp of
    /// another form (times serve the load's torque and the crank angle;
    /// historians export them with every record); empty: always read. A
    /// record without a `crank_angle_deg` column reads it too, as the
    /// crank angle is then found from the times.
    Values { only_with: &'static [&'static str] },
    /// A 0/1 column of that name marking the samples at which an event
    /// happened; the channel is the times (`time_s`) of the marked
    /// samples, so the CSV needs a `time_s` column with it.
    Marks(&'static str),
}

/// What a channel is unusable without.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Requires {
    /// Another channel, without which this one would be silently unused:
    /// refused, naming this one.
    Channel(&'static str),
    /// Any one of several consumers, each with the channels and the
    /// request's fields it needs: refused, naming this channel and each
    /// consumer with what it lacks, when none has all it needs.
    AnyOf(&'static [Consumer]),
    /// Used only to find a job's crank angle where the cycle has none:
    /// refused, naming itself, by a request that takes no such record
    /// (`POST /v1/torque`, whose card has its crank angle).
    CrankAngleSource,
    /// A field of the cycle its consumer cannot do without, where the
    /// cycle has that field (a cycle without it takes the value from
    /// elsewhere, as `/v1/torque` its front arm from the unit's
    /// dimensions): its absence is refused, naming that field.
    Field {
        /// The field's name in the cycle.
        name: &'static str,
        /// Why, said after "is needed with cycle.<channel>: ".
        why: &'static str,
    },
}

/// A consumer of a channel and what it needs besides it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Consumer {
    /// What it is (`the gearbox torque`).
    pub name: &'static str,
    /// The channels it needs.
    pub channels: &'static [&'static str],
    /// The request's top-level fields it needs (`motor`).
    pub fields: &'static [&'static str],
}

/// The crank angle of a record that has none: from the times, the motor's
/// speed, its power with the nameplate, and the switch.
pub const CRANK_ANGLE: &str = "the crank angle of a record without one";

/// A channel's second unit on the wire, converted into the channel's own
/// once, at the edge: the rules are checked in the unit sent, so that an
/// error names the field and the value the caller wrote.
#[derive(Debug, Clone, Copy)]
pub struct AltUnit {
    /// The field and column (`polished_rod_load_lbf`).
    pub name: &'static str,
    /// The unit as messages write it (`lbf`).
    pub unit: &'static str,
    /// The quantity (`load`), this unit in words (`pounds`) and the
    /// channel's own (`newtons`), for "give the load in newtons (...) or in
    /// pounds (...), not both".
    pub words: (&'static str, &'static str, &'static str),
    /// A value in the channel's unit from one in this unit.
    pub to_base: fn(f64) -> f64,
    /// A value in this unit from one in the channel's: its bound.
    pub from_base: fn(f64) -> f64,
    /// Its description in the document.
    pub doc: &'static str,
}

/// One channel.
#[derive(Debug, Clone, Copy)]
pub struct ChannelSpec {
    /// Its field in `cycle`, its CSV column and its stored name.
    pub name: &'static str,
    /// Its unit, as messages and the stored record write it.
    pub unit: &'static str,
    /// Why the bound is where it is, said after the unit in the message
    /// of a value beyond it (`2 MN, beyond any rod string`); may be empty.
    pub bound_why: &'static str,
    /// The largest |value| accepted, from the core's constants.
    pub bound: f64,
    /// What the channel is in a message of another channel that needs it
    /// (`the load channel`).
    pub called: &'static str,
    /// The same quantity in another unit, if the wire takes one.
    pub alternative: Option<AltUnit>,
    /// One value per sample, or events.
    pub sampling: Sampling,
    /// Whether each value must exceed the one before.
    pub increasing: bool,
    /// Why a record whose every value is the same is refused, if it is:
    /// a quantity that moves with every stroke of a working unit, so that
    /// one value throughout is a stuck or disconnected sensor.
    pub varies: Option<&'static str>,
    /// Its CSV form.
    pub csv: Csv,
    /// What it is unusable without.
    pub requires: &'static [Requires],
    /// What uses it, said when it comes without what it requires.
    pub used_by: &'static str,
    /// Its description in the document, bounds and sample counts added
    /// by the schema.
    pub doc: &'static str,
}

/// The torque's displacement rule, shared by the load channel.
const LOAD_NEEDS_DISPLACEMENT: Requires = Requires::Field {
    name: "displacement_m",
    why: "the torque factor's scale is the front arm L_A, which only the displacement gives",
};

/// Every channel, in the order of the cycle's fields, the CSV's columns
/// and the stored record.
pub const CHANNELS: &[ChannelSpec] = &[
    ChannelSpec {
        name: "polished_rod_load_n",
        unit: "N",
        bound_why: "2 MN, beyond any rod string",
        bound: MAX_LOAD_N,
        called: "the load channel",
        alternative: Some(AltUnit {
            name: "polished_rod_load_lbf",
            unit: "lbf",
            words: ("load", "pounds", "newtons"),
            to_base: newtons,
            from_base: pounds,
            doc: "The load per sample in pounds-force, as field dynamometers record\n\
                  it; give this or `polished_rod_load_n`.",
        }),
        sampling: Sampling::PerSample,
        increasing: false,
        varies: Some(
            "a rod string's load rises and falls with every stroke, so a load cell that reads one value \
             throughout is stuck or disconnected",
        ),
        csv: Csv::Values { only_with: &[] },
        requires: &[LOAD_NEEDS_DISPLACEMENT],
        used_by: "the gearbox torque",
        doc: "The load cell's reading per sample (N), the dynamometer card's load\n\
              channel: with it the answer carries the gearbox torque (a job's\n\
              `result.torque`), which needs a counterbalance (`counterbalance`,\n\
              or `motor_power_w` with `time_s`) and, in a job, `displacement_m`\n\
              too (for the front arm); its gearbox loading needs a gear\n\
              reducer's rating (`api_designation` or `gearbox_rating_n_m`).\n\
              Give this or `polished_rod_load_lbf`.",
    },
    ChannelSpec {
        name: "time_s",
        unit: "s",
        bound_why: "Unix time in seconds until the year 2286",
        bound: MAX_TIME_S,
        called: "the times",
        alternative: None,
        sampling: Sampling::PerSample,
        increasing: true,
        varies: None,
        csv: Csv::Values {
            only_with: &[
                "polished_rod_load_n",
                "motor_speed_rpm",
                "motor_power_w",
                "crank_switch_times_s",
            ],
        },
        requires: &[],
        used_by: "the gearbox torque",
        doc: "Time per sample (s), strictly increasing: for the crank's speed and\n\
              acceleration, the polished-rod power, the strokes per minute, the\n\
              articulating-inertia torque and motor power; and, in a job whose\n\
              cycle has no `crank_angle_deg`, for the crank angle (from\n\
              `motor_speed_rpm`, else `motor_power_w` with `motor`, else at\n\
              constant speed: see `result.crank_angle`). In seconds: a record\n\
              whose beam angle (or crank angle) repeats outside 0.1 to 30\n\
              strokes a minute in them is refused.",
    },
    ChannelSpec {
        name: "motor_power_w",
        unit: "W",
        bound_why: "",
        bound: MAX_POWER_W,
        called: "the motor's power",
        alternative: None,
        sampling: Sampling::PerSample,
        increasing: false,
        varies: Some(
            "the motor's power follows the gearbox torque through every stroke, so a meter that reads one \
             value throughout is stuck or disconnected",
        ),
        csv: Csv::Values { only_with: &[] },
        requires: &[Requires::AnyOf(&[
            Consumer {
                name: "the gearbox torque",
                channels: &["polished_rod_load_n"],
                fields: &[],
            },
            Consumer {
                name: CRANK_ANGLE,
                channels: &["time_s"],
                fields: &["motor"],
            },
        ])],
        used_by: "the gearbox torque",
        doc: "The motor's input power per sample (W), negative while it\n\
              generates: with `time_s` and without `counterbalance`, the\n\
              counterbalance is estimated from it (Rowlan, McCoy and Podio's\n\
              second method: net torque = power x efficiency / crank speed).\n\
              In a job whose cycle has no `crank_angle_deg` and no\n\
              `motor_speed_rpm`, with `time_s` and the nameplate (`motor`), the\n\
              motor's speed is read from it through the nameplate's slip line,\n\
              and the crank angle from that speed.",
    },
    ChannelSpec {
        name: "motor_speed_rpm",
        unit: "rpm",
        bound_why: "the fastest induction motor's synchronous speed",
        bound: MAX_MOTOR_RPM,
        called: "the motor's speed",
        alternative: None,
        sampling: Sampling::PerSample,
        increasing: false,
        varies: None,
        csv: Csv::Values { only_with: &[] },
        requires: &[Requires::Channel("time_s"), Requires::CrankAngleSource],
        used_by: CRANK_ANGLE,
        doc: "The motor's shaft speed per sample (rpm, above 0), as a drive or a\n\
              tachometer records it: in a job whose cycle has no\n\
              `crank_angle_deg`, with `time_s`, the crank angle is the motor's\n\
              revolutions over the drive ratio (`drive_ratio`, else estimated\n\
              from the beam angle's period).",
    },
    ChannelSpec {
        name: "crank_switch_times_s",
        unit: "s",
        bound_why: "",
        bound: MAX_TIME_S,
        called: "the crank switch",
        alternative: None,
        sampling: Sampling::Events,
        increasing: true,
        varies: None,
        csv: Csv::Marks("crank_switch"),
        requires: &[Requires::Channel("time_s"), Requires::CrankAngleSource],
        used_by: CRANK_ANGLE,
        doc: "The times a once-per-turn crank switch fired (s from the first\n\
              time stamp, or on the time stamps' own clock, such as Unix time,\n\
              when that clock starts later than the record lasts; within the\n\
              record, strictly increasing); in CSV a `crank_switch` column of\n\
              the switch's logged state (0/1, or its voltage), a sample marked\n\
              when on the side of the midpoint of the column's lowest and\n\
              highest values that holds fewer samples (a normally closed\n\
              switch reads high but while tripped), each run of marked\n\
              samples one firing at its first (a column of one level marks\n\
              none). In a job whose cycle\n\
              has no `crank_angle_deg`, its first firing is the crank angle's\n\
              zero, and with neither `motor_speed_rpm` nor `motor_power_w` the\n\
              crank turns at constant speed between its firings.",
    },
];

thread_local! {
    /// A table that replaces [`CHANNELS`] on this thread, for the tests
    /// that add a channel by its declaration alone.
    static TABLE: Cell<Option<&'static [ChannelSpec]>> = const { Cell::new(None) };
}

/// The table in force: [`CHANNELS`], or on a test's thread the table it
/// set with [`with_table`].
pub fn table() -> &'static [ChannelSpec] {
    TABLE.with(Cell::get).unwrap_or(CHANNELS)
}

/// Runs `f` with `table` in force on this thread (a test's extension of
/// [`CHANNELS`]).
pub fn with_table<R>(table: &'static [ChannelSpec], f: impl FnOnce() -> R) -> R {
    let before = TABLE.with(|t| t.replace(Some(table)));
    let out = f();
    TABLE.with(|t| t.set(before));
    out
}

/// The channel called `name` in the table in force.
pub fn spec(name: &str) -> Option<&'static ChannelSpec> {
    table().iter().find(|s| s.name == name)
}

/// The channel a wire name belongs to, and whether the name is its
/// alternative unit's.
pub fn by_wire_name(name: &str) -> Option<(&'static ChannelSpec, bool)> {
    table().iter().find_map(|s| {
        if s.name == name {
            Some((s, false))
        } else if s.alternative.is_some_and(|a| a.name == name) {
            Some((s, true))
        } else {
            None
        }
    })
}

/// The wire names of every channel, each with its alternative unit's after
/// it, in the table's order.
pub fn wire_names() -> impl Iterator<Item = &'static str> {
    table()
        .iter()
        .flat_map(|s| std::iter::once(s.name).chain(s.alternative.map(|a| a.name)))
}

/// A record's channels in their own units, by name, in the table's order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Channels(Vec<(&'static str, Vec<f64>)>);

impl Channels {
    /// The channel `name`'s values, if given.
    pub fn get(&self, name: &str) -> Option<&[f64]> {
        self.0.iter().find(|(n, _)| *n == name).map(|(_, v)| v.as_slice())
    }

    /// Whether `name` is given.
    pub fn has(&self, name: &str) -> bool {
        self.get(name).is_some()
    }

    /// Sets the channel `name` (a name of the table in force).
    pub fn insert(&mut self, name: &'static str, values: Vec<f64>) {
        self.0.retain(|(n, _)| *n != name);
        self.0.push((name, values));
        let t = table();
        self.0
            .sort_by_key(|(n, _)| t.iter().position(|s| s.name == *n).unwrap_or(usize::MAX));
    }

    /// Counts the time stamps from the first: the analysis takes only
    /// their differences, and a record stamped in Unix time (1.8e9 s)
    /// then gives what the same record stamped from zero gives. The crank
    /// switch's firings count from the first time stamp; firings that all
    /// lie within the record on its own clock, when that clock starts
    /// after the record's span (so that the two readings cannot overlap),
    /// are on the clock of the time stamps and are counted from the first
    /// the same way.
    pub fn time_from_first_sample(&mut self) {
        let Some((first, last)) = self.get("time_s").and_then(|t| Some((*t.first()?, *t.last()?))) else {
            return;
        };
        let on_clock = first > last - first
            && self
                .get("crank_switch_times_s")
                .is_some_and(|f| f.iter().all(|v| (first..=last).contains(v)));
        for (name, values) in self.0.iter_mut() {
            if *name == "time_s" || (on_clock && *name == "crank_switch_times_s") {
                values.iter_mut().for_each(|v| *v -= first);
            }
        }
    }

    /// The channels given, in the table's order.
    pub fn iter(&self) -> impl Iterator<Item = (&'static str, &[f64])> {
        self.0.iter().map(|(n, v)| (*n, v.as_slice()))
    }

    /// Whether none is given.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// The channels of the core's torque analysis, by name.
    pub fn from_load(c: &LoadChannelsRecord) -> Self {
        let mut out = Channels::default();
        out.insert("polished_rod_load_n", c.polished_rod_load_n.clone());
        if let Some(t) = &c.time_s {
            out.insert("time_s", t.clone());
        }
        if let Some(p) = &c.motor_power_w {
            out.insert("motor_power_w", p.clone());
        }
        out
    }
}

/// The channels of the core's torque analysis, if the record has its load.
pub fn load_channels(c: &Channels) -> Option<LoadChannelsRecord> {
    let owned = |name: &str| c.get(name).map(<[f64]>::to_vec);
    Some(LoadChannelsRecord {
        polished_rod_load_n: owned("polished_rod_load_n")?,
        time_s: owned("time_s"),
        motor_power_w: owned("motor_power_w"),
    })
}

/// A channel that breaks a rule of its declaration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ChannelError {
    /// A per-sample channel of the wrong length.
    #[error("must have one value per sample of {counted_by} ({samples}), got {got}")]
    Length {
        /// The field (a wire name).
        field: &'static str,
        /// The field whose length is the record's samples (a wire name):
        /// the crank angle, or the beam angle of a cycle without one.
        counted_by: &'static str,
        /// The record's samples.
        samples: usize,
        /// The values given.
        got: usize,
    },
    /// A value beyond the bound, or not finite.
    #[error("must be a finite number between -{bound} and {bound} {unit}, got {}", bpu_ssp_core::shown::shown(.value))]
    OutOfBounds {
        /// The field (a wire name).
        field: &'static str,
        /// The sample.
        index: usize,
        /// The bound, as shown.
        bound: String,
        /// The unit, with why the bound is there.
        unit: String,
        /// The value.
        value: f64,
    },
    /// A value not above the one before.
    #[error("must increase strictly, got {} after {}", bpu_ssp_core::shown::shown(.value), bpu_ssp_core::shown::shown(.previous))]
    NotIncreasing {
        /// The field.
        field: &'static str,
        /// The sample.
        index: usize,
        /// The value.
        value: f64,
        /// The value before.
        previous: f64,
    },
    /// A channel that must move over the record reads one value at every
    /// sample.
    #[error("must vary over the record: {why}; got the same value at every sample")]
    Flat {
        /// The field (a wire name).
        field: &'static str,
        /// Why ([`ChannelSpec::varies`]).
        why: &'static str,
    },
    /// Both units of one channel.
    #[error("give the {quantity} in {base_words} ({base}) or in {alt_words} ({alt}), not both")]
    BothUnits {
        /// The alternative's name, the field.
        alt: &'static str,
        /// The channel's name.
        base: &'static str,
        /// What it is (`load`).
        quantity: &'static str,
        /// Its unit in words.
        base_words: &'static str,
        /// The alternative in words.
        alt_words: &'static str,
    },
    /// A channel without the channel it needs.
    #[error("{}", unused_rule(.used_by, .needs.0))]
    Unused {
        /// The channel given.
        field: &'static str,
        /// What uses it.
        used_by: &'static str,
        /// The channel it needs.
        needs: Needed,
    },
    /// A channel that none of its consumers can use here.
    #[error("{rule}")]
    Unusable {
        /// The channel given.
        field: &'static str,
        /// Why, and what would make it usable.
        rule: String,
    },
    /// A channel without the cycle's field it needs.
    #[error("is needed with cycle.{channel}: {why}")]
    Needs {
        /// The field missing.
        field: &'static str,
        /// The channel given.
        channel: &'static str,
        /// Why.
        why: &'static str,
    },
}

/// The channel another needs, compared by name.
#[derive(Debug, Clone, Copy)]
pub struct Needed(pub &'static ChannelSpec);

impl PartialEq for Needed {
    fn eq(&self, other: &Self) -> bool {
        self.0.name == other.0.name
    }
}

/// "is for the gearbox torque, which needs the load channel: give
/// cycle.polished_rod_load_n (or polished_rod_load_lbf) as well, or leave
/// it out": the rule of a value that only `needs` makes usable.
pub fn unused_rule(used_by: &str, needs: &ChannelSpec) -> String {
    let alt = needs
        .alternative
        .map(|a| format!(" (or {})", a.name))
        .unwrap_or_default();
    format!(
        "is for {used_by}, which needs {}: give cycle.{}{alt} as well, or leave it out",
        needs.called, needs.name
    )
}

impl ChannelError {
    /// The error with `of` (a wire name) as the field that sets the
    /// record's samples, for a cycle whose samples are not its crank
    /// angle's.
    pub fn counted_by(self, of: &'static str) -> Self {
        match self {
            ChannelError::Length {
                field, samples, got, ..
            } => ChannelError::Length {
                field,
                counted_by: of,
                samples,
                got,
            },
            other => other,
        }
    }

    /// The field at fault, as the API names it (`cycle.time_s[9]`).
    pub fn field(&self) -> String {
        match self {
            ChannelError::Length { field, .. }
            | ChannelError::Flat { field, .. }
            | ChannelError::Unused { field, .. }
            | ChannelError::Unusable { field, .. } => {
                format!("cycle.{field}")
            }
            ChannelError::OutOfBounds { field, index, .. }
            | ChannelError::NotIncreasing { field, index, .. } => {
                format!("cycle.{field}[{index}]")
            }
            ChannelError::BothUnits { alt, .. } => format!("cycle.{alt}"),
            ChannelError::Needs { field, .. } => format!("cycle.{field}"),
        }
    }
}

/// Checks the values of `field` (sent in `unit`, bounded by `bound`) by
/// `spec`'s rules of length and bounds.
fn check_values(
    spec: &ChannelSpec,
    field: &'static str,
    values: &[f64],
    samples: usize,
    (bound, shown, unit): (f64, String, String),
) -> Result<(), ChannelError> {
    if spec.sampling == Sampling::PerSample && values.len() != samples {
        return Err(ChannelError::Length {
            field,
            counted_by: "cycle.crank_angle_deg",
            samples,
            got: values.len(),
        });
    }
    if let Some(index) = values.iter().position(|v| !(v.is_finite() && v.abs() <= bound)) {
        return Err(ChannelError::OutOfBounds {
            field,
            index,
            bound: shown,
            unit,
            value: values[index],
        });
    }
    match spec.varies {
        Some(why) if values.len() >= 2 && values.iter().all(|v| *v == values[0]) => {
            Err(ChannelError::Flat { field, why })
        }
        _ => Ok(()),
    }
}

/// The channels as the wire sent them, each in its own unit or its
/// alternative's, into their own units: a value in the alternative unit is
/// checked there (so that the error is in the caller's words) and
/// converted; both units of one channel are refused.
pub fn resolve(sent: Vec<(&'static str, Vec<f64>)>, samples: usize) -> Result<Channels, ChannelError> {
    let mut out = Channels::default();
    for spec in table() {
        let base = sent.iter().find(|(n, _)| *n == spec.name);
        let alt = spec
            .alternative
            .and_then(|a| sent.iter().find(|(n, _)| *n == a.name).map(|x| (a, x)));
        match (base, alt) {
            (Some(_), Some((a, _))) => {
                return Err(ChannelError::BothUnits {
                    alt: a.name,
                    base: spec.name,
                    quantity: a.words.0,
                    base_words: a.words.2,
                    alt_words: a.words.1,
                })
            }
            (Some((_, v)), None) => out.insert(spec.name, v.clone()),
            (None, Some((a, (_, v)))) => {
                let bound = (a.from_base)(spec.bound);
                check_values(
                    spec,
                    a.name,
                    v,
                    samples,
                    (bound, format!("{bound:.0}"), a.unit.to_string()),
                )?;
                out.insert(spec.name, v.iter().map(|x| (a.to_base)(*x)).collect());
            }
            (None, None) => {}
        }
    }
    Ok(out)
}

/// Checks every channel of a record of `samples` samples by its
/// declaration: one value per sample (or events), within its bounds,
/// increasing where it must.
pub fn check(channels: &Channels, samples: usize) -> Result<(), ChannelError> {
    for spec in table() {
        let Some(values) = channels.get(spec.name) else {
            continue;
        };
        let unit = if spec.bound_why.is_empty() {
            spec.unit.to_string()
        } else {
            format!("{} ({})", spec.unit, spec.bound_why)
        };
        check_values(
            spec,
            spec.name,
            values,
            samples,
            (spec.bound, spec.bound.to_string(), unit),
        )?;
        if spec.increasing {
            if let Some(index) = (1..values.len()).find(|&i| values[i] <= values[i - 1]) {
                return Err(ChannelError::NotIncreasing {
                    field: spec.name,
                    index,
                    value: values[index],
                    previous: values[index - 1],
                });
            }
        }
    }
    Ok(())
}

/// The first channel given without a channel it requires, or without
/// what any of its consumers needs (`field_given` says whether a top-level
/// field of the request is given).
pub fn unused(channels: &Channels, field_given: &dyn Fn(&str) -> bool) -> Option<ChannelError> {
    table().iter().filter(|s| channels.has(s.name)).find_map(|s| {
        s.requires.iter().find_map(|r| match r {
            Requires::Channel(c) if !channels.has(c) => Some(ChannelError::Unused {
                field: s.name,
                used_by: s.used_by,
                needs: Needed(spec(c)?),
            }),
            Requires::AnyOf(consumers) => {
                let lacks = |c: &Consumer| {
                    let mut out: Vec<String> = c
                        .channels
                        .iter()
                        .filter(|n| !channels.has(n))
                        .map(|n| {
                            let alt = spec(n)
                                .and_then(|x| x.alternative)
                                .map(|a| format!(" (or {})", a.name))
                                .unwrap_or_default();
                            format!("cycle.{n}{alt}")
                        })
                        .collect();
                    out.extend(c.fields.iter().filter(|f| !field_given(f)).map(|f| f.to_string()));
                    out
                };
                if consumers.iter().any(|c| lacks(c).is_empty()) {
                    return None;
                }
                let said: Vec<String> = consumers
                    .iter()
                    .map(|c| format!("{}, which needs {}", c.name, lacks(c).join(" and ")))
                    .collect();
                Some(ChannelError::Unusable {
                    field: s.name,
                    rule: format!(
                        "is for {}: give what one of them needs, or leave it out",
                        said.join(", or for ")
                    ),
                })
            }
            _ => None,
        })
    })
}

/// The first channel given that only finds a job's crank angle, for a
/// request that takes no record without one (`POST /v1/torque`).
pub fn crank_angle_sources(channels: &Channels) -> Option<ChannelError> {
    table()
        .iter()
        .filter(|s| channels.has(s.name))
        .find(|s| s.requires.contains(&Requires::CrankAngleSource))
        .map(|s| ChannelError::Unusable {
            field: s.name,
            rule: format!(
                "is for {}, which this request does not take (its card has cycle.crank_angle_deg): leave it out",
                s.used_by
            ),
        })
}

/// The first field of the cycle a given channel needs and the cycle lacks;
/// `given(name)` says whether the cycle has its field `name` given, none
/// when the cycle has no such field.
pub fn missing_field(channels: &Channels, given: impl Fn(&str) -> Option<bool>) -> Option<ChannelError> {
    table().iter().filter(|s| channels.has(s.name)).find_map(|s| {
        s.requires.iter().find_map(|r| match r {
            Requires::Field { name, why } if given(name) == Some(false) => Some(ChannelError::Needs {
                field: name,
                channel: s.name,
                why,
            }),
            _ => None,
        })
    })
}
