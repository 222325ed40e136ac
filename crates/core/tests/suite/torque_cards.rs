//! The torque analysis end to end on simulated cards of two published
//! units: a conventional C-320D-256-120 (Class I, SLB's catalogue letters)
//! and a Lufkin Mark II M-912D-365-168 (Class III, the AIB-DIGITAL-TWIN
//! unit file's letters and rod string), each card from the rod-string
//! model (Gibbs' damped wave equation).

use crate::common;

use bpu_ssp_core::model::{LeverClass, Rotation};
use bpu_ssp_core::torque::card::{LOAD_FIELD, MAX_LOAD_N};
use bpu_ssp_core::torque::counterbalance::{fit_from_motor_power, motor_power_w, peak_with_moment};
use bpu_ssp_core::torque::designation::DESIGNATION_FIELD;
use bpu_ssp_core::torque::rod_string::motor_power_from_torque;
use bpu_ssp_core::torque::units::newtons;
use bpu_ssp_core::torque::{
    analyse, crank_motion, net_torque, simulate, Card, Counterbalance, CounterbalanceSource, Designation,
    MotorPower, RodSection, RodString, SimulatedCard, Simulation, TorqueInput, TorqueUnit, Well,
};
use common::{units, MARK_II};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

const INCH: f64 = 0.0254;
const FOOT: f64 = 0.3048;

/// A published unit with a well for it.
struct Case {
    name: &'static str,
    designation: &'static str,
    unit: TorqueUnit,
    rods: RodString,
    well: Well,
    strokes_per_minute: f64,
    /// tau (deg): in line with the pin on the conventional crank; on the
    /// Mark II's opposite it and 20 deg on, where a scan of tau in steps of
    /// 10 deg found the lowest ideal peak for this card.
    offset_deg: f64,
}

fn cases() -> Vec<Case> {
    let well = |plunger_in: f64, fluid_level_m: f64| Well {
        plunger_diameter_m: plunger_in * INCH,
        fluid_level_m,
        fluid_density_kg_m3: 950.0,
        tubing_head_pressure_pa: 3.0e5,
        casing_head_pressure_pa: 1.0e5,
        damping_per_s: 0.4,
    };
    vec![
        Case {
            name: "C-320D-256-120",
            designation: "C-320D-256-120",
            // SU of +450 lb: an input of the test, not a published figure.
            unit: TorqueUnit::new(units()[1], LeverClass::I, Rotation::Clockwise, newtons(450.0)).unwrap(),
            rods: RodString::new(vec![
                RodSection::steel(400.0, 0.875 * INCH),
                RodSection::steel(800.0, 0.75 * INCH),
            ])
            .unwrap(),
            well: well(1.25, 1_000.0),
            strokes_per_minute: 7.0,
            offset_deg: 0.0,
        },
        Case {
            name: "M-912D-365-168",
            designation: "M-912D-365-168",
            // SU of -5,385 lb, as the AIB-DIGITAL-TWIN unit file gives it.
            unit: TorqueUnit::new(
                MARK_II.unit(0),
                LeverClass::III,
                Rotation::Counterclockwise,
                newtons(-5_385.0),
            )
            .unwrap(),
            // That file's string for well C147: 91, 111 and 96 rods of 30 ft
            // of 1, 7/8 and 3/4 in.
            rods: RodString::new(vec![
                RodSection::steel(91.0 * 30.0 * FOOT, 1.0 * INCH),
                RodSection::steel(111.0 * 30.0 * FOOT, 0.875 * INCH),
                RodSection::steel(96.0 * 30.0 * FOOT, 0.75 * INCH),
            ])
            .unwrap(),
            well: well(1.75, 2_000.0),
            strokes_per_minute: 6.0,
            offset_deg: -160.0,
        },
    ]
}

fn simulated(case: &Case) -> SimulatedCard {
    let sim = Simulation {
        strokes_per_minute: case.strokes_per_minute,
        ..Simulation::DEFAULT
    };
    simulate(&case.unit, &case.rods, &case.well, &sim).unwrap()
}

