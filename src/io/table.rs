//! OpenSim `.mot` / `.sto` tables and CSV tables with a header line: one reader and one writer.
//!
//! File layout (opensim.md §3):
//!
//! ```text
//! <name line, e.g. `Coordinates`>        optional
//! version=1                              key=value lines, all optional
//! nRows=121                              (OpenSim 3 writes nRows/nColumns, 4 may omit them)
//! nColumns=3
//! inDegrees=yes                          missing: radians
//! <free text>
//! endheader
//! time<TAB>r_shoulder_elev<TAB>...       column labels, the first one the time
//! 0.000<TAB>-0.034<TAB>...               numeric rows
//! ```
//!
//! Without an `endheader` line the file is a CSV table: its first non-empty line holds the
//! column labels (comma separated). Fields are separated by tabs, commas or runs of spaces
//! (whichever the label line uses); the `csv` crate splits them. Every error names the file,
//! the row or column and the reason.

use crate::error::{listed, quoted, Result, SinewError};
use crate::io::atomic::AtomicFile;
use crate::model::TimeSeries;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// A table read from a file: the time column and the named data columns.
#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    /// The file (names it in errors).
    pub path: PathBuf,
    /// The header's `key=value` pairs in file order (e.g. `("inDegrees", "yes")`); empty for
    /// a CSV table.
    pub header: Vec<(String, String)>,
    /// Labels of the data columns (the time column's label excluded), as written.
    pub labels: Vec<String>,
    /// Times (s), strictly increasing.
    pub time: Vec<f64>,
    /// One vector per label, each as long as `time`.
    pub columns: Vec<Vec<f64>>,
    /// Rows left out because they repeat the row before them (the same time, every value within
    /// [`REPEATED_ROW_TOLERANCE`]: OpenSim's RRA and CMC write a run's last state twice).
    pub repeated_rows: usize,
}

/// A row at the time of the row before it whose every value agrees with that row's within this
/// (relative, and absolute below 1) is a repeat, left out ([`Table::repeated_rows`]).
pub const REPEATED_ROW_TOLERANCE: f64 = 1e-9;

/// The field separator of a table, taken from its label line.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Separator {
    Tab,
    Comma,
    /// One or more spaces (collapsed before splitting).
    Spaces,
}

impl Table {
    /// A header value by key (case-insensitive), trimmed.
    pub fn header_value(&self, key: &str) -> Option<&str> {
        self.header.iter().find(|(k, _)| k.eq_ignore_ascii_case(key)).map(|(_, v)| v.as_str())
    }

    /// `inDegrees`: `Some(true)` for `yes`, `Some(false)` for `no`, `None` when absent (OpenSim
    /// then means radians).
    pub fn in_degrees(&self) -> Option<bool> {
        self.header_value("inDegrees").map(|v| v.eq_ignore_ascii_case("yes") || v.eq_ignore_ascii_case("true"))
    }

    /// The error type of this table: the file, a field (`row 4 column r_elbow_flex`, `header`,
    /// `inDegrees`, ...) and the reason.
    pub fn error(&self, field: impl Into<String>, reason: impl Into<String>) -> SinewError {
        SinewError::Invalid { path: self.path.clone(), field: field.into(), reason: reason.into() }
    }

    /// Index of the column labelled `label` (exact match).
    pub fn column(&self, label: &str) -> Option<usize> {
        self.labels.iter().position(|l| l == label)
    }

    /// Duration `t_last − t_first` (s).
    pub fn duration(&self) -> f64 {
        match (self.time.first(), self.time.last()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        }
    }
}

/// Read a `.mot` / `.sto` file or a CSV table with a header line.
pub fn read_table(path: &Path) -> Result<Table> {
    let text = std::fs::read_to_string(path).map_err(|source| SinewError::Io {
        path: path.to_path_buf(),
        action: "read",
        source,
    })?;
    parse_table(&text, path)
}

