//! The torque analysis on the wire: `POST /v1/torque`'s body and answer,
//! in API Spec 11E's conventions and SI units, with the inch-pound twins
//! (in-lb, lb) that field software shows beside the headline figures.

use serde::de::{self, MapAccess};
use serde::ser::SerializeMap;
use serde::{Deserialize, Serialize, Serializer};
use utoipa::ToSchema;

use crate::http::channels::{deserialize_cycle, ChannelValues};
use crate::unit_data;

use super::geometry::{deserialize_with_geometry, GeometryDefaults, UnitGeometry};
use super::{CrankAngleReferenceName, LeverClassName, RotationName};

/// The cranks' counterbalance in API 11E's sign: `T_net = TF (W - SU) - M
/// sin(theta + tau)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CounterbalanceSpec {
    /// M, the maximum moment of cranks and counterweights (N m, 0 to
    /// 2,000,000): their gravity torque when their centre of gravity is
    /// level with the crankshaft.
    #[schema(example = 47000.0)]
    pub max_moment_n_m: f64,
    /// tau, the offset of that centre of gravity from the crank pin (deg,
    /// -180 to 180), positive when it leads the pin in the direction of
    /// rotation: 0 on conventional cranks, near 180 on Class III units.
    /// Required, as the two classes' usual values are half a turn apart.
    #[schema(example = 0.0)]
    pub offset_deg: f64,
}

/// Counterweights of one size on the cranks (Lone Star's N, W and X).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CounterweightSpec {
    /// How many, on all cranks together.
    #[serde(deserialize_with = "super::whole::required")]
    #[schema(example = 4)]
    pub count: u32,
    /// The weight of one (N).
    #[schema(example = 3500.0)]
    pub weight_n: f64,
    /// Its centre of gravity's distance from the crankshaft along the crank
    /// (m): the counterweight arm radius.
    #[schema(example = 1.6)]
    pub position_m: f64,
}

/// The cranks' own share of the counterbalance moment (Lone Star's CW,
/// Rcg and CPW); without it, none.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CranksSpec {
    /// How many crank arms (2 on a beam unit).
    #[serde(deserialize_with = "super::whole::required")]
    pub count: u32,
    /// The weight of one crank (N).
    pub crank_weight_n: f64,
    /// The distance of its centre of gravity from the crankshaft (m).
    pub crank_cg_radius_m: f64,
    /// The weight of one crank pin (N).
    pub pin_weight_n: f64,
    /// The crank pin's radius, API 11E's R (m).
    pub pin_radius_m: f64,
}

/// Where the counterweights sit, after Lone Star's "Counterweight Position
/// & Counterbalance Effect" sheet: M = sum N W X + the cranks' share, the
/// weights in line with the crank's offset. With it the ideal
/// counterbalance says how far to move every weight along the crank, and
/// a layout whose moment is more than 5 % off the counterbalance used is
/// warned of.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CounterweightsSpec {
    /// The weights, by size (at least one).
    pub weights: Vec<CounterweightSpec>,
    /// The cranks' own share; default none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cranks: Option<CranksSpec>,
    /// The end of the crank's scale (m): no weight beyond it, where it
    /// is also said if the ideal needs one there.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_position_m: Option<f64>,
}

/// The record of one or more turns: crank angle and polished-rod load per
/// sample, optionally time and motor power.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct TorqueCycle {
    /// Crank angle per sample (deg), counted from `crank_angle_reference`
    /// in the direction of rotation; it may run on over several turns.
    pub crank_angle_deg: Vec<f64>,
    /// The channels (the load, times, motor power...), as
    /// `crate::channels::CHANNELS` declares them.
    #[serde(flatten)]
    #[schema(ignore)]
    pub channels: ChannelValues,
}

deserialize_cycle!(TorqueCycle {
    crank_angle_deg: required,
});

