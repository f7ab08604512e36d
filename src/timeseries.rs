//! The recorded [`Sample`]s as a file: `timeseries.csv` (every value to 7 significant digits,
//! the default) or `timeseries.parquet` (`--timeseries-format parquet`: the exact doubles, one
//! column per field), and the writer that streams it to disk while a run goes.
//!
//! The CSV text of each value is the one the `csv` crate (through `ryu`) writes for
//! [`round_significant`]`(x, 7)`: the shortest decimal that reads back as that number. It is
//! produced here without either: the 7-digit mantissa is an integer, written digit by digit,
//! with no logarithm (the file holds 35 numbers per sample, 6.3 million for a WLTC run at
//! 100 Hz; docs/performance.md has what it saved).
//! A unit test holds the text equal to the `csv` crate's over the whole range of doubles.
//!
//! [`TimeseriesFile`] formats and writes on a thread of its own, so on a machine with a second
//! core the file costs the simulation little more than handing over the samples; a third
//! thread syncs the file to disk as it grows.

use crate::error::{Error, Result};
use crate::output::create_dir;
use crate::settings::TimeseriesFormat;
use crate::sim::{Sample, SampleSink};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::thread::JoinHandle;

/// `x` rounded to `digits` (1 ..= 17) significant digits (so the shortest round-trip text is
/// short). Finite for every finite `x`: where the decimal scale 10^(digits − 1 − ⌊log₁₀|x|⌋)
/// would overflow (|x| below about 1e-290, subnormals included) or underflow, the rounding is
/// done in decimal text instead.
pub fn round_significant(x: f64, digits: i32) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let digits = digits.clamp(1, 17);
    let exponent = digits - 1 - x.abs().log10().floor() as i32;
    if exponent.abs() > 290 {
        let text = format!("{:.*e}", (digits - 1) as usize, x);
        return text.parse::<f64>().unwrap_or(x) + 0.0;
    }
    let scale = 10f64.powi(exponent);
    (x * scale).round() / scale + 0.0
}

/// Significant digits of every value in the file.
pub const DIGITS: i32 = 7;

/// 10^i for i = 0 ..= 22: every one exact in f64.
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20,
    1e21, 1e22,
];

/// 10^(i − 17) for i = 0 ..= 25 (1e-17 to 1e8), as the nearest doubles.
const DECADES: [f64; 26] = [
    1e-17, 1e-16, 1e-15, 1e-14, 1e-13, 1e-12, 1e-11, 1e-10, 1e-9, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1e0,
    1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8,
];

/// ⌊log₁₀ a⌋ for a finite a > 0 in [1e-16, 1e7), by comparison with the decades (no
/// logarithm); `None` outside. Where `round_significant`'s `log10().floor()` differs from it
/// (a within a few ulps of a power of ten, where the logarithm rounds onto the integer), both
/// round a to that power of ten at 7 digits, so the text is the same.
fn decade(a: f64) -> Option<i32> {
    if !(DECADES[1]..DECADES[24]).contains(&a) {
        return None;
    }
    // Binary exponent × log₁₀2 (1233/4096), then at most one step either way.
    let e2 = ((a.to_bits() >> 52) & 0x7ff) as i32 - 1023;
    let mut e = (e2 * 1233) >> 12;
    let idx = |e: i32| (e + 17) as usize;
    if a >= DECADES[idx(e + 1)] {
        e += 1;
    } else if a < DECADES[idx(e)] {
        e -= 1;
    }
    Some(e)
}

