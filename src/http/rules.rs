//! The rules the server enforces, written into the OpenAPI document from
//! the constants that enforce them, so that a client generated from the
//! document, or a gateway validating against it, sends what the server
//! accepts. What JSON Schema cannot state (arrays of equal length, a record
//! covering the turn, a linkage that assembles, `min < max`, options of the
//! other preset) stays in the descriptions; the service answers it with a
//! 422 naming the field.

use bpu_ssp_core::identify::config::{
    MAX_BOUND_M, MAX_BOUND_RATIO, MAX_RESTARTS, MAX_SUBSAMPLE, MAX_TOLERANCE_DEG, MIN_SUBSAMPLE,
};
use bpu_ssp_core::identify::input::{
    MAX_BEAM_ANGLE_DEG, MAX_CRANK_RADIUS_STD_FRACTION, MAX_CRANK_READING_DEG, MAX_DISPLACEMENT_M,
    MAX_SAMPLES, MIN_SAMPLES,
};
use bpu_ssp_core::model::api11e::inches;
use bpu_ssp_core::model::linkage::{MAX_CRANK_RADIUS_M, MAX_LENGTH_M, MIN_LENGTH_M};
use bpu_ssp_core::optimize::{
    MAX_COEFFICIENT, MAX_ITERATIONS, MAX_POPULATION, MAX_VELOCITY_LIMIT, MIN_POPULATION,
};
use bpu_ssp_core::synthetic::{MAX_NOISE, MAX_SPEED_VARIATION, MAX_SPIKE_DEG, MAX_TURNS, MIN_TURNS};
use utoipa::openapi::schema::{ArrayItems, Object, ObjectBuilder, Schema, SchemaType, Type};
use utoipa::openapi::{OpenApi, RefOr};
use utoipa::Modify;

use super::convert::job_request::{MAX_SEED, MAX_WELL_ID_CHARS};
use super::convert::tools::MAX_STROKES_PER_MINUTE;
use super::extract::MAX_PAGE;
use super::routes::jobs::MAX_IDEMPOTENCY_KEY_LEN;
use crate::jobs::store::CURSOR_PATTERN;

/// A bound of a numeric rule.
#[derive(Debug, Clone, Copy)]
pub enum Bound {
    /// The value may equal it.
    Inclusive(f64),
    /// The value must not equal it.
    Exclusive(f64),
}

/// One rule on one property.
#[derive(Debug, Clone, Copy)]
pub enum Rule {
    /// A number (or whole number) within bounds.
    Range(Option<Bound>, Option<Bound>),
    /// An array with this many items, each within bounds (if given).
    Items {
        /// Fewest items.
        min: usize,
        /// Most items.
        max: usize,
        /// The range of each item.
        each: Option<(f64, f64)>,
    },
    /// A `{min, max}` pair whose two values lie in `[lo, hi]`.
    Pair(f64, f64),
    /// A well id: 1 to `MAX_WELL_ID_CHARS` characters, none a control
    /// character.
    WellId,
}

use Bound::{Exclusive, Inclusive};

fn range(lo: f64, hi: f64) -> Rule {
    Rule::Range(Some(Inclusive(lo)), Some(Inclusive(hi)))
}

fn positive_up_to(hi: f64) -> Rule {
    Rule::Range(Some(Exclusive(0.0)), Some(Inclusive(hi)))
}

fn samples(each: Option<(f64, f64)>) -> Rule {
    Rule::Items {
        min: MIN_SAMPLES,
        max: MAX_SAMPLES,
        each,
    }
}

