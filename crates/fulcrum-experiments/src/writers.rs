//! The shared writers and readers of every experiment: per-step CSV rows, TOML files, serde rows.
//! (A module of its own so that traces, replays and runs depend on it and not on each other.)

use crate::ExperimentError;
use fulcrum_sim::EstimatorsConfig;
use nalgebra::Point3;
use serde::{Deserialize, Serialize};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

pub use fulcrum_estimation::MEASUREMENT_COLUMNS;

/// Where the fields of a row go: a CSV file ([`RowWriter`]) or columns in memory
/// ([`crate::observers::StepColumns`]); one function writes a step to either, so both hold the
/// same values.
pub trait RowSink {
    /// Appends one number (NaN = missing).
    fn number(&mut self, v: f64);
    /// Appends a text field.
    fn text(&mut self, s: &str);
    /// Appends a point's three coordinates, or three missing values.
    fn point(&mut self, p: Option<&Point3<f64>>) {
        match p {
            Some(p) => p.coords.iter().for_each(|v| self.number(*v)),
            None => (0..3).for_each(|_| self.number(f64::NAN)),
        }
    }
}

impl RowSink for RowWriter {
    fn number(&mut self, v: f64) {
        RowWriter::number(self, v)
    }
    fn text(&mut self, s: &str) {
        RowWriter::text(self, s)
    }
    fn point(&mut self, p: Option<&Point3<f64>>) {
        RowWriter::point(self, p)
    }
}

/// One column of [`Columns`].
#[derive(Debug, Clone, PartialEq)]
pub enum Column {
    /// Numbers (NaN where a CSV has an empty field).
    Numbers(Vec<f64>),
    /// Text (the hand's phase).
    Text(Vec<String>),
}

/// Rows kept in memory as named columns: a [`RowSink`] that fills column by column. A
/// column's kind (numbers or text) is set by the first row.
#[derive(Debug, Clone, PartialEq)]
pub struct Columns {
    names: Vec<String>,
    columns: Vec<Column>,
    cursor: usize,
    rows: usize,
    /// Rows to reserve once the first row has created the columns.
    reserve_hint: usize,
}

impl Columns {
    /// Empty columns with these names.
    pub fn new(names: Vec<String>) -> Self {
        Self {
            columns: Vec::with_capacity(names.len()),
            names,
            cursor: 0,
            rows: 0,
            reserve_hint: 0,
        }
    }

    /// Reserves room for `rows` more rows (before the first row, when that row has created the
    /// columns and set their kinds).
    pub fn reserve(&mut self, rows: usize) {
        if self.rows == 0 {
            self.reserve_hint = rows;
            return;
        }
        for c in &mut self.columns {
            match c {
                Column::Numbers(v) => v.reserve(rows),
                Column::Text(v) => v.reserve(rows),
            }
        }
    }

    /// Starts a row.
    pub fn begin_row(&mut self) {
        self.cursor = 0;
    }

    /// Ends a row: every column got exactly one field.
    pub fn end_row(&mut self) {
        assert_eq!(self.cursor, self.names.len(), "one field per column");
        self.rows += 1;
        if self.rows == 1 && self.reserve_hint > 0 {
            let hint = std::mem::take(&mut self.reserve_hint);
            self.reserve(hint);
        }
    }

    /// Rows so far.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Columns.
    pub fn width(&self) -> usize {
        self.names.len()
    }

    /// The names and the columns, in order.
    pub fn into_columns(self) -> Vec<(String, Column)> {
        self.names.into_iter().zip(self.columns).collect()
    }

    fn slot(&mut self, text: bool) -> &mut Column {
        if self.rows == 0 {
            self.columns.push(if text {
                Column::Text(Vec::new())
            } else {
                Column::Numbers(Vec::new())
            });
        }
        let c = self.cursor;
        self.cursor += 1;
        &mut self.columns[c]
    }
}

