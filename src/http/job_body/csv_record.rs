//! A CSV record as historians and spreadsheets export it: a header row
//! naming the columns, then one sample per line, separated by `,`, `;` or
//! tabs. The separator is read from the header row; a `;`-separated file
//! may write decimal commas (`12,5`), as spreadsheets in most of Europe do.
//! Quoting, CRLF line ends and a UTF-8 byte order mark are read as the
//! `csv` crate reads them (RFC 4180).

use serde_json::{Map, Number, Value};

use crate::channels::{self, Csv};
use crate::http::error::ApiError;

/// The columns of the angles, the displacement and the strokes; the
/// channels' follow from their declarations ([`csv_columns`]).
const OWN_COLUMNS: [&str; 4] = ["beam_angle_deg", "crank_angle_deg", "displacement_m", "stroke"];

/// The columns a CSV record may have: its own, then each channel's (its
/// name and its alternative unit's, or the column of its marks).
pub fn csv_columns() -> Vec<&'static str> {
    let mut out = OWN_COLUMNS.to_vec();
    for spec in channels::table() {
        match spec.csv {
            Csv::Values { .. } => {
                out.push(spec.name);
                out.extend(spec.alternative.map(|a| a.name));
            }
            Csv::Marks(column) => out.push(column),
        }
    }
    out
}

/// "polished_rod_load_n or polished_rod_load_lbf, time_s and motor_power_w
/// (optional)": the channels' columns, as the message of an unknown column
/// lists them.
fn channel_columns_said() -> String {
    let names: Vec<String> = channels::table()
        .iter()
        .map(|spec| match (spec.csv, spec.alternative) {
            (Csv::Values { .. }, Some(a)) => format!("{} or {}", spec.name, a.name),
            (Csv::Values { .. }, None) => spec.name.to_string(),
            (Csv::Marks(column), _) => column.to_string(),
        })
        .collect();
    match names.split_last() {
        Some((last, [])) => last.clone(),
        Some((last, rest)) => format!("{} and {last}", rest.join(", ")),
        None => String::new(),
    }
}

/// What separates the cells of a CSV record.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Separator {
    /// `,`
    Comma,
    /// `;`, with decimal commas allowed in the numbers.
    Semicolon,
    /// A tab.
    Tab,
}

impl Separator {
    const ALL: [Separator; 3] = [Separator::Comma, Separator::Semicolon, Separator::Tab];

    fn byte(self) -> u8 {
        match self {
            Separator::Comma => b',',
            Separator::Semicolon => b';',
            Separator::Tab => b'\t',
        }
    }

    /// Its name in the `Bpu-Ssp-Csv-Separator` response header.
    pub fn name(self) -> &'static str {
        match self {
            Separator::Comma => "comma",
            Separator::Semicolon => "semicolon",
            Separator::Tab => "tab",
        }
    }

    /// As messages show it.
    fn shown(self) -> &'static str {
        match self {
            Separator::Comma => "','",
            Separator::Semicolon => "';'",
            Separator::Tab => "tab",
        }
    }
}

/// A CSV record read: the `cycle` object and where each sample came from.
#[derive(Debug, Clone, PartialEq)]
pub struct CsvRecord {
    /// `beam_angle_deg`, `crank_angle_deg` and the optional columns, as JSON
    /// arrays.
    pub cycle: Map<String, Value>,
    /// The 1-based line of each sample.
    pub lines: Vec<usize>,
    /// The separator read from the header row.
    pub separator: Separator,
}

/// The 1-based column at fault and the header's name for it, if it has one.
type Column = Option<(usize, Option<String>)>;

/// A CSV body that cannot be read: where, what, and how it was read.
#[derive(Debug, Clone, PartialEq)]
pub struct CsvError {
    line: Option<usize>,
    column: Column,
    /// None when the file was refused before its cells were read.
    separator: Option<Separator>,
    problem: Problem,
}

/// What is wrong with a CSV body.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
enum Problem {
    #[error(
        "the CSV is empty; it needs a header row naming its columns ({}) and one sample per line",
        csv_columns().join(", ")
    )]
    Empty,
    #[error("the CSV is UTF-16 text; export it as UTF-8 (in a spreadsheet: CSV UTF-8)")]
    Utf16,
    #[error("the CSV is not UTF-8 text (at byte {byte}); export it as UTF-8 (in a spreadsheet: CSV UTF-8)")]
    NotUtf8 { byte: usize },
    #[error(
        "the header row has {} outside double quotes, so its separator is ambiguous; separate the \
         columns with one of them only, and put double quotes around a name that contains another",
        seen_list(.0)
    )]
    AmbiguousSeparator(Vec<(Separator, usize)>),
    #[error(
        "unknown column; the columns are beam_angle_deg (required), crank_angle_deg (or, without it, \
         time_s: the crank angle is then found from motor_speed_rpm, else motor_power_w with the motor's \
         nameplate, else at constant speed), displacement_m, stroke, and the channels {} (for the gearbox \
         torque and the crank angle), all optional but beam_angle_deg, in any order, and other time \
         stamps (a name starting with \"time\", ignored){}",
        channel_columns_said(),
        if *.lone { "; the header row has no ',', ';' or tab between its names" } else { "" }
    )]
    UnknownColumn { lone: bool },
    #[error("is named twice")]
    NamedTwice,
    #[error(
        "the column has no name; name it, or remove it (a separator at the end of the header row \
         makes one)"
    )]
    UnnamedColumn,
    #[error("the header row has no {0} column")]
    MissingColumn(&'static str),
    #[error("has {cells} {}, the header row has {header}{}", if *.cells == 1 { "cell" } else { "cells" }, .why.as_deref().unwrap_or(""))]
    CellCount {
        cells: usize,
        header: usize,
        /// A likely cause, starting with "; ".
        why: Option<String>,
    },
    #[error("a double-quoted cell runs on to line {to}; close its double quote on this line")]
    UnclosedQuote { to: usize },
    #[error("expected a number, got {}{}", echo(.text), .why.unwrap_or(""))]
    NotANumber {
        text: String,
        /// A likely cause, starting with "; ".
        why: Option<&'static str>,
    },
    #[error("expected up or down, got {}", echo(.0))]
    NotAStroke(String),
    #[error("the line cannot be read: {0}")]
    Unreadable(String),
}

