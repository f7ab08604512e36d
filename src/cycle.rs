//! Drive cycles: speed–time schedules the simulated driver follows.
//!
//! # File format
//!
//! A cycle is a CSV file with a header row naming two columns, in any order:
//!
//! * `time_s`: time in seconds, `>= 0` and strictly increasing (any start time is accepted);
//! * exactly one speed column: `speed_kmh` (km/h), `speed_mps` (m/s) or `speed_mph`
//!   (international miles per hour), never negative.
//!
//! ```text
//! time_s,speed_kmh
//! 0,0.0
//! 1,3.1
//! ```
//!
//! Cells are trimmed of surrounding whitespace, a UTF-8 byte-order mark is tolerated and blank
//! lines are skipped. Anything else is an [`Error::Csv`] naming the file, the line as an editor
//! shows it (the header is line 1) and the column: an unknown, missing, repeated or extra
//! column, a row with the wrong number of cells, a cell that is not a finite number, a negative
//! speed or time, a time that does not strictly increase, fewer than 2 data rows. Nothing is
//! guessed or silently fixed.
//!
//! # Units
//!
//! Speeds are converted to m/s on loading (through [`crate::units`]); inside, everything is SI
//! (s, m, m/s, m/s²). [`CycleSummary`] reports km and km/h for people.
//!
//! # Distances
//!
//! Samples are joined by straight lines: [`Cycle::speed_at`] interpolates linearly and
//! [`Cycle::distance_m`] integrates with the trapezoidal rule, the convention the distances in
//! `data/cycles/SOURCES.md` were computed with.
//!
//! # Embedded cycles
//!
//! The cycles in `data/cycles/` are compiled into the binary; see [`EMBEDDED`] and
//! [`Cycle::embedded`]. Their sources and checks are listed in `data/cycles/SOURCES.md`.

use std::path::Path;

use serde::Serialize;

use crate::config::short;
use crate::error::{Error, Result};
use crate::units::{kmh_to_mps, mph_to_mps, mps_to_kmh};

/// Names of the embedded cycles, in the order they are listed to users.
pub const EMBEDDED: &[&str] = &["wltc3b", "wltc3a", "nedc", "ftp75", "udds", "hwfet", "us06"];

/// CSV text of the embedded cycle `name` (one of [`EMBEDDED`]).
fn embedded_text(name: &str) -> Option<&'static str> {
    Some(match name {
        "wltc3b" => include_str!("../data/cycles/wltc3b.csv"),
        "wltc3a" => include_str!("../data/cycles/wltc3a.csv"),
        "nedc" => include_str!("../data/cycles/nedc.csv"),
        "ftp75" => include_str!("../data/cycles/ftp75.csv"),
        "udds" => include_str!("../data/cycles/udds.csv"),
        "hwfet" => include_str!("../data/cycles/hwfet.csv"),
        "us06" => include_str!("../data/cycles/us06.csv"),
        _ => return None,
    })
}

/// The time column's name.
const TIME_COLUMN: &str = "time_s";

/// A conversion of a speed column's unit to m/s.
type ToMps = fn(f64) -> f64;

/// Accepted speed columns and their conversion to m/s.
const SPEED_COLUMNS: &[(&str, ToMps)] = &[
    ("speed_kmh", kmh_to_mps),
    ("speed_mps", identity),
    ("speed_mph", mph_to_mps),
];

fn identity(x: f64) -> f64 {
    x
}

/// A drive cycle: speed samples (m/s) at strictly increasing times (s), joined linearly.
///
/// Always holds at least 2 samples, finite, with times `>= 0` strictly increasing and speeds
/// `>= 0`.
#[derive(Debug, Clone, PartialEq)]
pub struct Cycle {
    name: String,
    time_s: Vec<f64>,
    speed_mps: Vec<f64>,
    /// Sample spacing when all samples are (within [`crate::table::UNIFORM_TOL`]) equally spaced, for an
    /// O(1) lookup in [`Cycle::speed_at`].
    uniform_dt: Option<f64>,
}

/// A cycle's headline numbers, in the units people quote them in.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CycleSummary {
    /// The cycle's name (an embedded name or the CSV file's stem).
    pub name: String,
    /// Time from the first to the last sample, s.
    pub duration_s: f64,
    /// Distance covered by the trapezoidal rule over the samples, km.
    pub distance_km: f64,
    /// Highest sample speed, km/h.
    pub max_speed_kmh: f64,
    /// Mean speed, distance over duration (stops included), km/h.
    pub mean_speed_kmh: f64,
}