impl RowSink for Columns {
    fn number(&mut self, v: f64) {
        match self.slot(false) {
            Column::Numbers(c) => c.push(v),
            Column::Text(c) => c.push(String::new()),
        }
    }
    fn text(&mut self, s: &str) {
        match self.slot(true) {
            Column::Text(c) => c.push(s.to_owned()),
            Column::Numbers(c) => c.push(f64::NAN),
        }
    }
}

/// Writes CSV rows of f64 fields with the shortest representation that round-trips exactly;
/// a missing value is an empty field.
pub struct RowWriter {
    writer: csv::Writer<BufWriter<File>>,
    record: csv::ByteRecord,
    buf: ryu::Buffer,
    path: PathBuf,
}

impl RowWriter {
    /// Creates `path` and writes the header.
    pub fn create<S: AsRef<str>>(path: &Path, header: &[S]) -> Result<Self, ExperimentError> {
        let file = create_output(path)?;
        let mut writer = csv::Writer::from_writer(BufWriter::new(file));
        writer
            .write_record(header.iter().map(|h| h.as_ref()))
            .map_err(ExperimentError::csv(path))?;
        Ok(Self {
            writer,
            record: csv::ByteRecord::new(),
            buf: ryu::Buffer::new(),
            path: path.to_owned(),
        })
    }

    /// Appends one number to the current row (NaN as an empty field).
    pub fn number(&mut self, v: f64) {
        if v.is_finite() {
            self.record.push_field(self.buf.format_finite(v).as_bytes());
        } else if v.is_nan() {
            self.record.push_field(b"");
        } else if v > 0.0 {
            self.record.push_field(b"inf");
        } else {
            self.record.push_field(b"-inf");
        }
    }

    /// Appends a point, or three empty fields.
    pub fn point(&mut self, p: Option<&Point3<f64>>) {
        match p {
            Some(p) => p.coords.iter().for_each(|v| self.number(*v)),
            None => (0..3).for_each(|_| self.record.push_field(b"")),
        }
    }

    /// Appends a text field.
    pub fn text(&mut self, s: &str) {
        self.record.push_field(s.as_bytes());
    }

    /// Ends the row.
    pub fn end_row(&mut self) -> Result<(), ExperimentError> {
        self.writer
            .write_byte_record(&self.record)
            .map_err(ExperimentError::csv(&self.path))?;
        self.record.clear();
        Ok(())
    }

    /// Flushes to disk.
    pub fn flush(&mut self) -> Result<(), ExperimentError> {
        self.writer.flush().map_err(ExperimentError::io(&self.path))
    }

    /// The file written.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for RowWriter {
    fn drop(&mut self) {
        // Keep what was computed even when a run ends with an error.
        let _ = self.writer.flush();
    }
}

/// `name_x, name_y, name_z`.
pub fn xyz(name: &str) -> [String; 3] {
    [
        format!("{name}_x"),
        format!("{name}_y"),
        format!("{name}_z"),
    ]
}

/// The file `fulcrum estimate --config` reads: an `[estimators]` table and, in the sidecar files
/// the experiments write, a `[run]` table saying where the stream came from (ignored here).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimateConfigFile {
    /// What runs.
    #[serde(default)]
    pub estimators: EstimatorsConfig,
    /// Provenance, free-form.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run: Option<toml::Table>,
}

/// Reads a TOML file, naming the file in any error.
pub fn read_toml<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, ExperimentError> {
    let text = ExperimentError::read_text(path)?;
    toml::from_str(&text).map_err(|e| ExperimentError::Toml {
        path: path.to_owned(),
        message: e.to_string(),
    })
}

/// Writes a TOML file.
pub fn write_toml<T: Serialize>(path: &Path, value: &T) -> Result<(), ExperimentError> {
    let text = toml::to_string(value).map_err(|e| ExperimentError::Toml {
        path: path.to_owned(),
        message: e.to_string(),
    })?;
    write_atomically(path, text.as_bytes())
}

/// The files this command reads (its scenes, records, baselines, configurations), by canonical
/// path and file identity: no output may replace one ([`guard_inputs`]).
static INPUTS: std::sync::Mutex<Vec<Input>> = std::sync::Mutex::new(Vec::new());