/// Appends the text of `x` rounded to 7 significant digits to `out`: the text `ryu` gives for
/// [`round_significant`]`(x, 7)` ("0.0", "-0.0", "-12.5", "0.00001249551", "1.5e-7", "NaN", "inf").
pub fn push_value(out: &mut Vec<u8>, x: f64) {
    if x == 0.0 {
        // Most columns are zero most of the time.
        out.extend_from_slice(if x.is_sign_negative() { b"-0.0" } else { b"0.0" });
        return;
    }
    let a = x.abs();
    // Decimal exponent e = ⌊log₁₀|x|⌋ and the scale 10^n, n = 6 − e. Exact scaling (then
    // m/10^n is the double nearest the 7-digit decimal, whose shortest text is that decimal)
    // needs 0 ≤ n ≤ 22, which `decade`'s range gives; outside it (and for NaN and ±∞) the
    // general path.
    let Some(e) = decade(a) else {
        let mut b = ryu::Buffer::new();
        out.extend_from_slice(b.format(round_significant(x, DIGITS)).as_bytes());
        return;
    };
    let n = DIGITS - 1 - e;
    debug_assert!((0..=22).contains(&n));
    // The 7-digit mantissa (10^7 where rounding carries over: "10.0" for 9.9999996).
    let mut m = (a * POW10[n as usize]).round() as u64;
    let mut k = -n; // x ≈ m·10^k
    while m.is_multiple_of(10) {
        m /= 10;
        k += 1;
    }
    let mut digits = [0u8; 20];
    let mut len = 0;
    let mut q = m;
    while q > 0 {
        digits[19 - len] = b'0' + (q % 10) as u8;
        q /= 10;
        len += 1;
    }
    let d = &digits[20 - len..];
    if x < 0.0 {
        out.push(b'-');
    }
    // The layout of `ryu`'s shortest text: kk is the position of the decimal point after the
    // first digit, 10^(kk−1) ≤ |x| < 10^kk; here kk ≤ 8 (|x| < 10^7 before rounding), inside
    // `ryu`'s plain-decimal range (kk ≤ 16) for every integer and every |x| ≥ 10^-5.
    let kk = len as i32 + k;
    if k >= 0 {
        out.extend_from_slice(d);
        out.extend(std::iter::repeat_n(b'0', k as usize));
        out.extend_from_slice(b".0");
    } else if kk > 0 {
        out.extend_from_slice(&d[..kk as usize]);
        out.push(b'.');
        out.extend_from_slice(&d[kk as usize..]);
    } else if -5 < kk && kk <= 0 {
        out.extend_from_slice(b"0.");
        out.extend(std::iter::repeat_n(b'0', (-kk) as usize));
        out.extend_from_slice(d);
    } else {
        out.push(d[0]);
        if len > 1 {
            out.push(b'.');
            out.extend_from_slice(&d[1..]);
        }
        out.push(b'e');
        out.extend_from_slice((kk - 1).to_string().as_bytes());
    }
}

/// The header line: the [`Sample`] field names (which carry the units), comma separated.
pub fn header() -> Vec<u8> {
    let mut out = Sample::FIELDS.join(",").into_bytes();
    out.push(b'\n');
    out
}

/// Appends one sample's line to `out`.
pub fn push_row(out: &mut Vec<u8>, values: &[f64]) {
    for (i, &x) in values.iter().enumerate() {
        if i > 0 {
            out.push(b',');
        }
        push_value(out, x);
    }
    out.push(b'\n');
}

/// The whole time series as CSV text (header, then a line per sample).
pub fn csv_text(series: &[Sample]) -> Vec<u8> {
    let mut out = header();
    out.reserve(series.len() * 280);
    for s in series {
        push_row(&mut out, &s.values());
    }
    out
}

/// Samples handed to the writer thread at a time.
const BATCH: usize = 2048;
/// Batches in flight between the run and the writer thread (bounds the memory they take).
const IN_FLIGHT: usize = 4;
/// Bytes written between early syncs of the file to disk.
const SYNC_EVERY_BYTES: usize = 4 << 20;

type Batch = Vec<[f64; crate::sim::SAMPLE_FIELDS]>;

