use super::*;

#[test]
fn a_record_with_load_channels_and_its_jobs_torque_round_trip_and_one_without_is_written_as_before() {
    use bpu_ssp_core::model::CrankFrame;
    use bpu_ssp_core::torque::{analyse_record, load_channels, LoadModel};
    let mut s = Synthetic::table1();
    s.noise = Noise::REALISTIC;
    s.frame = CrankFrame::new(40.0, Rotation::Clockwise);
    let c = s.generate().unwrap();
    let model = LoadModel {
        structural_unbalance_n: 900.0,
        ..LoadModel::example(60_000.0, 3.0).unwrap()
    };
    let l = load_channels(&c, &model, 4).unwrap();
    let measurements = c.measurements(false).unwrap();
    let plain = JobInput::new(measurements.clone());
    let torque = RecordTorque::new(
        measurements.len(),
        LoadChannelsRecord {
            polished_rod_load_n: l.polished_rod_load_n,
            time_s: Some(l.time_s),
            motor_power_w: Some(l.motor_power_w),
        },
        UnitData {
            designation: Some(Designation::parse("C-320D-256-120").unwrap()),
            structural_unbalance_n: Some(900.0),
            motor_efficiency: Some(0.9),
            articulating_inertia_kg_m2: Some(1.0e5),
            counterweights: Some(
                CounterweightLayout::new(
                    vec![Counterweight {
                        count: 4,
                        weight_n: 3500.0,
                        position_m: 1.1,
                    }],
                    Cranks::NONE,
                    Some(1.5),
                )
                .unwrap(),
            ),
            ..UnitData::default()
        },
    )
    .unwrap();
    let input = JobInput {
        measurements,
        torque: Some(torque),
        crank: None,
        crank_unused: Vec::new(),
        time_s: None,
    };
    let bytes = encode_input(&input);
    assert_eq!(decode_input(&bytes).unwrap(), input);
    // Without a load, the bytes end after the strokes, as every build
    // before the load channels wrote them.
    let plain_bytes = encode_input(&plain);
    assert_eq!(decode_input(&plain_bytes).unwrap(), plain);
    assert!(!String::from_utf8_lossy(&plain_bytes).contains("unit_data"));
    assert!(bytes.len() > plain_bytes.len());

    let config = IdentifyConfig::default().with_seed(9);
    let identification = identify_quietly(&input.measurements, &config).unwrap();
    let analysed = analyse_record(
        &identification,
        input.measurements.crank_angle_deg(),
        input.torque.as_ref().unwrap(),
    );
    let mut job = Job::queued(Some("W-1".into()), config, Fingerprint([8; 32]));
    job.status = JobStatus::Succeeded;
    job.result = Some(Box::new(JobResult {
        identification,
        elapsed_ms: 30,
        torque: Some(JobTorque::of(analysed)),
        crank_angle: None,
        unit_match: None,
        changes: None,
    }));
    let (back, _) = decode_job(&encode_job(&job)).unwrap();
    assert_eq!(back, job);
    match &back.result.as_ref().unwrap().torque {
        Some(JobTorque::Analysed(a)) => {
            assert!(a.samples.is_empty() && a.envelope.as_ref().unwrap().samples.is_empty());
            assert_eq!(a.table.len(), 24);
        }
        other => panic!("{other:?}"),
    }
    job.result.as_mut().unwrap().torque = Some(JobTorque::Unavailable("the lever class".into()));
    assert_eq!(decode_job(&encode_job(&job)).unwrap().0, job);
}

#[test]
fn what_only_finds_a_crank_angle_beside_a_measured_one_is_kept_by_name_and_absent_before() {
    let plain = input_with_load();
    let named = JobInput {
        crank_unused: vec!["cycle.motor_speed_rpm".into(), "drive_ratio".into()],
        ..plain.clone()
    };
    let bytes = encode_input(&named);
    assert_eq!(decode_input(&bytes).unwrap(), named);
    // A record without them writes no such key, as the builds before it.
    assert!(!String::from_utf8_lossy(&encode_input(&plain)).contains("crank_unused"));
}