/// [`read_table`] on text already read; `path` names it in errors.
pub fn parse_table(text: &str, path: &Path) -> Result<Table> {
    let bad = |field: String, reason: String| SinewError::Invalid { path: path.to_path_buf(), field, reason };
    let lines: Vec<&str> = text.lines().collect();
    // The header, when there is one, ends at a line `endheader`.
    let end = lines.iter().position(|l| l.trim().eq_ignore_ascii_case("endheader"));
    let mut header = Vec::new();
    let body_start = match end {
        Some(e) => {
            for l in &lines[..e] {
                if let Some((k, v)) = l.split_once('=') {
                    let k = k.trim();
                    if !k.is_empty() && !k.contains(char::is_whitespace) {
                        header.push((k.to_string(), v.trim().to_string()));
                    }
                }
            }
            e + 1
        }
        None => 0,
    };
    // Line numbers (1-based) of the non-empty lines after the header.
    let body: Vec<(usize, &str)> = lines
        .iter()
        .enumerate()
        .skip(body_start)
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| (i + 1, *l))
        .collect();
    let Some(&(label_line, label_text)) = body.first() else {
        return Err(bad(
            "header".into(),
            "no column labels: the file needs a line of labels (`time` then one per column) after `endheader`, or as its first line for a CSV table".into(),
        ));
    };
    let sep = if label_text.contains('\t') {
        Separator::Tab
    } else if label_text.contains(',') {
        Separator::Comma
    } else {
        Separator::Spaces
    };
    let labels_all = split_line(label_text, sep, path, label_line)?;
    if labels_all.iter().all(|h| h.parse::<f64>().is_ok()) {
        return Err(bad(
            "header".into(),
            format!(
                "line {label_line} `{}` holds only numbers, but a header line is required: `t, <joint>, …` \
                 (a time column, then one column per joint; a `_deg` suffix marks a CSV column in degrees, \
                 e.g. `t, shoulder_deg, elbow_deg`, otherwise radians)",
                listed(&labels_all)
            ),
        ));
    }
    if labels_all.len() < 2 {
        return Err(bad(
            "header".into(),
            format!(
                "line {label_line} has {} column label(s) (`{}`): a time column and at least one data column are needed",
                labels_all.len(),
                listed(&labels_all)
            ),
        ));
    }
    // (A set: a table may have 10⁵ columns.)
    let mut seen = std::collections::HashSet::with_capacity(labels_all.len());
    for (k, l) in labels_all.iter().enumerate() {
        if l.is_empty() {
            return Err(bad(format!("line {label_line}"), format!("column label {} is empty", k + 1)));
        }
        if !seen.insert(l.as_str()) {
            return Err(bad(format!("line {label_line}"), format!("column label `{}` appears twice", quoted(l))));
        }
    }
    let ncol = labels_all.len();
    let labels: Vec<String> = labels_all[1..].to_vec();
    let mut time = Vec::new();
    let mut columns = vec![Vec::new(); ncol - 1];
    let mut rows = RowSplitter::new(&body[1..], sep, path);
    let mut repeated_rows = 0;
    let mut values = Vec::with_capacity(ncol);
    for (row, &(line_no, line)) in body.iter().skip(1).enumerate() {
        let row_no = row + 1;
        let fields = rows.next(line, line_no)?;
        if fields.len() != ncol {
            return Err(bad(
                format!("row {row_no} (line {line_no})"),
                format!("has {} values, the label line has {ncol} columns", fields.len()),
            ));
        }
        values.clear();
        for (c, v) in fields.iter().enumerate() {
            let x: f64 = v.parse().map_err(|_| {
                bad(
                    format!("row {row_no} (line {line_no}) column {}", quoted(&labels_all[c])),
                    format!("`{}` is not a number", quoted(v)),
                )
            })?;
            if !x.is_finite() {
                return Err(bad(
                    format!("row {row_no} (line {line_no}) column {}", quoted(&labels_all[c])),
                    format!("must be finite, got {}", quoted(v)),
                ));
            }
            values.push(x);
        }
        if let Some(&last) = time.last() {
            // OpenSim's tools (RRA, CMC) write a run's last state twice (gait10dof18musc's
            // RRA kinematics: the two agree to 1e-10°): a row at the time of the one before it
            // that repeats it to print precision is dropped; any other time that does not
            // increase is an error.
            let same = |a: f64, b: f64| (a - b).abs() <= REPEATED_ROW_TOLERANCE * a.abs().max(b.abs()).max(1.0);
            let repeat = values[0] == last
                && columns.iter().zip(&values[1..]).all(|(col, x)| col.last().is_some_and(|y| same(*x, *y)));
            if repeat {
                repeated_rows += 1;
                continue;
            }
            if values[0] <= last {
                return Err(bad(
                    format!("row {row_no} (line {line_no}) column {}", quoted(&labels_all[0])),
                    format!("times must increase strictly: {} s follows {last} s", values[0]),
                ));
            }
        }
        time.push(values[0]);
        for (col, x) in columns.iter_mut().zip(&values[1..]) {
            col.push(*x);
        }
    }
    if time.len() < 2 {
        return Err(bad("rows".into(), format!("needs at least two rows of numbers, found {}", time.len())));
    }
    let table = Table { path: path.to_path_buf(), header, labels, time, columns, repeated_rows };
    if let Some(v) = table.header_value("nRows") {
        let rows = table.time.len() + repeated_rows;
        match v.parse::<usize>() {
            Ok(k) if k == rows => {}
            Ok(k) => return Err(table.error("nRows", format!("says {k} rows, the table has {rows}"))),
            Err(_) => return Err(table.error("nRows", format!("`{v}` is not a row count"))),
        }
    }
    if let Some(v) = table.header_value("nColumns") {
        match v.parse::<usize>() {
            Ok(k) if k == ncol => {}
            Ok(k) => return Err(table.error("nColumns", format!("says {k} columns, the label line has {ncol}"))),
            Err(_) => return Err(table.error("nColumns", format!("`{v}` is not a column count"))),
        }
    }
    if let Some(v) = table.header_value("inDegrees") {
        let ok = ["yes", "no", "true", "false"].iter().any(|w| v.eq_ignore_ascii_case(w));
        if !ok {
            return Err(table.error("inDegrees", format!("must be `yes` or `no`, got `{v}`")));
        }
    }
    Ok(table)
}

