//! A rod-string model for simulated dynamometer cards: the damped wave
//! equation of Gibbs ("Predicting the Behavior of Sucker-Rod Pumping
//! Systems", JPT, July 1963),
//!
//! ```text
//! rho A u_tt = (E A u_x)_x - c rho A u_t + (rho - rho_f) g A,
//! ```
//!
//! u(x, t) the rods' displacement (down positive) at depth x, driven at the
//! top by the polished rod's motion from a [`TorqueUnit`] turning at a
//! constant speed, and held at the bottom by a full pump. The polished-rod
//! load per sample is the card.
//!
//! # Assumptions
//!
//! - Vertical well, rods in tubing full of liquid to the surface: the rods'
//!   buoyancy is taken as their weight in the liquid, `(rho - rho_f) g A`
//!   per metre, the textbook convention that makes the static load the
//!   rods' weight in fluid plus the fluid load (Gibbs; Takacs' handbook).
//! - Viscous damping proportional to the rods' velocity, with Gibbs'
//!   coefficient c (1/s) the same along the string; no Coulomb friction.
//! - A full pump of incompressible liquid and no gas: the plunger carries
//!   the fluid load `F_o = A_p (rho_f g H + p_t - p_c)` (H the fluid level's
//!   depth, p_t the tubing head's and p_c the casing head's pressure) while
//!   it rises (travelling valve shut), none while it falls (travelling
//!   valve open), and stands still, held by the liquid, while the rods'
//!   pull lies between the two: the load transfer at each end of the stroke.
//!   The plunger's mass, its friction and the valves' losses are left out;
//!   the tubing is anchored.
//! - The crank turns at a constant speed (a stiff prime mover).
//!
//! # Numerics
//!
//! The string is a chain of nodes (at every section's ends and about every
//! [`TARGET_NODE_SPACING_M`] between), each with half the mass and buoyed
//! weight of the segments either side, joined by springs `E A / dx`. The
//! explicit central-difference scheme (the damping term centred too) is
//! stable for `dt < 2 / omega_max`; the time step is 90 % of the bound that
//! Gershgorin's theorem puts on omega_max,
//! `omega_max^2 <= max_i 2 (k_(i-1) + k_i) / m_i`, which is the
//! Courant-Friedrichs-Lewy condition `dt < dx / a` of a
//! uniform string. The run settles for [`Simulation::settle_strokes`]
//! strokes from rest before the stroke it records.

use crate::identify::input::InputError;
use crate::shown::Shown;

use super::card::Card;
use super::net::TorqueUnit;
use super::units::STANDARD_GRAVITY;

/// Young's modulus of steel sucker rods (Pa): 30.5e6 psi, the value of
/// Everitt and Jennings' finite-difference card calculation (1992).
pub const STEEL_YOUNGS_MODULUS_PA: f64 = 30.5e6 * 6_894.757_293_168;
/// Density of steel sucker rods (kg/m^3): 490 lb/ft^3, as there.
pub const STEEL_DENSITY_KG_M3: f64 = 490.0 * 16.018_463_373_960_1;
/// The spacing of the nodes the string is divided into (m), at most.
pub const TARGET_NODE_SPACING_M: f64 = 15.0;
/// Longest rod string accepted (m).
pub const MAX_STRING_LENGTH_M: f64 = 6_000.0;
/// Most sections of a tapered string.
pub const MAX_SECTIONS: usize = 10;
/// Shortest section accepted (m).
pub const MIN_SECTION_LENGTH_M: f64 = 1.0;
/// Thinnest and thickest rod accepted (m): 5 to 100 mm, beyond the API
/// sizes (1/2 to 1 1/8 in) on both sides.
pub const ROD_DIAMETER_RANGE_M: (f64, f64) = (0.005, 0.1);
/// Smallest and largest plunger accepted (m): 10 to 150 mm.
pub const PLUNGER_DIAMETER_RANGE_M: (f64, f64) = (0.01, 0.15);
/// Lightest and heaviest produced liquid accepted (kg/m^3).
pub const FLUID_DENSITY_RANGE_KG_M3: (f64, f64) = (500.0, 2_000.0);
/// Largest head pressure accepted, either sign (Pa, gauge).
pub const MAX_HEAD_PRESSURE_PA: f64 = 5e7;
/// Largest damping coefficient accepted (1/s).
pub const MAX_DAMPING_PER_S: f64 = 10.0;

/// One section of a rod string, top to bottom.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RodSection {
    /// Length (m).
    pub length_m: f64,
    /// Diameter (m).
    pub diameter_m: f64,
    /// Young's modulus (Pa).
    pub youngs_modulus_pa: f64,
    /// Density (kg/m^3).
    pub density_kg_m3: f64,
}

impl RodSection {
    /// A steel section.
    pub fn steel(length_m: f64, diameter_m: f64) -> Self {
        RodSection {
            length_m,
            diameter_m,
            youngs_modulus_pa: STEEL_YOUNGS_MODULUS_PA,
            density_kg_m3: STEEL_DENSITY_KG_M3,
        }
    }

    /// Cross-section (m^2).
    pub fn area_m2(&self) -> f64 {
        std::f64::consts::PI * self.diameter_m * self.diameter_m / 4.0
    }
}

/// A validated rod string: one section, or a tapered string of several.
#[derive(Debug, Clone, PartialEq)]
pub struct RodString {
    sections: Vec<RodSection>,
}