/// Every rule, by schema and property.
pub fn rules() -> Vec<(&'static str, &'static str, Rule)> {
    let b = MAX_BEAM_ANGLE_DEG;
    let c = MAX_CRANK_READING_DEG;
    let d = MAX_DISPLACEMENT_M;
    let (noise_beam, noise_crank, noise_s) = MAX_NOISE;
    let angles = |each| Rule::Items {
        min: 1,
        max: MAX_SAMPLES,
        each,
    };
    vec![
        ("JobRequest", "well_id", Rule::WellId),
        (
            "JobRequest",
            "crank_radius_m",
            range(MIN_LENGTH_M, MAX_CRANK_RADIUS_M),
        ),
        (
            "JobRequest",
            "crank_radius_std_m",
            range(0.0, MAX_CRANK_RADIUS_STD_FRACTION * MAX_CRANK_RADIUS_M),
        ),
        ("Cycle", "beam_angle_deg", samples(Some((-b, b)))),
        ("Cycle", "crank_angle_deg", samples(Some((-c, c)))),
        ("Cycle", "displacement_m", samples(Some((-d, d)))),
        ("Cycle", "stroke", samples(None)),
        ("Cycle", "crank_angle_at_bdc_deg", range(-c, c)),
        (
            "JobOptions",
            "population",
            range(MIN_POPULATION as f64, MAX_POPULATION as f64),
        ),
        ("JobOptions", "max_iterations", range(1.0, MAX_ITERATIONS as f64)),
        ("JobOptions", "tolerance_deg", positive_up_to(MAX_TOLERANCE_DEG)),
        ("JobOptions", "max_restarts", range(0.0, MAX_RESTARTS as f64)),
        ("JobOptions", "velocity_limit", positive_up_to(MAX_VELOCITY_LIMIT)),
        (
            "JobOptions",
            "subsample",
            range(MIN_SUBSAMPLE as f64, MAX_SUBSAMPLE as f64),
        ),
        ("JobOptions", "seed", range(0.0, MAX_SEED as f64)),
        ("JobOptions", "bounds_m", Rule::Pair(0.0, MAX_BOUND_M)),
        ("JobOptions", "bounds_ratio", Rule::Pair(1.0, MAX_BOUND_RATIO)),
        ("JobOptions", "inertia", Rule::Pair(0.0, MAX_COEFFICIENT)),
        ("JobOptions", "cognitive", Rule::Pair(0.0, MAX_COEFFICIENT)),
        ("JobOptions", "social", Rule::Pair(0.0, MAX_COEFFICIENT)),
        ("Ssp", "crank_radius_m", range(MIN_LENGTH_M, MAX_CRANK_RADIUS_M)),
        ("Ssp", "link_length_m", range(MIN_LENGTH_M, MAX_LENGTH_M)),
        ("Ssp", "base_length_m", range(MIN_LENGTH_M, MAX_LENGTH_M)),
        ("Ssp", "height_m", range(0.0, MAX_LENGTH_M)),
        ("Ssp", "rear_arm_m", range(MIN_LENGTH_M, MAX_LENGTH_M)),
        ("Ssp", "front_arm_m", range(MIN_LENGTH_M, MAX_LENGTH_M)),
        ("SimulateRequest", "well_id", Rule::WellId),
        (
            "SimulateRequest",
            "samples",
            range(MIN_SAMPLES as f64, MAX_SAMPLES as f64),
        ),
        ("SimulateRequest", "turns", range(MIN_TURNS, MAX_TURNS)),
        ("SimulateRequest", "start_phase_deg", range(0.0, 360.0)),
        ("SimulateRequest", "crank_angle_at_bdc_deg", range(0.0, 360.0)),
        (
            "SimulateRequest",
            "speed_variation",
            range(0.0, MAX_SPEED_VARIATION),
        ),
        ("NoiseSpec", "beam_angle_deg", range(0.0, noise_beam)),
        ("NoiseSpec", "crank_angle_deg", range(0.0, noise_crank)),
        ("NoiseSpec", "displacement_m", range(0.0, noise_s)),
        ("SpikeSpec", "size_deg", Rule::Pair(0.0, MAX_SPIKE_DEG)),
        ("SimulateRequest", "seed", range(0.0, MAX_SEED as f64)),
        (
            "Api11eIn",
            "R",
            range(inches(MIN_LENGTH_M), inches(MAX_CRANK_RADIUS_M)),
        ),
        ("Api11eIn", "A", range(inches(MIN_LENGTH_M), inches(MAX_LENGTH_M))),
        ("Api11eIn", "C", range(inches(MIN_LENGTH_M), inches(MAX_LENGTH_M))),
        ("Api11eIn", "P", range(inches(MIN_LENGTH_M), inches(MAX_LENGTH_M))),
        ("Api11eIn", "K", range(inches(MIN_LENGTH_M), inches(MAX_LENGTH_M))),
        ("Api11eIn", "I", positive_up_to(inches(MAX_LENGTH_M))),
        ("Api11eIn", "H_minus_G", range(0.0, inches(MAX_LENGTH_M))),
        (
            "KinematicsRequest",
            "strokes_per_minute",
            positive_up_to(MAX_STROKES_PER_MINUTE),
        ),
        ("KinematicsRequest", "crank_angle_deg", angles(Some((0.0, 360.0)))),
        ("KinematicsRequest", "beam_angle_deg", angles(Some((-b, b)))),
        ("KinematicsRequest", "stroke", angles(None)),
    ]
}