/// The unit's data for the torque analysis as both requests that take it
/// send it (`POST /v1/jobs`, `POST /v1/torque`): top-level fields of the
/// request, flattened into it, those of `crate::unit_data::UNIT_FIELDS`
/// and in its order. The numbers are only named by the table: a request
/// reads and writes each under its name ([`UnitData::read`], `Serialize`),
/// the document takes each one's property, bounds and description from it
/// (`http::rules`), the core its value (`convert::record_torque`), so that
/// a new number is its table entry and its consumer in the core. The
/// structured fields have types of their own; their properties are
/// [`UnitDataSchema`]'s.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct UnitData {
    /// `api_designation`.
    pub api_designation: Option<String>,
    /// `counterbalance`.
    pub counterbalance: Option<CounterbalanceSpec>,
    /// `counterweights`.
    pub counterweights: Option<CounterweightsSpec>,
    /// The numbers given, by name, in the table's order.
    pub values: Vec<(&'static str, f64)>,
}

impl UnitData {
    /// The number `name`, if given.
    pub fn value(&self, name: &str) -> Option<f64> {
        self.values.iter().find(|(n, _)| *n == name).map(|(_, v)| *v)
    }

    /// Gives the number `name` of the table the value `v` (none takes it
    /// away); answers the name if the table has no such number.
    pub fn set<'a>(&mut self, name: &'a str, v: Option<f64>) -> Result<(), &'a str> {
        let spec = unit_data::numbers().find(|s| s.name == name).ok_or(name)?;
        self.values.retain(|(n, _)| *n != name);
        if let Some(v) = v {
            self.values.push((spec.name, v));
            self.sort();
        }
        Ok(())
    }

    fn sort(&mut self) {
        let order: Vec<&str> = unit_data::numbers().map(|s| s.name).collect();
        self.values
            .sort_by_key(|(n, _)| order.iter().position(|o| o == n).unwrap_or(usize::MAX));
    }

    /// Whether the field `name` of the table was given.
    fn has(&self, name: &str) -> bool {
        match name {
            "api_designation" => self.api_designation.is_some(),
            "counterbalance" => self.counterbalance.is_some(),
            "counterweights" => self.counterweights.is_some(),
            n => self.value(n).is_some(),
        }
    }

    /// The names of the fields given, in the table's order.
    pub fn given(&self) -> Vec<&'static str> {
        unit_data::fields()
            .iter()
            .map(|f| f.name())
            .filter(|n| self.has(n))
            .collect()
    }

    /// Reads the value of key `name` of a request that takes the unit's
    /// data (whose own fields are `base`), as serde's derive reads a
    /// struct: a field of the table, null being absent as for every
    /// optional field; an unknown or a duplicate field is refused in
    /// serde's words.
    pub fn read<'de, A: MapAccess<'de>>(
        &mut self,
        map: &mut A,
        name: &str,
        base: &[&str],
    ) -> Result<(), A::Error> {
        let Some(field) = unit_data::fields().iter().find(|f| f.name() == name) else {
            let names: Vec<String> = base
                .iter()
                .copied()
                .chain(unit_data::fields().iter().map(|f| f.name()))
                .map(|n| format!("`{n}`"))
                .collect();
            return Err(de::Error::custom(format_args!(
                "unknown field `{name}`, expected one of {}",
                names.join(", ")
            )));
        };
        let name = field.name();
        if self.has(name) {
            return Err(de::Error::duplicate_field(name));
        }
        match name {
            "api_designation" => self.api_designation = map.next_value()?,
            "counterbalance" => self.counterbalance = map.next_value()?,
            "counterweights" => self.counterweights = map.next_value()?,
            _ => {
                if let Some(v) = map.next_value::<Option<f64>>()? {
                    self.values.push((name, v));
                    self.sort();
                }
            }
        }
        Ok(())
    }
}

impl Serialize for UnitData {
    /// As the fields of the request they are flattened into, in the
    /// table's order (which a request's fingerprint keeps).
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut map = s.serialize_map(None)?;
        for field in unit_data::fields() {
            match field.name() {
                "api_designation" => {
                    if let Some(d) = &self.api_designation {
                        map.serialize_entry("api_designation", d)?;
                    }
                }
                "counterbalance" => {
                    if let Some(c) = &self.counterbalance {
                        map.serialize_entry("counterbalance", c)?;
                    }
                }
                "counterweights" => {
                    if let Some(c) = &self.counterweights {
                        map.serialize_entry("counterweights", c)?;
                    }
                }
                n => {
                    if let Some(v) = self.value(n) {
                        map.serialize_entry(n, &v)?;
                    }
                }
            }
        }
        map.end()
    }
}

