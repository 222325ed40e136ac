//! The verdict of a `load` job (a record with the polished-rod load and the
//! switch, no crank or motor channel) on drive-simulated records, run as
//! the service runs them (`common::no_sensor::run_load`): a `good` verdict
//! is never wrong. The sweep over 240 records is
//! `examples/load_verdicts.rs`.

use crate::common;

use bpu_ssp_core::crank_reading;
use common::drive::drive_record;
use common::no_sensor::{run_load, sweep_records, tilt_of, SweepRecord};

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
