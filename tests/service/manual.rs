//! The manual's reference tables against what they document: the flags
//! table of `docs/operations.md` against the command line's declaration,
//! the options table of `docs/api.md` against `OPTIONS`, and its error
//! tables against `ErrorCode::ALL` and `JobErrorCode::ALL`. Each fails
//! when the table misses a declared name, names one that does not exist,
//! or shows another default or status than the declaration's. And the
//! files the examples use are what the manual says they are.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use bpu_ssp::config::Cli;
use bpu_ssp::http::error::ErrorCode;
use bpu_ssp::jobs::model::JobErrorCode;
use bpu_ssp::options::{DefaultFrom, Kind, OptionSpec, Value, OPTIONS};
use bpu_ssp_core::identify::{AlgorithmKind, Preset, Settings};
use clap::CommandFactory;

fn document(path: &str) -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(path)).unwrap()
}

/// The section of `doc` under the heading `heading` (any level), up to the
/// next heading of that level or above.
fn section<'a>(doc: &'a str, heading: &str) -> &'a str {
    let level = heading.chars().take_while(|c| *c == '#').count();
    let start = doc
        .find(&format!("\n{heading}\n"))
        .unwrap_or_else(|| panic!("no heading {heading}"));
    let body = &doc[start + heading.len() + 2..];
    let end = body
        .lines()
        .scan(0, |at, line| {
            let here = *at;
            *at += line.len() + 1;
            Some((here, line))
        })
        .find(|(_, line)| {
            let hashes = line.chars().take_while(|c| *c == '#').count();
            hashes > 0 && hashes <= level && line[hashes..].starts_with(' ')
        })
        .map_or(body.len(), |(at, _)| at);
    &body[..end]
}

/// The cells of the table rows of `text` (not the header or the rule).
fn rows(text: &str) -> Vec<Vec<String>> {
    text.lines()
        .filter(|l| l.starts_with('|'))
        .skip(2)
        .map(|l| {
            l.trim_matches('|')
                .split('|')
                .map(|c| c.trim().to_string())
                .collect()
        })
        .collect()
}

/// The names in backticks in `cell`.
fn quoted(cell: &str) -> Vec<String> {
    cell.split('`').skip(1).step_by(2).map(str::to_string).collect()
}

#[test]
fn the_configuration_table_is_the_flags_own() {
    let doc = document("docs/operations.md");
    let mut table: BTreeMap<String, (String, String)> = BTreeMap::new();
    for cells in rows(section(&doc, "## Configuration")) {
        let flag = cells[0]
            .trim_matches('`')
            .split_whitespace()
            .next()
            .unwrap()
            .trim_start_matches("--");
        let env = cells[1].trim_matches('`').to_string();
        let default = cells[2].split('`').nth(1).unwrap_or("").to_string();
        table.insert(flag.to_string(), (env, default));
    }
    let cli = Cli::command();
    let mut flags = BTreeSet::new();
    for arg in cli.get_arguments() {
        let Some(long) = arg.get_long() else { continue };
        if matches!(long, "help" | "version") {
            continue;
        }
        flags.insert(long.to_string());
        let (env, default) = table
            .get(long)
            .unwrap_or_else(|| panic!("--{long} is missing from the table"));
        let want_env = arg
            .get_env()
            .map(|e| e.to_string_lossy().into_owned())
            .unwrap_or_default();
        assert_eq!(env, &want_env, "--{long}: the variable");
        let want_default: Vec<String> = arg
            .get_default_values()
            .iter()
            .map(|v| v.to_string_lossy().into_owned())
            .collect();
        match want_default.as_slice() {
            [] => assert_eq!(default, "", "--{long} has no default"),
            [d] => assert_eq!(default, d, "--{long}: the default"),
            _ => panic!("--{long}: several defaults"),
        }
    }
    let documented: BTreeSet<String> = table.keys().cloned().collect();
    assert_eq!(documented, flags, "the table documents exactly the flags");
}

/// How the table writes a default.
fn shown(value: Value) -> String {
    match value {
        Value::Bool(b) => b.to_string(),
        Value::Whole(n) => n.to_string(),
        Value::Number(x) => x.to_string(),
        Value::Pair(r) => format!("[{}, {}]", r.min, r.max),
        Value::Name(n) => format!("`{n}`"),
    }
}

