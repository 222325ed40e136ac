//! The verdict of a `load` job (a record with the polished-rod load and the
//! switch, no crank or motor channel) on drive-simulated records, run as
//! the service runs them (`common::no_sensor::run_load`): a `good` verdict
//! is never wrong. The sweep over 240 records is
//! `examples/load_verdicts.rs`.

use crate::common;

use bpu_ssp_core::crank_reading;
use common::drive::drive_record;
use common::no_sensor::{run_load, sweep_records, tilt_of, LoadOutcome, SweepRecord};

/// The sweep's record `seed` (of the Table 1 unit when even).
fn record(seed: u64) -> SweepRecord {
    let which = (seed % 2) as usize;
    let mut rec = drive_record(which, seed);
    rec.synthetic.tilt = tilt_of(seed);
    SweepRecord {
        seed,
        which,
        cycle: rec.generate().expect("a record"),
    }
}

#[test]
fn a_load_record_whose_95_percent_intervals_are_within_1_5_percent_but_whose_lengths_are_off_is_not_good() {
    // Table 1 record 40,248 of the sweep, the counterbalance's offset
    // declared: 95 % half-widths up to 1.46 %, L and H 1.91 % and 1.96 %
    // off (2.6 standard errors), the one such record of the sweep's 240
    // (`examples/load_verdicts.rs`); its 99 % intervals are not within
    // 1.5 %, so it is not good.
    let o = run_load(&record(40_248), true).expect("a load job");
    let h = o.half_width.expect("half-widths");
    assert!(crank_reading::pinned(&h), "half-widths {h:?}");
    assert!(o.wrong(), "errors {:?}, half-widths {h:?}", o.error);
    assert!(!o.good, "good with errors {:?}", o.error);
}

#[test]
fn no_load_record_with_the_counterbalance_offset_declared_is_good_and_wrong_and_the_table_1_unit_s_can_be_good(
) {
    use rayon::prelude::*;
    let mut good = [0usize; 2];
    // Each record's fit is seeded, so the rayon pool leaves the verdicts
    // as they are one by one.
    let records: Vec<_> = sweep_records(16).collect();
    let outcomes: Vec<_> = records
        .par_iter()
        .map(|r| run_load(r, true).expect("a load job"))
        .collect();
    for (r, o) in records.iter().zip(outcomes) {
        assert!(
            !(o.good && o.wrong()),
            "record {}: good with errors {:?} and half-widths {:?}",
            r.seed,
            o.error,
            o.half_width
        );
        good[r.which] += o.good as usize;
    }
    // 5 of these records of the Table 1 unit (of 8) were good when this
    // test was written.
    assert!(good[0] >= 4, "good per unit: {good:?}");
}

#[test]
fn table_1_load_records_drawn_again_with_the_samples_their_verdict_names_are_good_and_right() {
    // A record not good for its width alone is told how many samples at
    // its noise would make it good (`crank_reading::load_samples_to_pin`,
    // the half-widths shrinking as one over the square root of the
    // samples). The Table 1 records among the sweep's first 12, the offset
    // declared; those told, each drawn again over the same turns with that
    // many samples: every one good, none wrong. (Of the first 24's eleven
    // Table 1 records, four were told 1,700 to 6,600 samples, and each was
    // good at that length, at most 1.46 % off; the rest were good
    // already.)
    use bpu_ssp_core::identify::input::MAX_SAMPLES;
    use rayon::prelude::*;
    let records: Vec<_> = sweep_records(12).filter(|r| r.which == 0).collect();
    let results: Vec<_> = records
        .par_iter()
        .map(|r| {
            let o = run_load(r, true).expect("a load job");
            let samples = r.cycle.time_s.len();
            let needed = crank_reading::load_samples_to_pin(&o.found, &o.identification, samples);
            let again = needed.filter(|n| *n <= MAX_SAMPLES).map(|n| {
                let mut rec = drive_record(0, r.seed);
                rec.synthetic.tilt = tilt_of(r.seed);
                rec.synthetic.samples = n;
                let cycle = rec.generate().expect("a longer record");
                run_load(
                    &SweepRecord {
                        seed: r.seed,
                        which: 0,
                        cycle,
                    },
                    true,
                )
                .expect("a load job")
            });
            (r.seed, samples, o, needed, again)
        })
        .collect();
    // The widest 95 % half-width of an outcome.
    let widest_of = |o: &LoadOutcome| o.half_width.map(|h| h.into_iter().fold(0.0f64, f64::max));
    let mut told = 0;
    for (seed, samples, o, needed, again) in &results {
        let widest = widest_of(o);
        match (needed, again) {
            (None, _) => assert!(
                o.good,
                "record {seed}: not good and told nothing, half-widths {widest:?}"
            ),
            (Some(n), None) => panic!("record {seed}: {n} samples, more than a job takes"),
            (Some(n), Some(a)) => {
                told += 1;
                let widest_again = widest_of(a);
                println!(
                    "record {seed}: {samples} samples, widest half-width {:.2} % -> {n} samples, {:.2} %, good {}, \
                     worst error {:.2} %",
                    100.0 * widest.unwrap_or(f64::NAN),
                    100.0 * widest_again.unwrap_or(f64::NAN),
                    a.good,
                    100.0 * a.error.iter().fold(0.0f64, |x, y| x.max(*y))
                );
                assert!(
                    a.good && !a.wrong(),
                    "record {seed} at {n} samples: errors {:?}",
                    a.error
                );
            }
        }
    }
    // Records 40,004 and 40,010 were told when this test was written.
    assert!(told >= 2, "{told} of {} told", results.len());
}