fn seen_list(seen: &[(Separator, usize)]) -> String {
    let each: Vec<String> = seen
        .iter()
        .map(|(s, n)| match n {
            1 => format!("{} (once)", s.shown()),
            n => format!("{} ({n} times)", s.shown()),
        })
        .collect();
    each.join(" and ")
}

/// A cell as messages quote it: in double quotes, and cut when long.
fn echo(text: &str) -> String {
    const LONGEST: usize = 40;
    match text.char_indices().nth(LONGEST) {
        Some((end, _)) => format!("{:?}...", &text[..end]),
        None => format!("{text:?}"),
    }
}

impl std::fmt::Display for CsvError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match (self.line, &self.column) {
            (Some(line), Some((c, Some(name)))) => write!(f, "line {line}, column {c} ({name}): ")?,
            (Some(line), Some((c, None))) => write!(f, "line {line}, column {c}: ")?,
            (Some(line), None) => write!(f, "line {line}: ")?,
            (None, _) => {}
        }
        write!(f, "{}", self.problem)?;
        match self.separator {
            Some(Separator::Tab) => write!(f, " (read as tab-separated)"),
            Some(s) => write!(f, " (read as {}-separated)", s.shown()),
            None => Ok(()),
        }
    }
}

impl CsvError {
    /// The column at fault, as the error body's `field`.
    fn field(&self) -> Option<String> {
        match (&self.problem, &self.column) {
            (Problem::MissingColumn(name), _) => Some(name.to_string()),
            (_, Some((_, name))) => name.clone(),
            _ => None,
        }
    }
}

impl From<CsvError> for ApiError {
    fn from(e: CsvError) -> Self {
        ApiError::MalformedCsv {
            field: e.field(),
            message: e.to_string(),
        }
    }
}

/// How many of each candidate separator `line` has outside double quotes
/// (a doubled quote inside quotes toggles twice, so it needs no case).
fn separators_outside_quotes(line: &[u8]) -> [usize; 3] {
    let mut counts = [0; 3];
    let mut quoted = false;
    for &b in line {
        if b == b'"' {
            quoted = !quoted;
        } else if !quoted {
            if let Some(i) = Separator::ALL.iter().position(|s| s.byte() == b) {
                counts[i] += 1;
            }
        }
    }
    counts
}

/// Whether a line carries no cells: blank, a `#` comment, or separators
/// only (as spreadsheets export an empty row).
fn is_blank_or_comment(line: &[u8]) -> bool {
    match line.iter().position(|b| !b.is_ascii_whitespace()) {
        None => true,
        Some(s) => line[s] == b'#' || line.iter().all(|b| b.is_ascii_whitespace() || b",;".contains(b)),
    }
}

/// The first line that carries cells, with its number.
fn header_line(bytes: &[u8]) -> Option<(usize, &[u8])> {
    bytes
        .split(|&b| b == b'\n')
        .enumerate()
        .map(|(i, l)| (i + 1, l))
        .find(|(_, l)| !is_blank_or_comment(l))
}

/// The separator of the header row at `line`: the only one of `,`, `;` and
/// tab it has outside double quotes (`,` when it has none: one column).
fn detect_separator(line: usize, header: &[u8]) -> Result<Separator, CsvError> {
    let counts = separators_outside_quotes(header);
    let mut seen: Vec<(Separator, usize)> = Separator::ALL
        .into_iter()
        .zip(counts)
        .filter(|(_, n)| *n > 0)
        .collect();
    match seen.len() {
        0 => Ok(Separator::Comma),
        1 => Ok(seen[0].0),
        _ => {
            seen.sort_by_key(|(_, n)| std::cmp::Reverse(*n));
            Err(CsvError {
                line: Some(line),
                column: None,
                separator: None,
                problem: Problem::AmbiguousSeparator(seen),
            })
        }
    }
}

/// A number as the file writes it: in a `;`-separated file, one decimal
/// comma may stand for the decimal point.
fn number(text: &str, separator: Separator) -> Option<Number> {
    let parsed = if separator == Separator::Semicolon && !text.contains('.') && text.matches(',').count() == 1
    {
        text.replacen(',', ".", 1).parse::<f64>()
    } else {
        text.parse::<f64>()
    };
    parsed.ok().and_then(Number::from_f64)
}