fn input(case: &Case, card: Card, counterbalance: CounterbalanceSource) -> TorqueInput {
    TorqueInput {
        designation: Some(Designation::parse(case.designation).unwrap()),
        ..TorqueInput::new(case.unit, card, counterbalance)
    }
}

/// The ideal moment of a case's card, from a first analysis at no
/// counterbalance: the counterbalance the tests then declare.
fn balanced(case: &Case, card: &Card) -> Counterbalance {
    let zero = Counterbalance::new(0.0, case.offset_deg).unwrap();
    let first = analyse(&input(case, card.clone(), CounterbalanceSource::Declared(zero))).unwrap();
    zero.with_moment(first.ideal.ideal.max_moment_n_m)
}

#[test]
fn over_a_simulated_stroke_the_net_torque_does_the_rods_work_within_half_a_percent_on_both_lever_classes() {
    for case in cases() {
        let sim = simulated(&case);
        let card = sim.card().unwrap();
        let cb = balanced(&case, &card);
        let a = analyse(&input(&case, card, CounterbalanceSource::Declared(cb))).unwrap();
        let w = a.work;
        let rel = w.net_torque_work_per_stroke_j / w.polished_rod_work_per_stroke_j - 1.0;
        let delivered = sim.energy.pump_work_j + sim.energy.damping_loss_j;
        println!(
            "{}: rod work {:.0} J, net torque over crank angle {:.0} J ({:+.2e}); pump {:.0} J + damping {:.0} J = \
             {delivered:.0} J; {:.2} strokes per minute, polished-rod power {:.0} W; peak {:.0} N m ({:.0} % of the \
             rating), counterbalance effect {:.0} N",
            case.name,
            w.polished_rod_work_per_stroke_j,
            w.net_torque_work_per_stroke_j,
            rel,
            sim.energy.pump_work_j,
            sim.energy.damping_loss_j,
            w.strokes_per_minute.unwrap(),
            w.polished_rod_power_w.unwrap(),
            a.peak.net_torque_n_m,
            a.loading.unwrap().loading_percent,
            a.counterbalance.effect_n.unwrap()
        );
        assert!(rel.abs() < 5e-3, "{}: {rel}", case.name);
        assert!((w.polished_rod_work_per_stroke_j / delivered - 1.0).abs() < 5e-3);
        assert!((w.strokes_per_minute.unwrap() / case.strokes_per_minute - 1.0).abs() < 1e-6);
        assert_eq!(a.table.len(), 24);
        // The counterbalance effect lies between the card's loads.
        let effect = a.counterbalance.effect_n.unwrap();
        let loads = &sim.polished_rod_load_n;
        let (lo, hi) = loads
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), w| {
                (l.min(*w), h.max(*w))
            });
        assert!(
            effect > lo && effect < hi,
            "{}: {effect} outside {lo}..{hi}",
            case.name
        );
    }
}

#[test]
fn the_ideal_counterbalance_of_a_simulated_card_beats_every_moment_on_a_fine_grid_and_the_present_one() {
    for case in cases() {
        let card = simulated(&case).card().unwrap();
        let present = Counterbalance::new(60_000.0, case.offset_deg).unwrap();
        let a = analyse(&input(&case, card, CounterbalanceSource::Declared(present))).unwrap();
        let ideal = a.ideal.ideal;
        let grid_best = (0..=20_000)
            .map(|k| {
                peak_with_moment(
                    &a.samples,
                    &present,
                    2.0 * ideal.max_moment_n_m * k as f64 / 20_000.0,
                )
            })
            .fold(f64::INFINITY, f64::min);
        println!(
            "{}: ideal M {:.0} N m, peak |T| {:.0} N m (grid's best {grid_best:.0}), present M 60,000 N m gives {:.0} \
             N m; counterbalance effect at the ideal {:.0} N",
            case.name,
            ideal.max_moment_n_m,
            ideal.peak_net_torque_n_m,
            ideal.present_peak_net_torque_n_m,
            a.ideal.effect_n.unwrap()
        );
        assert!(grid_best >= ideal.peak_net_torque_n_m * (1.0 - 1e-12));
        assert!(ideal.peak_net_torque_n_m <= ideal.present_peak_net_torque_n_m);
    }
}