impl Cycle {
    /// A cycle from samples already in SI units (s, m/s), checked as a file would be.
    ///
    /// Errors are [`Error::Invalid`] with `file` = `name` and `key` = the offending field.
    pub fn new(name: impl Into<String>, time_s: Vec<f64>, speed_mps: Vec<f64>) -> Result<Cycle> {
        let name = name.into();
        let bad = |key: &str, message: String| Error::invalid(&name, key, message);
        if time_s.len() != speed_mps.len() {
            return Err(bad(
                "speed_mps",
                format!(
                    "{} speeds for {} times; they must pair up",
                    speed_mps.len(),
                    time_s.len()
                ),
            ));
        }
        if time_s.len() < 2 {
            return Err(bad(
                "time_s",
                format!("the cycle needs at least 2 rows, found {}", time_s.len()),
            ));
        }
        for (i, (&t, &v)) in time_s.iter().zip(&speed_mps).enumerate() {
            if !t.is_finite() {
                return Err(bad("time_s", format!("sample {i}: time {} is not finite", short(t))));
            }
            if !v.is_finite() {
                return Err(bad(
                    "speed_mps",
                    format!("sample {i}: speed {} is not finite", short(v)),
                ));
            }
            if t < 0.0 {
                return Err(bad("time_s", format!("sample {i}: negative time {}", short(t))));
            }
            if v < 0.0 {
                return Err(bad("speed_mps", format!("sample {i}: negative speed {}", short(v))));
            }
            if v > MAX_CYCLE_SPEED_MPS {
                return Err(bad(
                    "speed_mps",
                    format!(
                        "sample {i}: speed {} m/s above {MAX_CYCLE_SPEED_MPS} m/s (500 km/h: no road vehicle)",
                        short(v)
                    ),
                ));
            }
            if t - time_s[0] > MAX_CYCLE_DURATION_S {
                return Err(bad(
                    "time_s",
                    format!(
                        "sample {i}: time {} s is more than {MAX_CYCLE_DURATION_S} s (one week) after the first sample",
                        short(t)
                    ),
                ));
            }
            if i > 0 {
                let prev = time_s[i - 1];
                if t == prev {
                    return Err(bad("time_s", format!("sample {i}: duplicated time {}", short(t))));
                }
                if t < prev {
                    return Err(bad(
                        "time_s",
                        format!(
                            "sample {i}: time {} is before the previous time {}",
                            short(t),
                            short(prev)
                        ),
                    ));
                }
            }
        }
        Ok(Self::from_checked(name, time_s, speed_mps))
    }

    /// Builds a cycle from samples that have been checked.
    fn from_checked(name: String, time_s: Vec<f64>, speed_mps: Vec<f64>) -> Cycle {
        let uniform_dt = crate::table::uniform_step(&time_s);
        Cycle {
            name,
            time_s,
            speed_mps,
            uniform_dt,
        }
    }

    /// One of the [`EMBEDDED`] cycles, by its exact name.
    pub fn embedded(name: &str) -> Result<Cycle> {
        let text = embedded_text(name).ok_or_else(|| unknown(name))?;
        Self::from_csv_str(text, &format!("data/cycles/{name}.csv"))
    }

    /// Parses cycle CSV `text`; `file_name` is used in error messages and its file stem becomes
    /// the cycle's name.
    pub fn from_csv_str(text: &str, file_name: &str) -> Result<Cycle> {
        parse_csv(text, file_name)
    }

    /// Reads and parses a cycle CSV file; the cycle is named after the file stem.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Cycle> {
        let path = path.as_ref();
        let text = crate::input::read_text(path)?;
        Self::from_csv_str(&text, &path.display().to_string())
    }

    /// A cycle as named on a command line: an embedded cycle's name (case-insensitive), else a
    /// path ending in `.csv` or naming an existing file, else an [`Error::Unknown`].
    pub fn load(arg: &str) -> Result<Cycle> {
        if let Some(name) = EMBEDDED.iter().find(|n| n.eq_ignore_ascii_case(arg)) {
            return Self::embedded(name);
        }
        let path = Path::new(arg);
        let is_csv = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv"));
        if is_csv || path.exists() {
            return Self::from_file(path);
        }
        Err(unknown(arg))
    }

    /// The cycle's name (embedded name or file stem).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Sample times, s, strictly increasing.
    pub fn time_s(&self) -> &[f64] {
        &self.time_s
    }

    /// Sample speeds, m/s, one per time.
    pub fn speed_mps(&self) -> &[f64] {
        &self.speed_mps
    }

    /// Time from the first to the last sample, s.
    pub fn duration_s(&self) -> f64 {
        self.time_s[self.time_s.len() - 1] - self.time_s[0]
    }

    /// Distance covered, m, by the trapezoidal rule over the samples.
    pub fn distance_m(&self) -> f64 {
        self.time_s
            .windows(2)
            .zip(self.speed_mps.windows(2))
            .map(|(t, v)| 0.5 * (v[0] + v[1]) * (t[1] - t[0]))
            .sum()
    }

    /// Highest sample speed, m/s.
    pub fn max_speed_mps(&self) -> f64 {
        self.speed_mps.iter().copied().fold(0.0, f64::max)
    }

    /// Mean speed, m/s: distance over duration (stops included).
    pub fn mean_speed_mps(&self) -> f64 {
        self.distance_m() / self.duration_s()
    }

    /// Index `i` of the segment `[t_i, t_{i+1}]` to use for time `t`, `0 <= i <= n - 2`, for a
    /// `t` within the cycle (the caller clamps).
    fn segment(&self, t: f64) -> usize {
        crate::table::segment(&self.time_s, self.uniform_dt, t)
    }

    /// Speed at time `t`, m/s, interpolated linearly between samples and held at the first
    /// (last) sample before (after) the cycle. O(1) for uniformly spaced samples, else a binary
    /// search.
    pub fn speed_at(&self, t: f64) -> f64 {
        let n = self.time_s.len();
        if t <= self.time_s[0] {
            return self.speed_mps[0];
        }
        if t >= self.time_s[n - 1] {
            return self.speed_mps[n - 1];
        }
        let i = self.segment(t);
        let (t0, t1) = (self.time_s[i], self.time_s[i + 1]);
        let (v0, v1) = (self.speed_mps[i], self.speed_mps[i + 1]);
        let frac = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
        v0 + frac * (v1 - v0)
    }

    /// Acceleration at time `t`, m/s²: the slope of the segment `[t_i, t_{i+1})` containing
    /// `t` (at a sample time, the segment that starts there); 0 before the first and from the
    /// last sample on, where [`Cycle::speed_at`] holds the speed.
    pub fn acceleration_at(&self, t: f64) -> f64 {
        let n = self.time_s.len();
        // `!(a <= b)` also sends NaN here.
        if !(t >= self.time_s[0] && t < self.time_s[n - 1]) {
            return 0.0;
        }
        let i = self.segment(t);
        (self.speed_mps[i + 1] - self.speed_mps[i]) / (self.time_s[i + 1] - self.time_s[i])
    }

    /// Headline numbers in km and km/h.
    pub fn summary(&self) -> CycleSummary {
        CycleSummary {
            name: self.name.clone(),
            duration_s: self.duration_s(),
            distance_km: self.distance_m() / 1000.0,
            max_speed_kmh: mps_to_kmh(self.max_speed_mps()),
            mean_speed_kmh: mps_to_kmh(self.mean_speed_mps()),
        }
    }
}