/// One line as the `csv` crate reads it: trimmed, runs of spaces collapsed to one for a
/// space-separated table; and its delimiter.
fn line_text(line: &str, sep: Separator) -> (String, u8) {
    match sep {
        Separator::Tab => (line.trim().to_string(), b'\t'),
        Separator::Comma => (line.trim().to_string(), b','),
        Separator::Spaces => (line.split_whitespace().collect::<Vec<_>>().join(" "), b' '),
    }
}

/// A `csv` reader for a table's lines, each line one record with trimmed fields.
fn csv_reader<R: std::io::Read>(text: R, delimiter: u8) -> csv::Reader<R> {
    csv::ReaderBuilder::new()
        .has_headers(false)
        .delimiter(delimiter)
        .trim(csv::Trim::All)
        .flexible(true)
        .from_reader(text)
}

/// The error for a line the `csv` crate cannot split.
fn split_error(path: &Path, line_no: usize, e: csv::Error) -> SinewError {
    SinewError::Invalid {
        path: path.to_path_buf(),
        field: format!("line {line_no}"),
        reason: format!("cannot split the line into fields: {e}"),
    }
}

/// Split one line into trimmed fields with the `csv` crate.
fn split_line(line: &str, sep: Separator, path: &Path, line_no: usize) -> Result<Vec<String>> {
    let mut record = csv::StringRecord::new();
    split_into(line, sep, path, line_no, &mut record)?;
    Ok(record.iter().map(str::to_string).collect())
}

/// [`split_line`] into `record` (cleared first), whose buffers the next line reuses.
fn split_into(line: &str, sep: Separator, path: &Path, line_no: usize, record: &mut csv::StringRecord) -> Result<()> {
    let (text, delimiter) = line_text(line, sep);
    record.clear();
    match csv_reader(text.as_bytes(), delimiter).read_record(record) {
        Ok(_) => Ok(()),
        Err(e) => Err(split_error(path, line_no, e)),
    }
}

/// The data rows of a table split by one `csv` reader over all of them (building a reader
/// costs more than splitting a row), each line one record as [`split_line`] makes it. A row
/// with a quote character could open a field across lines and a carriage return could end
/// one inside a line, so a table with either is split line by line instead.
struct RowSplitter<'a> {
    reader: Option<csv::Reader<std::io::Cursor<Vec<u8>>>>,
    record: csv::StringRecord,
    sep: Separator,
    path: &'a Path,
}

impl<'a> RowSplitter<'a> {
    fn new(rows: &[(usize, &str)], sep: Separator, path: &'a Path) -> RowSplitter<'a> {
        let joined = (!rows.iter().any(|(_, l)| l.contains(['"', '\r']))).then(|| {
            let mut text = String::new();
            let mut delimiter = b',';
            for (_, l) in rows {
                let (t, d) = line_text(l, sep);
                text.push_str(&t);
                text.push('\n');
                delimiter = d;
            }
            (text, delimiter)
        });
        let reader = joined.map(|(text, d)| csv_reader(std::io::Cursor::new(text.into_bytes()), d));
        RowSplitter { reader, record: csv::StringRecord::new(), sep, path }
    }

    /// The fields of the next row, `line` (line `line_no` of the file), in one record whose
    /// buffers every row reuses (no string per field).
    fn next(&mut self, line: &str, line_no: usize) -> Result<&csv::StringRecord> {
        if let Some(reader) = self.reader.as_mut() {
            match reader.read_record(&mut self.record) {
                Ok(true) => return Ok(&self.record),
                // Every row is one record; should the reader end early, the line is split alone.
                Ok(false) => {}
                Err(e) => return Err(split_error(self.path, line_no, e)),
            }
        }
        split_into(line, self.sep, self.path, line_no, &mut self.record)?;
        Ok(&self.record)
    }
}

/// What an OpenSim table holds, for its header.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TableKind {
    /// A motion (`.mot`): coordinates, `inDegrees=yes`.
    Motion,
    /// A storage of muscle quantities (`.sto`, e.g. activations or forces): `inDegrees=no`.
    Storage,
}