/// A time stamp as historians export it, in seconds since the Unix epoch:
/// RFC 3339 (`2026-12-25T06:00:00.125Z`, `...+01:00`), or a date and time
/// of day without an offset (`2026-12-25 06:00:00.125`, `T` or a space
/// between them), read as UTC since only the stamps' differences count.
/// A double holds such a stamp to a quarter of a microsecond.
fn time_stamp(text: &str) -> Option<Number> {
    let at = chrono::DateTime::parse_from_rfc3339(text)
        .map(|t| t.to_utc())
        .or_else(|_| {
            ["%Y-%m-%dT%H:%M:%S%.f", "%Y-%m-%d %H:%M:%S%.f"]
                .iter()
                .find_map(|f| chrono::NaiveDateTime::parse_from_str(text, f).ok())
                .map(|t| t.and_utc())
                .ok_or(())
        })
        .ok()?;
    Number::from_f64(at.timestamp() as f64 + f64::from(at.timestamp_subsec_nanos()) * 1e-9)
}

/// Why a cell that is not a number may have been meant as one.
fn why_not_a_number(text: &str, separator: Separator) -> Option<&'static str> {
    let with_point = text.replacen(',', ".", 1);
    if text.matches(',').count() == 1 && !text.contains('.') && with_point.parse::<f64>().is_ok() {
        // Only a quoted cell of a ','-separated file, or a cell of a
        // tab-separated one, gets here.
        return Some(
            "; decimal commas are read only in a ';'-separated file: write a decimal point, \
             or export with ';' separators",
        );
    }
    let without_thousands = text.replace('.', "").replacen(',', ".", 1);
    let european = separator == Separator::Semicolon && text.contains('.') && text.contains(',');
    if european && without_thousands.parse::<f64>().is_ok() {
        return Some("; write it without thousands separators");
    }
    None
}

/// A cell pair of `cells` that may be one number split at its decimal
/// comma (`12`, `5` of `12,5`; a time stamp's `08:00:00`, `120Z` too), as
/// the file wrote it, when such pairs account for every cell beyond the
/// header's `header`. Numbers are shown before time stamps.
fn split_decimal_comma(cells: &csv::StringRecord, header: usize) -> Option<String> {
    let cells: Vec<&str> = cells.iter().collect();
    // A line that writes decimal points does not write decimal commas.
    if cells.iter().any(|c| c.contains('.')) {
        return None;
    }
    let ends_in_digit = |s: &str| s.bytes().last().is_some_and(|b| b.is_ascii_digit());
    let starts_with_digit = |s: &str| s.bytes().next().is_some_and(|b| b.is_ascii_digit());
    let number = |s: &str| {
        let digits = s.strip_prefix(['-', '+']).unwrap_or(s);
        !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit())
    };
    let (mut pairs, mut shown, mut i) = (Vec::new(), None, 0);
    while i + 1 < cells.len() {
        let (a, b) = (cells[i], cells[i + 1]);
        if ends_in_digit(a) && starts_with_digit(b) {
            if number(a) && number(b) {
                shown.get_or_insert((a, b));
            }
            pairs.push((a, b));
            i += 2;
        } else {
            i += 1;
        }
    }
    if pairs.len() < cells.len() - header {
        return None;
    }
    shown.or(pairs.first().copied()).map(|(a, b)| format!("{a},{b}"))
}

/// Why a line has another number of cells than the header row.
fn why_cell_count(
    raw: &str,
    cells: &csv::StringRecord,
    header: usize,
    separator: Separator,
) -> Option<String> {
    if separator == Separator::Comma && cells.len() > header {
        if let Some(split) = split_decimal_comma(cells, header) {
            return Some(format!(
                "; if its numbers have decimal commas ({split:?}), a ','-separated file splits each \
                 into two cells: export with ';' separators, or with decimal points"
            ));
        }
    }
    let counts = separators_outside_quotes(raw.as_bytes());
    let own = Separator::ALL.iter().position(|s| *s == separator)?;
    if counts[own] == 0 {
        let other = Separator::ALL
            .into_iter()
            .zip(counts)
            .find(|(_, n)| *n > 0)
            .map(|(s, _)| s)?;
        return Some(format!(
            "; the line is separated by {} and the header row by {}: separate them alike",
            other.shown(),
            separator.shown()
        ));
    }
    None
}

/// The offset in `raw` of the first byte of the record the `csv` reader
/// read from it: its reader starts a record where the last one ended,
/// before the empty lines and `#` comment lines it skips.
fn record_start(raw: &str) -> usize {
    let bytes = raw.as_bytes();
    let mut at = 0;
    while at < bytes.len() {
        match bytes[at] {
            b'\r' | b'\n' => at += 1,
            b'#' => {
                at = bytes[at..]
                    .iter()
                    .position(|&b| b == b'\n')
                    .map_or(bytes.len(), |i| at + i + 1)
            }
            _ => break,
        }
    }
    at
}

/// Line numbers of byte offsets, which come in increasing order.
struct Lines<'a> {
    text: &'a [u8],
    at: usize,
    line: usize,
}