/// The properties of the unit's structured fields in the requests' schemas
/// (a type for the document only: [`UnitData`] reads and writes them).
#[derive(ToSchema)]
#[allow(dead_code)]
pub struct UnitDataSchema {
    /// The unit's API 11E designation, e.g. `C-320D-256-120`: type
    /// (C conventional, B beam balanced, M Mark II, A air balanced;
    /// its class should agree with `unit_class`, else a warning),
    /// gearbox rating (thousands of in-lb), structure rating
    /// (hundreds of lb) and longest stroke (in; a longer stroke of
    /// the unit is warned of).
    #[schema(example = "C-320D-256-120")]
    api_designation: Option<String>,
    /// The cranks' counterbalance (API 11E's sign, see
    /// `CounterbalanceSpec`); without it, estimated from
    /// `cycle.motor_power_w`.
    counterbalance: Option<CounterbalanceSpec>,
    /// Where the counterweights sit (JSON only), for where to move
    /// them to the ideal counterbalance.
    counterweights: Option<CounterweightsSpec>,
}

/// Writes the `Deserialize` of a request that takes the unit's data
/// ([`deserialize_fields!`](crate::http::channels::deserialize_fields)):
/// its own fields and every field of `crate::unit_data::UNIT_FIELDS` into
/// its `unit` ([`UnitData::read`]).
macro_rules! deserialize_with_unit_data {
    ($ty:ident { $($field:ident: $kind:ident),* $(,)? }) => {
        $crate::http::channels::deserialize_fields!($ty { $($field: $kind),* }
            let unit = $crate::http::wire::torque::UnitData::default();
            else |map, key, names| unit.read(map, key, names);
            => { unit });
    };
}
pub(crate) use deserialize_with_unit_data;

/// Body of `POST /v1/torque`: a known unit and a card.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct TorqueRequest {
    /// The unit: `ssp` or `api_11e_in`, `unit_class`, `rotation` and
    /// `crank_angle_reference`, with [`TORQUE_GEOMETRY`]'s defaults;
    /// their properties are added to the schema (`http::rules`).
    #[serde(flatten)]
    #[schema(ignore)]
    pub geometry: UnitGeometry,
    /// The record.
    pub cycle: TorqueCycle,
    /// The unit's data, as `crate::unit_data::UNIT_FIELDS` declares it;
    /// its properties are added to the schema from the table.
    #[serde(flatten)]
    #[schema(ignore)]
    pub unit: UnitData,
}

deserialize_with_geometry!(TorqueRequest {
    cycle: required,
} unit_data: UnitData);

/// The unit's defaults on `POST /v1/torque`: API 11E's crank angle,
/// clockwise from 12 o'clock, and the class of the designation.
pub const TORQUE_GEOMETRY: GeometryDefaults = GeometryDefaults {
    rotation: RotationName::Clockwise,
    reference: CrankAngleReferenceName::Api,
    class_from_designation: true,
    angles: "the crank angles of `cycle.crank_angle_deg`",
};

/// The torque at one crank angle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct TorqueRow {
    /// API 11E's crank angle (deg, from 12 o'clock in the direction of
    /// rotation).
    pub crank_angle_deg: f64,
    /// The polished-rod load W (N).
    pub polished_rod_load_n: f64,
    /// API 11E's torque factor (m per rad), positive while the rod rises.
    pub torque_factor_m: f64,
    /// `TF (W - SU)` (N m).
    pub rod_torque_n_m: f64,
    /// `-M sin(theta + tau)` (N m).
    pub counterbalance_torque_n_m: f64,
    /// The articulating-inertia term (N m), when it is included.
    pub articulating_inertia_torque_n_m: Option<f64>,
    /// The rotary-inertia term `J epsilon` (N m), when it is included.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotary_inertia_torque_n_m: Option<f64>,
    /// Their sum (N m): positive while the gear reducer drives the crank.
    pub net_torque_n_m: f64,
}