/// Write a table in OpenSim's format (`name`, `version=1`, `nRows`, `nColumns`, `inDegrees`,
/// `DataType=double`, `endheader`, tab-separated labels and rows), atomically. `labels`
/// excludes the time column; `rows[k]` holds one value per label at `time[k]`. Values are
/// written in their shortest exact decimal form (`format_number`), so [`read_table`] gives
/// them back bit for bit.
pub fn write_table(
    path: &Path,
    name: &str,
    kind: TableKind,
    labels: &[String],
    time: &[f64],
    rows: &[Vec<f64>],
) -> Result<()> {
    let text = format_table(name, kind, labels, time, rows);
    crate::io::atomic::write_atomic(path, text.as_bytes())
}

/// The text [`write_table`] writes.
pub fn format_table(name: &str, kind: TableKind, labels: &[String], time: &[f64], rows: &[Vec<f64>]) -> String {
    let mut s = String::with_capacity(64 + time.len() * (labels.len() + 1) * 24);
    format_table_header(&mut s, name, kind, labels, time.len());
    for (t, row) in time.iter().zip(rows) {
        format_table_row(&mut s, *t, row.iter().copied());
    }
    s
}

/// The header of a table of `rows` rows, its column labels included (what [`format_table`]
/// writes before the rows).
fn format_table_header(s: &mut String, name: &str, kind: TableKind, labels: &[String], rows: usize) {
    let degrees = match kind {
        TableKind::Motion => "yes",
        TableKind::Storage => "no",
    };
    let _ = writeln!(s, "{name}");
    let _ = writeln!(s, "version=1");
    let _ = writeln!(s, "nRows={rows}");
    let _ = writeln!(s, "nColumns={}", labels.len() + 1);
    let _ = writeln!(s, "inDegrees={degrees}");
    let _ = writeln!(s, "DataType=double");
    let _ = writeln!(s, "OpenSimVersion=4.6");
    let _ = writeln!(s, "Written by sinew {}", env!("CARGO_PKG_VERSION"));
    let _ = writeln!(s, "endheader");
    s.push_str("time");
    for l in labels {
        s.push('\t');
        s.push_str(l);
    }
    s.push('\n');
}

/// One row of a table: the time, then the values, tab-separated.
fn format_table_row(s: &mut String, t: f64, values: impl Iterator<Item = f64>) {
    format_number(s, t);
    for v in values {
        s.push('\t');
        format_number(s, v);
    }
    s.push('\n');
}

/// A table written row by row as it is made (memory does not grow with its length), through
/// the one output writer (`AtomicFile`): the same bytes as [`write_table`]. The header
/// names the number of rows announced at [`TableStream::create`]; should a different number
/// of rows arrive, [`TableStream::commit`] writes the table again with the right header.
pub struct TableStream {
    path: PathBuf,
    name: String,
    kind: TableKind,
    labels: Vec<String>,
    planned_rows: usize,
    rows: usize,
    header_bytes: u64,
    out: std::io::BufWriter<AtomicFile>,
    line: String,
}

impl TableStream {
    /// Start writing `path`, a table of (probably) `planned_rows` rows.
    pub fn create(path: &Path, name: &str, kind: TableKind, labels: &[String], planned_rows: usize) -> Result<Self> {
        let mut line = String::new();
        format_table_header(&mut line, name, kind, labels, planned_rows);
        let mut out = std::io::BufWriter::with_capacity(1 << 16, AtomicFile::create(path)?);
        out.write_all(line.as_bytes()).map_err(|e| io_error(path, e))?;
        Ok(TableStream {
            path: path.to_path_buf(),
            name: name.to_string(),
            kind,
            labels: labels.to_vec(),
            planned_rows,
            rows: 0,
            header_bytes: line.len() as u64,
            out,
            line,
        })
    }

    /// Append one row (one value per label).
    pub fn push_row(&mut self, t: f64, values: impl Iterator<Item = f64>) -> Result<()> {
        self.line.clear();
        format_table_row(&mut self.line, t, values);
        self.rows += 1;
        self.out.write_all(self.line.as_bytes()).map_err(|e| io_error(&self.path, e))
    }