#[test]
fn motor_power_of_a_simulated_card_with_two_percent_noise_gives_back_its_counterbalance_with_intervals_that_hold(
) {
    let records = 200;
    let (mut covered_m, mut covered_t, mut worst_m, mut worst_t) = (0, 0, 0.0_f64, 0.0_f64);
    for case in cases() {
        let card = simulated(&case).card().unwrap();
        let truth = balanced(&case, &card);
        let speed = crank_motion(&card).unwrap().speed_rad_s;
        let torque: Vec<f64> = net_torque(&case.unit, &card, &truth, None)
            .iter()
            .map(|s| s.net_torque_n_m)
            .collect();
        let clean = motor_power_from_torque(&torque, &speed, 0.88);
        assert!((clean[3] - motor_power_w(torque[3], speed[3], 0.88)).abs() < 1e-9);
        let sd = 0.02 * clean.iter().fold(0.0_f64, |m, p| m.max(p.abs()));
        for seed in 0..records / 2 {
            let mut rng = ChaCha8Rng::seed_from_u64(31_000 + seed as u64);
            let noisy = clean
                .iter()
                .map(|p| {
                    let e: f64 = StandardNormal.sample(&mut rng);
                    p + sd * e
                })
                .collect();
            let power = MotorPower::new(noisy, 0.88).unwrap();
            let fit = fit_from_motor_power(&case.unit, &card, &power, &speed, None, false).unwrap();
            let (m, t) = (
                fit.counterbalance.max_moment_n_m(),
                fit.counterbalance.offset_deg(),
            );
            let (m0, t0) = (truth.max_moment_n_m(), truth.offset_deg());
            worst_m = worst_m.max((m / m0 - 1.0).abs());
            worst_t = worst_t.max((t - t0).abs());
            covered_m += usize::from(fit.interval_moment_n_m.0 <= m0 && m0 <= fit.interval_moment_n_m.1);
            covered_t += usize::from(fit.interval_offset_deg.0 <= t0 && t0 <= fit.interval_offset_deg.1);
        }
    }
    let (cm, ct) = (
        covered_m as f64 / records as f64,
        covered_t as f64 / records as f64,
    );
    println!(
        "motor power of simulated cards, 2 % noise, {records} records: worst M error {:.3} %, worst tau error \
         {worst_t:.3} deg; coverage M {cm:.3}, tau {ct:.3}",
        100.0 * worst_m
    );
    assert!(worst_m < 0.02, "{worst_m}");
    assert!(worst_t < 1.0, "{worst_t}");
    assert!((0.90..=0.99).contains(&cm), "{cm}");
    assert!((0.90..=0.99).contains(&ct), "{ct}");
}

#[test]
fn the_analysis_from_motor_power_uses_the_fitted_counterbalance_and_carries_its_error_into_the_peak() {
    let case = &cases()[0];
    let card = simulated(case).card().unwrap();
    let truth = balanced(case, &card);
    let speed = crank_motion(&card).unwrap().speed_rad_s;
    let torque: Vec<f64> = net_torque(&case.unit, &card, &truth, None)
        .iter()
        .map(|s| s.net_torque_n_m)
        .collect();
    let power = MotorPower::new(motor_power_from_torque(&torque, &speed, 0.9), 0.9).unwrap();
    let source = CounterbalanceSource::MotorPower {
        power,
        fit_unbalance: false,
        efficiency_declared: true,
    };
    let a = analyse(&input(case, card, source)).unwrap();
    let fit = a.counterbalance.fit.as_ref().unwrap();
    assert!((fit.counterbalance.max_moment_n_m() / truth.max_moment_n_m() - 1.0).abs() < 1e-6);
    assert!(a.counterbalance.effect_std_error_n.is_some());
    assert!(a.peak.parts.counterbalance_n_m.is_finite());
}