/// A row of the torque table every 15 deg, with the inch-pound twins.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct TorqueTableRow {
    /// API 11E's crank angle (deg): 0, 15, ..., 345.
    pub crank_angle_deg: f64,
    /// The polished-rod load W (N), from the card at that angle.
    pub polished_rod_load_n: f64,
    /// API 11E's torque factor (m per rad).
    pub torque_factor_m: f64,
    /// `TF (W - SU)` (N m).
    pub rod_torque_n_m: f64,
    /// `-M sin(theta + tau)` (N m).
    pub counterbalance_torque_n_m: f64,
    /// The articulating-inertia term (N m), when it is included.
    pub articulating_inertia_torque_n_m: Option<f64>,
    /// The rotary-inertia term `J epsilon` (N m), when it is included.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotary_inertia_torque_n_m: Option<f64>,
    /// Net torque (N m).
    pub net_torque_n_m: f64,
    /// The load (lb).
    pub polished_rod_load_lb: f64,
    /// The torque factor (in).
    pub torque_factor_in: f64,
    /// The net torque (in-lb).
    pub net_torque_in_lb: f64,
}

/// The peak or the minimum of the net torque.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct TorqueExtreme {
    /// The estimate (N m): the smoothed curve's extreme.
    pub net_torque_n_m: f64,
    /// The same (in-lb).
    pub net_torque_in_lb: f64,
    /// Where (API crank angle, deg).
    pub crank_angle_deg: f64,
    /// Its standard error (N m), from the geometry's covariance and the
    /// load's noise.
    pub std_error_n_m: f64,
    /// Its 95 % interval (N m): `[low, high]`.
    #[schema(min_items = 2, max_items = 2)]
    pub interval_95_n_m: [f64; 2],
    /// The extreme sample's own net torque (N m).
    pub sample_net_torque_n_m: f64,
    /// That sample's index.
    pub sample_index: usize,
    /// Present where the extreme is a corner (as where the valves act)
    /// that the quadratic over +-10 deg rounds off: what that quadratic
    /// gave (N m). The estimate is then a kinked quadratic's over +-5 deg.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub quadratic_n_m: Option<f64>,
}

/// How hard the gear reducer works.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct GearboxReport {
    /// The rating (N m).
    pub rating_n_m: f64,
    /// The rating (in-lb).
    pub rating_in_lb: f64,
    /// The larger of the peak and minus the minimum, in % of the rating.
    pub loading_percent: f64,
    /// The probability that the peak exceeds the rating.
    pub probability_peak_exceeds: f64,
    /// The probability that the minimum lies below minus the rating.
    pub probability_minimum_exceeds: f64,
    /// The probability that either does.
    pub probability_exceeds: f64,
}

/// Where the counterbalance came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum CounterbalanceSourceName {
    /// Given in the request.
    Declared,
    /// Estimated from motor power.
    Estimated,
    /// Implied by the `load` method's fit of the crank's speed
    /// (`result.crank_angle.drive`), for a record without a crank sensor
    /// or the motor's power that declares none.
    Implied,
}

/// The counterbalance the analysis used.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct CounterbalanceUsed {
    /// M (N m).
    pub max_moment_n_m: f64,
    /// M (in-lb).
    pub max_moment_in_lb: f64,
    /// tau (deg).
    pub offset_deg: f64,
    /// `declared`, `estimated` (from motor power) or `implied` (by the
    /// `load` method's fit).
    pub source: CounterbalanceSourceName,
    /// M's standard error (N m), when estimated or implied.
    pub max_moment_std_error_n_m: Option<f64>,
    /// tau's standard error (deg), when estimated, or implied with the
    /// offset estimated.
    pub offset_std_error_deg: Option<f64>,
    /// M's 95 % interval (N m), `[low, high]`, when estimated or implied.
    #[schema(min_items = 2, max_items = 2)]
    pub max_moment_interval_95_n_m: Option<[f64; 2]>,
    /// SU used (N).
    pub structural_unbalance_n: f64,
    /// The counterbalance effect (N): the polished-rod load the
    /// counterweights balance with the crank at 90 deg.
    pub effect_n: Option<f64>,
    /// The same (lb).
    pub effect_lb: Option<f64>,
    /// Its standard error (N), for a counterbalance estimated from motor
    /// power; null when declared.
    pub effect_std_error_n: Option<f64>,
    /// The efficiency of motor and drive the estimate used: declared, the
    /// default, or fitted (then with its standard error).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motor_efficiency: Option<f64>,
    /// The fitted efficiency's standard error.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motor_efficiency_std_error: Option<f64>,
}