#[test]
fn a_record_of_the_first_builds_with_load_channels_reads_its_channels_in_their_positional_layout() {
    let input = input_with_load();
    let record = InputRecord::from(&input);
    // As those builds wrote it: `unit_data` in the header, then the
    // load, a presence byte and the times, a presence byte and no power.
    let header = serde_json::to_vec(&InputHeader {
        crank_radius_m: record.crank_radius_m,
        crank_radius_std_m: record.crank_radius_std_m,
        bdc_reading_deg: record.bdc_reading_deg,
        rotation: record.rotation.clone(),
        unit_class: record.unit_class.clone(),
        beam_angle_positive: record.beam_angle_positive.clone(),
        stroke_meaning: record.stroke_meaning.clone(),
        unit_data: record.unit_data.clone(),
        channels: None,
        unit: None,
        crank: None,
        crank_unused: Vec::new(),
    })
    .unwrap();
    let mut bytes = INPUT_MAGIC.to_vec();
    bytes.extend_from_slice(&(header.len() as u32).to_le_bytes());
    bytes.extend_from_slice(&header);
    samples::encode_f64s(&mut bytes, &record.beam_angle_deg);
    samples::encode_f64s(&mut bytes, &record.crank_angle_deg);
    match &record.displacement_m {
        Some(d) => {
            bytes.push(1);
            samples::encode_f64s(&mut bytes, d);
        }
        None => bytes.push(0),
    }
    assert!(record.up_stroke.is_none());
    bytes.push(0);
    samples::encode_f64s(&mut bytes, record.channels.get("polished_rod_load_n").unwrap());
    bytes.push(1);
    samples::encode_f64s(&mut bytes, record.channels.get("time_s").unwrap());
    bytes.push(0);
    assert_eq!(decode_input(&bytes).unwrap(), input);
    // A byte too many is refused as before.
    bytes.push(0);
    assert!(decode_input(&bytes)
        .unwrap_err()
        .to_string()
        .contains("bytes after the last channel"));
}

#[test]
fn a_record_of_this_build_names_each_channel_so_that_earlier_builds_refuse_it_and_a_foreign_one_is_refused() {
    let input = input_with_load();
    let bytes = encode_input(&input);
    let len = u32::from_le_bytes(bytes[4..8].try_into().unwrap()) as usize;
    let header: serde_json::Value = serde_json::from_slice(&bytes[8..8 + len]).unwrap();
    let n = input.measurements.len();
    assert_eq!(
        header["channels"],
        json!([
            {"name": "polished_rod_load_n", "unit": "N", "len": n},
            {"name": "time_s", "unit": "s", "len": n},
        ])
    );
    // No `unit_data`: the builds of the positional layout read no load
    // and find bytes after the strokes, which they refuse as corrupt.
    assert!(header.get("unit_data").is_none() && header.get("unit").is_some());
    assert_eq!(decode_input(&bytes).unwrap(), input);
    // A channel this build does not know, or in another unit, is
    // refused rather than dropped.
    for (from, to, says) in [
        (
            "\"time_s\",\"unit\":\"s\"",
            "\"time_z\",\"unit\":\"s\"",
            "unknown to this build",
        ),
        (
            "\"time_s\",\"unit\":\"s\"",
            "\"time_s\",\"unit\":\"h\"",
            "this build keeps it in \"s\"",
        ),
    ] {
        let text = String::from_utf8(bytes[8..8 + len].to_vec())
            .unwrap()
            .replace(from, to);
        let mut foreign = bytes[..4].to_vec();
        foreign.extend_from_slice(&(text.len() as u32).to_le_bytes());
        foreign.extend_from_slice(text.as_bytes());
        foreign.extend_from_slice(&bytes[8 + len..]);
        let e = decode_input(&foreign).unwrap_err().to_string();
        assert!(e.contains(says), "{e}");
    }
}