#[test]
fn bad_input_is_refused_with_a_typed_error_naming_the_field() {
    let case = &cases()[0];
    let sim = simulated(case);
    let mut short = sim.polished_rod_load_n.clone();
    short.pop();
    let e = Card::new(short, sim.crank_angle_deg.clone(), sim.time_s.clone()).unwrap_err();
    assert_eq!(e.field, LOAD_FIELD);
    assert!(e.rule.contains("as many samples"), "{e}");
    let mut heavy = sim.polished_rod_load_n.clone();
    heavy[17] = 2.5e6;
    let e = Card::new(heavy, sim.crank_angle_deg.clone(), None).unwrap_err();
    assert_eq!((e.field, e.index), (LOAD_FIELD, Some(17)));
    assert!(e.rule.contains(&MAX_LOAD_N.to_string()), "{e}");
    assert_eq!(
        e.to_string().split(':').next().unwrap(),
        "cycle.polished_rod_load_n[17]"
    );
    let e: bpu_ssp_core::identify::InputError = Designation::parse("C-320-256").unwrap_err().into();
    assert_eq!(e.field, DESIGNATION_FIELD);
    let card = sim.card().unwrap();
    let mut wrong = input(
        case,
        card.clone(),
        CounterbalanceSource::Declared(Counterbalance::new(1.0, 0.0).unwrap()),
    );
    // A designation of the other class is a warning: the torque follows
    // the unit's class, and the designation still gives the ratings.
    wrong.designation = Some(Designation::parse("M-320D-256-120").unwrap());
    let warned = analyse(&wrong).unwrap();
    assert!(
        warned
            .warnings
            .iter()
            .any(|w| w.contains("designates a Class III unit")),
        "{:?}",
        warned.warnings
    );
    assert_eq!(
        warned.loading.unwrap().rating_n_m,
        Designation::parse("M-320D-256-120")
            .unwrap()
            .peak_torque_rating_n_m()
    );
    // No rating at all: the torque without the loading and the envelope.
    wrong.designation = None;
    let unrated = analyse(&wrong).unwrap();
    assert!(unrated.loading.is_none() && unrated.envelope.is_none());
    assert_eq!(unrated.peak, warned.peak);
    assert!(
        unrated
            .warnings
            .iter()
            .any(|w| w.contains("No gearbox rating was given")),
        "{:?}",
        unrated.warnings
    );
    let mut noisy = input(
        case,
        card,
        CounterbalanceSource::Declared(Counterbalance::new(1.0, 0.0).unwrap()),
    );
    noisy.load_noise_n = Some(-1.0);
    assert_eq!(analyse(&noisy).unwrap_err().field, "load_noise_n");
}

#[test]
fn a_load_above_the_structure_rating_is_a_warning_and_the_analysis_goes_on() {
    let case = &cases()[0];
    let card = simulated(case).card().unwrap();
    let cb = balanced(case, &card);
    let largest = card.load_n().iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mut small = input(case, card, CounterbalanceSource::Declared(cb));
    // A structure rated at 80 % of the card's largest load.
    small.structure_rating_n = Some(0.8 * largest);
    let a = analyse(&small).unwrap();
    let percent = a.structure_loading_percent.unwrap();
    println!("structure loaded to {percent:.0} %: {:?}", a.warnings);
    assert!((percent - 125.0).abs() < 1e-9);
    assert!(a
        .warnings
        .iter()
        .any(|w| w.contains("exceeds the structure's rating")));
}

