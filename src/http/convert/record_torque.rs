//! A record's load channels and the unit's data, as `POST /v1/jobs` and
//! `POST /v1/torque` both send them, to the core's [`RecordTorque`]: the
//! channels by their declarations, the designation read, the
//! counterbalance checked, and [`RecordTorque::new`]'s rules.

use bpu_ssp_core::identify::InputError;
use bpu_ssp_core::torque::{
    Counterbalance, CounterbalanceFallback, Counterweight, CounterweightLayout, Cranks, Designation,
    RecordTorque, UnitData,
};

use crate::channels::{self, Channels};
use crate::unit_data::set_values;

use crate::http::error::ApiError;
use crate::http::wire::torque::UnitData as UnitDataFields;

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
    let mut data = UnitData {
        counterweights,
        designation,
        counterbalance,
        ..UnitData::default()
    };
    // The wire's names are the table's (a test holds them to it).
    set_values(&mut data, w.values.iter().copied())
        .map_err(|name| ApiError::invalid(name, "is not a number of the unit's data"))?;
    Ok(data)
}

/// A record's channels and the unit's data, checked by their
/// declarations' rules ([`channels::check`]) and [`RecordTorque::new`]'s,
/// a counterbalance from `fallback` accepted; none without the load.
pub fn record_torque(
    samples: usize,
    channels: &Channels,
    data: &UnitDataFields,
    fallback: CounterbalanceFallback,
) -> Result<Option<RecordTorque>, ApiError> {
    channels::check(channels, samples)?;
    let Some(load) = channels::load_channels(channels) else {
        return Ok(None);
    };
    Ok(Some(RecordTorque::with_fallback(
        samples,
        load,
        unit_data(data)?,
        fallback,
    )?))
}