/// The rotary inertia used in the net torque.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct RotaryInertiaReport {
    /// J reduced to the crank (kg m^2), declared or fitted; where the
    /// crank's speed varies by less than 1 %, the middle of the prior range
    /// (0 to 150,000 kg m^2), which the record cannot narrow.
    pub inertia_kg_m2: f64,
    /// `declared`, `estimated` (fitted from the motor's power, or the
    /// prior range's below 1 % of speed variation) or `implied` (by the
    /// `load` method's fit of the crank's speed, for a record without the
    /// motor's power).
    pub source: CounterbalanceSourceName,
    /// J's standard error (kg m^2), when estimated: the prior range's
    /// (its width over the square root of 12) below 1 % of speed variation,
    /// carried into the counterbalance's and the net torque's intervals.
    pub std_error_kg_m2: Option<f64>,
    /// The largest |J epsilon| (N m).
    pub largest_torque_n_m: f64,
    /// The largest |J epsilon| in % of the largest |net torque|.
    pub share_percent: f64,
    /// The crank's speed variation, (largest - smallest) / (2 mean).
    pub speed_variation: f64,
}

/// The counterbalance that minimises the peak net torque.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct IdealCounterbalanceReport {
    /// M (N m), tau kept.
    pub max_moment_n_m: f64,
    /// M (in-lb).
    pub max_moment_in_lb: f64,
    /// Ideal less present M (N m).
    pub change_n_m: f64,
    /// The peak |net torque| it gives (N m).
    pub peak_net_torque_n_m: f64,
    /// The peak |net torque| now (N m).
    pub present_peak_net_torque_n_m: f64,
    /// Its counterbalance effect (N).
    pub effect_n: Option<f64>,
    /// How far to move every counterweight along the crank to reach it (m,
    /// outward positive), given `counterweights`; else null.
    pub counterweight_shift_m: Option<f64>,
    /// The same (in).
    pub counterweight_shift_in: Option<f64>,
}

/// The loads that keep the net torque within the rating at one angle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct EnvelopeRow {
    /// API crank angle (deg).
    pub crank_angle_deg: f64,
    /// The largest permitted load (N); null where any is (a dead centre).
    pub max_load_n: Option<f64>,
    /// The smallest permitted load (N); null where any is.
    pub min_load_n: Option<f64>,
}

/// The permissible load envelope.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct EnvelopeReport {
    /// Every 15 deg.
    pub table: Vec<EnvelopeRow>,
    /// The samples whose load is above the largest permitted.
    pub samples_above: Vec<usize>,
    /// The samples whose load is below the smallest permitted.
    pub samples_below: Vec<usize>,
}

/// Work and power of the polished rod.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct WorkReport {
    /// Whole turns integrated over.
    pub turns: usize,
    /// The card's area per stroke (J).
    pub polished_rod_work_per_stroke_j: f64,
    /// The net torque's integral over crank angle per stroke (J): equal to
    /// the card's area over whole turns, the counterbalance term
    /// integrating to zero.
    pub net_torque_work_per_stroke_j: f64,
    /// The crank-angle mean of the net torque (N m).
    pub mean_net_torque_n_m: f64,
    /// Strokes per minute, from the times (or as given).
    pub strokes_per_minute: Option<f64>,
    /// Polished-rod power (W).
    pub polished_rod_power_w: Option<f64>,
}

