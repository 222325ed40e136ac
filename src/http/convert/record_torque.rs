//! A record's load channels and the unit's data, as `POST /v1/jobs` and
//! `POST /v1/torque` both send them, to the core's [`RecordTorque`]: the
//! load in newtons from either unit, the designation read, the
//! counterbalance checked, and [`RecordTorque::new`]'s rules.

use bpu_ssp_core::identify::InputError;
use bpu_ssp_core::torque::card::MAX_LOAD_N;
use bpu_ssp_core::torque::units::{newtons, pounds};
use bpu_ssp_core::torque::{
    Counterbalance, Counterweight, CounterweightLayout, Cranks, Designation, LoadChannelsRecord,
    RecordTorque, UnitData,
};

use crate::http::error::ApiError;
use crate::http::wire::torque::UnitData as UnitDataFields;

/// The load channel in newtons from a cycle's `polished_rod_load_n` or
/// `polished_rod_load_lbf` (not both), each checked in the caller's unit,
/// so that an error names the field and the value sent; none if neither
/// is given.
pub fn load_newtons(
    n: Option<Vec<f64>>,
    lbf: Option<Vec<f64>>,
    samples: usize,
) -> Result<Option<Vec<f64>>, ApiError> {
    match (n, lbf) {
        (n, None) => Ok(n),
        (None, Some(lbf)) => {
            if lbf.len() != samples {
                return Err(ApiError::invalid(
                    "cycle.polished_rod_load_lbf",
                    format!(
                        "must have one value per sample of cycle.crank_angle_deg ({samples}), got {}",
                        lbf.len()
                    ),
                ));
            }
            let max = pounds(MAX_LOAD_N);
            if let Some((i, v)) = lbf
                .iter()
                .enumerate()
                .find(|(_, v)| !(v.is_finite() && v.abs() <= max))
            {
                return Err(ApiError::invalid(
                    format!("cycle.polished_rod_load_lbf[{i}]"),
                    format!("must be a finite number between -{max:.0} and {max:.0} lbf, got {v}"),
                ));
            }
            Ok(Some(lbf.into_iter().map(newtons).collect()))
        }
        (Some(_), Some(_)) => Err(ApiError::invalid(
            "cycle.polished_rod_load_lbf",
            "give the load in newtons (polished_rod_load_n) or in pounds (polished_rod_load_lbf), not both",
        )),
    }
}

/// The unit's data of a request, its designation read and its
/// counterbalance checked.
pub fn unit_data(w: &UnitDataFields) -> Result<UnitData, ApiError> {
    let designation = w
        .api_designation
        .as_deref()
        .map(Designation::parse)
        .transpose()
        .map_err(InputError::from)?;
    let counterbalance = w
        .counterbalance
        .map(|c| Counterbalance::new(c.max_moment_n_m, c.offset_deg))
        .transpose()?;
    let counterweights = match &w.counterweights {
        Some(c) => Some(CounterweightLayout::new(
            c.weights
                .iter()
                .map(|x| Counterweight {
                    count: x.count,
                    weight_n: x.weight_n,
                    position_m: x.position_m,
                })
                .collect(),
            c.cranks.map_or(Cranks::NONE, |k| Cranks {
                count: k.count,
                crank_weight_n: k.crank_weight_n,
                crank_cg_radius_m: k.crank_cg_radius_m,
                pin_weight_n: k.pin_weight_n,
                pin_radius_m: k.pin_radius_m,
            }),
            c.max_position_m,
        )?),
        None => None,
    };
    Ok(UnitData {
        counterweights,
        designation,
        gearbox_rating_n_m: w.gearbox_rating_n_m,
        structure_rating_n: w.structure_rating_n,
        structural_unbalance_n: w.structural_unbalance_n,
        counterbalance,
        motor_efficiency: w.motor_efficiency,
        articulating_inertia_kg_m2: w.articulating_inertia_kg_m2,
        strokes_per_minute: w.strokes_per_minute,
        load_noise_n: w.load_noise_n,
    })
}

/// A record's channels and the unit's data, checked by
/// [`RecordTorque::new`]'s rules.
pub fn record_torque(
    samples: usize,
    load_n: Vec<f64>,
    time_s: Option<Vec<f64>>,
    motor_power_w: Option<Vec<f64>>,
    data: &UnitDataFields,
) -> Result<RecordTorque, ApiError> {
    let channels = LoadChannelsRecord {
        polished_rod_load_n: load_n,
        time_s,
        motor_power_w,
    };
    Ok(RecordTorque::new(samples, channels, unit_data(data)?)?)
}
