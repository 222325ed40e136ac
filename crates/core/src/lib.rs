//! bpu-ssp-core: identification of the structural size parameters (SSP) of a
//! beam pumping unit from a record of its motion, after Liu and Ye,
//! "Research on the Identification of Structural Size Parameters in Beam
//! Pumping Units Using an Enhanced Particle Swarm Optimization Algorithm".
//!
//! Plain synchronous Rust, no HTTP, async or storage:
//! - [`model`]: the four-bar linkage, its kinematics (section 2.1, eqs 1-7
//!   and 10) and the crank-angle sensor's frame;
//! - [`optimize`]: Latin hypercube start, CEPSO (eqs 16-23), the PSO
//!   baseline and a Levenberg-Marquardt least-squares solver, apart from the
//!   problems they solve;
//! - [`identify`]: the identification procedures (the field preset and the
//!   paper's section 2.3), their uncertainty and verdict;
//! - [`synthetic`]: records generated from the forward model;
//! - [`drive`]: an induction motor turning the crank (its slip line,
//!   the drive ratio and the rotating inertia), integrated in time, and
//!   records of its sensors;
//! - [`crank_angle`]: the crank angle of a record without a crank-angle
//!   channel, from the motor's speed or a once-per-turn switch;
//! - [`crank_reading`]: the crank reading by the best method a record's
//!   channels allow, and its drive ratio's share of the lengths' uncertainty;
//! - [`torque`]: gearbox torque analysis from a dynamometer card (API Spec
//!   11E's net torque, its uncertainty, the counterbalance, the permissible
//!   load, work and power) and a rod-string model for simulated cards;
//! - [`changes`]: what changed on a well between two of its
//!   identifications (lengths, sensor frame, class, counterbalance, loading);
//! - [`unit_library`]: a library of catalogued units and the check of an
//!   identified unit against it;
//! - [`shown`]: numbers as error messages show them back.

pub mod changes;
pub mod crank_angle;
pub mod crank_reading;
pub mod drive;
pub mod identify;
pub mod model;
pub mod optimize;
pub mod sensorless;
pub mod shown;
pub mod synthetic;
pub mod torque;
pub mod unit_library;