const SECTION_FIELDS: [&str; 4] = [
    "rod_string.length_m",
    "rod_string.diameter_m",
    "rod_string.youngs_modulus_pa",
    "rod_string.density_kg_m3",
];

impl RodString {
    /// The string of the service's examples and tests: 400 m of 7/8 in and
    /// 800 m of 3/4 in steel rods, pumping [`Well::EXAMPLE`].
    pub fn example() -> RodString {
        RodString::new(vec![
            RodSection::steel(400.0, 0.875 * 0.0254),
            RodSection::steel(800.0, 0.75 * 0.0254),
        ])
        .expect("the example string is valid")
    }

    /// Checks 1 to 10 sections, each of length 1 m to
    /// [`MAX_STRING_LENGTH_M`] (and the whole at most that), diameter 5 to
    /// 100 mm, Young's modulus 1 to 300 GPa (fibreglass to steel) and
    /// density 1,000 to 10,000 kg/m^3. The error's index is the section's.
    pub fn new(sections: Vec<RodSection>) -> Result<Self, InputError> {
        if sections.is_empty() || sections.len() > MAX_SECTIONS {
            return Err(InputError::new(
                "rod_string",
                format!("must have 1 to {MAX_SECTIONS} sections, got {}", sections.len()),
            ));
        }
        for (i, s) in sections.iter().enumerate() {
            let checks = [
                (s.length_m, MIN_SECTION_LENGTH_M, MAX_STRING_LENGTH_M, "m"),
                (
                    s.diameter_m,
                    ROD_DIAMETER_RANGE_M.0,
                    ROD_DIAMETER_RANGE_M.1,
                    "m (5 to 100 mm)",
                ),
                (s.youngs_modulus_pa, 1e9, 3e11, "Pa"),
                (s.density_kg_m3, 1_000.0, 10_000.0, "kg/m^3"),
            ];
            for (field, (v, lo, hi, unit)) in SECTION_FIELDS.iter().zip(checks) {
                if !(v.is_finite() && v >= lo && v <= hi) {
                    return Err(InputError::at(
                        field,
                        i,
                        format!("must be between {lo} and {hi} {unit}, got {}", Shown(v)),
                    ));
                }
            }
        }
        let total: f64 = sections.iter().map(|s| s.length_m).sum();
        if total > MAX_STRING_LENGTH_M {
            return Err(InputError::new(
                "rod_string",
                format!(
                    "must be at most {MAX_STRING_LENGTH_M} m long in all, got {} m",
                    Shown(total)
                ),
            ));
        }
        Ok(RodString { sections })
    }

    /// The sections, top to bottom.
    pub fn sections(&self) -> &[RodSection] {
        &self.sections
    }

    /// The pump's depth: the string's length (m).
    pub fn length_m(&self) -> f64 {
        self.sections.iter().map(|s| s.length_m).sum()
    }

    /// The string's weight in air (N).
    pub fn weight_in_air_n(&self) -> f64 {
        self.sections
            .iter()
            .map(|s| s.density_kg_m3 * STANDARD_GRAVITY * s.area_m2() * s.length_m)
            .sum()
    }

    /// The string's weight in a liquid of density `fluid_density_kg_m3`
    /// (N).
    pub fn weight_in_fluid_n(&self, fluid_density_kg_m3: f64) -> f64 {
        self.sections
            .iter()
            .map(|s| (s.density_kg_m3 - fluid_density_kg_m3) * STANDARD_GRAVITY * s.area_m2() * s.length_m)
            .sum()
    }

    /// The string's stretch per newton at its bottom, `sum L / (E A)` (m/N).
    pub fn compliance_m_per_n(&self) -> f64 {
        self.sections
            .iter()
            .map(|s| s.length_m / (s.youngs_modulus_pa * s.area_m2()))
            .sum()
    }
}

/// The well the string pumps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Well {
    /// The plunger's diameter (m).
    pub plunger_diameter_m: f64,
    /// The depth of the annulus' fluid level below the surface (m), at
    /// most the pump's depth.
    pub fluid_level_m: f64,
    /// The produced liquid's density (kg/m^3).
    pub fluid_density_kg_m3: f64,
    /// The tubing head's pressure (Pa, gauge).
    pub tubing_head_pressure_pa: f64,
    /// The casing head's pressure (Pa, gauge).
    pub casing_head_pressure_pa: f64,
    /// Gibbs' damping coefficient c (1/s); 0 for none.
    pub damping_per_s: f64,
}

impl Well {
    /// The well of the service's examples and tests, for
    /// [`RodString::example`]: a 1 1/4 in plunger, the fluid level at
    /// 1,000 m, a liquid of 950 kg/m^3, 3 bar at the tubing head and 1 bar
    /// at the casing head, damping 0.4 1/s.
    pub const EXAMPLE: Well = Well {
        plunger_diameter_m: 1.25 * 0.0254,
        fluid_level_m: 1_000.0,
        fluid_density_kg_m3: 950.0,
        tubing_head_pressure_pa: 3.0e5,
        casing_head_pressure_pa: 1.0e5,
        damping_per_s: 0.4,
    };