fn number(v: f64) -> utoipa::Number {
    if v.fract() == 0.0 && v.abs() < 1e15 {
        utoipa::Number::Int(v as isize)
    } else {
        utoipa::Number::Float(v)
    }
}

fn apply_range(o: &mut Object, lo: Option<Bound>, hi: Option<Bound>) {
    match lo {
        Some(Inclusive(v)) => o.minimum = Some(number(v)),
        Some(Exclusive(v)) => o.exclusive_minimum = Some(number(v)),
        None => {}
    }
    match hi {
        Some(Inclusive(v)) => o.maximum = Some(number(v)),
        Some(Exclusive(v)) => o.exclusive_maximum = Some(number(v)),
        None => {}
    }
}

/// The schema of a bounded `{min, max}` pair, in place of the shared
/// `MinMax` reference.
fn pair(lo: f64, hi: f64, description: Option<String>, nullable: bool) -> RefOr<Schema> {
    let value = |d: &str| {
        ObjectBuilder::new()
            .schema_type(Type::Number)
            .format(Some(utoipa::openapi::SchemaFormat::KnownFormat(
                utoipa::openapi::KnownFormat::Double,
            )))
            .minimum(Some(number(lo)))
            .maximum(Some(number(hi)))
            .description(Some(d))
            .build()
    };
    let schema_type = if nullable {
        SchemaType::from_iter([Type::Object, Type::Null])
    } else {
        SchemaType::new(Type::Object)
    };
    RefOr::T(Schema::Object(
        ObjectBuilder::new()
            .schema_type(schema_type)
            .description(description)
            .property("min", value("Smallest value; less than max."))
            .property("max", value("Largest value."))
            .required("min")
            .required("max")
            .additional_properties(Some(utoipa::openapi::schema::AdditionalProperties::FreeForm(
                false,
            )))
            .build(),
    ))
}

/// The description a property carries, wherever utoipa put it.
fn description_of(schema: &RefOr<Schema>) -> Option<String> {
    match schema {
        RefOr::T(Schema::Object(o)) => o.description.clone(),
        RefOr::T(Schema::OneOf(one)) => one
            .description
            .clone()
            .or_else(|| one.items.iter().find_map(description_of)),
        RefOr::Ref(r) => Some(r.description.clone()).filter(|d| !d.is_empty()),
        _ => None,
    }
}

fn apply(schema: &mut RefOr<Schema>, rule: Rule) -> bool {
    match (rule, &mut *schema) {
        (Rule::Range(lo, hi), RefOr::T(Schema::Object(o))) => {
            apply_range(o, lo, hi);
            true
        }
        (Rule::WellId, RefOr::T(Schema::Object(o))) => {
            o.min_length = Some(1);
            o.max_length = Some(MAX_WELL_ID_CHARS);
            // Rust's `char::is_control` is Unicode's Cc category.
            o.pattern = Some("^[^\\u0000-\\u001F\\u007F-\\u009F]+$".into());
            true
        }
        (Rule::Items { min, max, each }, RefOr::T(Schema::Array(a))) => {
            a.min_items = Some(min);
            a.max_items = Some(max);
            if let (Some((lo, hi)), ArrayItems::RefOrSchema(item)) = (each, &mut a.items) {
                if let RefOr::T(Schema::Object(o)) = item.as_mut() {
                    apply_range(o, Some(Inclusive(lo)), Some(Inclusive(hi)));
                }
            }
            true
        }
        (Rule::Pair(lo, hi), _) => {
            let nullable = matches!(schema, RefOr::T(Schema::OneOf(_)));
            let description = description_of(schema);
            *schema = pair(lo, hi, description, nullable);
            true
        }
        _ => false,
    }
}

/// The schemas whose properties `POST /v1/jobs`' query parameters repeat.
const QUERY_SOURCES: [&str; 3] = ["JobRequest", "Cycle", "JobOptions"];