/// An input's canonical path and its file identity (device, inode).
type Input = (PathBuf, Option<(u64, u64)>);

fn identity(path: &Path) -> Option<(u64, u64)> {
    use std::os::unix::fs::MetadataExt;
    std::fs::metadata(path).ok().map(|m| (m.dev(), m.ino()))
}

/// Declares the inputs of this command: every later output path is refused if it is one of
/// them (the same canonical path, or the same file through another name — a hard link).
pub fn guard_inputs<'a>(paths: impl IntoIterator<Item = &'a Path>) {
    let mut inputs = INPUTS.lock().unwrap_or_else(|p| p.into_inner());
    for p in paths {
        let canonical = std::fs::canonicalize(p).unwrap_or_else(|_| p.to_owned());
        inputs.push((canonical, identity(p)));
    }
}

/// The input `path` would replace, if any.
fn input_at(path: &Path) -> Option<PathBuf> {
    let inputs = INPUTS.lock().unwrap_or_else(|p| p.into_inner());
    if inputs.is_empty() {
        return None;
    }
    let canonical = std::fs::canonicalize(path).ok();
    let id = identity(path);
    inputs
        .iter()
        .find(|(c, i)| canonical.as_ref() == Some(c) || (id.is_some() && *i == id))
        .map(|(c, _)| c.clone())
}

/// How an output reaches its path.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Sink {
    /// A regular file (or none yet), replaced atomically: at this path (a symlink's target).
    Atomic(PathBuf),
    /// A character device or a FIFO (`/dev/stdout`, a pipe someone reads): written through, never
    /// replaced by a file.
    Through(PathBuf),
}

fn refused(path: &Path, message: String) -> ExperimentError {
    ExperimentError::Output {
        path: path.to_owned(),
        message,
    }
}

/// Where `path` leads, by the one rule of every file the tool writes: a regular file or a new one
/// is written atomically; a symlink is followed (its target is written, the link stays); a
/// character device or a FIFO is written through; a folder, a block device, a socket, a dangling
/// symlink and any input of the command are refused, with the reason.
fn sink(path: &Path) -> Result<Sink, ExperimentError> {
    use std::os::unix::fs::FileTypeExt;
    let target = match std::fs::symlink_metadata(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Sink::Atomic(path.into())),
        Err(e) => return Err(ExperimentError::io(path)(e)),
        Ok(m) if m.file_type().is_symlink() => std::fs::canonicalize(path).map_err(|_| {
            refused(
                path,
                "a symlink to nothing: refusing to write through it (remove it or point it at a file)"
                    .into(),
            )
        })?,
        Ok(_) => path.to_owned(),
    };
    if let Some(input) = input_at(&target) {
        return Err(refused(
            path,
            format!(
                "an input of this command ({}): refusing to write over it (choose another output)",
                input.display()
            ),
        ));
    }
    let kind = match std::fs::metadata(&target) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Sink::Atomic(target)),
        Err(e) => return Err(ExperimentError::io(path)(e)),
        Ok(m) => m.file_type(),
    };
    if kind.is_file() {
        Ok(Sink::Atomic(target))
    } else if kind.is_char_device() || kind.is_fifo() {
        Ok(Sink::Through(target))
    } else {
        let what = if kind.is_dir() {
            "a folder, not a file"
        } else if kind.is_block_device() {
            "a block device: refusing to write a report onto it"
        } else {
            "neither a file, a character device nor a FIFO: refusing to write to it"
        };
        Err(refused(path, what.into()))
    }
}

/// Checks up front that `path` may be written (the rule of `sink`), so that a refused output
/// is an error before the work, not after it.
pub fn check_output(path: &Path) -> Result<(), ExperimentError> {
    sink(path).map(|_| ())
}