    /// Checks the well against the string: plunger 10 to 150 mm, fluid level
    /// from 0 to the pump's depth, liquid 500 to 2,000 kg/m^3, pressures
    /// within +-50 MPa, damping 0 to 10 1/s, and a fluid load of at least
    /// 0.
    pub fn check(&self, rods: &RodString) -> Result<(), InputError> {
        let depth = rods.length_m();
        let checks = [
            (
                "well.plunger_diameter_m",
                self.plunger_diameter_m,
                PLUNGER_DIAMETER_RANGE_M.0,
                PLUNGER_DIAMETER_RANGE_M.1,
            ),
            ("well.fluid_level_m", self.fluid_level_m, 0.0, depth),
            (
                "well.fluid_density_kg_m3",
                self.fluid_density_kg_m3,
                FLUID_DENSITY_RANGE_KG_M3.0,
                FLUID_DENSITY_RANGE_KG_M3.1,
            ),
            (
                "well.tubing_head_pressure_pa",
                self.tubing_head_pressure_pa,
                -MAX_HEAD_PRESSURE_PA,
                MAX_HEAD_PRESSURE_PA,
            ),
            (
                "well.casing_head_pressure_pa",
                self.casing_head_pressure_pa,
                -MAX_HEAD_PRESSURE_PA,
                MAX_HEAD_PRESSURE_PA,
            ),
            ("well.damping_per_s", self.damping_per_s, 0.0, MAX_DAMPING_PER_S),
        ];
        for (field, v, lo, hi) in checks {
            if !(v.is_finite() && v >= lo && v <= hi) {
                return Err(InputError::new(
                    field,
                    format!("must be between {lo} and {hi}, got {}", Shown(v)),
                ));
            }
        }
        if self.fluid_load_n() < 0.0 {
            return Err(InputError::new(
                "well.casing_head_pressure_pa",
                format!(
                    "leaves a negative fluid load on the plunger ({:.0} N): the casing's pressure lifts the column",
                    self.fluid_load_n()
                ),
            ));
        }
        if rods
            .sections()
            .iter()
            .any(|s| s.density_kg_m3 <= self.fluid_density_kg_m3)
        {
            return Err(InputError::new(
                "well.fluid_density_kg_m3",
                "must be below every rod section's density: rods lighter than the liquid float".to_string(),
            ));
        }
        Ok(())
    }

    /// The plunger's area (m^2).
    pub fn plunger_area_m2(&self) -> f64 {
        std::f64::consts::PI * self.plunger_diameter_m * self.plunger_diameter_m / 4.0
    }

    /// The fluid load on the plunger of a full pump (N): `A_p (rho_f g H +
    /// p_t - p_c)`, the pressure difference across the shut travelling
    /// valve.
    pub fn fluid_load_n(&self) -> f64 {
        self.plunger_area_m2()
            * (self.fluid_density_kg_m3 * STANDARD_GRAVITY * self.fluid_level_m
                + self.tubing_head_pressure_pa
                - self.casing_head_pressure_pa)
    }
}

/// How to run the model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Simulation {
    /// Crank speed (strokes per minute), above 0 and at most 30; 0 gives
    /// the static card ([`static_card`]).
    pub strokes_per_minute: f64,
    /// Samples of the recorded stroke, 32 to 4,096, evenly spaced in time.
    pub samples_per_stroke: usize,
    /// Strokes run from rest before the recorded one, at most 50.
    pub settle_strokes: usize,
}

impl Simulation {
    /// 8 strokes per minute, 512 samples, 8 strokes to settle.
    pub const DEFAULT: Simulation = Simulation {
        strokes_per_minute: 8.0,
        samples_per_stroke: 512,
        settle_strokes: 8,
    };

    fn check(&self) -> Result<(), InputError> {
        if !(self.strokes_per_minute.is_finite() && (0.0..=30.0).contains(&self.strokes_per_minute)) {
            return Err(InputError::new(
                "simulation.strokes_per_minute",
                format!("must be between 0 and 30, got {}", Shown(self.strokes_per_minute)),
            ));
        }
        if !(32..=4_096).contains(&self.samples_per_stroke) {
            return Err(InputError::new(
                "simulation.samples_per_stroke",
                format!("must be between 32 and 4096, got {}", self.samples_per_stroke),
            ));
        }
        if self.settle_strokes > 50 {
            return Err(InputError::new(
                "simulation.settle_strokes",
                format!("must be at most 50, got {}", self.settle_strokes),
            ));
        }
        Ok(())
    }
}

/// Where the recorded stroke's work went (J).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnergyBalance {
    /// The unit's work on the rods over the stroke, summed over the time
    /// steps (`W dS`).
    pub polished_rod_work_j: f64,
    /// The plunger's work lifting the fluid load.
    pub pump_work_j: f64,
    /// Dissipated by the damping.
    pub damping_loss_j: f64,
    /// The change of the string's kinetic, elastic and gravitational
    /// energy over the stroke (0 once the run has settled).
    pub stored_change_j: f64,
}

/// A simulated card.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulatedCard {
    /// API crank angle per sample (deg), from the horsehead's bottom.
    pub crank_angle_deg: Vec<f64>,
    /// Time per sample (s) from the recorded stroke's start; `None` for the
    /// static card.
    pub time_s: Option<Vec<f64>>,
    /// Polished-rod position above the bottom of its stroke (m).
    pub polished_rod_position_m: Vec<f64>,
    /// Polished-rod load (N).
    pub polished_rod_load_n: Vec<f64>,
    /// The plunger's position above its lowest in the stroke (m).
    pub pump_position_m: Vec<f64>,
    /// The plunger's load (N): the fluid load it carries.
    pub pump_load_n: Vec<f64>,
    /// The rods' weight in the liquid (N).
    pub rod_weight_in_fluid_n: f64,
    /// The fluid load on the plunger (N).
    pub fluid_load_n: f64,
    /// The energy balance of the recorded stroke (on the static card the
    /// card's area from its samples, the pump's work, and no losses).
    pub energy: EnergyBalance,
    /// The time step (s), 0 for the static card.
    pub time_step_s: f64,
    /// Nodes of the string.
    pub nodes: usize,
}