/// The error for a cycle name that is neither embedded nor a file.
fn unknown(name: &str) -> Error {
    Error::Unknown {
        what: "cycle",
        name: name.to_string(),
        known: format!("{} (or a path to a .csv file)", EMBEDDED.join(", ")),
    }
}

/// The stem of `file_name`, as the cycle's name.
fn file_stem(file_name: &str) -> String {
    Path::new(file_name)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| file_name.to_string())
}

/// Turns the byte offsets the csv reader reports into 1-based line numbers.
struct LineCounter<'a> {
    text: &'a [u8],
    /// Offset up to which newlines have been counted, and the line number there.
    offset: usize,
    line: usize,
}

impl<'a> LineCounter<'a> {
    fn new(text: &'a str) -> Self {
        LineCounter {
            text: text.as_bytes(),
            offset: 0,
            line: 1,
        }
    }

    /// Line of the record reported at byte `byte`: the first line at or after `byte` that is
    /// not empty (the reader reports a record's offset before the empty lines it skipped).
    /// Offsets must not decrease from call to call.
    fn line_at(&mut self, byte: u64) -> usize {
        let mut start = (byte as usize).min(self.text.len());
        while start < self.text.len() && matches!(self.text[start], b'\r' | b'\n') {
            start += 1;
        }
        if start >= self.offset {
            self.line += self.text[self.offset..start].iter().filter(|&&b| b == b'\n').count();
            self.offset = start;
        }
        self.line
    }
}

/// The cells of `rec` joined by commas, for messages.
fn join(rec: &csv::StringRecord) -> String {
    cut(&rec.iter().collect::<Vec<_>>().join(","))
}

/// Longest piece of a user's file echoed in a message, characters.
const MAX_ECHO_CHARS: usize = 80;

/// `text` cut to [`MAX_ECHO_CHARS`] characters (with an ellipsis and the full length), so a
/// huge cell does not flood the terminal.
fn cut(text: &str) -> String {
    let n = text.chars().count();
    if n <= MAX_ECHO_CHARS {
        text.to_string()
    } else {
        let head: String = text.chars().take(MAX_ECHO_CHARS).collect();
        format!("{head}… ({n} characters)")
    }
}