/// A file being written by a writer thread, synced to disk as it grows: it is synced before
/// it is renamed into place, as every output is (`output::write_atomic`), and a 100 Hz WLTC
/// series is 49 MB of CSV; one sync at the end would wait for all of it. A thread of its own
/// syncs what is written every [`SYNC_EVERY_BYTES`] while the run goes on, so the last sync
/// finds little left. Its errors are not lost: the final `sync_all` reports any write-back
/// error of the file.
struct SyncingFile {
    file: std::fs::File,
    nudge: SyncSender<()>,
    unsynced: usize,
}

impl SyncingFile {
    fn new(file: std::fs::File) -> std::io::Result<Self> {
        let early = file.try_clone()?;
        let (nudge, nudged) = sync_channel::<()>(1);
        std::thread::Builder::new().name("series sync".into()).spawn(move || {
            for () in nudged {
                let _ = early.sync_data();
            }
        })?;
        Ok(Self {
            file,
            nudge,
            unsynced: 0,
        })
    }

    /// The last sync: the whole file is on disk when it returns.
    fn finish(mut self) -> std::io::Result<()> {
        self.file.flush()?;
        self.file.sync_all()
    }
}

impl Write for SyncingFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.file.write(buf)?;
        self.unsynced += n;
        if self.unsynced >= SYNC_EVERY_BYTES {
            // Never waits: a sync still running takes this data along.
            let _ = self.nudge.try_send(());
            self.unsynced = 0;
        }
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush()
    }
}

/// The CSV writer thread's work: the header, then each batch's lines.
fn write_csv(receiver: Receiver<Batch>, mut file: SyncingFile) -> std::io::Result<()> {
    let mut text = header();
    for batch in receiver {
        for values in &batch {
            push_row(&mut text, values);
        }
        file.write_all(&text)?;
        text.clear();
    }
    file.write_all(&text)?;
    file.finish()
}

/// Rows per Parquet row group (each column chunk 128 KiB of doubles).
#[cfg(feature = "parquet")]
const ROW_GROUP: usize = 16_384;

/// The Parquet schema: one required DOUBLE column per [`Sample`] field, in its order.
pub fn parquet_schema() -> String {
    let cols: Vec<String> = Sample::FIELDS
        .iter()
        .map(|f| format!("  REQUIRED DOUBLE {f};"))
        .collect();
    format!("message timeseries {{\n{}\n}}", cols.join("\n"))
}

/// The Parquet writer thread's work: the samples gathered column by column, a row group per
/// [`ROW_GROUP`] rows, plain encoding, no dictionary, no compression, column-chunk statistics.
#[cfg(feature = "parquet")]
fn write_parquet(receiver: Receiver<Batch>, file: SyncingFile) -> std::io::Result<()> {
    use parquet::basic::Encoding;
    use parquet::data_type::DoubleType;
    use parquet::file::properties::{EnabledStatistics, WriterProperties};
    use parquet::file::writer::SerializedFileWriter;
    use parquet::schema::parser::parse_message_type;
    use std::sync::Arc;
    let pq = |e: parquet::errors::ParquetError| std::io::Error::other(e.to_string());
    let schema = Arc::new(parse_message_type(&parquet_schema()).map_err(pq)?);
    let props = Arc::new(
        WriterProperties::builder()
            .set_dictionary_enabled(false)
            .set_encoding(Encoding::PLAIN)
            .set_statistics_enabled(EnabledStatistics::Chunk)
            .set_created_by(format!("brakeblend {}", env!("CARGO_PKG_VERSION")))
            .build(),
    );
    let mut writer = SerializedFileWriter::new(file, schema, props).map_err(pq)?;
    let mut columns: Vec<Vec<f64>> = (0..crate::sim::SAMPLE_FIELDS)
        .map(|_| Vec::with_capacity(ROW_GROUP))
        .collect();
    let flush = |writer: &mut SerializedFileWriter<SyncingFile>, columns: &mut [Vec<f64>]| {
        let mut group = writer.next_row_group().map_err(pq)?;
        for column in columns.iter_mut() {
            let mut w = group
                .next_column()
                .map_err(pq)?
                .ok_or_else(|| std::io::Error::other("parquet: fewer columns than fields"))?;
            w.typed::<DoubleType>().write_batch(column, None, None).map_err(pq)?;
            w.close().map_err(pq)?;
            column.clear();
        }
        group.close().map_err(pq)?;
        Ok::<(), std::io::Error>(())
    };
    for batch in receiver {
        for values in &batch {
            for (column, x) in columns.iter_mut().zip(values) {
                column.push(*x);
            }
            if columns[0].len() >= ROW_GROUP {
                flush(&mut writer, &mut columns)?;
            }
        }
    }
    if !columns[0].is_empty() {
        flush(&mut writer, &mut columns)?;
    }
    writer.into_inner().map_err(pq)?.finish()
}

