//! bpu-ssp: identification of the structural size parameters (SSP) of a beam
//! pumping unit from one measured stroke cycle, after Liu and Ye, "Research on
//! the Identification of Structural Size Parameters in Beam Pumping Units Using
//! an Enhanced Particle Swarm Optimization Algorithm".
//!
//! The numeric core is plain synchronous Rust:
//! - [`kinematics`]: the four-bar model (section 2.1, eqs 1-7 and 10);
//! - [`stroke`]: up/down stroke detection from the data;
//! - [`objective`]: the crank-angle objective (eqs 11-13);
//! - [`optimize`]: Latin hypercube start, CEPSO (eqs 16-23) and the PSO baseline;
//! - [`refine`]: a least-squares polish of the swarm result (not in the paper);
//! - [`front_arm`]: L_A by eq 14 with Chauvenet's criterion;
//! - [`identify`]: the whole procedure of section 2.3 with eq 15's scaling;
//! - [`synthetic`]: cycles generated from the forward model.
//!

pub mod front_arm;
pub mod identify;
pub mod input;
pub mod kinematics;
pub mod objective;
pub mod optimize;
pub mod refine;
pub mod service;
pub mod stroke;
pub mod synthetic;