/// The torque analysis of one card.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct TorqueReport {
    /// The unit's lever class.
    pub lever_class: LeverClassName,
    /// Its rotation, seen with the well on the right.
    pub rotation: RotationName,
    /// Per sample, in the record's order. A job's come with `GET
    /// /v1/jobs/{id}` only: null in list pages and callbacks, which keep
    /// to the figures.
    pub samples: Option<Vec<TorqueRow>>,
    /// Every 15 deg, as API 11E lays out its tables.
    pub table: Vec<TorqueTableRow>,
    /// The peak net torque.
    pub peak: TorqueExtreme,
    /// The minimum net torque.
    pub minimum: TorqueExtreme,
    /// The gearbox's loading; null without a gearbox rating (neither
    /// `gearbox_rating_n_m` nor `api_designation` given).
    pub gearbox: Option<GearboxReport>,
    /// The structure's rating (N), if known.
    pub structure_rating_n: Option<f64>,
    /// The largest load in % of it.
    pub structure_loading_percent: Option<f64>,
    /// The counterbalance used.
    pub counterbalance: CounterbalanceUsed,
    /// The ideal counterbalance.
    pub ideal_counterbalance: IdealCounterbalanceReport,
    /// The permissible load envelope, which the gearbox rating bounds;
    /// null without one.
    pub envelope: Option<EnvelopeReport>,
    /// Work and power.
    pub work: WorkReport,
    /// The load channel's noise used (N).
    pub load_noise_n: f64,
    /// Whether it was estimated from the card.
    pub load_noise_estimated: bool,
    /// Whether the articulating-inertia torque is in the net torque.
    pub inertia_included: bool,
    /// The rotary inertia whose torque is in the net torque (a record with
    /// `cycle.time_s` and a declared or fitted J); null where it is
    /// omitted.
    #[serde(default)]
    pub rotary_inertia: Option<RotaryInertiaReport>,
    /// What the engineer should know.
    pub warnings: Vec<String>,
}

#[cfg(test)]
mod tests {
    use std::cell::Cell;

    use serde_json::{json, Value};
    use utoipa::OpenApi as _;

    use super::TorqueRequest;
    use crate::http::convert::record_torque::unit_data;
    use crate::http::extract::parse_json;
    use crate::http::job_body::query_parameter_names;
    use crate::http::openapi::ApiDoc;
    use crate::http::wire::JobRequest;
    use crate::unit_data::{with_fields, UnitField, UnitValueSpec, UNIT_FIELDS};

    thread_local! {
        /// What the new number's consumer in the core received.
        static RECEIVED: Cell<Option<f64>> = const { Cell::new(None) };
    }

    /// A number the unit's data does not have, declared as a new one
    /// would be (its place in the core's data stands in for the field a
    /// new consumer would read).
    static MOTOR_RATING_W: UnitValueSpec = UnitValueSpec {
        name: "motor_rating_w",
        range: (1.0, 1.0e6),
        doc: "The motor's nameplate rating (W).",
        get: |_| RECEIVED.with(Cell::get),
        set: |_, v| RECEIVED.with(|r| r.set(Some(v))),
    };

