//! A job's input: the samples, the declarations, the channels and the
//! unit's data.

use bpu_ssp_core::identify::{FrameSpec, LeverSpec, Measurements, StrokeMeaning};
use bpu_ssp_core::model::{Rotation, Stroke, TiltConvention, UnitType};
use serde::{Deserialize, Serialize};

use crate::jobs::model::{CrankInput, JobInput};
use crate::jobs::store::RecordError;
use bpu_ssp_core::drive::InductionMotor;

use super::RECORD_VERSION;
use crate::channels::{load_channels, Channels};
use crate::unit_data;
use bpu_ssp_core::crank_reading::counterbalance_fallback;
use bpu_ssp_core::torque::{
    Counterbalance, Counterweight, CounterweightLayout, Cranks, Designation, RecordTorque, UnitData,
};

/// A job's input.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InputRecord {
    /// [`RECORD_VERSION`].
    pub version: u32,
    /// Beam angle (deg).
    pub beam_angle_deg: Vec<f64>,
    /// Crank-angle readings (deg).
    pub crank_angle_deg: Vec<f64>,
    /// Displacement (m).
    pub displacement_m: Option<Vec<f64>>,
    /// Strokes, true for up.
    pub up_stroke: Option<Vec<bool>>,
    /// What the strokes mean: `physical`, or absent for the paper's
    /// branches, which every record before the name holds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stroke_meaning: Option<String>,
    /// R_m (m).
    pub crank_radius_m: f64,
    /// Uncertainty of R_m (m).
    pub crank_radius_std_m: f64,
    /// Declared reading at BDC (deg).
    pub bdc_reading_deg: Option<f64>,
    /// Declared rotation.
    pub rotation: Option<String>,
    /// Declared unit type; absent from records of builds before it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unit_class: Option<String>,
    /// Declared tilt convention; absent from records of builds before it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub beam_angle_positive: Option<String>,
    /// The channels beyond the angles, by name (`crate::channels`); none
    /// in the records of version 2, whose builds had none, and kept in
    /// version 3's binary form only.
    #[serde(skip)]
    pub channels: Channels,
    /// The unit's data for the torque analysis, with a load channel.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unit_data: Option<UnitDataRecord>,
    /// For a record without a crank angle, what it is found from besides
    /// the channels; its `crank_angle_deg` is then empty, so that the
    /// builds before it refuse the record rather than run it on nothing.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crank: Option<CrankRecord>,
    /// What the request sent that only finds a crank angle, beside a
    /// measured one ([`JobInput::crank_unused`]); none in the records
    /// before it.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub crank_unused: Vec<String>,
}

/// The unit's data for the torque analysis, as the request gave it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UnitDataRecord {
    /// The API 11E designation, as written by [`Designation`]'s display.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub api_designation: Option<String>,
    /// M (N m) and tau (deg).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub counterbalance: Option<(f64, f64)>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub counterweights: Option<CounterweightsRecord>,
    /// The numbers (`crate::unit_data::UNIT_DATA`), each under its name,
    /// as every build has kept them.
    #[serde(flatten)]
    pub values: std::collections::BTreeMap<String, f64>,
}

/// Where the counterweights sit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CounterweightsRecord {
    /// Count, weight (N) and position (m) of each size.
    pub weights: Vec<(u32, f64, f64)>,
    /// The cranks: count, crank weight (N), its centre of gravity's radius
    /// (m), pin weight (N), pin radius (m).
    pub cranks: (u32, f64, f64, f64, f64),
    /// The end of the crank's scale (m).
    pub max_position_m: Option<f64>,
}

impl From<&CounterweightLayout> for CounterweightsRecord {
    fn from(l: &CounterweightLayout) -> Self {
        let c = l.cranks();
        CounterweightsRecord {
            weights: l
                .weights()
                .iter()
                .map(|w| (w.count, w.weight_n, w.position_m))
                .collect(),
            cranks: (
                c.count,
                c.crank_weight_n,
                c.crank_cg_radius_m,
                c.pin_weight_n,
                c.pin_radius_m,
            ),
            max_position_m: l.max_position_m(),
        }
    }
}

