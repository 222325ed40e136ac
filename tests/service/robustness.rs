//! Bad input never breaks the service: seeded random mutations of valid
//! bodies (fields dropped, replaced by values of every type and extreme
//! magnitudes, arrays cut) always get a 2xx or a 4xx with the one error
//! body, never a 5xx. Bounded: 600 requests to 127.0.0.1.

use crate::common::*;
use bpu_ssp::config::{ServiceConfig, Storage};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{json, Value};

fn odd_value(rng: &mut ChaCha8Rng) -> Value {
    let values = [
        Value::Null,
        json!(true),
        json!(0),
        json!(-1),
        json!(1e308),
        json!(-1e308),
        json!(1e-320),
        json!(2.5),
        json!(361),
        json!(1_000_000_000_000u64),
        json!(""),
        json!("x"),
        json!([]),
        json!([1]),
        json!({}),
        json!({"a": 1}),
    ];
    values[rng.random_range(0..values.len())].clone()
}

fn mutate(v: &Value, rng: &mut ChaCha8Rng) -> Value {
    match v {
        Value::Object(map) => {
            let mut map = map.clone();
            let keys: Vec<String> = map.keys().cloned().collect();
            let key = if keys.is_empty() || rng.random_bool(0.1) {
                "unexpected".to_string()
            } else {
                keys[rng.random_range(0..keys.len())].clone()
            };
            match rng.random_range(0..3) {
                0 => {
                    map.remove(&key);
                }
                1 if map.contains_key(&key) => {
                    let inner = mutate(&map[&key], rng);
                    map.insert(key, inner);
                }
                _ => {
                    map.insert(key, odd_value(rng));
                }
            }
            Value::Object(map)
        }
        Value::Array(items) if !items.is_empty() => {
            let mut items = items.clone();
            if rng.random_bool(0.3) {
                items.truncate(rng.random_range(0..items.len()));
            } else {
                let i = rng.random_range(0..items.len());
                items[i] = if rng.random_bool(0.5) {
                    odd_value(rng)
                } else {
                    mutate(&items[i], rng)
                };
            }
            Value::Array(items)
        }
        _ => odd_value(rng),
    }
}

#[tokio::test]
async fn random_mutations_of_valid_bodies_get_4xx_errors_of_one_shape_and_never_a_5xx() {
    // Room for every job, so that a 503 can only mean a fault.
    let data = tempfile::tempdir().unwrap();
    let app = spawn_app_with(ServiceConfig {
        workers: 2,
        queue_capacity: 1000,
        storage: Storage::Directory(data.path().to_path_buf()),
        ..ServiceConfig::default()
    })
    .await;
    let mut job = app.simulate(table1_simulation(64)).await;
    job["options"] = json!({
        "population": 5, "max_iterations": 3, "max_restarts": 0, "refine": false, "seed": 1,
        "bounds_ratio": {"min": 1.0, "max": 10.0}, "inertia": {"min": 0.5, "max": 0.8}
    });
    let simulate = json!({"ssp": table1(), "samples": 64, "noise": {"beam_angle_deg": 0.1}, "seed": 3});
    let kinematics = json!({"ssp": table1(), "crank_angle_deg": [0.0, 90.0, 180.0],
                            "beam_angle_deg": [1.0], "stroke": ["up"]});
    let mut rng = ChaCha8Rng::seed_from_u64(2026);
    for i in 0..600 {
        let (path, valid) = match i % 4 {
            0 | 1 => ("/v1/jobs", &job),
            2 => ("/v1/simulate", &simulate),
            _ => ("/v1/kinematics", &kinematics),
        };
        let mut body = mutate(valid, &mut rng);
        if rng.random_bool(0.5) {
            body = mutate(&body, &mut rng);
        }
        let r = app.post(path, &body).await;
        let status = r.status().as_u16();
        let text = r.text().await.unwrap();
        assert!(status < 500, "{path} answered {status} to {body}: {text}");
        if status >= 400 {
            let e: Value = serde_json::from_str(&text).unwrap_or_else(|_| panic!("not JSON: {text}"));
            assert!(
                e["error"]["code"].is_string() && e["error"]["message"].is_string(),
                "{text}"
            );
            let message = e["error"]["message"].as_str().unwrap_or_default();
            assert!(longest_digit_run(message) <= 20, "{path}, {body}: {message}");
        }
    }
}

/// The most digits in a row in `text`: 20 for u64's largest value, about
/// 300 for a 1e300 or a 1e-300 echoed with all the digits of its plain form.
fn longest_digit_run(text: &str) -> usize {
    text.split(|c: char| !c.is_ascii_digit() && c != '.')
        .map(|run| run.chars().filter(char::is_ascii_digit).count())
        .max()
        .unwrap_or(0)
}

#[tokio::test]
async fn a_value_far_beyond_its_bound_is_echoed_in_exponent_form_as_it_was_sent() {
    let app = spawn_app().await;
    let mut job = app.simulate(table1_simulation(64)).await;
    for (field, value, shown) in [
        ("crank_radius_m", json!(1e300), "got 1e300"),
        ("crank_radius_std_m", json!(-2.5e-300), "got -2.5e-300"),
    ] {
        let sent = job[field].clone();
        job[field] = value;
        let r = app.post("/v1/jobs", &job).await;
        assert_eq!(r.status().as_u16(), 422, "{field}");
        let e: Value = r.json().await.unwrap();
        let message = e["error"]["message"].as_str().unwrap();
        assert!(message.starts_with(&format!("{field}: ")), "{message}");
        assert!(message.ends_with(shown), "{message}");
        job[field] = sent;
    }
    let i = 5;
    job["cycle"]["beam_angle_deg"][i] = json!(1e200);
    let e: Value = app.post("/v1/jobs", &job).await.json().await.unwrap();
    let message = e["error"]["message"].as_str().unwrap();
    assert_eq!(
        e["error"]["field"],
        format!("cycle.beam_angle_deg[{i}]"),
        "{message}"
    );
    assert!(message.ends_with("got 1e200"), "{message}");
}
