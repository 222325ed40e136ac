//! Examples for the OpenAPI document. The cycle example is generated from
//! the paper's Table 1 unit (32 samples, no noise, rounded), so it is a
//! valid request that `POST /v1/jobs` accepts.

use serde_json::{json, Value};

use super::wire::{Cycle, JobRequest, KinematicsRequest, SimulateRequest, Ssp};
use crate::synthetic::Synthetic;

fn round(v: &[f64], digits: i32) -> Vec<f64> {
    let k = 10f64.powi(digits);
    v.iter().map(|x| (x * k).round() / k).collect()
}

/// The paper's Table 1 unit with its front arm.
pub fn table1() -> Ssp {
    Ssp {
        crank_radius_m: 1.12,
        link_length_m: 3.4,
        base_length_m: 4.424,
        height_m: 3.47,
        rear_arm_m: 2.745,
        front_arm_m: 3.64,
    }
}

/// Example of [`Ssp`].
pub fn table1_ssp() -> Value {
    json!(table1())
}

/// A 32-sample cycle of the Table 1 unit.
pub fn job_request() -> Value {
    let mut s = Synthetic::table1();
    s.samples = 32;
    let c = s.generate().expect("the Table 1 preset is valid");
    json!(JobRequest {
        well_id: Some("W-17".into()),
        crank_radius_m: 1.12,
        cycle: Cycle {
            beam_angle_deg: round(&c.beam_angle_deg, 3),
            crank_angle_deg: round(&c.crank_angle_deg, 2),
            displacement_m: Some(round(&c.displacement_m, 4)),
            stroke: None,
        },
        options: None,
    })
}

/// Example of [`SimulateRequest`]: the Table 1 unit at the paper's 511
/// samples with realistic sensor noise.
pub fn simulate_request() -> Value {
    json!(SimulateRequest {
        ssp: table1(),
        samples: Some(511),
        start_phase_deg: None,
        speed_variation: None,
        noise: Some(super::wire::NoiseSpec {
            beam_angle_deg: 0.05,
            crank_angle_deg: 0.2,
            displacement_m: 0.005,
        }),
        seed: Some(7),
        well_id: Some("W-17".into()),
    })
}

/// Example of [`KinematicsRequest`].
pub fn kinematics_request() -> Value {
    json!(KinematicsRequest {
        ssp: table1(),
        crank_angle_deg: Some(vec![0.0, 90.0, 180.0, 270.0]),
        beam_angle_deg: None,
        stroke: None,
    })
}

/// A succeeded job.
pub fn job_succeeded() -> Value {
    json!({
        "id": "0b9f6a4e-5f43-4c3e-9d6c-2f1f7a0f3b11",
        "well_id": "W-17",
        "status": "succeeded",
        "created_at": "2025-01-01T08:00:00.000Z",
        "started_at": "2025-01-01T08:00:00.002Z",
        "finished_at": "2025-01-01T08:00:00.410Z",
        "options": effective_options(),
        "progress": {"restart": 0, "iteration": 200, "best_objective_deg": 0.21},
        "result": {
            "ssp": {
                "crank_radius_m": 1.12, "link_length_m": 3.401, "base_length_m": 4.425,
                "height_m": 3.469, "rear_arm_m": 2.746, "front_arm_m": 3.641
            },
            "objective_deg": 0.158, "tolerance_met": true, "restarts": 0,
            "iterations": 200, "evaluations": 40100, "elapsed_ms": 408,
            "convergence": [9.7, 4.1, 2.3, 0.9, 0.21],
            "refined": true, "strokes_detected": true, "scale_factor": 0.93,
            "warnings": []
        },
        "error": null
    })
}

/// The effective options of the example jobs: Table 2 with seed 42.
fn effective_options() -> Value {
    json!({
        "algorithm": "cepso", "population": 100, "max_iterations": 200,
        "tolerance_deg": 1.0, "max_restarts": 10, "bounds_m": {"min": 0.0, "max": 10.0},
        "velocity_limit": 1.0, "inertia": {"min": 0.5, "max": 0.8},
        "cognitive": {"min": 2.0, "max": 3.0}, "social": {"min": 1.0, "max": 2.0},
        "opposition": true, "boundary_rebound": true, "refine": true, "seed": 42
    })
}

/// A job just accepted.
pub fn job_queued() -> Value {
    json!({
        "id": "0b9f6a4e-5f43-4c3e-9d6c-2f1f7a0f3b11",
        "well_id": "W-17",
        "status": "queued",
        "created_at": "2025-01-01T08:00:00.000Z",
        "started_at": null,
        "finished_at": null,
        "options": effective_options(),
        "progress": null,
        "result": null,
        "error": null
    })
}

/// An error body.
pub fn error(code: &str, message: &str, field: Option<&str>) -> Value {
    match field {
        Some(f) => json!({"error": {"code": code, "message": message, "field": f}}),
        None => json!({"error": {"code": code, "message": message}}),
    }
}
