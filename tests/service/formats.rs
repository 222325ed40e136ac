//! Records as CSV, query parameters, and errors in the user's words.

use std::path::Path;

use serde_json::{json, Value};

use crate::common::{assert_error, error_message, spawn_app, table1, TestApp};

/// A simulated record of the Table 1 unit with noise, as a job body.
async fn record(app: &TestApp) -> Value {
    app.simulate(json!({
        "ssp": table1(), "samples": 200, "seed": 11, "turns": 1.5, "crank_angle_at_bdc_deg": 125.0,
        "noise": {"beam_angle_deg": 0.05, "crank_angle_deg": 0.2, "displacement_m": 0.005}
    }))
    .await
}

/// The record's cycle as CSV with the columns in another order than the
/// JSON's, a time stamp column and a comment.
fn as_csv(body: &Value) -> String {
    let cycle = &body["cycle"];
    let col = |name: &str| cycle[name].as_array().unwrap().clone();
    let (b, c, s) = (
        col("beam_angle_deg"),
        col("crank_angle_deg"),
        col("displacement_m"),
    );
    let mut csv = String::from(
        "# well W-9, exported 2026-12-01\r\ntime_s,displacement_m,crank_angle_deg,beam_angle_deg\r\n",
    );
    for i in 0..b.len() {
        csv.push_str(&format!("{},{},{},{}\r\n", i as f64 * 0.01, s[i], c[i], b[i]));
    }
    csv
}

/// The manual's CSV example: its file and its query.
const MANUAL_QUERY: &str = "crank_radius_m=1.12&well_id=W-17&seed=7";

fn repository_file(path: &str) -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(path)).unwrap()
}

/// `examples/w17.csv` with line `line` (1-based) changed by `edit`.
fn w17_with(line: usize, edit: impl Fn(&str) -> String) -> String {
    let csv = repository_file("examples/w17.csv");
    let mut lines: Vec<String> = csv.lines().map(str::to_string).collect();
    lines[line - 1] = edit(&lines[line - 1]);
    lines.join("\n") + "\n"
}

/// Posts `csv` (as bytes) and waits for the job: the separator the answer
/// names and the job's result without its duration.
async fn csv_job(app: &TestApp, query: &str, csv: &[u8]) -> (String, Value) {
    let r = app
        .post_raw(&format!("/v1/jobs?{query}"), Some("text/csv"), csv.to_vec())
        .await;
    let status = r.status();
    let separator = r
        .headers()
        .get("bpu-ssp-csv-separator")
        .map(|v| v.to_str().unwrap().to_string())
        .unwrap_or_default();
    let accepted: Value = r.json().await.unwrap();
    assert_eq!(status, 202, "{accepted}");
    let job = app.wait_finished(accepted["id"].as_str().unwrap()).await;
    assert_eq!(job["status"], "succeeded", "{job}");
    let mut result = job["result"].clone();
    result["elapsed_ms"] = Value::Null;
    (separator, result)
}

async fn post_csv(app: &TestApp, query: &str, csv: &str) -> reqwest::Response {
    app.post_raw(
        &format!("/v1/jobs?{query}"),
        Some("text/csv"),
        csv.as_bytes().to_vec(),
    )
    .await
}

#[tokio::test]
async fn the_same_record_as_csv_and_as_json_with_the_same_seed_gives_the_same_result() {
    let app = spawn_app().await;
    let body = record(&app).await;
    let mut json_body = body.clone();
    json_body["well_id"] = json!("W-9");
    json_body["options"] = json!({"seed": 5, "inertia": {"min": 0.5, "max": 0.8}});
    let from_json = app.submit_ok(&json_body).await;

    let r = post_csv(
        &app,
        "crank_radius_m=1.12&well_id=W-9&seed=5&inertia=0.5,0.8",
        &as_csv(&body),
    )
    .await;
    assert_eq!(r.status(), 202, "{}", r.text().await.unwrap());
    let accepted: Value = r.json().await.unwrap();
    assert_eq!(accepted["well_id"], "W-9");
    let from_csv = accepted["id"].as_str().unwrap().to_string();

    let a = app.wait_finished(&from_json).await;
    let b = app.wait_finished(&from_csv).await;
    assert_eq!(a["status"], "succeeded", "{a}");
    assert_eq!(a["options"], b["options"]);
    // The second job of the well is compared with the first: only it has
    // `changes` (none).
    let strip = |mut r: Value| {
        r["elapsed_ms"] = Value::Null;
        r.as_object_mut().unwrap().remove("changes");
        r
    };
    assert_eq!(strip(a["result"].clone()), strip(b["result"].clone()));
}