/// `DIR/timeseries.csv` or `DIR/timeseries.parquet` written sample by sample as a run goes (a
/// [`SampleSink`]): formatted and written on a thread of its own into a temporary file that
/// [`SampleSink::finish`] syncs and renames into place, so a long run holds only a thinned copy
/// in memory and a failed or killed one leaves no complete-looking file.
pub struct TimeseriesFile {
    tmp: PathBuf,
    path: PathBuf,
    batch: Batch,
    sender: Option<SyncSender<Batch>>,
    worker: Option<JoinHandle<std::io::Result<()>>>,
}

/// The CSV time series's sink (the default format).
pub type TimeseriesCsv = TimeseriesFile;

impl TimeseriesFile {
    /// Starts `dir/timeseries.csv` (creating `dir`).
    pub fn create(dir: &Path) -> Result<Self> {
        Self::create_as(dir, TimeseriesFormat::Csv)
    }

    /// Starts the time series in `format` in `dir` (creating `dir`).
    pub fn create_as(dir: &Path, format: TimeseriesFormat) -> Result<Self> {
        if format == TimeseriesFormat::Parquet && !cfg!(feature = "parquet") {
            return Err(Error::Usage(
                "time-series format `parquet`: this build of brakeblend has no Parquet writer (the library's `parquet` feature is off)"
                    .into(),
            ));
        }
        create_dir(dir)?;
        let name = format.file_name();
        let path = dir.join(name);
        let tmp = dir.join(crate::output::temp_name(name, "tmp"));
        let (sender, receiver) = sync_channel::<Batch>(IN_FLIGHT);
        let started = std::fs::File::create(&tmp).and_then(SyncingFile::new).and_then(|file| {
            std::thread::Builder::new()
                .name(name.into())
                .spawn(move || match format {
                    TimeseriesFormat::Csv => write_csv(receiver, file),
                    #[cfg(feature = "parquet")]
                    TimeseriesFormat::Parquet => write_parquet(receiver, file),
                    #[cfg(not(feature = "parquet"))]
                    TimeseriesFormat::Parquet => {
                        drop((receiver, file));
                        Err(std::io::Error::other("no Parquet writer in this build"))
                    }
                })
        });
        let worker = started.map_err(|e| {
            // Nothing half-made stays behind.
            let _ = std::fs::remove_file(&tmp);
            Error::io(&tmp, e)
        })?;
        Ok(Self {
            tmp,
            path,
            batch: Vec::with_capacity(BATCH),
            sender: Some(sender),
            worker: Some(worker),
        })
    }

    /// Stops the writer thread and returns how it ended.
    fn join(&mut self) -> Result<()> {
        self.sender = None;
        let Some(worker) = self.worker.take() else {
            return Ok(());
        };
        match worker.join() {
            Ok(r) => r.map_err(|e| Error::io(&self.tmp, e)),
            Err(_) => Err(Error::io(
                &self.tmp,
                std::io::Error::other("the writer thread panicked"),
            )),
        }
    }