impl SimulatedCard {
    /// The card as the torque analysis reads it.
    pub fn card(&self) -> Result<Card, InputError> {
        Card::new(
            self.polished_rod_load_n.clone(),
            self.crank_angle_deg.clone(),
            self.time_s.clone(),
        )
    }
}

/// The plunger's state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Plunger {
    /// Held by the liquid, both valves shut.
    Still,
    /// Rising with the fluid load.
    Rising,
    /// Falling through the liquid.
    Falling,
}

/// The chain of nodes.
struct Chain {
    /// Node masses (kg).
    mass: Vec<f64>,
    /// Node buoyed weights (N).
    weight: Vec<f64>,
    /// Spring stiffnesses between node j and j + 1 (N/m).
    stiffness: Vec<f64>,
}

impl Chain {
    fn new(rods: &RodString, fluid_density: f64) -> Self {
        let mut stiffness = Vec::new();
        let mut seg_mass = Vec::new();
        let mut seg_weight = Vec::new();
        for s in rods.sections() {
            let count = (s.length_m / TARGET_NODE_SPACING_M).ceil().max(1.0) as usize;
            let dx = s.length_m / count as f64;
            for _ in 0..count {
                stiffness.push(s.youngs_modulus_pa * s.area_m2() / dx);
                seg_mass.push(s.density_kg_m3 * s.area_m2() * dx);
                seg_weight.push((s.density_kg_m3 - fluid_density) * STANDARD_GRAVITY * s.area_m2() * dx);
            }
        }
        let n = stiffness.len() + 1;
        let mut mass = vec![0.0; n];
        let mut weight = vec![0.0; n];
        for j in 0..n - 1 {
            mass[j] += 0.5 * seg_mass[j];
            mass[j + 1] += 0.5 * seg_mass[j];
            weight[j] += 0.5 * seg_weight[j];
            weight[j + 1] += 0.5 * seg_weight[j];
        }
        Chain {
            mass,
            weight,
            stiffness,
        }
    }

    fn nodes(&self) -> usize {
        self.mass.len()
    }

    /// The largest stable time step, by Gershgorin's bound on the highest
    /// natural frequency.
    fn stable_step_s(&self) -> f64 {
        let n = self.nodes();
        let omega2 = (0..n)
            .map(|i| {
                let left = if i > 0 { self.stiffness[i - 1] } else { 0.0 };
                let right = if i + 1 < n { self.stiffness[i] } else { 0.0 };
                2.0 * (left + right) / self.mass[i]
            })
            .fold(0.0, f64::max);
        2.0 / omega2.sqrt()
    }

    /// Static displacements with the top at `top` and the plunger's load
    /// `pump_load` (N, down) at the bottom.
    fn static_state(&self, top: f64, pump_load: f64) -> Vec<f64> {
        let n = self.nodes();
        let mut u = vec![top; n];
        // Tension in segment j: everything below it.
        let mut below = pump_load + self.weight[n - 1];
        let mut tension = vec![0.0; n - 1];
        for j in (0..n - 1).rev() {
            tension[j] = below;
            below += self.weight[j];
        }
        for j in 0..n - 1 {
            u[j + 1] = u[j] + tension[j] / self.stiffness[j];
        }
        u
    }

    /// Kinetic, elastic and gravitational energy (J).
    fn energy(&self, u: &[f64], v: &[f64]) -> f64 {
        let kinetic: f64 = self.mass.iter().zip(v).map(|(m, v)| 0.5 * m * v * v).sum();
        let elastic: f64 = self
            .stiffness
            .iter()
            .enumerate()
            .map(|(j, k)| 0.5 * k * (u[j + 1] - u[j]).powi(2))
            .sum();
        let gravity: f64 = self.weight.iter().zip(u).map(|(w, u)| -w * u).sum();
        kinetic + elastic + gravity
    }
}

fn check_inputs(rods: &RodString, well: &Well, sim: &Simulation) -> Result<(), InputError> {
    well.check(rods)?;
    sim.check()
}

/// The API crank angle (deg) of the horsehead's bottom.
fn bottom_angle_deg(unit: &TorqueUnit) -> f64 {
    let m = unit.motion();
    m.crank_frame(crate::model::CrankAngleReference::TwelveOClock)
        .to_reading(m.bdc_crank_angle())
}