#[tokio::test]
async fn query_parameters_override_a_json_body_and_unknown_ones_are_refused() {
    let app = spawn_app().await;
    let mut body = record(&app).await;
    body["options"] = json!({"seed": 5, "population": 10, "max_iterations": 10});
    let r = app
        .client
        .post(app.url("/v1/jobs?seed=9&well_id=W-3"))
        .json(&body)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 202);
    let job: Value = r.json().await.unwrap();
    assert_eq!(
        (job["options"]["seed"].clone(), job["well_id"].clone()),
        (json!(9), json!("W-3"))
    );
    assert_eq!(job["options"]["population"], 10, "the body's other options stand");

    let r = app
        .client
        .post(app.url("/v1/jobs?colour=red"))
        .json(&body)
        .send()
        .await
        .unwrap();
    assert_error(r, 400, "invalid_query", Some("colour")).await;
    let r = post_csv(
        &app,
        "crank_radius_m=1.12&population=many",
        "beam_angle_deg,crank_angle_deg\n1,2\n",
    )
    .await;
    assert_error(r, 400, "invalid_query", Some("population")).await;
}

#[tokio::test]
async fn a_bad_csv_line_is_a_400_naming_the_line_and_the_column_and_nothing_is_stored() {
    let app = spawn_app().await;
    let body = record(&app).await;
    let csv = as_csv(&body);
    let mut lines: Vec<String> = csv.lines().map(str::to_string).collect();
    // Line 14 of the file: the header is line 2, so this is sample 12.
    let cells: Vec<&str> = lines[13].split(',').collect();
    lines[13] = format!("{},{},12.5x,{}", cells[0], cells[1], cells[3]);
    let r = post_csv(&app, "crank_radius_m=1.12", &lines.join("\n")).await;
    let e = assert_error(r, 400, "malformed_csv", Some("crank_angle_deg")).await;
    assert_eq!(
        e["error"]["message"],
        "line 14, column 3 (crank_angle_deg): expected a number, got \"12.5x\" (read as ','-separated)"
    );

    for (csv, field) in [
        ("beam_angle_deg,crank_angle_deg\n1,2,3\n", None),
        ("beam_angle_deg,crank_angel_deg\n1,2\n", Some("crank_angel_deg")),
        ("crank_angle_deg\n1\n", Some("beam_angle_deg")),
        ("", None),
    ] {
        let r = post_csv(&app, "crank_radius_m=1.12", csv).await;
        assert_error(r, 400, "malformed_csv", field).await;
    }
    // Without a crank-angle column, the times would find it.
    let r = post_csv(&app, "crank_radius_m=1.12", "beam_angle_deg\n1\n").await;
    let e = assert_error(r, 422, "invalid_field", Some("cycle.crank_angle_deg")).await;
    assert!(error_message(&e).contains("cycle.time_s"), "{e}");
    // A rule broken by one sample names it and its line in the file.
    let mut lines: Vec<String> = csv.lines().map(str::to_string).collect();
    let cells: Vec<&str> = lines[9].split(',').collect();
    lines[9] = format!("{},{},{},400", cells[0], cells[1], cells[2]);
    let r = post_csv(&app, "crank_radius_m=1.12", &lines.join("\n")).await;
    let e = assert_error(r, 422, "invalid_field", Some("cycle.beam_angle_deg[7]")).await;
    assert_eq!(
        error_message(&e),
        "cycle.beam_angle_deg[7]: must be between -80 and 80 deg, got 400 (line 10 of the CSV)"
    );
    // A CSV without its crank radius.
    let r = post_csv(&app, "", &csv).await;
    assert_error(r, 422, "invalid_field", Some("crank_radius_m")).await;
    let r = app
        .post_raw("/v1/jobs", Some("text/plain"), csv.into_bytes())
        .await;
    let e = assert_error(r, 415, "unsupported_media_type", None).await;
    assert!(error_message(&e).contains("text/csv"), "{e}");

    let list: Value = app.get("/v1/jobs").await.json().await.unwrap();
    assert_eq!(list["jobs"], json!([]), "nothing refused was stored");
}