/// Parses a cycle CSV; see the module documentation for the format and the errors.
fn parse_csv(text: &str, file_name: &str) -> Result<Cycle> {
    let csv_err = |line: usize, message: String| csv_error(file_name, line, message);
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());

    // Records with their 1-based line numbers, blank lines (a single empty cell) left out.
    // The csv reader skips empty lines but neither counts them in `Position::line` nor puts
    // `Position::byte` past them, so lines are counted here from the byte offsets.
    let mut lines = LineCounter::new(text);
    let mut records = reader.records().filter_map(move |r| match r {
        Ok(rec) if rec.len() == 1 && rec[0].is_empty() => None,
        Ok(rec) => {
            let line = rec.position().map_or(0, |p| lines.line_at(p.byte()));
            Some(Ok((line, rec)))
        }
        Err(e) => {
            let line = e.position().map_or(0, |p| lines.line_at(p.byte()));
            Some(Err(csv_err(line, format!("malformed CSV: {e}"))))
        }
    });

    // Header.
    let expected = HEADER_EXPECTED;
    let (header_line, header) = match records.next() {
        None => return Err(csv_err(1, format!("the file is empty; {expected}"))),
        Some(r) => r?,
    };
    if header.iter().all(|c| c.parse::<f64>().is_ok()) {
        return Err(csv_err(
            header_line,
            format!("missing header row (found data `{}`); {expected}", join(&header)),
        ));
    }
    let Columns {
        time: time_col,
        speed: speed_col,
        speed_name,
        to_mps,
    } = header_columns(&header, header_line, file_name)?;
    let n_cols = header.len();

    // Data rows.
    let mut time_s = Vec::new();
    let mut speed_mps = Vec::new();
    let mut prev: Option<(usize, f64)> = None;
    let mut last_line = header_line;
    for r in records {
        let (line, rec) = r?;
        last_line = line;
        if rec.len() != n_cols {
            return Err(csv_err(
                line,
                format!("expected {n_cols} cells ({}), found {}", join(&header), rec.len()),
            ));
        }
        let t = data_cell(&rec, time_col, TIME_COLUMN, line, file_name)?;
        let v = data_cell(&rec, speed_col, speed_name, line, file_name)?;
        if t < 0.0 {
            return Err(csv_err(
                line,
                format!("column `{TIME_COLUMN}`: negative time {}", short(t)),
            ));
        }
        if v < 0.0 {
            return Err(csv_err(
                line,
                format!("column `{speed_name}`: negative speed {}", short(v)),
            ));
        }
        if to_mps(v) > MAX_CYCLE_SPEED_MPS {
            return Err(csv_err(
                line,
                format!(
                    "column `{speed_name}`: speed {} above 500 km/h (no road vehicle)",
                    short(v)
                ),
            ));
        }
        if let Some(&t0) = time_s.first() {
            if t - t0 > MAX_CYCLE_DURATION_S {
                return Err(csv_err(
                    line,
                    format!(
                        "column `{TIME_COLUMN}`: time {} s is more than {MAX_CYCLE_DURATION_S} s (one week) after the first sample",
                        short(t)
                    ),
                ));
            }
        }
        if let Some((prev_line, prev_t)) = prev {
            if t == prev_t {
                return Err(csv_err(
                    line,
                    format!(
                        "column `{TIME_COLUMN}`: duplicated time {} (also on line {prev_line})",
                        short(t)
                    ),
                ));
            }
            if t < prev_t {
                return Err(csv_err(
                    line,
                    format!(
                        "column `{TIME_COLUMN}`: time {} is before {} on line {prev_line}; \
                         times must strictly increase",
                        short(t),
                        short(prev_t)
                    ),
                ));
            }
        }
        prev = Some((line, t));
        let v = to_mps(v);
        time_s.push(t);
        speed_mps.push(v);
    }
    if time_s.len() < 2 {
        return Err(csv_err(
            last_line,
            format!("the cycle needs at least 2 rows, found {}", time_s.len()),
        ));
    }
    Ok(Cycle::from_checked(file_stem(file_name), time_s, speed_mps))
}

/// Highest speed a cycle may ask for, m/s (500 km/h: beyond any road vehicle).
pub const MAX_CYCLE_SPEED_MPS: f64 = 500.0 / 3.6;
/// Longest a cycle may last, s (one week; its samples may carry any time stamps, e.g. epoch
/// seconds; the recorded time series is bounded separately by
/// [`crate::sim::MAX_RECORDED_SAMPLES`]).
pub const MAX_CYCLE_DURATION_S: f64 = 7.0 * 86_400.0;

/// What a cycle file's header must name (error messages).
const HEADER_EXPECTED: &str =
    "expected a header naming `time_s` and exactly one of `speed_kmh`, `speed_mps`, `speed_mph`";

/// The columns a cycle file's header names.
struct Columns {
    /// Index of `time_s`.
    time: usize,
    /// Index of the speed column.
    speed: usize,
    /// Its name (`speed_kmh`, `speed_mps` or `speed_mph`).
    speed_name: &'static str,
    /// Its conversion to m/s.
    to_mps: ToMps,
}

/// The error for line `line` of `file`.
fn csv_error(file: &str, line: usize, message: String) -> Error {
    Error::Csv {
        file: file.to_string(),
        line,
        message,
    }
}

/// Reads the header `header` (on line `line` of `file`): `time_s` and exactly one speed
/// column, nothing else, nothing twice.
fn header_columns(header: &csv::StringRecord, line: usize, file: &str) -> Result<Columns> {
    let expected = HEADER_EXPECTED;
    let mut time_col = None;
    let mut speed_col: Option<(usize, &str, ToMps)> = None;
    let mut unknown_cols = Vec::new();
    for (i, cell) in header.iter().enumerate() {
        if cell == TIME_COLUMN {
            if time_col.is_some() {
                return Err(csv_error(file, line, format!("column `{TIME_COLUMN}` appears twice")));
            }
            time_col = Some(i);
        } else if let Some(&(name, to_mps)) = SPEED_COLUMNS.iter().find(|(n, _)| *n == cell) {
            if let Some((_, other, _)) = speed_col {
                let what = if other == name {
                    format!("column `{name}` appears twice")
                } else {
                    format!("two speed columns `{other}` and `{name}`; give exactly one")
                };
                return Err(csv_error(file, line, what));
            }
            speed_col = Some((i, name, to_mps));
        } else if cell.is_empty() {
            unknown_cols.push(format!("(empty name, column {})", i + 1));
        } else {
            unknown_cols.push(format!("`{}`", cut(cell)));
        }
    }
    if !unknown_cols.is_empty() {
        let s = if unknown_cols.len() > 1 { "s" } else { "" };
        return Err(csv_error(
            file,
            line,
            format!("unknown column{s} {}; {expected}", unknown_cols.join(", ")),
        ));
    }
    let Some(time) = time_col else {
        return Err(csv_error(
            file,
            line,
            format!("missing column `{TIME_COLUMN}`; {expected}"),
        ));
    };
    let Some((speed, speed_name, to_mps)) = speed_col else {
        return Err(csv_error(
            file,
            line,
            format!("missing speed column (`speed_kmh`, `speed_mps` or `speed_mph`); {expected}"),
        ));
    };
    Ok(Columns {
        time,
        speed,
        speed_name,
        to_mps,
    })
}