impl CounterweightsRecord {
    fn to_layout(&self) -> Result<CounterweightLayout, RecordError> {
        let (count, crank_weight_n, crank_cg_radius_m, pin_weight_n, pin_radius_m) = self.cranks;
        CounterweightLayout::new(
            self.weights
                .iter()
                .map(|&(count, weight_n, position_m)| Counterweight {
                    count,
                    weight_n,
                    position_m,
                })
                .collect(),
            Cranks {
                count,
                crank_weight_n,
                crank_cg_radius_m,
                pin_weight_n,
                pin_radius_m,
            },
            self.max_position_m,
        )
        .map_err(|e| RecordError::malformed("counterweights", e.rule))
    }
}

impl From<&UnitData> for UnitDataRecord {
    fn from(d: &UnitData) -> Self {
        UnitDataRecord {
            api_designation: d.designation.map(|x| x.to_string()),
            counterbalance: d.counterbalance.map(|c| (c.max_moment_n_m(), c.offset_deg())),
            counterweights: d.counterweights.as_ref().map(CounterweightsRecord::from),
            values: unit_data::values(d)
                .into_iter()
                .map(|(n, v)| (n.to_string(), v))
                .collect(),
        }
    }
}

impl UnitDataRecord {
    fn to_unit_data(&self) -> Result<UnitData, RecordError> {
        let designation = match &self.api_designation {
            Some(d) => Some(Designation::parse(d).map_err(|e| RecordError::malformed("api designation", e))?),
            None => None,
        };
        let counterbalance = match self.counterbalance {
            Some((m, tau)) => Some(
                Counterbalance::new(m, tau).map_err(|e| RecordError::malformed("counterbalance", e.rule))?,
            ),
            None => None,
        };
        let mut data = UnitData {
            counterweights: self
                .counterweights
                .as_ref()
                .map(CounterweightsRecord::to_layout)
                .transpose()?,
            designation,
            counterbalance,
            ..UnitData::default()
        };
        unit_data::set_values(&mut data, self.values.iter().map(|(n, v)| (n.as_str(), *v)))
            .map_err(|name| RecordError::malformed("unit data", format!("unknown number {name:?}")))?;
        Ok(data)
    }
}

/// What a record without a crank angle finds it from besides its
/// channels: the motor's nameplate (synchronous and rated speed in rpm,
/// rated power in W, efficiency) and the drive ratio, as given.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CrankRecord {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motor: Option<(f64, f64, f64, f64)>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub drive_ratio: Option<f64>,
}

impl From<&JobInput> for InputRecord {
    fn from(i: &JobInput) -> Self {
        let m = &i.measurements;
        let mut channels = i
            .torque
            .as_ref()
            .map(|t| Channels::from_load(t.channels()))
            .unwrap_or_default();
        if let Some(t) = &i.time_s {
            channels.insert("time_s", t.clone());
        }
        if let Some(c) = &i.crank {
            channels.insert("time_s", c.time_s.clone());
            for (name, values) in [
                ("motor_speed_rpm", &c.motor_speed_rpm),
                ("motor_power_w", &c.motor_power_w),
                ("crank_switch_times_s", &c.crank_switch_times_s),
            ] {
                if let Some(v) = values {
                    channels.insert(name, v.clone());
                }
            }
        }
        InputRecord {
            version: RECORD_VERSION,
            beam_angle_deg: m.beam_angle_deg().to_vec(),
            crank_angle_deg: match i.crank {
                Some(_) => Vec::new(),
                None => m.crank_angle_deg().to_vec(),
            },
            displacement_m: m.displacement_m().map(<[f64]>::to_vec),
            up_stroke: m.stroke().map(|s| s.iter().map(|x| *x == Stroke::Up).collect()),
            stroke_meaning: match m.stroke_meaning() {
                StrokeMeaning::PaperBranch => None,
                meaning => Some(meaning.as_str().to_string()),
            },
            crank_radius_m: m.crank_radius_m(),
            crank_radius_std_m: m.crank_radius_std_m(),
            bdc_reading_deg: m.frame().bdc_reading_deg,
            rotation: m.frame().rotation.map(|r| r.as_str().to_string()),
            unit_class: m.lever().unit_type.map(|t| t.as_str().to_string()),
            beam_angle_positive: m.lever().tilt.map(|t| t.as_str().to_string()),
            channels,
            unit_data: i.torque.as_ref().map(|t| UnitDataRecord::from(t.data())),
            crank: i.crank.as_ref().map(|c| CrankRecord {
                motor: c
                    .motor
                    .map(|m| (m.synchronous_rpm, m.rated_rpm, m.rated_power_w, m.efficiency)),
                drive_ratio: c.drive_ratio,
            }),
            crank_unused: i.crank_unused.clone(),
        }
    }
}

