//! The HTTP side of the channels declared in [`crate::channels`]: the
//! cycle's channel fields read from JSON by the table (so that a cycle type
//! declares only its own fields and takes every channel), written back in
//! the table's order, and their properties in the OpenAPI document (their
//! bounds are `http::rules`', their errors 422s by `http::error`).

use serde::de::{self, MapAccess};
use serde::ser::SerializeMap;
use serde::{Serialize, Serializer};
use utoipa::openapi::schema::{
    ArrayBuilder, KnownFormat, ObjectBuilder, Schema, SchemaFormat, SchemaType, Type,
};
use utoipa::openapi::{OpenApi, RefOr};

use bpu_ssp_core::identify::input::{MAX_SAMPLES, MIN_SAMPLES};
use bpu_ssp_core::torque::card::{MAX_CARD_SAMPLES, MIN_CARD_SAMPLES};

use crate::channels::{self, ChannelError, ChannelSpec, Channels, Requires};

/// The cycle types that carry the channels, and the samples each takes:
/// a job's record (the identification's and a card's fewest), and a card
/// of `POST /v1/torque`.
pub const CYCLES: &[(&str, usize, usize)] = &[
    (
        "Cycle",
        if MIN_SAMPLES > MIN_CARD_SAMPLES {
            MIN_SAMPLES
        } else {
            MIN_CARD_SAMPLES
        },
        MAX_SAMPLES,
    ),
    ("TorqueCycle", MIN_CARD_SAMPLES, MAX_CARD_SAMPLES),
];

/// A cycle's channels as the wire has them: by wire name (a channel's or
/// its alternative unit's), in the table's order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ChannelValues(pub Vec<(&'static str, Vec<f64>)>);

impl ChannelValues {
    /// The values of the wire name `name`, if sent.
    pub fn get(&self, name: &str) -> Option<&[f64]> {
        self.0.iter().find(|(n, _)| *n == name).map(|(_, v)| v.as_slice())
    }

    /// Whether `name` was sent.
    pub fn has(&self, name: &str) -> bool {
        self.get(name).is_some()
    }

    /// The channels in their own units, by [`channels::resolve`].
    pub fn resolve(&self, samples: usize) -> Result<Channels, ChannelError> {
        channels::resolve(self.0.clone(), samples)
    }

    fn sort(&mut self) {
        let order: Vec<&str> = channels::wire_names().collect();
        self.0
            .sort_by_key(|(n, _)| order.iter().position(|o| o == n).unwrap_or(usize::MAX));
    }
}

impl From<&Channels> for ChannelValues {
    /// Each channel under its own name, in its own unit.
    fn from(c: &Channels) -> Self {
        ChannelValues(c.iter().map(|(n, v)| (n, v.to_vec())).collect())
    }
}

impl Serialize for ChannelValues {
    /// As the fields of the cycle they are flattened into.
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut map = s.serialize_map(Some(self.0.len()))?;
        for (name, values) in &self.0 {
            map.serialize_entry(name, values)?;
        }
        map.end()
    }
}

/// serde's words for an unknown field, which the error wording knows.
fn unknown_field(name: &str, base: &[&str]) -> String {
    let names: Vec<String> = base
        .iter()
        .map(|n| format!("`{n}`"))
        .chain(channels::wire_names().map(|n| format!("`{n}`")))
        .collect();
    format!("unknown field `{name}`, expected one of {}", names.join(", "))
}

/// Reads the value of key `name` of a cycle as a channel, if the table has
/// it; null is absent, as for every optional field.
pub fn read_channel<'de, A: MapAccess<'de>>(
    map: &mut A,
    out: &mut ChannelValues,
    name: &str,
    base: &[&str],
) -> Result<(), A::Error> {
    let Some(wire) = channels::wire_names().find(|n| *n == name) else {
        return Err(de::Error::custom(unknown_field(name, base)));
    };
    if out.has(wire) {
        return Err(de::Error::custom(format_args!("duplicate field `{wire}`")));
    }
    if let Some(v) = map.next_value::<Option<Vec<f64>>>()? {
        out.0.push((wire, v));
        out.sort();
    }
    Ok(())
}