impl Lines<'_> {
    fn of(&mut self, offset: usize) -> usize {
        let offset = offset.min(self.text.len());
        self.line += self.text[self.at..offset].iter().filter(|&&b| b == b'\n').count();
        self.at = offset;
        self.line
    }
}

/// The header row: each column's name and the cycle field it fills (None:
/// a time stamp, ignored).
struct Header {
    names: Vec<String>,
    fields: Vec<Option<&'static str>>,
}

impl Header {
    /// The header row's columns, or the column at fault and why.
    fn read(record: &csv::StringRecord, separator: Separator) -> Result<Header, (Column, Problem)> {
        let names: Vec<String> = record.iter().map(str::to_string).collect();
        let columns = csv_columns();
        let mut fields: Vec<Option<&'static str>> = Vec::with_capacity(names.len());
        for (i, name) in names.iter().enumerate() {
            let at = || Some((i + 1, Some(name.clone())));
            if name.is_empty() {
                return Err((Some((i + 1, None)), Problem::UnnamedColumn));
            }
            let known = columns.iter().find(|c| *c == name).copied();
            if known.is_none() && !is_time_stamp(name) {
                // One name and no separator: the columns are separated by
                // something else (spaces, `|`).
                let lone = names.len() == 1 && separator == Separator::Comma;
                return Err((at(), Problem::UnknownColumn { lone }));
            }
            if known.is_some() && fields.contains(&known) {
                return Err((at(), Problem::NamedTwice));
            }
            fields.push(known);
        }
        // Without a crank-angle column the crank angle is found from the
        // times (and the motor's channels), which the conversion of the
        // cycle asks for.
        if !fields.contains(&Some("beam_angle_deg")) {
            return Err((None, Problem::MissingColumn("beam_angle_deg")));
        }
        let crank_measured = fields.contains(&Some("crank_angle_deg"));
        // A channel read only beside others (times serve the load's torque
        // and the crank angle) is, without any of their columns, a time
        // stamp like any other, ignored (as every build before the load
        // columns read it, whatever it holds) unless the record has no
        // crank angle.
        for spec in channels::table() {
            let Csv::Values { only_with } = spec.csv else {
                continue;
            };
            if only_with.is_empty() || !crank_measured {
                continue;
            }
            let with = only_with.iter().filter_map(|o| channels::spec(o)).any(|o| {
                let names: Vec<&str> = match o.csv {
                    Csv::Marks(column) => vec![column],
                    Csv::Values { .. } => std::iter::once(o.name)
                        .chain(o.alternative.map(|a| a.name))
                        .collect(),
                };
                names.iter().any(|n| fields.contains(&Some(n)))
            });
            if !with {
                for f in fields.iter_mut().filter(|f| **f == Some(spec.name)) {
                    *f = None;
                }
            }
        }
        Ok(Header { names, fields })
    }
}

/// Whether the column `name`, which is none of [`CSV_COLUMNS`], is a time
/// stamp to ignore: its name starts with `time` in any case (`Time`,
/// `Timestamp`, `TIME_UTC`, as loggers and spreadsheets name them). A
/// `time_s` in another case is not one: with a load column it would drop
/// the times silently, so it is refused as unknown.
fn is_time_stamp(name: &str) -> bool {
    let lower = name.to_ascii_lowercase();
    lower.starts_with("time") && lower != "time_s"
}

const UTF8_BOM: &[u8] = b"\xef\xbb\xbf";