impl InputRecord {
    /// The measurements, validated again (by the same rules as at
    /// submission); an error says which rule a stored record breaks.
    pub fn to_input(&self) -> Result<JobInput, RecordError> {
        let rotation = match &self.rotation {
            Some(r) => Some(
                Rotation::parse(r)
                    .ok_or_else(|| RecordError::malformed("rotation", format!("unknown value {r:?}")))?,
            ),
            None => None,
        };
        let crank = match &self.crank {
            Some(c) => Some(CrankInput {
                time_s: self
                    .channels
                    .get("time_s")
                    .ok_or_else(|| {
                        RecordError::malformed("input record", "a crank record without its times")
                    })?
                    .to_vec(),
                motor_speed_rpm: self.channels.get("motor_speed_rpm").map(<[f64]>::to_vec),
                motor_power_w: self.channels.get("motor_power_w").map(<[f64]>::to_vec),
                crank_switch_times_s: self.channels.get("crank_switch_times_s").map(<[f64]>::to_vec),
                motor: c
                    .motor
                    .map(
                        |(synchronous_rpm, rated_rpm, rated_power_w, efficiency)| InductionMotor {
                            synchronous_rpm,
                            rated_rpm,
                            rated_power_w,
                            efficiency,
                        },
                    ),
                drive_ratio: c.drive_ratio,
            }),
            None => None,
        };
        let measurements = Measurements::new(
            self.beam_angle_deg.clone(),
            match &crank {
                Some(c) => c.stand_in_crank_angle(),
                None => self.crank_angle_deg.clone(),
            },
            self.displacement_m.clone(),
            self.up_stroke.as_ref().map(|s| {
                s.iter()
                    .map(|up| if *up { Stroke::Up } else { Stroke::Down })
                    .collect()
            }),
            self.crank_radius_m,
        )
        .and_then(|m| m.with_crank_radius_std(self.crank_radius_std_m))
        .and_then(|m| {
            m.with_frame(FrameSpec {
                bdc_reading_deg: self.bdc_reading_deg,
                rotation,
            })
        })
        .map_err(RecordError::Measurements)?;
        let stroke_meaning = match &self.stroke_meaning {
            None => StrokeMeaning::PaperBranch,
            Some(m) => StrokeMeaning::parse(m)
                .ok_or_else(|| RecordError::malformed("stroke meaning", format!("unknown value {m:?}")))?,
        };
        let measurements = measurements.with_stroke_meaning(stroke_meaning);
        let unit_type = match &self.unit_class {
            Some(u) => Some(
                UnitType::parse(u)
                    .ok_or_else(|| RecordError::malformed("unit class", format!("unknown value {u:?}")))?,
            ),
            None => None,
        };
        let tilt =
            match &self.beam_angle_positive {
                Some(t) => Some(TiltConvention::parse(t).ok_or_else(|| {
                    RecordError::malformed("tilt convention", format!("unknown value {t:?}"))
                })?),
                None => None,
            };
        let measurements = measurements.with_lever(LeverSpec { unit_type, tilt });
        let torque = match (load_channels(&self.channels), &self.unit_data) {
            (Some(load), Some(data)) => Some(
                RecordTorque::with_fallback(
                    measurements.len(),
                    load,
                    data.to_unit_data()?,
                    counterbalance_fallback(crank.as_ref().map(|c| c.method(true))),
                )
                .map_err(RecordError::Measurements)?,
            ),
            (None, None) => None,
            _ => {
                return Err(RecordError::malformed(
                    "input record",
                    "a load channel without the unit's data, or the other way round",
                ))
            }
        };
        // The times of a measured crank angle without a load (none in the
        // records of builds before them).
        let time_s = match (&crank, &torque) {
            (None, None) => self.channels.get("time_s").map(<[f64]>::to_vec),
            _ => None,
        };
        Ok(JobInput {
            measurements,
            torque,
            crank,
            crank_unused: self.crank_unused.clone(),
            time_s,
        })
    }
}
