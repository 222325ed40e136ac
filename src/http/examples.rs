//! Examples for the OpenAPI document. The cycle example is generated from
//! the paper's Table 1 unit (32 samples, no noise, rounded), so it is a
//! valid request that `POST /v1/jobs` accepts.

use serde_json::{json, Value};

use bpu_ssp_core::identify::{AlgorithmKind, Preset, Settings};
use bpu_ssp_core::model::api11e::inches;
use bpu_ssp_core::synthetic::Synthetic;

use super::wire::geometry::UnitGeometry;
use super::wire::{
    Api11eIn, CrankAngleReferenceName, Cycle, JobRequest, KinematicsRequest, RotationName, SimulateRequest,
    SimulatedDrive, SimulatedLoad, SimulatedRodSection, SimulatedWell, Ssp,
};
use crate::options::{self, OPTIONS};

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

/// A 48-sample record of the Table 1 unit, its sensor zeroed 40 deg from
/// BDC and counting clockwise.
pub fn job_request() -> Value {
    let mut s = Synthetic::table1();
    s.samples = 48;
    s.frame = bpu_ssp_core::model::CrankFrame::new(40.0, bpu_ssp_core::model::Rotation::Clockwise);
    let c = s.generate().expect("the Table 1 preset is valid");
    json!(JobRequest {
        well_id: Some("W-17".into()),
        crank_radius_m: 1.12,
        crank_radius_std_m: None,
        unit_class: None,
        cycle: Cycle {
            beam_angle_deg: round(&c.beam_angle_deg, 3),
            crank_angle_deg: Some(round(&c.crank_angle_deg, 2)),
            displacement_m: Some(round(&c.displacement_m, 4)),
            stroke: None,
            crank_angle_at_bdc_deg: None,
            rotation: None,
            beam_angle_positive: None,
            ..Cycle::default()
        },
        options: None,
        callback_url: None,
        ..JobRequest::default()
    })
}

/// The record of [`job_request`] as a CSV body (for `?crank_radius_m=1.12`).
pub fn csv_record() -> String {
    let body = job_request();
    let cycle = &body["cycle"];
    let column = |name: &str| cycle[name].as_array().cloned().unwrap_or_default();
    let (beam, crank, s) = (
        column("beam_angle_deg"),
        column("crank_angle_deg"),
        column("displacement_m"),
    );
    let mut csv = String::from("crank_angle_deg,beam_angle_deg,displacement_m\n");
    for ((b, c), d) in beam.iter().zip(&crank).zip(&s) {
        csv.push_str(&format!("{c},{b},{d}\n"));
    }
    csv
}

/// Example of [`SimulateRequest`]: the Table 1 unit at the paper's 511
/// samples with realistic sensor noise.
pub fn simulate_request() -> Value {
    json!(SimulateRequest {
        ssp: Some(table1()),
        api_11e_in: None,
        samples: Some(511),
        turns: Some(1.0),
        start_phase_deg: None,
        unit_class: None,
        beam_angle_positive: None,
        crank_angle_at_bdc_deg: Some(40.0),
        rotation: Some(super::wire::RotationName::Clockwise),
        speed_variation: None,
        crank_angle_from_time: None,
        noise: Some(super::wire::NoiseSpec {
            beam_angle_deg: 0.05,
            crank_angle_deg: 0.2,
            displacement_m: 0.005,
        }),
        spikes: None,
        seed: Some(7),
        well_id: Some("W-17".into()),
        load: None,
        drive: None,
        sensors: None,
    })
}