#[test]
fn stroke_flags_of_earlier_builds_read_back_as_the_papers_branches_and_new_ones_as_physical() {
    let mut s = Synthetic::table1();
    s.noise = Noise::REALISTIC;
    let input = JobInput::new(s.generate().unwrap().measurements(true).unwrap());
    assert_eq!(input.measurements.stroke_meaning(), StrokeMeaning::Physical);
    assert_eq!(decode_input(&encode_input(&input)).unwrap(), input);
    let mut old = InputRecord::from(&input);
    old.version = 2;
    old.stroke_meaning = None;
    let back = decode_input(&serde_json::to_vec(&old).unwrap()).unwrap();
    assert_eq!(back.measurements.stroke_meaning(), StrokeMeaning::PaperBranch);
    assert_eq!(back.measurements.stroke(), input.measurements.stroke());
    // Written again, the meaning stays with the flags.
    let again = decode_input(&encode_input(&back)).unwrap();
    assert_eq!(again.measurements.stroke_meaning(), StrokeMeaning::PaperBranch);
}

#[test]
fn an_input_of_version_2_json_reads_as_it_is_and_one_of_version_3_is_binary_and_smaller() {
    let v2 = r#"{"version": 2, "beam_angle_deg": [22.405284952373787, 22.079208254535157], "crank_angle_deg": [359.77431560711733, 7.570881779485343], "displacement_m": [-0.002096331525364184, 0.024293468083123375], "up_stroke": null, "crank_radius_m": 1.12, "crank_radius_std_m": 0.0, "bdc_reading_deg": null, "rotation": null}"#;
    let record = InputRecord::from_bytes(v2.as_bytes()).unwrap();
    assert_eq!(record.crank_angle_deg[1], 7.570881779485343);
    assert_eq!(record.displacement_m.as_ref().unwrap()[0], -0.002096331525364184);
    let binary = record.to_bytes();
    assert!(binary.starts_with(&INPUT_MAGIC));
    assert_eq!(
        InputRecord::from_bytes(&binary).unwrap(),
        InputRecord {
            version: RECORD_VERSION,
            ..record
        }
    );
    let v9 = v2.replace(r#""version": 2"#, r#""version": 9"#);
    assert!(InputRecord::from_bytes(v9.as_bytes())
        .unwrap_err()
        .to_string()
        .contains("version 9"));

    let mut s = Synthetic::table1();
    s.noise = Noise::REALISTIC;
    let input = JobInput::new(s.generate().unwrap().measurements(true).unwrap());
    let n = input.measurements.beam_angle_deg().len();
    let (json, binary) = (
        serde_json::to_vec(&InputRecord::from(&input)).unwrap(),
        encode_input(&input),
    );
    // Full-precision floats: 8 bytes a sample and channel, a bit a
    // sample for the strokes, and a header.
    assert!(
        binary.len() < 3 * 8 * n + n.div_ceil(8) + 200,
        "{} bytes for {n} samples",
        binary.len()
    );
    assert!(
        binary.len() * 2 < json.len(),
        "{} binary, {} JSON",
        binary.len(),
        json.len()
    );
    assert_eq!(decode_input(&binary).unwrap(), input);
    for cut in [0, 5, binary.len() / 2, binary.len() - 1] {
        assert!(decode_input(&binary[..cut]).is_err(), "cut at {cut}");
    }
}

#[test]
fn the_times_of_a_measured_crank_angle_without_a_load_are_kept_and_absent_before() {
    let n = 40;
    let crank: Vec<f64> = (0..n).map(|i| 360.0 * i as f64 / n as f64).collect();
    let beam = crank.iter().map(|p| 20.0 * p.to_radians().cos()).collect();
    let plain =
        JobInput::new(bpu_ssp_core::identify::Measurements::new(beam, crank, None, None, 1.12).unwrap());
    let timed = JobInput {
        time_s: Some((0..n).map(|i| 0.02 * i as f64).collect()),
        ..plain.clone()
    };
    let back = decode_input(&encode_input(&timed)).unwrap();
    assert_eq!(back, timed);
    assert_eq!(back.time_s(), timed.time_s.as_deref());
    // A record without them reads back without them.
    assert_eq!(decode_input(&encode_input(&plain)).unwrap().time_s, None);
}