#[test]
fn the_articulating_inertia_is_in_the_net_torque_with_time_stamps_and_said_to_be_omitted_without() {
    let case = &cases()[0];
    let sim = simulated(case);
    let cb = Counterbalance::new(60_000.0, 0.0).unwrap();
    let mut with = input(case, sim.card().unwrap(), CounterbalanceSource::Declared(cb));
    with.articulating_inertia_kg_m2 = Some(40_000.0);
    let a = analyse(&with).unwrap();
    assert!(a.inertia_included);
    assert!(a
        .samples
        .iter()
        .all(|s| s.articulating_inertia_torque_n_m.is_some()));
    let untimed = Card::new(sim.polished_rod_load_n.clone(), sim.crank_angle_deg.clone(), None).unwrap();
    let mut without = input(case, untimed, CounterbalanceSource::Declared(cb));
    without.articulating_inertia_kg_m2 = Some(40_000.0);
    let b = analyse(&without).unwrap();
    assert!(!b.inertia_included);
    assert!(
        b.warnings
            .iter()
            .any(|w| w.contains("articulating-inertia torque is omitted")),
        "{:?}",
        b.warnings
    );
    // At a constant crank speed the beam's inertia still swings the
    // torque, but does no work over the stroke.
    let largest = a
        .samples
        .iter()
        .map(|s| s.articulating_inertia_torque_n_m.unwrap().abs())
        .fold(0.0, f64::max);
    let extra = a.work.net_torque_work_per_stroke_j - b.work.net_torque_work_per_stroke_j;
    println!("articulating inertia 40,000 kg m^2: up to {largest:.0} N m, {extra:.1} J per stroke");
    assert!(largest > 1_000.0 && extra.abs() < 1e-3 * a.work.polished_rod_work_per_stroke_j);
}

#[test]
fn the_peaks_interval_widens_with_the_geometrys_covariance_and_holds_the_clean_cards_peak() {
    use bpu_ssp_core::torque::LengthCovariance;
    for case in cases() {
        let sim = simulated(&case);
        let card = sim.card().unwrap();
        let cb = balanced(&case, &card);
        let clean = analyse(&input(&case, card.clone(), CounterbalanceSource::Declared(cb))).unwrap();
        // 5 mm on every length, P and H correlated by 0.95, and 300 N of
        // load noise.
        let sd = 0.005;
        let cov = LengthCovariance::new(std::array::from_fn(|i| {
            std::array::from_fn(|j| {
                let r = if i == j {
                    1.0
                } else if (i, j) == (1, 2) || (i, j) == (2, 1) {
                    0.95
                } else {
                    0.0
                };
                r * sd * sd
            })
        }))
        .unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let noisy_loads = card
            .load_n()
            .iter()
            .map(|w| {
                let e: f64 = StandardNormal.sample(&mut rng);
                w + 300.0 * e
            })
            .collect();
        let noisy = Card::new(
            noisy_loads,
            card.crank_angle_deg().to_vec(),
            card.time_s().map(<[f64]>::to_vec),
        )
        .unwrap();
        let mut uncertain = input(&case, noisy, CounterbalanceSource::Declared(cb));
        uncertain.geometry_covariance = Some(cov);
        let a = analyse(&uncertain).unwrap();
        let p = &a.peak;
        println!(
            "{}: peak {:.0} N m +- {:.0} (geometry {:.0}, noise {:.0}), 95 % interval {:.0} to {:.0}, clean card's \
             {:.0}; load noise estimated {:.0} N; loading {:.1} %, probability of exceeding the rating {:.2e}",
            case.name,
            p.net_torque_n_m,
            p.std_error_n_m,
            p.parts.geometry_n_m,
            p.parts.load_noise_n_m,
            p.interval_95_n_m.0,
            p.interval_95_n_m.1,
            clean.peak.net_torque_n_m,
            a.load_noise_n,
            a.loading.unwrap().loading_percent,
            a.loading.unwrap().probability_exceeds
        );
        assert!(a.load_noise_estimated && (a.load_noise_n / 300.0 - 1.0).abs() < 0.15);
        assert!(p.parts.geometry_n_m > 0.0 && p.parts.load_noise_n_m > 0.0);
        assert!(
            p.interval_95_n_m.0 <= clean.peak.net_torque_n_m
                && clean.peak.net_torque_n_m <= p.interval_95_n_m.1
        );
        assert_eq!(clean.peak.std_error_n_m, clean.peak.parts.load_noise_n_m.max(0.0));
    }
}