/// Opens a character device or a FIFO for writing, without creating or truncating anything; a
/// FIFO without a reader is an error, not a hang.
fn open_through(path: &Path) -> Result<File, ExperimentError> {
    use std::os::unix::fs::OpenOptionsExt;
    // A non-blocking open fails at once when a FIFO has no reader; then the file is opened again,
    // blocking, so that a reader slower than the writer is waited for, not an error. The probe
    // stays open until the second open has returned: closed before it, the reader could see no
    // writer at all, read end-of-file and leave, and the second open would wait for ever (a race
    // that hung a CI run).
    let _probe = std::fs::OpenOptions::new()
        .write(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(path)
        .map_err(|e| {
            if e.raw_os_error() == Some(libc::ENXIO) {
                refused(
                    path,
                    "a FIFO that nobody reads: start the reader first".into(),
                )
            } else {
                ExperimentError::io(path)(e)
            }
        })?;
    std::fs::OpenOptions::new()
        .write(true)
        .open(path)
        .map_err(ExperimentError::io(path))
}

/// Opens `path` for a file written as it goes (a per-step CSV, a sweep's partial rows), by the
/// rule of `sink`: a regular file is created or truncated (or a symlink's target), a device or
/// FIFO written through, anything else refused.
pub fn create_output(path: &Path) -> Result<File, ExperimentError> {
    match sink(path)? {
        Sink::Atomic(p) => File::create(&p).map_err(ExperimentError::io(path)),
        Sink::Through(p) => open_through(&p),
    }
}

/// Writes `bytes` to `path` by the rule of `sink`. A regular file goes to a temporary file
/// beside it, renamed over it: a reader (or a `--resume`) sees the old file or the whole new one,
/// never a cut one (a full disk fails the write and leaves the old file).
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), ExperimentError> {
    let target = match sink(path)? {
        Sink::Atomic(p) => p,
        Sink::Through(p) => {
            use std::io::Write as _;
            return open_through(&p)?
                .write_all(bytes)
                .map_err(ExperimentError::io(path));
        }
    };
    let name = target
        .file_name()
        .map_or_else(|| "out".into(), |n| n.to_string_lossy().into_owned());
    let tmp = target.with_file_name(format!(".{name}.tmp"));
    let written = std::fs::write(&tmp, bytes).and_then(|_| std::fs::rename(&tmp, &target));
    if let Err(e) = written {
        let _ = std::fs::remove_file(&tmp);
        return Err(ExperimentError::Io {
            path: path.to_owned(),
            source: e,
        });
    }
    Ok(())
}

/// Moves a finished file (written at `tmp`, beside `path`, e.g. a plot) to `path` by the rule
/// of `sink`: renamed over a regular file, copied through to a device or FIFO.
pub fn publish(tmp: &Path, path: &Path) -> Result<(), ExperimentError> {
    let result = match sink(path) {
        Ok(Sink::Atomic(p)) => std::fs::rename(tmp, &p).map_err(ExperimentError::io(path)),
        Ok(Sink::Through(p)) => std::fs::read(tmp)
            .map_err(ExperimentError::io(tmp))
            .and_then(|bytes| {
                use std::io::Write as _;
                open_through(&p)?
                    .write_all(&bytes)
                    .map_err(ExperimentError::io(path))
            }),
        Err(e) => Err(e),
    };
    let _ = std::fs::remove_file(tmp);
    result
}

/// Writes serde rows as a CSV with a header.
pub fn write_rows<T: serde::Serialize>(
    path: &std::path::Path,
    rows: &[T],
) -> Result<(), ExperimentError> {
    write_serialized(path, csv::Writer::from_writer(Vec::new()), rows)
}

/// Serialises `rows` after whatever `w` holds, and writes it all to `path` atomically.
fn write_serialized<T: serde::Serialize>(
    path: &std::path::Path,
    mut w: csv::Writer<Vec<u8>>,
    rows: &[T],
) -> Result<(), ExperimentError> {
    for r in rows {
        w.serialize(r).map_err(ExperimentError::csv(path))?;
    }
    let bytes = w
        .into_inner()
        .map_err(|e| ExperimentError::io(path)(e.into_error()))?;
    write_atomically(path, &bytes)
}