/// The static card: the rods in equilibrium at every position of a stroke
/// (no inertia, no damping), the plunger still while the rods' pull lies
/// between 0 and the fluid load, the pull changing by `dS / sum(L / (E
/// A))`. Its loads are the rods' weight in fluid and that plus the fluid
/// load, joined by the load transfers.
pub fn static_card(
    unit: &TorqueUnit,
    rods: &RodString,
    well: &Well,
    samples: usize,
) -> Result<SimulatedCard, InputError> {
    check_inputs(
        rods,
        well,
        &Simulation {
            strokes_per_minute: 0.0,
            samples_per_stroke: samples,
            settle_strokes: 0,
        },
    )?;
    let start = bottom_angle_deg(unit);
    let weight = rods.weight_in_fluid_n(well.fluid_density_kg_m3);
    let fo = well.fluid_load_n();
    let lambda = rods.compliance_m_per_n();
    let angles: Vec<f64> = (0..samples)
        .map(|i| (start + 360.0 * i as f64 / samples as f64).rem_euclid(360.0))
        .collect();
    let positions: Vec<f64> = angles.iter().map(|a| unit.position(*a)).collect();
    // Two strokes from the bottom with the travelling valve open settle the
    // plunger's cycle; the second is recorded.
    let mut pull = 0.0;
    let mut plunger = 0.0;
    let (mut loads, mut pump_loads, mut pump_positions) = (Vec::new(), Vec::new(), Vec::new());
    let mut previous = positions[0];
    let mut pump_work = 0.0;
    for lap in 0..2 {
        for s in positions.iter().chain(std::iter::once(&positions[0])).skip(1) {
            let wanted = pull + (s - previous) / lambda;
            let new_pull = wanted.clamp(0.0, fo);
            // What the pull cannot take up, the plunger travels.
            let travel = (wanted - new_pull) * lambda;
            if lap == 1 {
                pump_work += new_pull * travel.max(0.0);
            }
            plunger += travel;
            pull = new_pull;
            previous = *s;
            if lap == 1 {
                loads.push(weight + pull);
                pump_loads.push(pull);
                pump_positions.push(plunger);
            }
        }
    }
    // The last entry is the first sample's, one stroke on: rotate it
    // first.
    loads.rotate_right(1);
    pump_loads.rotate_right(1);
    pump_positions.rotate_right(1);
    let lowest = pump_positions.iter().copied().fold(f64::INFINITY, f64::min);
    // The card's area from its samples, closed: the unit's work.
    let n = positions.len();
    let area: f64 = (0..n)
        .map(|i| 0.5 * (loads[i] + loads[(i + 1) % n]) * (positions[(i + 1) % n] - positions[i]))
        .sum();
    Ok(SimulatedCard {
        crank_angle_deg: angles,
        time_s: None,
        polished_rod_position_m: positions,
        polished_rod_load_n: loads,
        pump_position_m: pump_positions.iter().map(|p| p - lowest).collect(),
        pump_load_n: pump_loads,
        rod_weight_in_fluid_n: weight,
        fluid_load_n: fo,
        energy: EnergyBalance {
            polished_rod_work_j: area,
            pump_work_j: pump_work,
            damping_loss_j: 0.0,
            stored_change_j: 0.0,
        },
        time_step_s: 0.0,
        nodes: 0,
    })
}

/// Simulates a card: the unit turning at `sim.strokes_per_minute` from the
/// horsehead's bottom, the rods from rest in static equilibrium there, the
/// stroke after `sim.settle_strokes` recorded. At 0 strokes per minute,
/// the static card.
pub fn simulate(
    unit: &TorqueUnit,
    rods: &RodString,
    well: &Well,
    sim: &Simulation,
) -> Result<SimulatedCard, InputError> {
    check_inputs(rods, well, sim)?;
    if sim.strokes_per_minute == 0.0 {
        return static_card(unit, rods, well, sim.samples_per_stroke);
    }
    let mut wave = Wave::new(unit, rods, well, sim);
    let total = wave.steps * (sim.settle_strokes + 1);
    let record_from = wave.steps * sim.settle_strokes;
    let mut recording = Recording::new();
    // The polished rod's position at a step is the top's boundary value a
    // step before, so each is computed once; its speed and acceleration,
    // and the load they give, only in the recorded stroke (the settling
    // strokes, eight of nine by default, need the boundary alone).
    let mut position = unit.position(wave.angle_at(0));
    for step in 0..=total {
        wave.step_interior();
        let pump_load = wave.step_plunger();
        // The top follows the polished rod.
        let next_position = unit.position(wave.angle_at(step + 1));
        wave.u_next[0] = -next_position;
        if step >= record_from {
            let phi = unit.paper_angle(wave.angle_at(step));
            let motion = unit.motion();
            let (v_rod, a_rod) = (
                motion.velocity(phi, wave.omega),
                motion.acceleration(phi, wave.omega),
            );
            let at = Instant {
                polished: wave.polished_load(v_rod, a_rod),
                v_rod,
                pump_load,
                position,
            };
            recording.record(&wave, (step, record_from, total), &at);
        }
        wave.advance();
        position = next_position;
    }
    Ok(wave.card(recording, rods, well, sim.samples_per_stroke))
}

/// The rods' chain stepped through the damped wave equation by central
/// differences in time, with the plunger's valves.
struct Wave {
    chain: Chain,
    /// The crank's speed (rad/s).
    omega: f64,
    /// Time steps per recorded sample, and per stroke.
    per_sample: usize,
    steps: usize,
    dt: f64,
    /// The crank angle at the start (deg): the horsehead's bottom.
    start: f64,
    /// The fluid load (N).
    fo: f64,
    /// The damping (1/s).
    c: f64,
    damp_plus: f64,
    damp_minus: f64,
    /// The nodes' displacements (m, down positive) now, a step before and
    /// a step on.
    u: Vec<f64>,
    u_prev: Vec<f64>,
    u_next: Vec<f64>,
    plunger: Plunger,
}