/// Rules on operation parameters: the list's page size and cursor, the
/// idempotency key, and the query parameters of `POST /v1/jobs` (the rules
/// of the body fields they stand for).
fn apply_parameters(openapi: &mut OpenApi) {
    let rules = rules();
    for (path, item) in openapi.paths.paths.iter_mut() {
        for op in [&mut item.get, &mut item.post, &mut item.delete]
            .into_iter()
            .flatten()
        {
            let has_body = op.request_body.is_some();
            for param in op.parameters.iter_mut().flatten() {
                let Some(schema) = param.schema.as_mut() else {
                    continue;
                };
                let rule = match (path.as_str(), param.name.as_str()) {
                    ("/v1/jobs", "limit") => Some(range(1.0, MAX_PAGE as f64)),
                    ("/v1/jobs", "cursor") => {
                        if let RefOr::T(Schema::Object(o)) = schema {
                            o.pattern = Some(CURSOR_PATTERN.into());
                        }
                        None
                    }
                    (_, "Idempotency-Key") => {
                        if let RefOr::T(Schema::Object(o)) = schema {
                            o.pattern = Some(format!("^[!-~]{{1,{MAX_IDEMPOTENCY_KEY_LEN}}}$"));
                        }
                        None
                    }
                    ("/v1/jobs", name) if has_body => rules
                        .iter()
                        .find(|(s, p, r)| {
                            QUERY_SOURCES.contains(s) && *p == name && !matches!(r, Rule::Pair(..))
                        })
                        .map(|(_, _, r)| *r),
                    _ => None,
                };
                if let Some(rule) = rule {
                    apply(schema, rule);
                }
            }
        }
    }
}

/// `{"required": [name], "properties": {name: {"not": {"type": "null"}}}}`:
/// the field is given, and not as null (which the service reads as absent).
fn given(name: &str) -> serde_json::Value {
    serde_json::json!({"required": [name], "properties": {name: {"not": {"type": "null"}}}})
}

/// Rules between the fields of one object, in JSON Schema's combinators.
/// utoipa's model has no `not`, so they go in as raw keywords.
fn combinations() -> Vec<(&'static str, &'static str, serde_json::Value)> {
    let unit = serde_json::json!([given("ssp"), given("api_11e_in")]);
    vec![
        // The unit as metres or as API 11E letters: exactly one.
        ("SimulateRequest", "oneOf", unit.clone()),
        (
            "KinematicsRequest",
            "allOf",
            serde_json::json!([
                {"oneOf": unit},
                // Forward (crank angles, or none for the table) or inverse
                // (beam angles with their strokes, no crank angles).
                {"anyOf": [
                    {"not": {"anyOf": [given("beam_angle_deg"), given("stroke")]}},
                    {"allOf": [given("beam_angle_deg"), given("stroke"), {"not": given("crank_angle_deg")}]}
                ]}
            ]),
        ),
        // K, I or both.
        ("Api11eIn", "anyOf", serde_json::json!([given("K"), given("I")])),
    ]
}

/// Writes [`rules`] into the components' schemas and the operations'
/// parameters; answers the rules whose property the document lacks.
pub fn apply_all(openapi: &mut OpenApi) -> Vec<String> {
    let mut missing = Vec::new();
    if let Some(components) = openapi.components.as_mut() {
        for (name, property, rule) in rules() {
            let applied = match components.schemas.get_mut(name) {
                Some(RefOr::T(Schema::Object(o))) => {
                    o.properties.get_mut(property).is_some_and(|p| apply(p, rule))
                }
                _ => false,
            };
            if !applied {
                missing.push(format!("{name}.{property}"));
            }
        }
    }
    if let Some(components) = openapi.components.as_mut() {
        for (name, keyword, value) in combinations() {
            match components.schemas.get_mut(name) {
                Some(RefOr::T(Schema::Object(o))) => {
                    o.extensions
                        .get_or_insert_with(Default::default)
                        .insert(keyword.to_string(), value);
                }
                _ => missing.push(format!("{name} ({keyword})")),
            }
        }
    }
    apply_parameters(openapi);
    missing
}

/// The modifier of the document that applies [`apply_all`].
pub struct Rules;

impl Modify for Rules {
    fn modify(&self, openapi: &mut OpenApi) {
        // A rule without its property is a bug of this module, which the
        // test below catches; the document is still served.
        let _ = apply_all(openapi);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use utoipa::OpenApi as _;

    #[test]
    fn every_rule_finds_its_property_in_the_document() {
        let mut doc = crate::http::openapi::ApiDoc::openapi();
        assert_eq!(apply_all(&mut doc), Vec::<String>::new());
    }
}