/// A required field of a cycle.
pub fn required<T, E: de::Error>(v: Option<T>, name: &'static str) -> Result<T, E> {
    v.ok_or_else(|| E::missing_field(name))
}

/// An optional field of a cycle: absent and null alike are none.
pub fn optional<T, E>(v: Option<Option<T>>, _name: &'static str) -> Result<Option<T>, E> {
    Ok(v.flatten())
}

/// Writes the `Deserialize` of a struct as serde's derive reads one
/// (unknown and duplicate fields refused with serde's words): its own
/// fields, each `required` or `optional`, and every other key handed to
/// `else |map, key, names| READ`, which reads it into the `let` values
/// (or refuses it) given the map, the key and the own fields' names. The
/// struct is the own fields with the listed `let` values.
macro_rules! deserialize_fields {
    ($ty:ident { $($field:ident: $kind:ident),* $(,)? }
     $(let $part:ident = $init:expr;)+
     else |$map:ident, $key:ident, $names:ident| $read:expr;
     => { $($out:ident),+ $(,)? }) => {
        impl<'de> serde::Deserialize<'de> for $ty {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                const FIELDS: &[&str] = &[$(stringify!($field)),*];
                struct FieldsVisitor;
                impl<'de> serde::de::Visitor<'de> for FieldsVisitor {
                    type Value = $ty;

                    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                        f.write_str(concat!("struct ", stringify!($ty)))
                    }

                    fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<$ty, A::Error> {
                        $(let mut $field = None;)*
                        $(let mut $part = $init;)+
                        while let Some(key) = map.next_key::<String>()? {
                            match key.as_str() {
                                $(stringify!($field) => {
                                    if $field.is_some() {
                                        return Err(serde::de::Error::duplicate_field(stringify!($field)));
                                    }
                                    $field = Some(map.next_value()?);
                                })*
                                other => {
                                    let ($map, $key, $names) = (&mut map, other, FIELDS);
                                    let read: Result<(), A::Error> = $read;
                                    read?
                                }
                            }
                        }
                        Ok($ty {
                            $($field: $crate::http::channels::$kind($field, stringify!($field))?,)*
                            $($out,)+
                        })
                    }
                }
                d.deserialize_struct(stringify!($ty), FIELDS, FieldsVisitor)
            }
        }
    };
}
pub(crate) use deserialize_fields;

/// Writes a cycle type's `Deserialize` ([`deserialize_fields!`]): its own
/// fields and every channel of the table into its `channels`.
macro_rules! deserialize_cycle {
    ($ty:ident { $($field:ident: $kind:ident),* $(,)? }) => {
        $crate::http::channels::deserialize_fields!($ty { $($field: $kind),* }
            let channels = $crate::http::channels::ChannelValues::default();
            else |map, key, names| $crate::http::channels::read_channel(map, &mut channels, key, names);
            => { channels });
    };
}
pub(crate) use deserialize_cycle;

/// A channel's property in a cycle's schema: a nullable array of numbers,
/// its description from the table (the bounds are `http::rules`').
fn property(doc: &str) -> Schema {
    let item = ObjectBuilder::new()
        .schema_type(SchemaType::Type(Type::Number))
        .format(Some(SchemaFormat::KnownFormat(KnownFormat::Double)));
    Schema::Array(
        ArrayBuilder::new()
            .schema_type(SchemaType::from_iter([Type::Array, Type::Null]))
            .items(item)
            .description(Some(doc))
            .build(),
    )
}

/// Whether cycle schema `cycle` of [`CYCLES`] documents channel `spec`: a
/// card of `POST /v1/torque` has its crank angle, so it takes no channel
/// that only finds one (it refuses them, saying so).
pub fn documented(cycle: &str, spec: &ChannelSpec) -> bool {
    cycle != "TorqueCycle" || !spec.requires.contains(&Requires::CrankAngleSource)
}