#[tokio::test]
async fn wrong_types_say_what_was_expected_and_echo_the_value_without_positions() {
    let app = spawn_app().await;
    let mut body = record(&app).await;
    body["cycle"]["beam_angle_deg"][150] = json!("12.5");
    let e = assert_error(
        app.post("/v1/jobs", &body).await,
        422,
        "invalid_field",
        Some("cycle.beam_angle_deg[150]"),
    )
    .await;
    assert_eq!(
        e["error"]["message"],
        "cycle.beam_angle_deg[150]: expected a number, got the string \"12.5\" (write numbers without quotes)"
    );

    let mut body = record(&app).await;
    body["options"] = json!({"population": "ten"});
    let e = assert_error(
        app.post("/v1/jobs", &body).await,
        422,
        "invalid_field",
        Some("options.population"),
    )
    .await;
    assert_eq!(
        e["error"]["message"],
        "options.population: expected a whole number from 0 to 4294967295, got the string \"ten\""
    );

    // A syntax error deep in a long one-line body quotes the text there.
    let text = serde_json::to_string(&record(&app).await).unwrap();
    let broken = text.replacen("],\"crank_angle_deg\"", "] \"crank_angle_deg\"", 1);
    let r = app
        .post_raw("/v1/jobs", Some("application/json"), broken.into_bytes())
        .await;
    let e = assert_error(r, 400, "malformed_json", None).await;
    let m = error_message(&e);
    assert!(m.contains("near \"") && m.contains("] \\\"crank"), "{m}");
    assert!(!m.contains("column"), "{m}");
}

#[tokio::test]
async fn angles_plausibly_in_radians_are_named_as_such() {
    let app = spawn_app().await;
    let body = record(&app).await;
    let cycle = |body: &Value, name: &str| -> Vec<f64> {
        body["cycle"][name]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect()
    };
    let beam = cycle(&body, "beam_angle_deg");
    let crank = cycle(&body, "crank_angle_deg");

    let mut radians = body.clone();
    radians["cycle"]["beam_angle_deg"] = json!(beam.iter().map(|v| v.to_radians()).collect::<Vec<_>>());
    let e = assert_error(
        app.post("/v1/jobs", &radians).await,
        422,
        "invalid_field",
        Some("cycle.beam_angle_deg"),
    )
    .await;
    let m = error_message(&e);
    assert!(
        m.contains("are they radians (") && m.ends_with("? send degrees"),
        "{m}"
    );

    let mut radians = body.clone();
    radians["cycle"]["crank_angle_deg"] = json!(crank
        .iter()
        .map(|v| v.rem_euclid(360.0).to_radians())
        .collect::<Vec<_>>());
    let e = assert_error(
        app.post("/v1/jobs", &radians).await,
        422,
        "invalid_field",
        Some("cycle.crank_angle_deg"),
    )
    .await;
    let m = error_message(&e);
    assert!(
        m.ends_with("; the readings lie within [0, 6.28]: are they radians? send degrees"),
        "{m}"
    );

    // A beam in radians swinging 1.1 passes the rules (a swing of 1.1 deg
    // would be allowed): the job says what it looks like.
    let (lo, hi) = beam.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(*v), b.max(*v))
    });
    let scale = 1.1 / (hi - lo);
    let mut wide = crate::common::with_options(body.clone(), crate::common::quick_options());
    wide["cycle"]["beam_angle_deg"] = json!(beam
        .iter()
        .map(|v| (v - (lo + hi) / 2.0) * scale)
        .collect::<Vec<_>>());
    let id = app.submit_ok(&wide).await;
    let job = app.wait_finished(&id).await;
    let first = job["result"]["warnings"][0].as_str().unwrap_or_default();
    assert!(
        first.starts_with("In cycle.beam_angle_deg, the readings lie within [-0.55, 0.55], a swing of 1.10")
            && first.ends_with("are they radians (63.0 deg)? send degrees."),
        "{job}"
    );
}