impl Wave {
    /// At rest at the bottom: the travelling valve open, no fluid load.
    fn new(unit: &TorqueUnit, rods: &RodString, well: &Well, sim: &Simulation) -> Self {
        let chain = Chain::new(rods, well.fluid_density_kg_m3);
        let n = chain.nodes();
        let period = 60.0 / sim.strokes_per_minute;
        let omega = std::f64::consts::TAU / period;
        let per_sample =
            (period / (0.9 * chain.stable_step_s() * sim.samples_per_stroke as f64)).ceil() as usize;
        let steps = per_sample * sim.samples_per_stroke;
        let dt = period / steps as f64;
        let start = bottom_angle_deg(unit);
        let c = well.damping_per_s;
        let (damp_plus, damp_minus) = (1.0 + 0.5 * c * dt, 1.0 - 0.5 * c * dt);
        let u = chain.static_state(-unit.position(start), 0.0);
        Wave {
            omega,
            per_sample,
            steps,
            dt,
            start,
            fo: well.fluid_load_n(),
            c,
            damp_plus,
            damp_minus,
            u_prev: u.clone(),
            u,
            u_next: vec![0.0; n],
            plunger: Plunger::Still,
            chain,
        }
    }

    fn angle_at(&self, step: usize) -> f64 {
        self.start + 360.0 * step as f64 / self.steps as f64
    }

    /// The interior nodes a step on.
    fn step_interior(&mut self) {
        let (chain, u, u_prev, dt) = (&self.chain, &self.u, &self.u_prev, self.dt);
        for i in 1..chain.nodes() - 1 {
            let force = chain.stiffness[i] * (u[i + 1] - u[i]) - chain.stiffness[i - 1] * (u[i] - u[i - 1])
                + chain.weight[i];
            self.u_next[i] =
                (2.0 * u[i] - self.damp_minus * u_prev[i] + dt * dt * force / chain.mass[i]) / self.damp_plus;
        }
    }

    /// The plunger's node a step on; returns the pump's load (N).
    fn step_plunger(&mut self) -> f64 {
        let (chain, u, u_prev, dt, fo) = (&self.chain, &self.u, &self.u_prev, self.dt, self.fo);
        let b = chain.nodes() - 1;
        let spring = -chain.stiffness[b - 1] * (u[b] - u[b - 1]) + chain.weight[b];
        let integrate = |load: f64| {
            (2.0 * u[b] - self.damp_minus * u_prev[b] + dt * dt * (spring + load) / chain.mass[b])
                / self.damp_plus
        };
        // The load that would hold the plunger still (down positive) decides
        // whether it moves: it must lie between 0 and the fluid load.
        let hold = -spring;
        let (next, state, load) = match self.plunger {
            Plunger::Still if hold > fo => (integrate(fo), Plunger::Rising, fo),
            Plunger::Still if hold < 0.0 => (integrate(0.0), Plunger::Falling, 0.0),
            Plunger::Still => (u[b], Plunger::Still, hold),
            Plunger::Rising => {
                let x = integrate(fo);
                if x >= u[b] {
                    (u[b], Plunger::Still, hold.clamp(0.0, fo))
                } else {
                    (x, Plunger::Rising, fo)
                }
            }
            Plunger::Falling => {
                let x = integrate(0.0);
                if x <= u[b] {
                    (u[b], Plunger::Still, hold.clamp(0.0, fo))
                } else {
                    (x, Plunger::Falling, 0.0)
                }
            }
        };
        self.u_next[b] = next;
        self.plunger = state;
        load
    }

    /// The polished rod's load (N) at the rod's velocity and acceleration.
    fn polished_load(&self, v_rod: f64, a_rod: f64) -> f64 {
        let (chain, u) = (&self.chain, &self.u);
        let m0 = chain.mass[0];
        chain.stiffness[0] * (u[1] - u[0]) + chain.weight[0] + self.c * m0 * v_rod + m0 * a_rod
    }

    /// The nodes' velocities now (m/s), centred.
    fn speed(&self) -> Vec<f64> {
        self.u_next
            .iter()
            .zip(&self.u_prev)
            .map(|(a, b)| (a - b) / (2.0 * self.dt))
            .collect()
    }

    /// A step on: the three states' buffers rotated rather than copied,
    /// as the next step writes every node of `u_next` before it reads one.
    fn advance(&mut self) {
        std::mem::swap(&mut self.u_prev, &mut self.u);
        std::mem::swap(&mut self.u, &mut self.u_next);
    }

    /// The recorded card.
    fn card(&self, recording: Recording, rods: &RodString, well: &Well, samples: usize) -> SimulatedCard {
        let lowest = recording
            .pump_positions
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        let per_sample = self.per_sample;
        SimulatedCard {
            crank_angle_deg: (0..samples)
                .map(|i| self.angle_at(i * per_sample).rem_euclid(360.0))
                .collect(),
            time_s: Some((0..samples).map(|i| (i * per_sample) as f64 * self.dt).collect()),
            polished_rod_position_m: recording.positions,
            polished_rod_load_n: recording.loads,
            pump_position_m: recording.pump_positions.iter().map(|p| p - lowest).collect(),
            pump_load_n: recording.pump_loads,
            rod_weight_in_fluid_n: rods.weight_in_fluid_n(well.fluid_density_kg_m3),
            fluid_load_n: self.fo,
            energy: recording.energy,
            time_step_s: self.dt,
            nodes: self.chain.nodes(),
        }
    }
}

/// The polished rod and the pump at one step of the recorded stroke.
struct Instant {
    /// The polished rod's load (N), velocity (m/s) and position (m).
    polished: f64,
    v_rod: f64,
    position: f64,
    /// The pump's load (N).
    pump_load: f64,
}