/// The number in column `col` (named `name`) of the record on line `line` of `file`: present,
/// numeric and finite.
fn data_cell(rec: &csv::StringRecord, col: usize, name: &str, line: usize, file: &str) -> Result<f64> {
    let raw = &rec[col];
    if raw.is_empty() {
        return Err(csv_error(file, line, format!("column `{name}`: empty cell")));
    }
    let x: f64 = raw
        .parse()
        .map_err(|_| csv_error(file, line, format!("column `{name}`: `{raw}` is not a number")))?;
    if !x.is_finite() {
        return Err(csv_error(
            file,
            line,
            format!("column `{name}`: `{raw}` is not a finite number"),
        ));
    }
    Ok(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    const KMH: f64 = 1.0 / 3.6;

    /// Parses `text` as `bad.csv` and returns the error message.
    fn err(text: &str) -> String {
        match Cycle::from_csv_str(text, "dir/bad.csv") {
            Ok(c) => panic!("expected an error, got a cycle of {} rows", c.time_s().len()),
            Err(e) => {
                assert!(matches!(e, Error::Csv { .. }), "not a CSV error: {e:?}");
                e.to_string()
            }
        }
    }

    /// Asserts that `msg` names the file, `line` and every string in `also`.
    fn assert_names(msg: &str, line: usize, also: &[&str]) {
        assert!(msg.contains("dir/bad.csv"), "no file name in: {msg}");
        assert!(msg.contains(&format!("line {line}:")), "not line {line}: {msg}");
        for s in also {
            assert!(msg.contains(s), "`{s}` missing from: {msg}");
        }
    }

    #[test]
    fn wltc3b_headline_numbers() {
        let c = Cycle::embedded("wltc3b").unwrap();
        assert_eq!(c.name(), "wltc3b");
        assert_eq!(c.duration_s(), 1800.0);
        assert_eq!(c.time_s().len(), 1801);
        let km = c.distance_m() / 1000.0;
        assert!((km - 23.27).abs() <= 0.05, "distance {km} km");
        assert!((km - 23.266).abs() <= 0.001, "distance {km} km");
        assert!((mps_to_kmh(c.max_speed_mps()) - 131.3).abs() < 1e-9);
    }

    #[test]
    fn every_embedded_cycle_matches_sources_table() {
        // (name, duration s, distance km, max km/h, mean km/h) from data/cycles/SOURCES.md.
        let table: &[(&str, f64, f64, f64, f64)] = &[
            ("wltc3b", 1800.0, 23.266, 131.3, 46.5),
            ("wltc3a", 1800.0, 23.194, 131.3, 46.4),
            ("nedc", 1180.0, 11.028, 120.0, 33.6),
            ("ftp75", 1874.0, 17.770, 91.3, 34.1),
            ("udds", 1369.0, 11.990, 91.3, 31.5),
            ("hwfet", 765.0, 16.507, 96.4, 77.6),
            ("us06", 600.0, 12.888, 129.2, 77.2),
        ];
        assert_eq!(
            table.iter().map(|r| r.0).collect::<Vec<_>>(),
            EMBEDDED,
            "table and EMBEDDED disagree"
        );
        for &(name, dur, km, vmax, vmean) in table {
            let s = Cycle::embedded(name).unwrap().summary();
            assert_eq!(s.name, name);
            assert_eq!(s.duration_s, dur, "{name} duration");
            assert!((s.distance_km - km).abs() <= 0.01, "{name}: {} km", s.distance_km);
            assert!(
                (s.max_speed_kmh - vmax).abs() <= 0.05,
                "{name}: max {}",
                s.max_speed_kmh
            );
            // Mean speed is distance / duration here. The table's mean column divides by the
            // number of 1 Hz samples (duration + 1 s) instead: e.g. US06 77.2 vs 77.3 km/h.
            assert!(
                (s.mean_speed_kmh - s.distance_km / s.duration_s * 3600.0).abs() < 1e-9,
                "{name}: mean {}",
                s.mean_speed_kmh
            );
            let per_sample_kmh = s.distance_km / (s.duration_s + 1.0) * 3600.0;
            assert!(
                (per_sample_kmh - vmean).abs() <= 0.05,
                "{name}: table mean {vmean} vs {per_sample_kmh}"
            );
        }
    }

    #[test]
    fn summary_serializes() {
        let s = Cycle::embedded("us06").unwrap().summary();
        let json = serde_json::to_string(&s).unwrap();
        for key in ["name", "duration_s", "distance_km", "max_speed_kmh", "mean_speed_kmh"] {
            assert!(json.contains(&format!("\"{key}\"")), "{json}");
        }
    }

    #[test]
    fn speed_at_interpolates_at_half_second() {
        let c = Cycle::embedded("wltc3b").unwrap();
        // wltc3b.csv: 13 s → 1.7 km/h, 14 s → 5.4 km/h.
        assert!((c.speed_at(13.5) - 3.55 * KMH).abs() < 1e-12);
        assert!((c.speed_at(13.0) - 1.7 * KMH).abs() < 1e-12);
        assert!((c.speed_at(14.0) - 5.4 * KMH).abs() < 1e-12);
        assert!((c.speed_at(13.25) - (1.7 + 0.25 * 3.7) * KMH).abs() < 1e-12);
        // Clamped to the ends.
        assert_eq!(c.speed_at(-5.0), c.speed_mps()[0]);
        assert_eq!(c.speed_at(1e6), *c.speed_mps().last().unwrap());
        // Acceleration: slope of the segment, 3.7 km/h over 1 s.
        assert!((c.acceleration_at(13.5) - 3.7 * KMH).abs() < 1e-12);
        assert!((c.acceleration_at(13.0) - 3.7 * KMH).abs() < 1e-12);
        assert_eq!(c.acceleration_at(-1.0), 0.0);
        assert_eq!(c.acceleration_at(1800.0), 0.0);
    }

    #[test]
    fn uniform_lookup_agrees_with_binary_search() {
        let c = Cycle::embedded("nedc").unwrap();
        assert!(c.uniform_dt.is_some());
        let slow = Cycle {
            uniform_dt: None,
            ..c.clone()
        };
        let mut t = -0.5;
        while t < 1181.0 {
            assert_eq!(c.speed_at(t), slow.speed_at(t), "t = {t}");
            assert_eq!(c.acceleration_at(t), slow.acceleration_at(t), "t = {t}");
            t += 0.01;
        }
    }

    #[test]
    fn non_uniform_times() {
        let c = Cycle::from_csv_str("time_s,speed_mps\n5,0\n6,2\n10,10\n", "x.csv").unwrap();
        assert!(c.uniform_dt.is_none());
        assert_eq!(c.duration_s(), 5.0);
        assert_eq!(c.distance_m(), 1.0 + 24.0);
        assert_eq!(c.mean_speed_mps(), 5.0);
        assert_eq!(c.speed_at(8.0), 6.0);
        assert_eq!(c.speed_at(6.0), 2.0);
        assert_eq!(c.acceleration_at(5.5), 2.0);
        assert_eq!(c.acceleration_at(6.0), 2.0);
        assert_eq!(c.speed_at(0.0), 0.0);
    }

    #[test]
    fn mph_and_mps_headers_convert() {
        let mph = Cycle::from_csv_str("speed_mph,time_s\n0,0\n60,1\n", "a.csv").unwrap();
        assert!((mph.speed_mps()[1] - 26.8224).abs() < 1e-9);
        assert_eq!(mph.time_s(), &[0.0, 1.0]);
        let mps = Cycle::from_csv_str("time_s,speed_mps\n0,0\n1,12.5\n", "b.csv").unwrap();
        assert_eq!(mps.speed_mps(), &[0.0, 12.5]);
        let kmh = Cycle::from_csv_str("time_s,speed_kmh\n0,0\n1,36\n", "c.csv").unwrap();
        assert!((kmh.speed_mps()[1] - 10.0).abs() < 1e-12);
    }

    #[test]
    fn tolerates_bom_whitespace_crlf_and_blank_lines() {
        let text = "\u{feff} time_s , speed_kmh \r\n 0 , 0 \r\n\r\n1,36\r\n\n   \n";
        let c = Cycle::from_csv_str(text, "dir/ok.csv").unwrap();
        assert_eq!(c.name(), "ok");
        assert_eq!(c.time_s(), &[0.0, 1.0]);
        assert!((c.speed_mps()[1] - 10.0).abs() < 1e-12);
        // Line numbers still count the blank line.
        let msg = err("time_s,speed_kmh\n0,0\n\n1,x\n");
        assert_names(&msg, 4, &["`speed_kmh`", "`x`"]);
        let msg = err("\r\n\ntime_s,speed_kmh\r\n\r\n0,0\r\n  \r\n\r\n1,y\r\n");
        assert_names(&msg, 8, &["`speed_kmh`", "`y`"]);
        assert_names(&err("\n\ntime_s,foo\n0,0\n"), 3, &["`foo`"]);
    }

    #[test]
    fn load_resolves_names_and_files() {
        assert_eq!(Cycle::load("WLTC3B").unwrap().name(), "wltc3b");
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("mine.csv");
        std::fs::write(&path, "time_s,speed_kmh\n0,0\n1,1\n").unwrap();
        let c = Cycle::load(path.to_str().unwrap()).unwrap();
        assert_eq!(c.name(), "mine");
        // A file without the .csv extension that exists.
        let other = dir.path().join("mine.txt");
        std::fs::write(&other, "time_s,speed_kmh\n0,0\n1,1\n").unwrap();
        assert_eq!(Cycle::load(other.to_str().unwrap()).unwrap().name(), "mine");
        // A missing .csv file is an IO error naming it.
        let missing = dir.path().join("nope.csv");
        let e = Cycle::load(missing.to_str().unwrap()).unwrap_err();
        assert!(matches!(e, Error::Io { .. }), "{e:?}");
        assert!(e.to_string().contains("nope.csv"));
    }

    #[test]
    fn a_huge_column_name_is_echoed_cut() {
        let name = "x".repeat(10_000_000);
        let e = Cycle::from_csv_str(&format!("time_s,speed_kmh,{name}\n0,0,1\n1,1,1\n"), "big.csv")
            .unwrap_err()
            .to_string();
        assert!(
            e.len() < 400 && e.contains("10000000 characters") && e.contains("big.csv"),
            "{}",
            &e[..200.min(e.len())]
        );
    }

    #[test]
    fn unknown_names_are_errors() {
        for (e, asked) in [
            (Cycle::load("wltp").unwrap_err(), "wltp"),
            (Cycle::embedded("WLTC3B").unwrap_err(), "WLTC3B"),
        ] {
            let Error::Unknown { what, name, known } = &e else {
                panic!("{e:?}")
            };
            assert_eq!(*what, "cycle");
            assert_eq!(name, asked);
            for n in EMBEDDED {
                assert!(known.contains(n), "{known}");
            }
        }
    }

    #[test]
    fn error_empty_file() {
        assert_names(&err(""), 1, &["empty"]);
        assert_names(&err("\n\n  \n"), 1, &["empty"]);
        assert_names(&err("\u{feff}"), 1, &["empty"]);
    }

    #[test]
    fn error_missing_header() {
        assert_names(
            &err("0,0\n1,5\n"),
            1,
            &["missing header row (found data `0,0`)", "`time_s`"],
        );
    }

    #[test]
    fn error_unknown_column() {
        let msg = err("time_s,speed_kmh,grade\n0,0,0\n1,1,0\n");
        assert_names(&msg, 1, &["unknown column `grade`;"]);
        // Two unknown columns are "columns".
        let msg = err("time_s,speed_kmh,grade,gear\n0,0,0,1\n1,1,0,1\n");
        assert_names(&msg, 1, &["unknown columns `grade`, `gear`;"]);
        let msg = err("time_s,velocity\n0,0\n1,1\n");
        assert_names(&msg, 1, &["unknown column", "`velocity`"]);
        let msg = err("time_s,speed_kmh,\n0,0,\n1,1,\n");
        assert_names(&msg, 1, &["unknown column", "empty name, column 3"]);
    }

    #[test]
    fn error_extra_or_repeated_columns() {
        let msg = err("time_s,speed_kmh,speed_mph\n0,0,0\n1,1,1\n");
        assert_names(&msg, 1, &["`speed_kmh`", "`speed_mph`", "exactly one"]);
        let msg = err("time_s,speed_kmh,time_s\n0,0,0\n1,1,1\n");
        assert_names(&msg, 1, &["`time_s`", "twice"]);
    }

    #[test]
    fn error_missing_column() {
        assert_names(&err("speed_kmh\n0\n1\n"), 1, &["missing column `time_s`"]);
        assert_names(&err("time_s\n0\n1\n"), 1, &["missing speed column", "`speed_kmh`"]);
    }

    #[test]
    fn error_wrong_cell_count() {
        let msg = err("time_s,speed_kmh\n0,0\n1,2,3\n");
        assert_names(&msg, 3, &["expected 2 cells (time_s,speed_kmh)", "found 3"]);
        let msg = err("time_s,speed_kmh\n0,0\n1,2\n2\n");
        assert_names(&msg, 4, &["expected 2 cells", "found 1"]);
    }

    #[test]
    fn error_non_numeric_cell() {
        let msg = err("time_s,speed_kmh\n0,0\n1,fast\n");
        assert_names(&msg, 3, &["`speed_kmh`", "`fast` is not a number"]);
        let msg = err("time_s,speed_kmh\n0,0\nabc,1\n");
        assert_names(&msg, 3, &["`time_s`", "`abc` is not a number"]);
        let msg = err("time_s,speed_kmh\n0,0\n1,\n");
        assert_names(&msg, 3, &["`speed_kmh`", "empty cell"]);
    }

    #[test]
    fn error_nan_or_infinite() {
        let msg = err("time_s,speed_kmh\n0,0\n1,NaN\n");
        assert_names(&msg, 3, &["`speed_kmh`", "not a finite number"]);
        let msg = err("time_s,speed_kmh\n0,0\ninf,1\n");
        assert_names(&msg, 3, &["`time_s`", "not a finite number"]);
        let msg = err("time_s,speed_kmh\n0,0\n1,-infinity\n2,0\n");
        assert_names(&msg, 3, &["`speed_kmh`", "not a finite number"]);
    }

    #[test]
    fn error_negative_speed() {
        let msg = err("time_s,speed_mps\n0,0\n1,-0.5\n2,0\n");
        assert_names(&msg, 3, &["`speed_mps`", "negative speed -0.5"]);
    }

    /// Issue 10: a speed of 1e308 km/h was echoed as 309 digits.
    #[test]
    fn an_absurd_value_is_echoed_in_scientific_notation() {
        let msg = err("time_s,speed_kmh\n0,0\n1,1e308\n2,0\n");
        assert_names(&msg, 3, &["`speed_kmh`", "speed 1e308 above 500 km/h"]);
        assert!(msg.len() < 200, "{msg}");
        let msg = err("time_s,speed_kmh\n0,0\n1e300,0\n");
        assert!(msg.contains("time 1e300 s") && msg.len() < 200, "{msg}");
    }

    #[test]
    fn error_negative_time() {
        let msg = err("time_s,speed_kmh\n-1,0\n0,0\n");
        assert_names(&msg, 2, &["`time_s`", "negative time -1"]);
        // A start other than 0 is fine.
        let c = Cycle::from_csv_str("time_s,speed_kmh\n10,0\n11,0\n", "x.csv").unwrap();
        assert_eq!(c.duration_s(), 1.0);
    }

    #[test]
    fn error_time_not_increasing() {
        let msg = err("time_s,speed_kmh\n0,0\n2,0\n1,0\n");
        assert_names(&msg, 4, &["`time_s`", "strictly increase", "line 3"]);
    }

    #[test]
    fn error_duplicated_time() {
        let msg = err("time_s,speed_kmh\n0,0\n1,0\n1,5\n");
        assert_names(&msg, 4, &["`time_s`", "duplicated time 1", "line 3"]);
    }

    #[test]
    fn error_too_few_rows() {
        assert_names(&err("time_s,speed_kmh\n"), 1, &["at least 2 rows", "found 0"]);
        assert_names(&err("time_s,speed_kmh\n0,0\n"), 2, &["at least 2 rows", "found 1"]);
    }

    /// The CSV reader's own bounds at their edges (as `Cycle::new`'s): exactly 500 km/h and
    /// exactly one week after the first sample are accepted, and the week is counted from the
    /// first sample, so epoch time stamps are read.
    #[test]
    fn csv_bounds_hold_at_their_edges_and_epoch_stamps_are_read() {
        let c = Cycle::from_csv_str("time_s,speed_kmh\n0,0\n1,500\n", "edge.csv").unwrap();
        assert_eq!(c.max_speed_mps(), MAX_CYCLE_SPEED_MPS);
        assert_names(&err("time_s,speed_kmh\n0,0\n1,500.001\n"), 3, &["above 500 km/h"]);
        let c = Cycle::from_csv_str("time_s,speed_kmh\n0,0\n604800,1\n", "week.csv").unwrap();
        assert_eq!(c.duration_s(), MAX_CYCLE_DURATION_S);
        assert_names(&err("time_s,speed_kmh\n0,0\n604801,1\n"), 3, &["one week"]);
        let c = Cycle::from_csv_str("time_s,speed_kmh\n1700000000,0\n1700000001,36\n", "epoch.csv").unwrap();
        assert_eq!((c.duration_s(), c.speed_at(1_700_000_001.0)), (1.0, 10.0));
    }

    /// The acceleration is the slope of the segment that starts at or before t, and 0 from
    /// the last sample on and before the first: on (0, 0), (1, 2), (3, 8) m/s the slopes are
    /// 2 and 3 m/s².
    #[test]
    fn acceleration_is_the_segments_slope_and_zero_outside() {
        let c = Cycle::new("x", vec![0.0, 1.0, 3.0], vec![0.0, 2.0, 8.0]).unwrap();
        for (t, a) in [
            (-1.0, 0.0),
            (0.0, 2.0),
            (0.5, 2.0),
            (1.0, 3.0),
            (2.9, 3.0),
            (3.0, 0.0),
            (4.0, 0.0),
            (f64::NAN, 0.0),
        ] {
            assert_eq!(c.acceleration_at(t), a, "t = {t}");
        }
    }

    #[test]
    fn new_checks_samples() {
        let c = Cycle::new("ramp", vec![0.0, 1.0, 2.0], vec![0.0, 1.0, 2.0]).unwrap();
        assert_eq!(c.distance_m(), 2.0);
        assert!(c.uniform_dt.is_some());
        for (t, v) in [
            (vec![0.0], vec![0.0]),
            (vec![0.0, 1.0], vec![0.0]),
            (vec![0.0, 0.0], vec![0.0, 1.0]),
            (vec![1.0, 0.5], vec![0.0, 1.0]),
            (vec![0.0, 1.0], vec![0.0, -1.0]),
            (vec![-1.0, 1.0], vec![0.0, 1.0]),
            (vec![0.0, f64::NAN], vec![0.0, 1.0]),
        ] {
            let e = Cycle::new("bad", t, v).unwrap_err();
            assert!(matches!(e, Error::Invalid { .. }), "{e:?}");
        }
        // The bounds, each named by its field: above 500 km/h or more than a week after the
        // first sample is refused, exactly 500 km/h and exactly a week are not ("above", "more
        // than"), and a week is counted from the first sample, so epoch stamps are welcome.
        let week = MAX_CYCLE_DURATION_S;
        for (t, v, key, says) in [
            (vec![0.0, 1.0], vec![0.0, f64::INFINITY], "speed_mps", "not finite"),
            (vec![0.0, 1.0], vec![0.0, 600.0 / 3.6], "speed_mps", "above"),
            (vec![0.0, week + 1.0], vec![0.0, 1.0], "time_s", "one week"),
            (vec![1.7e9, 1.7e9 + week + 1.0], vec![0.0, 1.0], "time_s", "one week"),
        ] {
            match Cycle::new("bad", t, v) {
                Err(Error::Invalid { file, key: k, message }) => {
                    assert_eq!((file.as_str(), k.as_str()), ("bad", key));
                    assert!(message.contains(says), "{message}");
                }
                other => panic!("{key}: {other:?}"),
            }
        }
        for (t, v) in [
            (vec![0.0, 1.0], vec![0.0, MAX_CYCLE_SPEED_MPS]),
            (vec![0.0, week], vec![0.0, 1.0]),
            (vec![1.7e9, 1.7e9 + 2.0 * 86_400.0], vec![0.0, 1.0]),
        ] {
            let end = t[1];
            assert_eq!(Cycle::new("ok", t, v).unwrap().time_s()[1], end);
        }
    }
}