#[tokio::test]
async fn a_length_plausibly_in_the_wrong_unit_is_named_as_such() {
    let app = spawn_app().await;
    let mut body = record(&app).await;
    body["crank_radius_m"] = json!(1120);
    let e = assert_error(
        app.post("/v1/jobs", &body).await,
        422,
        "invalid_field",
        Some("crank_radius_m"),
    )
    .await;
    let m = error_message(&e);
    assert!(m.contains("1120 looks like millimetres (1.1200 m)"), "{m}");

    let mut ssp = table1();
    ssp["link_length_m"] = json!(133.86);
    let r = app.post("/v1/simulate", &json!({"ssp": ssp})).await;
    let e = assert_error(r, 422, "invalid_field", Some("ssp.link_length_m")).await;
    let m = error_message(&e);
    assert!(m.contains("looks like inches (3.4000 m)"), "{m}");
}

#[tokio::test]
async fn the_manual_csv_example_is_accepted_and_identifies_the_table_1_unit_with_a_good_verdict() {
    // The manual's script (run as it is by `examples.rs`) posts this file
    // with this query.
    let manual = repository_file("docs/api.md");
    for shown in [
        format!("/v1/jobs?{MANUAL_QUERY}\""),
        "--data-binary @examples/w17.csv".to_string(),
    ] {
        assert!(manual.contains(&shown), "the manual's CSV example has {shown}");
    }

    let app = spawn_app().await;
    let csv = repository_file("examples/w17.csv");
    assert!(csv.lines().count() > 300, "a few hundred samples");
    let (separator, result) = csv_job(&app, MANUAL_QUERY, csv.as_bytes()).await;
    assert_eq!(separator, "comma");
    assert_eq!(result["quality"], "good", "{}", result["warnings"]);
    for (name, truth) in table1().as_object().unwrap() {
        let got = result["ssp"][name].as_f64().unwrap();
        let truth = truth.as_f64().unwrap();
        assert!(
            (got - truth).abs() < 0.01 * truth,
            "{name}: {got} against {truth}"
        );
    }
    assert_eq!(result["crank_frame"]["rotation"], "clockwise");
}

#[tokio::test]
async fn a_quoted_cell_may_hold_a_comma_and_crlf_line_ends_and_a_byte_order_mark_change_nothing() {
    let app = spawn_app().await;
    let body = record(&app).await;
    let query = "crank_radius_m=1.12&seed=3";
    let plain = as_csv(&body).replace("\r\n", "\n");
    let (_, expected) = csv_job(&app, query, plain.as_bytes()).await;

    // Time stamps as spreadsheets in most of Europe write them, quoted.
    let mut quoted = String::from("\u{feff}");
    for (i, line) in as_csv(&body).split_inclusive("\r\n").enumerate() {
        quoted.push_str(&match i {
            0 | 1 => line.to_string(),
            _ => {
                let (_, rest) = line.split_once(',').unwrap();
                format!(
                    "\"2026-12-01 08:00:{:02},{:03}\",{rest}",
                    (i - 2) / 100,
                    (i - 2) % 100 * 10
                )
            }
        });
    }
    assert!(
        quoted.contains("\"2026-12-01 08:00:00,120\","),
        "{}",
        &quoted[..300]
    );
    assert!(quoted.contains("\r\n"));
    let (separator, result) = csv_job(&app, query, quoted.as_bytes()).await;
    assert_eq!(separator, "comma");
    assert_eq!(result, expected);
}