/// Example of [`SimulatedLoad`]: the example rod string (400 m of 7/8 in
/// over 800 m of 3/4 in steel) on a 1 1/4 in plunger below a fluid level
/// at 1,000 m, at 7 strokes per minute, with a load cell's and a power
/// meter's noise, the counterbalance left for the job to estimate.
pub fn simulated_load() -> Value {
    json!(SimulatedLoad {
        rods: Some(vec![
            SimulatedRodSection {
                length_m: 400.0,
                diameter_in: 0.875,
            },
            SimulatedRodSection {
                length_m: 800.0,
                diameter_in: 0.75,
            },
        ]),
        well: Some(SimulatedWell {
            plunger_diameter_in: 1.25,
            fluid_level_m: 1_000.0,
            fluid_density_kg_m3: Some(950.0),
            tubing_head_pressure_pa: Some(3.0e5),
            casing_head_pressure_pa: Some(1.0e5),
            damping_per_s: Some(0.4),
        }),
        strokes_per_minute: Some(7.0),
        structural_unbalance_n: Some(0.0),
        counterbalance: Some(super::wire::torque::CounterbalanceSpec {
            max_moment_n_m: 30_000.0,
            offset_deg: 0.0,
        }),
        motor_efficiency: Some(0.9),
        noise_n: Some(200.0),
        power_noise_fraction: Some(0.02),
        declare_counterbalance: Some(false),
        gearbox_rating_n_m: None,
        api_designation: None,
    })
}

/// Example of [`SimulatedDrive`]: a 30 kW NEMA D motor of 6 % rated slip
/// at 1200 rpm synchronous, J 5e4 kg m^2, a tachometer of 0.2 % and a
/// switch of 2 ms jitter; N from the load's strokes per minute.
pub fn simulated_drive() -> Value {
    json!(SimulatedDrive {
        rated_power_w: Some(30_000.0),
        rated_slip: Some(0.06),
        rated_rpm: None,
        synchronous_rpm: Some(1200.0),
        motor_efficiency: Some(0.9),
        efficiency: Some(0.95),
        inertia_kg_m2: Some(5.0e4),
        drive_ratio: None,
        motor_speed_noise_fraction: Some(0.002),
        switch_jitter_s: Some(0.002),
        switch_deg: Some(0.0),
    })
}

/// Example of [`KinematicsRequest`].
pub fn kinematics_request() -> Value {
    json!(KinematicsRequest {
        geometry: UnitGeometry {
            ssp: None,
            api_11e_in: Some(Api11eIn {
                a: 155.0,
                c: 111.06,
                i: Some(111.02),
                k: None,
                p: 132.01,
                r: 42.01,
                h_minus_g: 135.99,
            }),
            unit_class: None,
            rotation: Some(RotationName::Clockwise),
            crank_angle_reference: Some(CrankAngleReferenceName::Api),
        },
        strokes_per_minute: Some(8.5),
        crank_angle_deg: Some(vec![0.0, 90.0, 180.0, 270.0]),
        beam_angle_deg: None,
        stroke: None,
    })
}

/// A page of a well's history: the job of [`job_succeeded`], its figures
/// taken from it, and a cursor to the next page.
pub fn well_history() -> Value {
    let job = job_succeeded();
    let r = &job["result"];
    let mut entry = json!({"job_id": job["id"], "finished_at": job["finished_at"]});
    for field in [
        "quality",
        "ssp",
        "ssp_interval_95",
        "lever_class",
        "crank_frame",
        "crank_angle_source",
    ] {
        entry[field] = r[field].clone();
    }
    entry["drive_ratio"] = Value::Null;
    entry["drive_ratio_interval_95"] = Value::Null;
    entry["torque"] = Value::Null;
    json!({
        "well_id": job["well_id"],
        "entries": [entry],
        "next_cursor": "h1-5ef6ae0c2e7c8-2a",
    })
}