/// Adds every channel's property (and its alternative unit's) to the
/// schemas of [`CYCLES`] that take it ([`documented`]).
pub fn add_properties(openapi: &mut OpenApi) {
    let Some(components) = openapi.components.as_mut() else {
        return;
    };
    for (name, _, _) in CYCLES {
        if let Some(RefOr::T(Schema::Object(o))) = components.schemas.get_mut(*name) {
            for spec in channels::table().iter().filter(|s| documented(name, s)) {
                let doc = |doc: &str| match spec.varies {
                    Some(why) => format!("{doc}\nRefused when every value is the same: {why}."),
                    None => doc.to_string(),
                };
                o.properties
                    .insert(spec.name.to_string(), RefOr::T(property(&doc(spec.doc))));
                if let Some(a) = spec.alternative {
                    o.properties
                        .insert(a.name.to_string(), RefOr::T(property(&doc(a.doc))));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use bpu_ssp_core::synthetic::Synthetic;
    use bpu_ssp_core::torque::{load_channels, LoadModel};
    use serde_json::{json, Value};
    use utoipa::OpenApi as _;

    use crate::channels::{with_table, ChannelSpec, Csv, Requires, Sampling, CHANNELS};
    use crate::http::convert::job_request::record_torque;
    use crate::http::extract::parse_json;
    use crate::http::job_body::csv_record;
    use crate::http::openapi::ApiDoc;
    use crate::http::wire::{Cycle, JobRequest};
    use crate::storage::record::InputRecord;

    /// A channel the service does not have, declared as a new one would be.
    const MOTOR_CURRENT: ChannelSpec = ChannelSpec {
        name: "motor_current_a",
        unit: "A",
        bound_why: "",
        bound: 5000.0,
        called: "the motor's current",
        alternative: None,
        sampling: Sampling::PerSample,
        increasing: false,
        varies: None,
        csv: Csv::Values { only_with: &[] },
        requires: &[Requires::Channel("polished_rod_load_n")],
        used_by: "the gearbox torque",
        doc: "The motor's current per sample (A).",
    };

    /// [`CHANNELS`] and the new channel: its declaration is all that is
    /// added.
    fn extended() -> &'static [ChannelSpec] {
        let mut t = CHANNELS.to_vec();
        t.push(MOTOR_CURRENT);
        Box::leak(t.into_boxed_slice())
    }

    /// A job's body with a load channel and the unit's data, and the
    /// current `current` per sample.
    fn body(current: impl Fn(usize) -> f64) -> Value {
        let c = Synthetic::table1().generate().unwrap();
        let l = load_channels(&c, &LoadModel::example(60_000.0, 3.0).unwrap(), 4).unwrap();
        let current: Vec<f64> = (0..c.crank_angle_deg.len()).map(current).collect();
        json!({
            "crank_radius_m": c.linkage().crank_radius,
            "gearbox_rating_n_m": 400_000.0,
            "counterbalance": {"max_moment_n_m": 60_000.0, "offset_deg": 3.0},
            "cycle": {
                "beam_angle_deg": c.beam_angle_deg,
                "crank_angle_deg": c.crank_angle_deg,
                "displacement_m": c.displacement_m,
                "polished_rod_load_n": l.polished_rod_load_n,
                "motor_current_a": current,
            }
        })
    }

    #[test]
    fn a_channel_added_by_its_declaration_alone_is_read_bounded_documented_and_stored() {
        with_table(extended(), || {
            // Read from JSON, under its name.
            let sent = body(|i| 40.0 + i as f64 / 10.0);
            let request: JobRequest = parse_json(sent.to_string().as_bytes()).unwrap();
            let current = request.cycle.channels.get("motor_current_a").unwrap().to_vec();
            assert_eq!(
                Some(current.len()),
                request.cycle.crank_angle_deg.as_ref().map(Vec::len)
            );
            assert_eq!(current[10], 41.0);
            assert!(record_torque(&request).unwrap().is_some());
            // Written back in the table's order, after the load.
            let back = serde_json::to_value(&request.cycle).unwrap();
            assert_eq!(back["motor_current_a"], sent["cycle"]["motor_current_a"]);

            // Read from a CSV column of its name.
            let csv = "beam_angle_deg,crank_angle_deg,motor_current_a\n1.5,10,42.5\n1.25,20,43\n";
            let record = csv_record::read(csv.as_bytes()).unwrap();
            let cycle: Cycle = serde_json::from_value(Value::Object(record.cycle)).unwrap();
            assert_eq!(cycle.channels.get("motor_current_a"), Some(&[42.5, 43.0][..]));

            // Bounded: a value beyond its bound is a 422 naming the sample.
            let request: JobRequest = parse_json(
                body(|i| if i == 7 { 6000.0 } else { 40.0 })
                    .to_string()
                    .as_bytes(),
            )
            .unwrap();
            let e = record_torque(&request).unwrap_err();
            assert_eq!(e.status().as_u16(), 422);
            assert_eq!(
                e.message(),
                "cycle.motor_current_a[7]: must be a finite number between -5000 and 5000 A, got 6000"
            );
            // Required: without the load it would be unused, so is refused.
            let mut alone = body(|_| 40.0);
            alone["cycle"]
                .as_object_mut()
                .unwrap()
                .remove("polished_rod_load_n");
            for k in ["gearbox_rating_n_m", "counterbalance"] {
                alone.as_object_mut().unwrap().remove(k);
            }
            let request: JobRequest = parse_json(alone.to_string().as_bytes()).unwrap();
            let e = record_torque(&request).unwrap_err();
            assert!(
                e.message().starts_with(
                    "cycle.motor_current_a: is for the gearbox torque, which needs the load channel"
                ),
                "{}",
                e.message()
            );
            // An unknown field's message lists it among the cycle's fields.
            let e = parse_json::<Cycle>(
                br#"{"beam_angle_deg": [], "crank_angle_deg": [], "motor_curent_a": []}"#,
            )
            .unwrap_err();
            assert!(
                e.message().contains("crank_switch_times_s, motor_current_a"),
                "{}",
                e.message()
            );

            // Documented in both cycles, with its bounds and description.
            let doc = serde_json::to_value(ApiDoc::openapi()).unwrap();
            for (schema, min, max) in super::CYCLES {
                let p = &doc["components"]["schemas"][schema]["properties"]["motor_current_a"];
                assert_eq!(
                    p["description"], "The motor's current per sample (A).",
                    "{schema}"
                );
                assert_eq!(p["items"]["maximum"], 5000.0, "{schema}");
                assert_eq!(p["items"]["minimum"], -5000.0, "{schema}");
                assert_eq!(p["minItems"], *min, "{schema}");
                assert_eq!(p["maxItems"], *max, "{schema}");
            }

            // Stored by name in the input record and read back.
            let request: JobRequest = parse_json(sent.to_string().as_bytes()).unwrap();
            let submission = crate::http::convert::job_request::submission(
                &request,
                None,
                crate::jobs::callback::CallbackPolicy::default(),
            )
            .unwrap();
            let mut stored = InputRecord::from(&submission.new.input);
            let channels = request.cycle.channels.resolve(current.len()).unwrap();
            stored.channels = channels.clone();
            let bytes = stored.to_bytes();
            assert!(
                String::from_utf8_lossy(&bytes).contains(r#"{"name":"motor_current_a","unit":"A","len":"#)
            );
            let read = InputRecord::from_bytes(&bytes).unwrap();
            assert_eq!(read.channels.get("motor_current_a"), Some(&current[..]));
            assert_eq!(read, stored);
        });
        // Outside the test's table the channel is unknown again.
        assert!(parse_json::<Cycle>(
            br#"{"beam_angle_deg": [], "crank_angle_deg": [], "motor_current_a": []}"#
        )
        .is_err());
    }
}