    /// Hands the collected samples to the writer thread; an error is the thread's.
    fn send(&mut self) -> Result<()> {
        let batch = std::mem::replace(&mut self.batch, Vec::with_capacity(BATCH));
        let sent = self.sender.as_ref().is_some_and(|s| s.send(batch).is_ok());
        if sent {
            return Ok(());
        }
        // The thread stopped early: only a write error stops it.
        self.join()?;
        Err(Error::io(&self.tmp, std::io::Error::other("the writer thread stopped")))
    }
}

impl SampleSink for TimeseriesFile {
    fn push(&mut self, sample: &Sample) -> Result<()> {
        if self.worker.is_none() {
            return Err(Error::Usage(format!(
                "{}: a sample pushed after finish",
                self.path.display()
            )));
        }
        self.batch.push(sample.values());
        if self.batch.len() >= BATCH {
            self.send()?;
        }
        Ok(())
    }

    fn finish(&mut self) -> Result<()> {
        if self.worker.is_none() {
            return Ok(());
        }
        if !self.batch.is_empty() {
            self.send()?;
        }
        self.join()?;
        std::fs::rename(&self.tmp, &self.path).map_err(|e| Error::io(&self.path, e))
    }
}

impl Drop for TimeseriesFile {
    /// A run that failed: the thread is stopped and its partial file removed.
    fn drop(&mut self) {
        if self.worker.is_some() {
            let _ = self.join();
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_decade_is_the_floor_of_the_logarithm() {
        for e in -16..7 {
            let p = 10f64.powi(e);
            for x in [p, p * 1.5, p * 9.999, p * (1.0 + 1e-12)] {
                assert_eq!(decade(x), Some(e), "{x:e}");
            }
            if e > -16 {
                assert_eq!(decade(p * (1.0 - 1e-12)), Some(e - 1), "{:e}", p * (1.0 - 1e-12));
            }
        }
        assert_eq!(decade(1e-17), None);
        assert_eq!(decade(1e7), None);
        assert_eq!(decade(f64::MIN_POSITIVE), None);
    }

    /// The `csv` crate's text for x rounded to 7 digits: what the file held before this
    /// module, and what a user's CSV reader must get back.
    fn reference(x: f64) -> String {
        let mut w = csv::Writer::from_writer(Vec::new());
        w.serialize([round_significant(x, DIGITS)]).unwrap();
        String::from_utf8(w.into_inner().unwrap())
            .unwrap()
            .trim_end()
            .to_string()
    }

    fn text(x: f64) -> String {
        let mut out = Vec::new();
        push_value(&mut out, x);
        String::from_utf8(out).unwrap()
    }

    #[test]
    fn every_value_is_written_as_the_csv_crate_writes_it_rounded() {
        let mut cases = vec![
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.1 + 0.2,
            9.9999996,
            9999999.5,
            0.00001249551,
            -0.00005693406,
            1.5e-7,
            1e-5,
            1e-4,
            123456789.0,
            1e16,
            1e22,
            1.7e308,
            f64::MIN_POSITIVE,
            4.9e-324,
            -1.079714123e-305,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        // Every decade from 1e-30 to 1e30, each with many mantissas (deterministic LCG).
        let mut seed: u64 = 0x2545_f491_4f6c_dd1d;
        for e in -30..=30 {
            for _ in 0..400 {
                seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                let u = (seed >> 11) as f64 / (1u64 << 53) as f64;
                let sign = if seed & 1 == 0 { 1.0 } else { -1.0 };
                cases.push(sign * (1.0 + 9.0 * u) * 10f64.powi(e));
            }
            // Values just below a power of ten round up across it; the doubles next to it
            // are where a logarithm rounds onto the integer.
            let p = 10f64.powi(e);
            cases.push(p * (1.0 - 1e-9));
            for k in 1..4u64 {
                cases.push(f64::from_bits(p.to_bits() - k));
                cases.push(f64::from_bits(p.to_bits() + k));
            }
            cases.push(p * (1.0 - 4.9e-8));
            cases.push(p * (1.0 - 5.1e-8));
        }
        for x in cases {
            assert_eq!(text(x), reference(x), "x = {x:e}");
        }
    }

    /// timeseries.parquet holds every sample's exact doubles (bits compared, -0.0 and tiny
    /// values included) under the field names, over several row groups; a sink dropped
    /// unfinished leaves neither the file nor its temporary.
    #[test]
    #[cfg(feature = "parquet")]
    fn the_parquet_file_reads_back_bit_for_bit() {
        use parquet::file::reader::{FileReader, SerializedFileReader};
        use parquet::record::Field;
        let dir = tempfile::tempdir().unwrap();
        let n = ROW_GROUP + 1000;
        let samples: Vec<Sample> = (0..n)
            .map(|i| {
                let mut v = Sample::FIELDS.map(|_| 0.0);
                for (j, x) in v.iter_mut().enumerate() {
                    *x = (i as f64 * 0.37 + j as f64).sin() * 10f64.powi(j as i32 % 9 - 4);
                }
                v[1] = -0.0;
                v[2] = 1e-300 * i as f64;
                Sample::from_values(&v)
            })
            .collect();
        let mut sink = TimeseriesFile::create_as(dir.path(), TimeseriesFormat::Parquet).unwrap();
        for s in &samples {
            sink.push(s).unwrap();
        }
        sink.finish().unwrap();
        let file = std::fs::File::open(dir.path().join("timeseries.parquet")).unwrap();
        let reader = SerializedFileReader::new(file).unwrap();
        let meta = reader.metadata();
        assert_eq!(meta.file_metadata().num_rows() as usize, n);
        assert_eq!(meta.num_row_groups(), 2);
        let names: Vec<String> = meta
            .file_metadata()
            .schema_descr()
            .columns()
            .iter()
            .map(|c| c.name().to_string())
            .collect();
        assert_eq!(names, Sample::FIELDS.map(String::from).to_vec());
        let mut rows = 0;
        for (i, row) in reader.get_row_iter(None).unwrap().enumerate() {
            let want = samples[i].values();
            for (j, (_, field)) in row.unwrap().get_column_iter().enumerate() {
                let Field::Double(x) = field else {
                    panic!("column {j}: {field:?}")
                };
                assert_eq!(x.to_bits(), want[j].to_bits(), "row {i}, column {}", Sample::FIELDS[j]);
            }
            rows += 1;
        }
        assert_eq!(rows, n);
        // Dropped before finish: nothing left behind.
        let other = tempfile::tempdir().unwrap();
        let mut sink = TimeseriesFile::create_as(other.path(), TimeseriesFormat::Parquet).unwrap();
        sink.push(&samples[0]).unwrap();
        drop(sink);
        assert_eq!(std::fs::read_dir(other.path()).unwrap().count(), 0);
    }

    #[test]
    fn the_text_is_the_whole_series_with_its_header() {
        let mut s = Sample::FIELDS.map(|_| 0.0);
        s[0] = 0.01;
        s[2] = 27.485321;
        let sample = Sample::from_values(&s);
        let t = String::from_utf8(csv_text(&[sample, sample])).unwrap();
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(lines.len(), 3);
        assert_eq!(lines[0].split(',').count(), crate::sim::SAMPLE_FIELDS);
        assert!(lines[0].starts_with("time_s,target_speed_kmh,speed_kmh,"));
        assert!(lines[1].starts_with("0.01,0.0,27.48532,0.0,"), "{}", lines[1]);
        // The same text as the `csv` crate serialising the rounded sample.
        let mut w = csv::Writer::from_writer(Vec::new());
        w.serialize(sample.map(|x| round_significant(x, DIGITS))).unwrap();
        w.serialize(sample.map(|x| round_significant(x, DIGITS))).unwrap();
        assert_eq!(t.into_bytes(), w.into_inner().unwrap());
    }
}