/// The record of a CSV body: a header row naming the columns in any order,
/// then one sample per line. Empty lines (also those of separators only,
/// as spreadsheets export empty rows) and lines starting with `#` are
/// skipped; columns whose name starts with `time` in any case, other than
/// `time_s` (time stamps in other forms, which the method does not need),
/// are ignored.
pub fn read(bytes: &[u8]) -> Result<CsvRecord, CsvError> {
    let refused = |problem| CsvError {
        line: None,
        column: None,
        separator: None,
        problem,
    };
    if bytes.starts_with(b"\xff\xfe") || bytes.starts_with(b"\xfe\xff") {
        return Err(refused(Problem::Utf16));
    }
    let bytes = bytes.strip_prefix(UTF8_BOM).unwrap_or(bytes);
    let Some((header_at, header)) = header_line(bytes) else {
        return Err(refused(Problem::Empty));
    };
    let separator = detect_separator(header_at, header)?;
    let text = std::str::from_utf8(bytes).map_err(|e| {
        let byte = e.valid_up_to();
        CsvError {
            line: Some(1 + bytes[..byte].iter().filter(|&&b| b == b'\n').count()),
            column: None,
            separator: Some(separator),
            problem: Problem::NotUtf8 { byte },
        }
    })?;
    let error = |line, column, problem| CsvError {
        line: Some(line),
        column,
        separator: Some(separator),
        problem,
    };

    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .delimiter(separator.byte())
        .from_reader(text.as_bytes());
    let mut lines = Lines {
        text: text.as_bytes(),
        at: 0,
        line: 1,
    };
    let mut record = csv::StringRecord::new();
    let mut header: Option<Header> = None;
    let mut values: Vec<Vec<Value>> = Vec::new();
    let mut sample_lines = Vec::new();
    loop {
        let from = reader.position().byte() as usize;
        match reader.read_record(&mut record) {
            Ok(true) => {}
            Ok(false) => break,
            // The text is UTF-8 and in memory: the reader has nothing else
            // to fail on, but should it, the client hears where.
            Err(e) => {
                let line = lines.of(from + record_start(&text[from..]));
                return Err(error(line, None, Problem::Unreadable(e.to_string())));
            }
        }
        let to = (reader.position().byte() as usize).min(text.len());
        let start = from + record_start(&text[from..to]);
        let raw = &text[start..to];
        let line = lines.of(start);
        if record.iter().all(str::is_empty) || raw.trim_start().starts_with('#') {
            continue;
        }
        if let Some(c) = record.iter().position(|cell| cell.contains('\n')) {
            let end = line + raw.trim_end().matches('\n').count();
            let name = header.as_ref().and_then(|h| h.names.get(c).cloned());
            return Err(error(
                line,
                Some((c + 1, name)),
                Problem::UnclosedQuote { to: end },
            ));
        }
        let Some(h) = &header else {
            let read =
                Header::read(&record, separator).map_err(|(column, problem)| error(line, column, problem))?;
            values = vec![Vec::new(); read.fields.len()];
            header = Some(read);
            continue;
        };
        if record.len() != h.fields.len() {
            let why = why_cell_count(raw, &record, h.fields.len(), separator);
            let problem = Problem::CellCount {
                cells: record.len(),
                header: h.fields.len(),
                why,
            };
            return Err(error(line, None, problem));
        }
        for (c, (text, field)) in record.iter().zip(&h.fields).enumerate() {
            let Some(name) = field else { continue };
            let at = Some((c + 1, Some(name.to_string())));
            let value = if *name == "stroke" {
                match text {
                    "up" | "down" => Value::String(text.to_string()),
                    _ => return Err(error(line, at, Problem::NotAStroke(text.to_string()))),
                }
            } else {
                let read = match *name {
                    "time_s" => number(text, separator).or_else(|| time_stamp(text)),
                    _ => number(text, separator),
                };
                match read {
                    Some(n) => Value::Number(n),
                    None => {
                        let why = why_not_a_number(text, separator).or((*name == "time_s").then_some(
                            "; time_s takes seconds or a time stamp such as 2026-12-25T06:00:00.125Z",
                        ));
                        let text = text.to_string();
                        return Err(error(line, at, Problem::NotANumber { text, why }));
                    }
                }
            };
            values[c].push(value);
        }
        sample_lines.push(line);
    }
    let Some(Header { fields: columns, .. }) = header else {
        return Err(refused(Problem::Empty));
    };
    let mut cycle = Map::new();
    for (column, v) in columns.iter().zip(values) {
        if let Some(name) = column {
            cycle.insert(name.to_string(), Value::Array(v));
        }
    }
    // A channel of events written as marks is the times at which a run of
    // marked samples begins: a controller that logs the switch's state
    // marks every sample while the crank arm passes it, and that is one
    // firing, where the state rose. A run already under way at the first
    // sample rose before the record, at a time it does not hold, unless it
    // is that one sample.
    for spec in channels::table() {
        let Csv::Marks(column) = spec.csv else { continue };
        let Some(Value::Array(marks)) = cycle.remove(column) else {
            continue;
        };
        let Some(Value::Array(times)) = cycle.get("time_s") else {
            return Err(refused(Problem::MissingColumn("time_s")));
        };
        // The channel's times count from the first time stamp.
        let first = times.first().and_then(Value::as_f64).unwrap_or(0.0);
        let marked = marked_samples(&marks);
        let rises = |i: usize| match i {
            0 => marked[0] && !marked.get(1).copied().unwrap_or(false),
            _ => marked[i] && !marked[i - 1],
        };
        let fired = times
            .iter()
            .enumerate()
            .filter(|(i, _)| *i < marked.len() && rises(*i))
            .map(|(_, t)| {
                t.as_f64()
                    .map_or_else(|| t.clone(), |t| serde_json::json!(t - first))
            })
            .collect();
        cycle.insert(spec.name.to_string(), Value::Array(fired));
    }
    Ok(CsvRecord {
        cycle,
        lines: sample_lines,
        separator,
    })
}