    /// [`UNIT_FIELDS`] and the new number: its declaration is all that is
    /// added.
    fn extended() -> &'static [UnitField] {
        let mut t = UNIT_FIELDS.to_vec();
        t.push(UnitField::Number(&MOTOR_RATING_W));
        Box::leak(t.into_boxed_slice())
    }

    fn field_of(e: &crate::http::error::ApiError) -> Value {
        serde_json::from_str::<Value>(&e.to_json()).unwrap()["error"]["field"].clone()
    }

    #[test]
    fn a_unit_data_number_added_by_its_declaration_alone_reaches_both_requests_the_core_and_the_document() {
        let job = json!({
            "crank_radius_m": 1.12,
            "cycle": {"beam_angle_deg": [1.0, 2.0], "crank_angle_deg": [0.0, 10.0]},
            "gearbox_rating_n_m": 100000.0,
            "motor_rating_w": 37000.0,
        });
        let torque = json!({"cycle": {"crank_angle_deg": [0.0, 10.0]}, "motor_rating_w": 37000.0});
        with_fields(extended(), || {
            // Read from both requests under its name, in the table's order.
            let request: JobRequest = parse_json(job.to_string().as_bytes()).unwrap();
            assert_eq!(request.unit.value("motor_rating_w"), Some(37000.0));
            assert_eq!(request.unit.given(), ["gearbox_rating_n_m", "motor_rating_w"]);
            let card: TorqueRequest = parse_json(torque.to_string().as_bytes()).unwrap();
            assert_eq!(card.unit.values, [("motor_rating_w", 37000.0)]);
            // Written back under its name.
            let back = serde_json::to_value(&request).unwrap();
            assert_eq!(back["motor_rating_w"], 37000.0);
            assert_eq!(serde_json::to_value(&card).unwrap()["motor_rating_w"], 37000.0);
            // Into the core's data, by its declaration.
            RECEIVED.with(|r| r.set(None));
            unit_data(&card.unit).unwrap();
            assert_eq!(RECEIVED.with(Cell::get), Some(37000.0));

            // A wrong type is refused naming it.
            let e = parse_json::<TorqueRequest>(
                br#"{"cycle": {"crank_angle_deg": [0.0]}, "motor_rating_w": "x"}"#,
            )
            .unwrap_err();
            assert_eq!(e.status().as_u16(), 422);
            assert_eq!(field_of(&e), "motor_rating_w");
            // An unknown field's message lists it among the request's.
            let e = parse_json::<JobRequest>(br#"{"motor_ratin_w": 1}"#).unwrap_err();
            assert!(e.message().contains(", motor_rating_w"), "{}", e.message());
            // A CSV job takes it as a query parameter.
            assert!(query_parameter_names().any(|n| n == "motor_rating_w"));

            // Documented on both requests, with its bounds and description,
            // and as a query parameter of `POST /v1/jobs`.
            let doc = serde_json::to_value(ApiDoc::openapi()).unwrap();
            for schema in ["JobRequest", "TorqueRequest"] {
                let p = &doc["components"]["schemas"][schema]["properties"]["motor_rating_w"];
                assert_eq!(p["description"], "The motor's nameplate rating (W).", "{schema}");
                assert_eq!(p["type"], json!(["number", "null"]), "{schema}");
                assert_eq!(p["minimum"], 1.0, "{schema}");
                assert_eq!(p["maximum"], 1.0e6, "{schema}");
            }
            let parameter = doc["paths"]["/v1/jobs"]["post"]["parameters"]
                .as_array()
                .unwrap()
                .iter()
                .find(|p| p["name"] == "motor_rating_w")
                .cloned();
            assert_eq!(parameter.unwrap()["schema"]["maximum"], 1.0e6);
        });
        // Outside the test's table the number is unknown again.
        let e = parse_json::<TorqueRequest>(torque.to_string().as_bytes()).unwrap_err();
        assert!(
            e.message().starts_with("unknown field \"motor_rating_w\""),
            "{}",
            e.message()
        );
    }

    #[test]
    fn both_requests_write_the_unit_data_back_as_they_read_it() {
        let job = json!({
            "crank_radius_m": 1.12,
            "cycle": {"beam_angle_deg": [1.0, 2.0], "crank_angle_deg": [0.0, 10.0]},
            "api_designation": "C-320D-256-120",
            "structural_unbalance_n": -400.0,
            "counterbalance": {"max_moment_n_m": 45000.0, "offset_deg": 0.0},
            "load_noise_n": 50.0,
        });
        let request: JobRequest = parse_json(job.to_string().as_bytes()).unwrap();
        // The same fields, in the table's order.
        let text = serde_json::to_string(&request).unwrap();
        let at = |k: &str| text.find(&format!("\"{k}\"")).unwrap();
        assert!(at("cycle") < at("api_designation"));
        assert!(at("api_designation") < at("structural_unbalance_n"));
        assert!(at("structural_unbalance_n") < at("counterbalance"));
        assert!(at("counterbalance") < at("load_noise_n"));
        assert_eq!(serde_json::from_str::<Value>(&text).unwrap(), job);
        // Null is absent, as for every optional field; twice is refused.
        let request: JobRequest =
            parse_json(br#"{"crank_radius_m": 1, "cycle": {"beam_angle_deg": [], "crank_angle_deg": []}, "load_noise_n": null}"#)
                .unwrap();
        assert!(request.unit.given().is_empty());
        let e = parse_json::<TorqueRequest>(
            br#"{"cycle": {"crank_angle_deg": []}, "load_noise_n": 1, "load_noise_n": 2}"#,
        )
        .unwrap_err();
        assert!(e.message().contains("load_noise_n"), "{}", e.message());
    }
}