/// [`write_rows`] with the `header` written even when there are no rows (a table with nothing in
/// it is a header, never a 0-byte file). `header` must be `T`'s field names, in order.
pub fn write_table<T: serde::Serialize>(
    path: &std::path::Path,
    header: &[&str],
    rows: &[T],
) -> Result<(), ExperimentError> {
    let mut w = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(Vec::new());
    w.write_record(header).map_err(ExperimentError::csv(path))?;
    write_serialized(path, w, rows)
}

/// The header of a CSV being read, as owned names; an error names the file.
pub fn csv_header<R: std::io::Read>(
    reader: &mut csv::Reader<R>,
    path: &Path,
) -> Result<Vec<String>, ExperimentError> {
    Ok(reader
        .headers()
        .map_err(ExperimentError::csv(path))?
        .iter()
        .map(String::from)
        .collect())
}

/// Creates `dir` (with its parents) and checks that files can be written in it, before any
/// work: an unwritable `--out` is an error up front, not after the run.
pub fn prepare_out_dir(dir: &Path) -> Result<(), ExperimentError> {
    writable_dir_for("--out", dir)
}

/// What keeps `dir` from being a folder however it is made: it is a file, or a symlink to
/// nothing (dangling, or a loop). `None` when it is a folder or nothing yet.
pub fn not_a_folder(dir: &Path) -> Option<&'static str> {
    match (std::fs::symlink_metadata(dir), std::fs::metadata(dir)) {
        (Ok(_), Err(_)) => Some("a symlink to nothing: dangling, or a loop"),
        (_, Ok(m)) if !m.is_dir() => Some("a file"),
        _ => None,
    }
}

/// [`writable_dir`], its failure naming the option that gave the folder (`--out = … is invalid:
/// it must be a folder that can be created and written to (Not a directory (os error 20))`).
pub fn writable_dir_for(option: &str, dir: &Path) -> Result<(), ExperimentError> {
    if let Some(what) = not_a_folder(dir) {
        return Err(ExperimentError::param(
            option,
            dir.display(),
            &format!("a folder (this is {what})"),
        ));
    }
    writable_dir(dir).map_err(|e| match e {
        ExperimentError::Io { source, .. } => ExperimentError::param(
            option,
            dir.display(),
            &format!("a folder that can be created and written to ({source})"),
        ),
        other => other,
    })
}

/// Checks before any work that the file `path`, given with `option` (`--junit out/j.xml`), can
/// be written: not a folder (an existing one, or a path ending in `/`), its folder made and
/// writable, the file allowed by the rule of `sink` ([`check_output`]); each failure names the
/// option, the path and, for its folder, what is wrong there.
pub fn writable_file_for(option: &str, path: &Path) -> Result<(), ExperimentError> {
    let invalid =
        |requirement: String| ExperimentError::param(option, path.display(), &requirement);
    if path.is_dir() || path.as_os_str().as_encoded_bytes().ends_with(b"/") {
        return Err(invalid("a file, not a folder".into()));
    }
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let in_folder = |why: String| invalid(format!("a file in a folder ({} {why})", dir.display()));
    if let Some(what) = not_a_folder(dir) {
        return Err(in_folder(format!("is {what}")));
    }
    writable_dir(dir).map_err(|e| match e {
        ExperimentError::Io { source, .. } => {
            in_folder(format!("cannot be created and written to: {source}"))
        }
        other => other,
    })?;
    check_output(path)
}

/// Creates `dir` (with its parents) and checks that a file can be written in it: the one check
/// every command makes before its runs, so that hours of work are not lost to a read-only folder.
pub fn writable_dir(dir: &Path) -> Result<(), ExperimentError> {
    std::fs::create_dir_all(dir).map_err(ExperimentError::io(dir))?;
    let probe = dir.join(".fulcrum-write-probe");
    std::fs::write(&probe, b"").map_err(ExperimentError::io(dir))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}