/// The samples a marks column marks: those on the side of the midpoint of
/// its lowest and highest values that holds fewer samples, above it when
/// both hold as many. A 0/1 column, a 0/5 or 0/24 V log of the switch's
/// contact and an analog input's noisy voltage are then read alike, where
/// "any number but 0" would read a noisy low level as marked throughout
/// and so as no firing at all; and a normally closed switch, which reads
/// high but while the crank arm passes, fires where it opens, since a
/// once-per-turn switch is tripped for a few degrees of the turn. A column
/// of one value marks nothing.
fn marked_samples(marks: &[Value]) -> Vec<bool> {
    let values: Vec<f64> = marks.iter().map(|m| m.as_f64().unwrap_or(f64::NAN)).collect();
    let (lo, hi) = values
        .iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    let midpoint = lo + 0.5 * (hi - lo);
    let above: Vec<bool> = values.iter().map(|&v| lo < hi && v > midpoint).collect();
    let high = above.iter().filter(|a| **a).count();
    let low = values.iter().filter(|v| v.is_finite() && **v <= midpoint).count();
    if high > low {
        values.iter().map(|&v| v.is_finite() && v <= midpoint).collect()
    } else {
        above
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn csv_error(text: &str) -> (Option<String>, String) {
        let e = read(text.as_bytes()).unwrap_err();
        (e.field(), e.to_string())
    }

    #[test]
    fn columns_come_in_any_order_with_time_stamps_and_comments_skipped() {
        let text = "\u{feff}# exported from the historian\r\ntime,crank_angle_deg,\"beam_angle_deg\"\r\n\
                    2026-01-01T00:00:00Z,10,1.5\r\n\r\n2026-01-01T00:00:01Z,20.5,-2\r\n";
        let record = read(text.as_bytes()).unwrap();
        assert_eq!(record.cycle["crank_angle_deg"], json!([10.0, 20.5]));
        assert_eq!(record.cycle["beam_angle_deg"], json!([1.5, -2.0]));
        assert_eq!(record.lines, vec![3, 5]);
        assert!(!record.cycle.contains_key("time"));
        assert_eq!(record.separator, Separator::Comma);
    }

    #[test]
    fn a_time_s_column_of_historian_time_stamps_is_read_as_seconds_since_the_epoch() {
        let text = "time_s,beam_angle_deg\n2026-12-25T06:00:00Z,1\n2026-12-25T07:00:00.25+01:00,2\n\
                    2026-12-25 06:00:00.5,3\n2026-12-25T06:00:01.125,4\n1798178401.5,5\n";
        let record = read(text.as_bytes()).unwrap();
        let t: Vec<f64> = serde_json::from_value(record.cycle["time_s"].clone()).unwrap();
        // 2026-12-25T06:00:00Z is 1,798,178,400 s after the epoch.
        let since: Vec<f64> = t.iter().map(|v| v - 1_798_178_400.0).collect();
        for (got, want) in since.iter().zip([0.0, 0.25, 0.5, 1.125, 1.5]) {
            assert!((got - want).abs() < 1e-6, "{since:?}");
        }
        // Another column takes numbers only.
        let (field, message) =
            csv_error("time_s,beam_angle_deg\n2026-12-25T06:00:00Z,2026-12-25T06:00:00Z\n");
        assert_eq!(field.as_deref(), Some("beam_angle_deg"), "{message}");
    }

    #[test]
    fn a_switch_column_logged_as_its_state_fires_once_where_each_run_of_marks_begins() {
        // The run of four marks under way at the first sample rose before
        // the record; the single mark at 0.6 s is one firing. Then, in
        // volts, a mark at the first sample alone and a run of two from
        // 0.2 s are one firing each.
        let text = "time_s,beam_angle_deg,crank_switch\n10.0,1,1\n10.1,2,1\n10.2,3,1\n10.3,4,1\n10.4,5,0\n\
                    10.5,6,0\n10.6,7,1\n10.7,8,0\n10.8,9,0\n10.9,10,0\n11.0,11,0\n11.1,12,0\n";
        let record = read(text.as_bytes()).unwrap();
        let fired: Vec<f64> = record.cycle["crank_switch_times_s"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(fired.len(), 1, "{fired:?}");
        assert!((fired[0] - 0.6).abs() < 1e-9, "{fired:?}");
        let text = "time_s,beam_angle_deg,crank_switch\n10.0,1,5\n10.1,2,0\n10.2,3,5\n10.3,4,5\n10.4,5,0\n\
                    10.5,6,0\n10.6,7,0\n10.7,8,0\n";
        let record = read(text.as_bytes()).unwrap();
        assert_eq!(record.cycle["crank_switch_times_s"].as_array().unwrap().len(), 2);
    }

    #[test]
    fn a_switch_logged_as_a_noisy_voltage_or_normally_closed_fires_where_it_is_tripped() {
        // An analog input reads 0.1 to 0.3 V while the contact is open and
        // 4.8 to 5.1 V while the crank arm passes: one firing, at 10.3 s,
        // where any number but 0 would have marked every sample.
        let text = "time_s,beam_angle_deg,crank_switch\n10.0,1,0.21\n10.1,2,0.13\n10.2,3,0.28\n\
                    10.3,4,4.93\n10.4,5,5.06\n10.5,6,0.19\n10.6,7,0.24\n";
        let record = read(text.as_bytes()).unwrap();
        let fired = record.cycle["crank_switch_times_s"].as_array().unwrap();
        assert_eq!(fired.len(), 1, "{fired:?}");
        assert!((fired[0].as_f64().unwrap() - 0.3).abs() < 1e-9, "{fired:?}");
        // A normally closed switch reads high but while the arm passes: it
        // fires where it opens, at 10.3 s.
        let text = "time_s,beam_angle_deg,crank_switch\n10.0,1,1\n10.1,2,1\n10.2,3,1\n10.3,4,0\n10.4,5,0\n\
                    10.5,6,1\n10.6,7,1\n";
        let record = read(text.as_bytes()).unwrap();
        let fired = record.cycle["crank_switch_times_s"].as_array().unwrap();
        assert_eq!(fired.len(), 1, "{fired:?}");
        assert!((fired[0].as_f64().unwrap() - 0.3).abs() < 1e-9, "{fired:?}");
        // A column of one level, on or off, marks no firing.
        for level in ["0", "1", "4.9"] {
            let text = format!(
                "time_s,beam_angle_deg,crank_switch\n10.0,1,{level}\n10.1,2,{level}\n10.2,3,{level}\n"
            );
            let record = read(text.as_bytes()).unwrap();
            assert_eq!(record.cycle["crank_switch_times_s"], json!([]), "{level}");
        }
    }

    proptest::proptest! {
        // Fixed seed and no persistence: the same cases on every run and
        // machine.
        #![proptest_config(proptest::test_runner::Config {
            cases: 256,
            rng_seed: proptest::test_runner::RngSeed::Fixed(0x5171_c4ed),
            failure_persistence: None,
            ..proptest::test_runner::Config::default()
        })]

        /// Whatever levels a switch's state is logged at, with an analog
        /// input's noise of up to a fifth of its swing, and whichever its
        /// polarity, its firings are those of the same state logged 0/1.
        #[test]
        fn a_switch_s_firings_do_not_depend_on_its_levels_noise_or_polarity(
            tripped in proptest::collection::vec(proptest::bool::weighted(0.2), 2..60),
            low in -30.0f64..30.0,
            swing in 0.5f64..30.0,
            noise in proptest::collection::vec(-1.0f64..1.0, 60),
            amplitude in 0.0f64..0.2,
            closed in proptest::bool::ANY,
        ) {
            let trips = tripped.iter().filter(|t| **t).count();
            // A once-per-turn switch is tripped for the lesser part of the
            // record, and at least once.
            proptest::prop_assume!(trips > 0 && 2 * trips < tripped.len());
            let csv = |cell: &dyn Fn(usize, bool) -> String| {
                let mut text = String::from("time_s,beam_angle_deg,crank_switch\n");
                for (i, t) in tripped.iter().enumerate() {
                    text.push_str(&format!("{:.1},{i},{}\n", 10.0 + 0.1 * i as f64, cell(i, *t)));
                }
                read(text.as_bytes()).unwrap().cycle["crank_switch_times_s"].clone()
            };
            let plain = csv(&|_, t| if t { "1".into() } else { "0".into() });
            let logged = csv(&|i, t| {
                let high = t != closed;
                let level = if high { low + swing } else { low };
                format!("{:.9}", level + amplitude * swing * noise[i])
            });
            proptest::prop_assert_eq!(plain, logged);
        }
    }

    #[test]
    fn a_bad_cell_is_named_by_its_line_and_column() {
        let (field, message) = csv_error("beam_angle_deg,crank_angle_deg\n1,2\n3,abc\n");
        assert_eq!(field.as_deref(), Some("crank_angle_deg"));
        assert_eq!(
            message,
            "line 3, column 2 (crank_angle_deg): expected a number, got \"abc\" (read as ','-separated)"
        );
        let (_, message) = csv_error("beam_angle_deg,crank_angle_deg\n1.5,2,3\n");
        assert_eq!(
            message,
            "line 2: has 3 cells, the header row has 2 (read as ','-separated)"
        );
        let (field, message) = csv_error("beam_angle_deg,crank,crank_angle_deg\n");
        assert_eq!(field.as_deref(), Some("crank"));
        assert!(
            message.starts_with("line 1, column 2 (crank): unknown column"),
            "{message}"
        );
        let (_, message) = csv_error("beam_angle_deg crank_angle_deg\n1 2\n");
        assert!(
            message.contains(
                "; the header row has no ',', ';' or tab between its names (read as ','-separated)"
            ),
            "{message}"
        );
        let (field, message) = csv_error("beam_angle_deg;crank_angle_deg;\n1;2;\n");
        assert_eq!(field, None);
        assert!(
            message.starts_with("line 1, column 3: the column has no name; name it, or remove it"),
            "{message}"
        );
        let (field, _) = csv_error("crank_angle_deg\n1\n");
        assert_eq!(field.as_deref(), Some("beam_angle_deg"));
        // Without a crank-angle column the record is read; the cycle's
        // conversion asks for the times that would find it.
        assert!(read(b"beam_angle_deg\n1\n").is_ok());
        assert!(csv_error("").1.contains("empty"));
        assert!(csv_error("beam_angle_deg,crank_angle_deg,stroke\n1,2,sideways\n")
            .1
            .contains("up or down"));
        assert!(csv_error("beam_angle_deg,crank_angle_deg\n1,NaN\n")
            .1
            .contains("expected a number"));
    }

    #[test]
    fn lines_are_counted_past_comments_blank_lines_and_quoted_line_breaks() {
        let text = "# one\n\n  # indented\n;;\ntime;beam_angle_deg;crank_angle_deg\n\
                    \"a;b\";1;2\n   \n;;\n# two\nx;3;4\n";
        let record = read(text.as_bytes()).unwrap();
        assert_eq!(record.separator, Separator::Semicolon);
        assert_eq!(record.lines, vec![6, 10]);
        assert_eq!(record.cycle["beam_angle_deg"], json!([1.0, 3.0]));
    }

    #[test]
    fn a_semicolon_file_reads_decimal_commas_and_points_but_not_thousands() {
        let record = read(b"beam_angle_deg;crank_angle_deg\n12,5;-0,25\n1.5;,5\n").unwrap();
        assert_eq!(record.cycle["beam_angle_deg"], json!([12.5, 1.5]));
        assert_eq!(record.cycle["crank_angle_deg"], json!([-0.25, 0.5]));
        let (_, message) = csv_error("beam_angle_deg;crank_angle_deg\n1.234,5;2\n");
        assert_eq!(
            message,
            "line 2, column 1 (beam_angle_deg): expected a number, got \"1.234,5\"; \
             write it without thousands separators (read as ';'-separated)"
        );
    }

    #[test]
    fn a_tab_file_is_read_and_says_so() {
        let record = read(b"beam_angle_deg\tcrank_angle_deg\n1.5\t2\n").unwrap();
        assert_eq!(record.separator, Separator::Tab);
        let (_, message) = csv_error("beam_angle_deg\tcrank_angle_deg\n1,5\t2\n");
        assert!(message.ends_with("(read as tab-separated)"), "{message}");
        assert!(
            message.contains("decimal commas are read only in a ';'-separated file"),
            "{message}"
        );
    }

    #[test]
    fn a_header_with_two_separators_is_refused_naming_both() {
        let (field, message) = csv_error("# export\ntime, UTC;beam_angle_deg;crank_angle_deg\n");
        assert_eq!(field, None);
        assert_eq!(
            message,
            "line 2: the header row has ';' (2 times) and ',' (once) outside double quotes, so its \
             separator is ambiguous; separate the columns with one of them only, and put double \
             quotes around a name that contains another"
        );
        // Inside double quotes a separator is part of the name.
        let record = read(b"\"time, UTC\";beam_angle_deg;crank_angle_deg\n1;2,5;3\n").unwrap();
        assert_eq!(record.cycle["beam_angle_deg"], json!([2.5]));
    }

    #[test]
    fn a_comma_file_split_at_decimal_commas_says_so() {
        let (_, message) = csv_error("beam_angle_deg,crank_angle_deg\n13,702,32,5\n");
        assert_eq!(
            message,
            "line 2: has 4 cells, the header row has 2; if its numbers have decimal commas \
             (\"13,702\"), a ','-separated file splits each into two cells: export with ';' \
             separators, or with decimal points (read as ','-separated)"
        );
        // Whole numbers alone may be that too; a line with decimal points is not.
        let (_, message) = csv_error("beam_angle_deg,crank_angle_deg\n1,2,3\n");
        assert!(message.contains("(\"1,2\")"), "{message}");
        let (_, message) = csv_error("time,beam_angle_deg,crank_angle_deg\n1,2.5,3,4\n");
        assert_eq!(
            message,
            "line 2: has 4 cells, the header row has 3 (read as ','-separated)"
        );
        let (_, message) = csv_error("beam_angle_deg,crank_angle_deg\n1;2\n");
        assert!(
            message.contains("the line is separated by ';' and the header row by ','"),
            "{message}"
        );
    }

    #[test]
    fn an_unclosed_quote_is_named_where_it_opens() {
        let (field, message) = csv_error("time,beam_angle_deg,crank_angle_deg\n\"08:00,1,2\n08:01,3,4\n");
        assert_eq!(field.as_deref(), Some("time"));
        assert_eq!(
            message,
            "line 2, column 1 (time): a double-quoted cell runs on to line 3; close its double \
             quote on this line (read as ','-separated)"
        );
    }

    #[test]
    fn text_that_is_not_utf8_is_refused_with_what_to_do() {
        let e = read(b"beam_angle_deg,crank_angle_deg\n1\xb0,2\n").unwrap_err();
        assert_eq!(
            e.to_string(),
            "line 2: the CSV is not UTF-8 text (at byte 32); export it as UTF-8 (in a spreadsheet: \
             CSV UTF-8) (read as ','-separated)"
        );
        let e = read(b"\xff\xfeb\x00").unwrap_err();
        assert!(e.to_string().starts_with("the CSV is UTF-16 text"), "{e}");
    }

    #[test]
    fn any_text_is_read_or_refused_with_a_message_never_a_panic() {
        use rand::{Rng, SeedableRng};
        let pieces: [&[u8]; 16] = [
            b",",
            b";",
            b"\t",
            b"\"",
            b"\r",
            b"\n",
            b"#",
            b" ",
            b"12",
            b",5",
            b"time",
            b"beam_angle_deg",
            b"crank_angle_deg",
            b"stroke",
            b"\xef\xbb\xbf",
            b"\xb0",
        ];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
        for _ in 0..5000 {
            let n = rng.random_range(0..40);
            let text: Vec<u8> = (0..n)
                .flat_map(|_| pieces[rng.random_range(0..pieces.len())].iter().copied())
                .collect();
            match read(&text) {
                Ok(record) => {
                    let lines = text.split(|&b| b == b'\n').count();
                    assert!(record.lines.iter().all(|&l| l >= 2 && l <= lines), "{text:?}");
                }
                Err(e) => {
                    let m = e.to_string();
                    assert!(
                        m.starts_with("line ") || m.starts_with("the CSV is "),
                        "{m} from {text:?}"
                    );
                }
            }
        }
    }
}