#[tokio::test]
async fn a_semicolon_file_with_decimal_commas_and_a_tab_file_give_the_job_of_the_comma_file() {
    let app = spawn_app().await;
    let body = record(&app).await;
    let query = "crank_radius_m=1.12&seed=4";
    let comma = as_csv(&body);
    let (separator, expected) = csv_job(&app, query, comma.as_bytes()).await;
    assert_eq!(separator, "comma");

    let semicolon = comma.replace(',', ";").replace('.', ",");
    let first = semicolon.lines().nth(2).unwrap();
    assert_eq!(first.matches(',').count(), 3, "three decimal commas in {first}");
    let (separator, result) = csv_job(&app, query, semicolon.as_bytes()).await;
    assert_eq!(separator, "semicolon");
    assert_eq!(result, expected);

    let tab = comma.replace(',', "\t");
    let (separator, result) = csv_job(&app, query, tab.as_bytes()).await;
    assert_eq!(separator, "tab");
    assert_eq!(result, expected);
}

/// A `,`-separated file with decimal points as a spreadsheet in most of
/// Europe exports it: `;` separators and decimal commas.
fn european(csv: &str) -> String {
    csv.replace(',', ";").replace('.', ",")
}

#[tokio::test]
async fn every_csv_error_says_which_separator_it_was_read_with() {
    let app = spawn_app().await;
    // The manual's example file with a decimal comma, quoted, in it.
    let csv = w17_with(14, |l| {
        let cells: Vec<&str> = l.split(',').collect();
        format!("{},\"12,5\",{},{}", cells[0], cells[2], cells[3])
    });
    let r = post_csv(&app, MANUAL_QUERY, &csv).await;
    let e = assert_error(r, 400, "malformed_csv", Some("crank_angle_deg")).await;
    assert_eq!(
        error_message(&e),
        "line 14, column 2 (crank_angle_deg): expected a number, got \"12,5\"; decimal commas are \
         read only in a ';'-separated file: write a decimal point, or export with ';' separators \
         (read as ','-separated)"
    );

    // The same file exported with ';' and decimal commas, with a bad cell.
    let csv = european(&w17_with(14, |l| {
        let cells: Vec<&str> = l.split(',').collect();
        format!("{},12.5x,{},{}", cells[0], cells[2], cells[3])
    }));
    let r = post_csv(&app, MANUAL_QUERY, &csv).await;
    let e = assert_error(r, 400, "malformed_csv", Some("crank_angle_deg")).await;
    assert_eq!(
        error_message(&e),
        "line 14, column 2 (crank_angle_deg): expected a number, got \"12,5x\" (read as ';'-separated)"
    );

    // With tabs, a line short of a cell.
    let csv = w17_with(20, |l| l.replacen(',', "", 1)).replace(',', "\t");
    let r = post_csv(&app, MANUAL_QUERY, &csv).await;
    let e = assert_error(r, 400, "malformed_csv", None).await;
    assert_eq!(
        error_message(&e),
        "line 20: has 3 cells, the header row has 4 (read as tab-separated)"
    );
    let list: Value = app.get("/v1/jobs").await.json().await.unwrap();
    assert_eq!(list["jobs"], json!([]), "nothing refused was stored");
}