/// What the recorded stroke gathers: the samples and the energy balance.
struct Recording {
    loads: Vec<f64>,
    positions: Vec<f64>,
    pump_loads: Vec<f64>,
    pump_positions: Vec<f64>,
    energy: EnergyBalance,
    stored_at_start: f64,
}

impl Recording {
    fn new() -> Self {
        Recording {
            loads: Vec::new(),
            positions: Vec::new(),
            pump_loads: Vec::new(),
            pump_positions: Vec::new(),
            energy: EnergyBalance {
                polished_rod_work_j: 0.0,
                pump_work_j: 0.0,
                damping_loss_j: 0.0,
                stored_change_j: 0.0,
            },
            stored_at_start: 0.0,
        }
    }

    /// Step `step` of the recorded stroke (from `record_from` to `total`).
    fn record(&mut self, wave: &Wave, (step, record_from, total): (usize, usize, usize), at: &Instant) {
        let (chain, u, dt, c) = (&wave.chain, &wave.u, wave.dt, wave.c);
        let (n, b) = (chain.nodes(), chain.nodes() - 1);
        // Powers at step n, the velocities centred; integrated over the
        // recorded stroke by the trapezoidal rule in time.
        let v = wave.speed();
        let weight = if step == record_from || step == total {
            0.5 * dt
        } else {
            dt
        };
        let energy = &mut self.energy;
        energy.polished_rod_work_j += weight * at.polished * at.v_rod;
        energy.pump_work_j += weight * at.pump_load * -v[b];
        energy.damping_loss_j += weight * (0..n).map(|i| c * chain.mass[i] * v[i] * v[i]).sum::<f64>();
        if step == record_from {
            self.stored_at_start = chain.energy(u, &v);
        }
        if step == total {
            energy.stored_change_j = chain.energy(u, &v) - self.stored_at_start;
        }
        if step < total && (step - record_from) % wave.per_sample == 0 {
            self.loads.push(at.polished);
            self.positions.push(at.position);
            self.pump_loads.push(at.pump_load);
            self.pump_positions.push(-u[b]);
        }
    }
}