    /// Put the table in place (see `AtomicFile::commit`).
    pub fn commit(self) -> Result<()> {
        let path = self.path.clone();
        let file = self.out.into_inner().map_err(|e| io_error(&path, e.into_error()))?;
        if self.rows == self.planned_rows {
            return file.commit();
        }
        // Another number of rows than announced: the header again, then the rows written.
        let Some(tmp) = file.temporary().map(Path::to_path_buf) else { return file.commit() };
        let mut header = String::new();
        format_table_header(&mut header, &self.name, self.kind, &self.labels, self.rows);
        let mut fixed = AtomicFile::create(&path)?;
        let copied = (|| -> std::io::Result<()> {
            use std::io::Seek;
            let mut body = std::fs::File::open(&tmp)?;
            body.seek(std::io::SeekFrom::Start(self.header_bytes))?;
            fixed.write_all(header.as_bytes())?;
            std::io::copy(&mut body, &mut fixed)?;
            Ok(())
        })();
        drop(file);
        copied.map_err(|e| io_error(&path, e))?;
        fixed.commit()
    }
}

fn io_error(path: &Path, source: std::io::Error) -> SinewError {
    SinewError::Io { path: path.to_path_buf(), action: "write", source }
}

/// Append `x` in its shortest decimal form that reads back to the same `f64` (Rust's `{}`),
/// switching to exponent form (`1.5e-9`) outside `[1e-6, 1e15)` so that no number is written
/// with hundreds of digits.
pub(crate) fn format_number(s: &mut String, x: f64) {
    let a = x.abs();
    if a == 0.0 || (1e-6..1e15).contains(&a) {
        crate::io::numfmt::push_display(s, x);
    } else {
        crate::io::numfmt::push_lower_exp(s, x);
    }
}

/// The columns of one table: sample times (s) and named columns of samples.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct NamedTable {
    /// Sample times (s), strictly increasing.
    pub time: Vec<f64>,
    /// `(name, samples)` in file order (the time column excluded).
    pub columns: Vec<(String, Vec<f64>)>,
}

impl NamedTable {
    /// The series of column `name`, if the table has it.
    pub fn series(&self, name: &str) -> Option<TimeSeries> {
        self.columns.iter().find(|(c, _)| c == name).map(|(_, y)| TimeSeries::new(self.time.clone(), y.clone()))
    }

    /// Column names (the time column excluded).
    pub fn names(&self) -> Vec<&str> {
        self.columns.iter().map(|(c, _)| c.as_str()).collect()
    }
}

/// Read a table of named columns (a load table) through [`read_table`]: the first column is
/// time (s). Errors name the file, the row and column, and the reason.
pub(crate) fn read_named_columns(path: &Path) -> Result<NamedTable> {
    let t = read_table(path)?;
    Ok(NamedTable { time: t.time, columns: t.labels.into_iter().zip(t.columns).collect() })
}

/// The columns named `names` of the table at `path` (read by [`read_table`]; other columns
/// are ignored): the times and one column per name, in the order of `names`. Every name must
/// have a column; the error names the missing ones (`what` says what they hold, e.g.
/// `activation`).
pub(crate) fn read_named_columns_of(path: &Path, names: &[String], what: &str) -> Result<(Vec<f64>, Vec<Vec<f64>>)> {
    let t = read_table(path)?;
    let missing: Vec<&str> = names.iter().filter(|m| t.column(m).is_none()).map(|m| m.as_str()).collect();
    if !missing.is_empty() {
        return Err(t.error(
            "columns",
            format!("no {what} column for {} (the file has: {})", missing.join(", "), t.labels.join(", ")),
        ));
    }
    let columns = names.iter().map(|m| t.columns[t.column(m).unwrap_or(0)].clone()).collect();
    Ok((t.time, columns))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_split_line_by_line_read_as_the_rows_split_by_one_reader() {
        // A quote or a carriage return in a row makes every row split alone (`split_into`, one
        // record reused); the numbers are those of the table without them.
        let plain = "t,a,b\n0,1.5,-2\n0.5, 3 ,4e-3\n1,5,6\n";
        let quoted = "t,a,b\r\n0,\"1.5\",-2\r\n0.5, 3 ,4e-3\r\n1,5,6\r\n";
        let (p, q) =
            (parse_table(plain, Path::new("p.csv")).unwrap(), parse_table(quoted, Path::new("q.csv")).unwrap());
        assert_eq!(p.labels, q.labels);
        assert_eq!(p.time, q.time);
        assert_eq!(p.columns, q.columns);
        assert_eq!(p.columns, vec![vec![1.5, 3.0, 5.0], vec![-2.0, 4e-3, 6.0]]);
    }
}