#[tokio::test]
async fn a_file_whose_separator_is_ambiguous_is_refused_naming_what_was_seen() {
    let app = spawn_app().await;
    // A ';' export whose time column's name has a comma, unquoted.
    let csv = european(&repository_file("examples/w17.csv")).replacen("time", "time, UTC", 1);
    let r = post_csv(&app, MANUAL_QUERY, &csv).await;
    let e = assert_error(r, 400, "malformed_csv", None).await;
    assert_eq!(
        error_message(&e),
        "line 1: the header row has ';' (3 times) and ',' (once) outside double quotes, so its \
         separator is ambiguous; separate the columns with one of them only, and put double quotes \
         around a name that contains another"
    );
    // Quoted, the name is read as it is.
    let csv = csv.replacen("time, UTC", "\"time, UTC\"", 1);
    let r = post_csv(&app, MANUAL_QUERY, &csv).await;
    assert_eq!(r.status(), 202, "{}", r.text().await.unwrap());

    // Decimal commas in a ','-separated file split every number in two.
    let csv = repository_file("examples/w17.csv");
    let (header, rows) = csv.split_once('\n').unwrap();
    let csv = format!("{header}\n{}", rows.replace('.', ","));
    let r = post_csv(&app, MANUAL_QUERY, &csv).await;
    let e = assert_error(r, 400, "malformed_csv", None).await;
    assert_eq!(
        error_message(&e),
        "line 2: has 8 cells, the header row has 4; if its numbers have decimal commas (\"39,72\"), a \
         ','-separated file splits each into two cells: export with ';' separators, or with decimal \
         points (read as ','-separated)"
    );
}

#[tokio::test]
async fn a_time_stamp_column_is_ignored_whatever_the_case_of_its_name() {
    let app = spawn_app().await;
    let body = record(&app).await;
    let query = "crank_radius_m=1.12&seed=5";
    let csv = as_csv(&body);
    assert!(csv.contains("\r\ntime_s,"));
    let (_, expected) = csv_job(
        &app,
        query,
        csv.replace("\r\ntime_s,", "\r\ntimestamp,").as_bytes(),
    )
    .await;
    for name in ["Time", "Timestamp", "TIME_UTC", "time"] {
        let renamed = csv.replace("\r\ntime_s,", &format!("\r\n{name},"));
        let (_, result) = csv_job(&app, query, renamed.as_bytes()).await;
        assert_eq!(result, expected, "{name}");
    }
    // `time_s` in another case is not taken for a time stamp: with a load
    // column, ignoring it would drop the times without a word.
    let r = post_csv(&app, query, &csv.replace("\r\ntime_s,", "\r\nTIME_S,")).await;
    let e = assert_error(r, 400, "malformed_csv", Some("TIME_S")).await;
    assert!(error_message(&e).contains("TIME_S"), "{e}");
}

#[tokio::test]
async fn a_csv_stamped_by_a_historian_s_clock_gives_the_job_of_the_same_file_in_seconds() {
    // The manual's record without a crank sensor, its time_s column
    // rewritten as the historian's clock: RFC 3339 in UTC from
    // 2026-12-25T06:00:00Z, with the milliseconds the file holds.
    let app = spawn_app().await;
    let csv = include_str!("../../examples/no-crank-sensor.csv");
    let stamped: String = csv
        .lines()
        .enumerate()
        .map(|(i, line)| {
            let Some((t, rest)) = line.split_once(',').filter(|_| i > 0) else {
                return format!("{line}\n");
            };
            let ms = (t.parse::<f64>().unwrap() * 1000.0).round() as i64;
            format!(
                "2026-12-25T06:{:02}:{:02}.{:03}Z,{rest}\n",
                ms / 60_000,
                ms / 1000 % 60,
                ms % 1000
            )
        })
        .collect();
    assert!(
        stamped.contains("\n2026-12-25T06:00:00.018Z,"),
        "{}",
        &stamped[..200]
    );
    let query = "crank_radius_m=1.12&seed=1";
    let (_, seconds) = csv_job(&app, query, csv.as_bytes()).await;
    let (_, clock) = csv_job(&app, query, stamped.as_bytes()).await;
    assert_eq!(clock["crank_angle_source"], "motor_speed", "{clock}");
    assert_eq!(clock["quality"], seconds["quality"], "{clock}");
    for (name, v) in seconds["ssp"].as_object().unwrap() {
        let (a, b) = (v.as_f64().unwrap(), clock["ssp"][name].as_f64().unwrap());
        let se = seconds["ssp_std_error"][name].as_f64().unwrap_or(0.0);
        assert!(
            (a - b).abs() <= 0.01 * se + 1e-12,
            "{name}: {a} in seconds, {b} by the clock"
        );
    }
}