/// A succeeded job.
pub fn job_succeeded() -> Value {
    let mut job = json!({
        "id": "0b9f6a4e-5f43-4c3e-9d6c-2f1f7a0f3b11",
        "well_id": "W-17",
        "status": "succeeded",
        "created_at": "2025-01-01T08:00:00.000Z",
        "started_at": "2025-01-01T08:00:00.002Z",
        "finished_at": "2025-01-01T08:00:00.040Z",
        "options": effective_options(),
        "progress": {"restart": 1, "iteration": 41, "best_objective_deg": 0.21},
        "result": {
            "ssp": {
                "crank_radius_m": 1.12, "link_length_m": 3.401, "base_length_m": 4.425,
                "height_m": 3.469, "rear_arm_m": 2.7452, "front_arm_m": 3.6402
            },
            "ssp_std_error": {
                "crank_radius_m": 0.0, "link_length_m": 0.0075, "base_length_m": 0.0057,
                "height_m": 0.0077, "rear_arm_m": 0.0005, "front_arm_m": 0.0007
            },
            "ssp_interval_95": {
                "crank_radius_m": [1.12, 1.12], "link_length_m": [3.3863, 3.4157],
                "base_length_m": [4.4138, 4.4362], "height_m": [3.4539, 3.4841],
                "rear_arm_m": [2.7442, 2.7462], "front_arm_m": [3.6388, 3.6416]
            },
            "api_11e_in": api_11e_in(),
            "api_11e_std_error_in": api_11e_std_error_in(),
            "ssp_not_determined": null,
            "crank_frame": {
                "crank_angle_at_bdc_deg": 40.02, "crank_angle_at_bdc_std_error_deg": 0.02,
                "crank_angle_at_bdc_interval_95_deg": [39.98, 40.06],
                "crank_angle_at_bdc_source": "estimated",
                "rotation": "clockwise", "rotation_source": "estimated"
            },
            "lever_class": "I", "lever_class_source": "estimated",
            "beam_angle_positive": "pitman_end_up", "beam_angle_positive_source": "estimated",
            "quality": "good", "warnings": [],
            "noise": {"beam_angle_deg": 0.049, "crank_angle_deg": 0.21, "displacement_m": 0.0051},
            "preset": "field", "beam_rms_deg": 0.071, "objective_deg": 0.34, "outliers": [],
            "tolerance_met": true, "restarts": 1, "iterations": 82, "evaluations": 4008,
            "elapsed_ms": 38, "convergence": [2.7, 0.9, 0.4, 0.21],
            "refined": true, "strokes_detected": true, "scale_factor": 1.0, "turns": 1.0,
            "front_arm_method": "least_squares",
            "torque": null,
            "torque_unavailable": null
        },
        "error": null,
        "callback": {"state": "delivered", "attempts": 1, "last_error": null, "next_attempt_at": null}
    });
    // Beside the rest, which fills json!'s recursion limit.
    let result = &mut job["result"];
    result["crank_angle_source"] = json!("measured");
    result["crank_angle"] = Value::Null;
    result["unit_match"] = unit_match();
    result["changes"] = changes();
    job
}

/// The example job's changes since the well's last job: its crank-angle
/// sensor was re-mounted 30 deg away (the reading at BDC was 10.02 deg).
fn changes() -> Value {
    json!([{
        "kind": "crank_frame",
        "compared_with": "5d0c8a52-1e7b-4b0e-8f0a-3c9d2b6e4a70",
        "moved": [{
            "name": "bdc_reading_deg", "before": 10.02, "after": 40.02, "difference": 30.0,
            "std_error": 0.028, "std_errors": 1071.4
        }],
        "statistic": 1071.4, "degrees_of_freedom": 1, "p_value": 0.0, "significance": 0.0027,
        "crank_radius": null,
        "check": "The crank-angle reading at the horsehead's bottom moved by 30.0 deg (from 10.0 to 40.0 deg, \
                  1071.4 standard errors): the crank-angle sensor was re-mounted, slipped on its shaft, or was \
                  replaced. Check its mounting; declare the new reading (cycle.crank_angle_at_bdc_deg) if it stays."
    }])
}

/// The example job's unit match: the paper's Table 1 unit is in no
/// catalogue, and its nearest unit is as a job of it answers.
fn unit_match() -> Value {
    json!({
        "fits": false,
        "lengths": ["P", "K", "H_minus_G", "C", "A"],
        "candidates": [{
            "designation": "C-114D-133-54", "class": "I", "crank_hole": 1,
            "crank_radius_in": 24.0, "distance_se": null,
            "chi_square": 60409.196, "degrees_of_freedom": 5
        }]
    })
}

