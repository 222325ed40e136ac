//! Gearbox torque analysis: the net torque on a beam pumping unit's gear
//! reducer from a dynamometer card, in API Spec 11E's convention, with its
//! uncertainty, the counterbalance (declared, or estimated from motor power
//! after Rowlan, McCoy and Podio, CIPC 2004-132), the ideal counterbalance,
//! the permissible load envelope, the work and power of the polished rod,
//! and a rod-string model that simulates cards (Gibbs' damped wave
//! equation).
//!
//! # The convention
//!
//! ```text
//! T_net(theta) = TF(theta) (W - SU) - M sin(theta + tau)   [+ T_inertia]
//! ```
//!
//! - theta: API 11E's crank angle, from 12 o'clock in the direction of
//!   rotation, whichever way the unit turns;
//! - TF: API 11E's torque factor `dS/dtheta` (m per rad), positive while
//!   the rod rises, from [`crate::model::UnitMotion::torque_factor`] (the
//!   one implementation of it, for both lever classes);
//! - W: the polished-rod load; SU: the structural unbalance (the force at
//!   the polished rod that holds the beam level with the pitmans off);
//! - M: the counterbalance's maximum moment, the gravity torque of cranks
//!   and counterweights with their centre of gravity level with the
//!   crankshaft;
//! - tau: the offset of that centre of gravity from the crank pin, positive
//!   when it leads the pin in the direction of rotation. Conventional
//!   cranks carry their weights in line with the pin (tau = 0): a Class I
//!   unit lifts its rod while the pin goes down (theta from about 0 to 180
//!   deg), when the weights' fall helps. A Class III unit (Mark II, air
//!   balanced) lifts it while the pin goes up, so its weights sit opposite
//!   the pin and tau is near 180 deg; phased cranks (Mark II, reverse
//!   Mark) offset them from there.
//!
//! Seen with the well on the right, a unit turning clockwise:
//!
//! ```text
//!                    12 o'clock: theta = 0
//!                          |      counterweights' centre of gravity,
//!                          |   *  at theta + tau (here tau > 0: ahead
//!                          |  /   of the pin in the direction of rotation)
//!                          | /
//!                          |/ tau
//!                          O------- o  crank pin at theta
//!                      crankshaft      (here theta = 90 deg: 3 o'clock)
//!        rotation -->  clockwise: 12 -> 3 -> 6 -> 9 o'clock
//!
//!   weight of the counterweights: straight down, so its torque in the
//!   direction of rotation is +M sin(theta + tau): the most help at
//!   theta + tau = 90 deg, where the centre of gravity is level with the
//!   crankshaft on the side that is going down.
//! ```
//!
//! The net torque is what the gear reducer must supply in the direction of
//! rotation: the rod's demand less the counterweights' help. The unit
//! turning counterclockwise is the mirror image; theta and tau are counted
//! the same way, in its direction of rotation, so the formula holds for
//! both.
//!
//! # Sources
//!
//! - API Spec 11E (torque factors every 15 deg, the designation); Guo,
//!   Lyons and Ghalambor, *Petroleum Production Engineering* (2007),
//!   p. 12/163 for the designation.
//! - Takacs, *Sucker-Rod Pumping Handbook* (2015), and Takacs, Kis and
//!   Koncz, "The calculation of gearbox torque components on sucker-rod
//!   pumping units using dynamometer card data", JPEPT (2015): the net
//!   torque and its inertial terms.
//! - Rowlan, McCoy and Podio, "Best Method to Balance Torque Loadings on a
//!   Pumping Unit Gearbox", CIPC 2004-132: net torque from motor power, the
//!   counterbalance effect.
//! - Lone Star's "Counterweight Position & Counterbalance Effect" sheet:
//!   CBT = (CBE - SU) TF(90 deg) and the counterweights' moment.
//! - Gibbs, "Predicting the Behavior of Sucker-Rod Pumping Systems", JPT
//!   (1963): the damped wave equation of the rod string.

//! # The modules
//!
//! - [`designation`]: API 11E designations such as C-320D-256-120;
//! - [`card`]: the card (load against API crank angle) and its load noise;
//! - [`net`]: the unit, the counterbalance and the net torque per sample
//!   and every 15 deg;
//! - [`peak`]: the peak and the minimum with their errors, the loading and
//!   the probability of exceeding the rating;
//! - [`counterbalance`]: the counterbalance effect, the counterbalance
//!   from motor power, the ideal counterbalance, the counterweights;
//! - [`envelope`]: the permissible load envelope;
//! - [`mod@work`]: work, power, the crank's speed and the articulating inertia;
//! - [`rotary`]: the rotary inertia's term `J epsilon`, with J and the
//!   efficiency fitted from motor power where not declared;
//! - [`rod_string`]: simulated cards from the damped wave equation;
//! - [`analysis`]: all of it in one call, [`analyse`], on a
//!   [`TorqueInput`], the shape of the service's torque endpoint;
//! - [`identified`] and [`record`]: the analysis of a record's own load
//!   channel on the unit identified from it.

pub mod analysis;
pub mod card;
pub mod channels;
pub mod counterbalance;
pub mod designation;
pub mod envelope;
pub mod identified;
pub mod net;
pub mod peak;
pub mod record;
pub mod rod_string;
pub mod rotary;
pub mod units;
pub mod work;

pub use analysis::{
    analyse, CounterbalanceReport, CounterbalanceSource, IdealReport, TorqueAnalysis, TorqueInput,
};
pub use card::Card;
pub use channels::{load_channels, load_channels_on, LoadChannels, LoadCurve, LoadModel};
pub use counterbalance::{
    counterbalance_effect_n, fit_from_motor_power, ideal_counterbalance, CounterbalanceFit, Counterweight,
    CounterweightLayout, Cranks, IdealCounterbalance, ImpliedCounterbalance, MotorPower,
};
pub use designation::{Designation, DesignationError, DesignationPart};
pub use envelope::{load_limits, permissible_load, LoadLimits, PermissibleLoad};
pub use identified::{api_crank_angles, identified_unit, length_covariance, NotAnalysable};
pub use net::{net_torque, torque_table, Counterbalance, TorqueSample, TorqueUnit};
pub use peak::{
    extremes, gearbox_loading, CrankAngleNoise, Extreme, GearboxLoading, LengthCovariance, TorqueUncertainty,
};
pub use record::{
    analyse_record, analyse_record_with, grade, power_mismatch, record_samples, CounterbalanceFallback,
    ImpliedDrive, LoadChannelsRecord, RecordAnalysis, RecordTorque, UnitData,
};
pub use rod_string::{simulate, static_card, RodSection, RodString, SimulatedCard, Simulation, Well};
pub use work::{articulating_inertia_torque, crank_motion, work, CrankMotion, Work};