/// What the table must show for `spec` under `preset`: its default there,
/// `None` where it does not apply.
fn default_under(spec: &OptionSpec, preset: Preset) -> Option<String> {
    if !spec.presets.contains(&preset) {
        return None;
    }
    // The preset's own algorithm unless the option is the other one's.
    let algorithm = if spec.algorithms.contains(&AlgorithmKind::Cepso) {
        AlgorithmKind::Cepso
    } else {
        AlgorithmKind::Pso
    };
    Some(match (spec.name, spec.default, spec.kind) {
        ("preset", _, _) => format!("`{}`", preset.as_str()),
        (_, DefaultFrom::First, Kind::Choice { names, .. }) => format!("`{}`", names[0]),
        (_, DefaultFrom::Drawn, _) => "drawn at submission".to_string(),
        _ => shown((spec.get)(&Settings::defaults(preset, algorithm))?),
    })
}

#[test]
fn the_options_table_names_every_option_with_its_defaults_under_each_preset() {
    let doc = document("docs/api.md");
    let table = rows(section(&doc, "## Options"));
    assert!(!table.is_empty(), "the table is there");
    let mut documented = BTreeSet::new();
    for cells in &table {
        let names = quoted(cells[0].split(" (").next().unwrap());
        let field_cell = cells[1].clone();
        for (preset, cell) in [(Preset::Field, &field_cell), (Preset::Paper, &cells[2])] {
            let cell = if cell == "the same" { &field_cell } else { cell };
            // Each default that applies, in the row's order of the names.
            let mut from = 0;
            let mut any = false;
            for name in &names {
                let spec = OPTIONS
                    .iter()
                    .find(|s| s.name == name)
                    .unwrap_or_else(|| panic!("the table names `{name}`, which is no option"));
                let Some(want) = default_under(spec, preset) else {
                    continue;
                };
                any = true;
                let at = cell[from..].find(&want).unwrap_or_else(|| {
                    panic!("`{name}` under {preset:?}: the table shows {cell:?}, the default is {want}")
                });
                from += at + want.len();
            }
            if !any {
                assert!(
                    cell.starts_with('('),
                    "{names:?} do not apply under {preset:?}: {cell:?}"
                );
            }
        }
        documented.extend(names);
    }
    let declared: BTreeSet<String> = OPTIONS.iter().map(|s| s.name.to_string()).collect();
    assert_eq!(documented, declared, "the table names exactly the options");
}

#[test]
fn the_error_table_names_every_code_with_its_status() {
    let doc = document("docs/api.md");
    let mut documented = BTreeSet::new();
    for cells in rows(section(&doc, "### Codes of a refused request")) {
        for code in quoted(&cells[1]) {
            let declared = ErrorCode::ALL
                .iter()
                .find(|c| c.as_str() == code)
                .unwrap_or_else(|| panic!("the table names `{code}`, which is no error code"));
            let status = declared.meaning().split(':').next().unwrap();
            let status = if status.parse::<u16>().is_ok() {
                status
            } else {
                "other"
            };
            assert_eq!(cells[0], status, "`{code}`: the status");
            documented.insert(code);
        }
    }
    let declared: BTreeSet<String> = ErrorCode::ALL.iter().map(|c| c.as_str().to_string()).collect();
    assert_eq!(documented, declared, "the table names exactly the codes");
}

#[test]
fn the_failed_job_table_names_every_job_error_code() {
    let doc = document("docs/api.md");
    let documented: BTreeSet<String> = rows(section(&doc, "### Codes of a failed job"))
        .iter()
        .flat_map(|cells| quoted(&cells[0]))
        .collect();
    let declared: BTreeSet<String> = JobErrorCode::ALL.iter().map(|c| c.as_str().to_string()).collect();
    assert_eq!(
        documented, declared,
        "the table names exactly the job error codes"
    );
}

#[test]
fn the_torque_example_file_is_the_documents_torque_request_example() {
    let file: serde_json::Value = serde_json::from_str(&document("examples/c320-torque.json")).unwrap();
    let openapi: serde_json::Value = serde_json::from_str(&document("openapi/openapi.json")).unwrap();
    assert_eq!(
        file,
        openapi["components"]["schemas"]["TorqueRequest"]["examples"][0]
    );
}

#[test]
fn the_callback_receiver_checks_signatures_with_the_function_the_manual_shows() {
    let doc = document("docs/api.md");
    let shown = doc
        .split("```python\n")
        .nth(1)
        .and_then(|rest| rest.split("```").next())
        .expect("the manual shows the receiver's check");
    assert!(shown.contains("def verify("), "{shown}");
    assert!(
        document("examples/callback-receiver.py").contains(shown),
        "examples/callback-receiver.py holds the manual's verify function as it is shown"
    );
}