/// The example job's unit in API 11E letters (in), from its `ssp`.
fn api_11e_in() -> Value {
    let (r, l, p, h, lb, la) = (1.12, 3.401, 4.425, 3.469, 2.7452, 3.6402);
    let inch = |m: f64| (inches(m) * 100.0).round() / 100.0;
    json!({
        "A": inch(la), "C": inch(lb), "I": inch(f64::sqrt(p * p - h * h)), "K": inch(p),
        "P": inch(l), "R": inch(r), "H_minus_G": inch(h)
    })
}

/// The standard errors of the example job's letters (in).
fn api_11e_std_error_in() -> Value {
    let inch = |m: f64| (inches(m) * 1000.0).round() / 1000.0;
    json!({
        "A": inch(0.0007), "C": inch(0.0005), "I": inch(0.0031), "K": inch(0.0057),
        "P": inch(0.0075), "R": 0.0, "H_minus_G": inch(0.0077)
    })
}

/// The effective options of the example jobs: the field preset with seed 42.
fn effective_options() -> Value {
    let mut s = Settings::defaults(Preset::Field, AlgorithmKind::Cepso);
    s.seed = 42;
    serde_json::to_value(options::effective(OPTIONS, &s)).expect("options serialise")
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
        "error": null,
        "callback": null
    })
}

/// An error body.
pub fn error(code: &str, message: &str, field: Option<&str>) -> Value {
    match field {
        Some(f) => json!({"error": {"code": code, "message": message, "field": f}}),
        None => json!({"error": {"code": code, "message": message}}),
    }
}

/// The C-320D-256-120 of the kinematics example on its 42 in hole, with
/// the static card (36 samples every 10 deg from 12 o'clock) of 1,200 m of
/// 7/8 and 3/4 in steel rods lifting from 1,000 m through a 1 1/4 in
/// plunger, and a declared counterbalance.
pub fn torque_request() -> Value {
    use bpu_ssp_core::model::{LeverClass, PumpingUnit, Rotation};
    use bpu_ssp_core::torque::{static_card, RodString, TorqueUnit, Well};

    let KinematicsRequest {
        geometry: UnitGeometry {
            api_11e_in: Some(letters),
            ..
        },
        ..
    } = serde_json::from_value(kinematics_request()).expect("the kinematics example")
    else {
        unreachable!("the kinematics example gives the letters")
    };
    let unit = PumpingUnit::try_from(&letters).expect("the example's letters make a unit");
    let unit = TorqueUnit::new(unit, LeverClass::I, Rotation::Clockwise, 0.0).expect("a unit");
    let (rods, well) = (RodString::example(), Well::EXAMPLE);
    let card = static_card(&unit, &rods, &well, 720).expect("the static card");
    // Every 10 deg of API crank angle: the nearest of the card's samples.
    let (mut angle, mut load) = (Vec::new(), Vec::new());
    for k in 0..36 {
        let target = 10.0 * k as f64;
        let i = (0..card.crank_angle_deg.len())
            .min_by(|&a, &b| {
                let d = |i: usize| {
                    (card.crank_angle_deg[i] - target)
                        .rem_euclid(360.0)
                        .min((target - card.crank_angle_deg[i]).rem_euclid(360.0))
                };
                d(a).total_cmp(&d(b))
            })
            .expect("samples");
        angle.push(target);
        load.push((card.polished_rod_load_n[i] / 10.0).round() * 10.0);
    }
    json!({
        "api_11e_in": letters,
        "rotation": "clockwise",
        "api_designation": "C-320D-256-120",
        "counterbalance": {"max_moment_n_m": 45000.0, "offset_deg": 0.0},
        "strokes_per_minute": 7.0,
        "cycle": {"crank_angle_deg": angle, "polished_rod_load_n": load}
    })
}