/// The motor's power per sample (W) for a net torque per sample at the
/// crank speed per sample, through a motor and drive of `efficiency`
/// ([`super::counterbalance::motor_power_w`]).
pub fn motor_power_from_torque(net_torque_n_m: &[f64], speed_rad_s: &[f64], efficiency: f64) -> Vec<f64> {
    net_torque_n_m
        .iter()
        .zip(speed_rad_s)
        .map(|(t, w)| super::counterbalance::motor_power_w(*t, *w, efficiency))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{LeverClass, PumpingUnit, Rotation};

    const INCH: f64 = 0.0254;

    /// A tapered 86 string to 2,000 m: 1, 7/8 and 3/4 in steel.
    fn rods() -> RodString {
        RodString::new(vec![
            RodSection::steel(600.0, 1.0 * INCH),
            RodSection::steel(700.0, 0.875 * INCH),
            RodSection::steel(700.0, 0.75 * INCH),
        ])
        .unwrap()
    }

    fn well(damping: f64) -> Well {
        Well {
            plunger_diameter_m: 1.75 * INCH,
            fluid_level_m: 1_500.0,
            fluid_density_kg_m3: 900.0,
            tubing_head_pressure_pa: 0.0,
            casing_head_pressure_pa: 0.0,
            damping_per_s: damping,
        }
    }

    fn unit(class: LeverClass) -> TorqueUnit {
        TorqueUnit::new(PumpingUnit::TABLE1, class, Rotation::Counterclockwise, 0.0).unwrap()
    }

    /// The rods' weight in fluid, the fluid load and the string's stretch
    /// per newton by hand, apart from the model.
    fn by_hand() -> (f64, f64, f64) {
        let g = 9.806_65;
        let rho = 490.0 * 16.018_463_373_960_1;
        let e = 30.5e6 * 6_894.757_293_168;
        let area = |d_in: f64| std::f64::consts::PI * (d_in * INCH).powi(2) / 4.0;
        let sections = [(600.0, 1.0), (700.0, 0.875), (700.0, 0.75)];
        let weight: f64 = sections
            .iter()
            .map(|(l, d)| (rho - 900.0) * g * area(*d) * l)
            .sum();
        let fluid = area(1.75) * 900.0 * g * 1_500.0;
        let stretch: f64 = sections.iter().map(|(l, d)| l / (e * area(*d))).sum();
        (weight, fluid, stretch)
    }

    #[test]
    fn the_static_card_carries_the_rods_weight_in_fluid_and_that_plus_the_fluid_load_of_a_full_pump() {
        let (weight, fluid, stretch) = by_hand();
        for class in LeverClass::BOTH {
            let u = unit(class);
            let card = static_card(&u, &rods(), &well(0.3), 720).unwrap();
            let hi = card
                .polished_rod_load_n
                .iter()
                .copied()
                .fold(f64::NEG_INFINITY, f64::max);
            let lo = card
                .polished_rod_load_n
                .iter()
                .copied()
                .fold(f64::INFINITY, f64::min);
            println!(
                "{class:?}: static loads {lo:.1} and {hi:.1} N; by hand {weight:.1} and {:.1} N",
                weight + fluid
            );
            assert!((lo - weight).abs() < 1e-6 * weight);
            assert!((hi - (weight + fluid)).abs() < 1e-6 * weight);
            // The load picked up on the upstroke: the stretch S lambda.
            for (s, w) in card.polished_rod_position_m.iter().zip(&card.polished_rod_load_n) {
                if *s < 0.5 * stretch * fluid && *w < weight + 0.99 * fluid {
                    assert!(
                        (w - weight - s / stretch).abs() < 1e-6 * fluid || *w == weight,
                        "{s} {w}"
                    );
                }
            }
            // The plunger's stroke: the polished rod's less the stretch (the
            // samples miss the top dead centre by up to half a step).
            let plunger = card.pump_position_m.iter().copied().fold(0.0, f64::max);
            let stroke = u.motion().stroke_length();
            assert!(
                (plunger - (stroke - stretch * fluid)).abs() < 1e-3,
                "{plunger} vs {stroke}"
            );
            // Its work: the fluid load over the plunger's stroke, which is
            // the card's area.
            assert!((card.energy.pump_work_j - fluid * plunger).abs() < 1e-6 * fluid);
            assert!((card.energy.polished_rod_work_j / card.energy.pump_work_j - 1.0).abs() < 1e-3);
            // simulate at 0 strokes per minute is the static card.
            let sim = Simulation {
                strokes_per_minute: 0.0,
                samples_per_stroke: 720,
                settle_strokes: 3,
            };
            assert_eq!(
                simulate(&u, &rods(), &well(0.0), &sim)
                    .unwrap()
                    .polished_rod_load_n,
                card.polished_rod_load_n
            );
        }
    }

    #[test]
    fn at_a_crawl_and_with_no_damping_the_wave_equation_gives_the_static_card() {
        let (_, fluid, _) = by_hand();
        let u = unit(LeverClass::I);
        let sim = Simulation {
            strokes_per_minute: 0.1,
            samples_per_stroke: 360,
            settle_strokes: 0,
        };
        let dynamic = simulate(&u, &rods(), &well(0.0), &sim).unwrap();
        let stat = static_card(&u, &rods(), &well(0.0), 360).unwrap();
        let worst = dynamic
            .polished_rod_load_n
            .iter()
            .zip(&stat.polished_rod_load_n)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        println!(
            "0.1 strokes per minute, no damping: worst difference from the static card {worst:.1} N ({:.2} % of the \
             fluid load), {} nodes, time step {:.2e} s",
            100.0 * worst / fluid,
            dynamic.nodes,
            dynamic.time_step_s
        );
        assert!(worst < 0.01 * fluid, "{worst}");
    }

    #[test]
    fn over_a_settled_stroke_the_cards_area_is_the_pump_work_plus_the_damping_loss_within_half_a_percent() {
        for class in LeverClass::BOTH {
            let u = unit(class);
            let sim = Simulation::DEFAULT;
            let card = simulate(&u, &rods(), &well(0.5), &sim).unwrap();
            let e = card.energy;
            // The card's own area from its samples, closed.
            let (s, w) = (&card.polished_rod_position_m, &card.polished_rod_load_n);
            let n = s.len();
            let area: f64 = (0..n)
                .map(|i| 0.5 * (w[i] + w[(i + 1) % n]) * (s[(i + 1) % n] - s[i]))
                .sum();
            let delivered = e.pump_work_j + e.damping_loss_j;
            println!(
                "{class:?}: card area {area:.0} J, work over the time steps {:.0} J, pump {:.0} J + damping {:.0} J \
                 = {delivered:.0} J, stored change {:.1} J; loads {:.0} to {:.0} N",
                e.polished_rod_work_j,
                e.pump_work_j,
                e.damping_loss_j,
                e.stored_change_j,
                w.iter().copied().fold(f64::INFINITY, f64::min),
                w.iter().copied().fold(f64::NEG_INFINITY, f64::max)
            );
            assert!(
                (area / delivered - 1.0).abs() < 5e-3,
                "{class:?}: {area} vs {delivered}"
            );
            assert!((e.polished_rod_work_j / area - 1.0).abs() < 5e-3);
            assert!(e.stored_change_j.abs() < 1e-3 * area);
            assert!(e.damping_loss_j > 0.05 * area, "{e:?}");
            // The dynamic card swings beyond the static loads.
            let (weight, fluid, _) = by_hand();
            assert!(w.iter().copied().fold(f64::NEG_INFINITY, f64::max) > weight + fluid);
            assert!(w.iter().copied().fold(f64::INFINITY, f64::min) < weight);
            assert!(card.card().is_ok());
        }
    }

    #[test]
    fn strings_wells_and_runs_that_cannot_be_are_refused_naming_the_field() {
        let e = RodString::new(vec![RodSection::steel(600.0, 1.0)]).unwrap_err();
        assert_eq!((e.field, e.index), ("rod_string.diameter_m", Some(0)));
        let e = RodString::new(vec![
            RodSection::steel(4_000.0, 0.02),
            RodSection::steel(4_000.0, 0.02),
        ])
        .unwrap_err();
        assert_eq!(e.field, "rod_string");
        let mut w = well(0.3);
        w.fluid_level_m = 2_500.0;
        assert_eq!(w.check(&rods()).unwrap_err().field, "well.fluid_level_m");
        let mut sim = Simulation::DEFAULT;
        sim.strokes_per_minute = 45.0;
        let e = simulate(&unit(LeverClass::I), &rods(), &well(0.3), &sim).unwrap_err();
        assert_eq!(e.field, "simulation.strokes_per_minute");
    }
}
