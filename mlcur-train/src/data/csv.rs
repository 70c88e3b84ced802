//! Numeric CSV files: an optional header row, then rows of numbers, all of one width.

use std::path::Path;

use crate::error::TrainError;

/// A numeric table.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// Column names, when the first row is not numeric.
    pub header: Option<Vec<String>>,
    /// Number of columns.
    pub cols: usize,
    /// Values, row-major (without the text column).
    pub data: Vec<f64>,
    /// The text column's cells, one per row, when one was asked for and the header has it.
    pub text: Option<Vec<String>>,
}

impl Table {
    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.data.len().checked_div(self.cols).unwrap_or(0)
    }
}

/// Reads a numeric CSV file. Errors name the row (1-based, as an editor shows it) and column.
///
/// # Errors
///
/// [`TrainError::Io`] when the file cannot be read; [`TrainError::Data`] naming the row and column
/// of a malformed or non-numeric cell, or rows of different lengths.
pub fn read_table(path: &Path) -> Result<Table, TrainError> {
    crate::memory::check_file(path)?;
    let bytes =
        std::fs::read(path).map_err(|source| TrainError::Io { path: path.into(), source })?;
    parse_table(&bytes, path)
}

/// Parses numeric CSV bytes (`path` names them in errors).
///
/// # Errors
///
/// [`TrainError::Data`] naming the row and column of a malformed or non-numeric cell, or rows of
/// different lengths.
pub fn parse_table(bytes: &[u8], path: &Path) -> Result<Table, TrainError> {
    parse_table_with(bytes, path, None)
}

/// Reads a numeric CSV file in which one column, named `text_column` in the header (any
/// case), may hold text: its cells come back in [`Table::text`], the other columns as numbers.
///
/// # Errors
///
/// [`TrainError::Io`] when the file cannot be read; [`TrainError::Data`] for a malformed cell, rows
/// of different lengths, or a missing `text_column`.
pub fn read_table_with(path: &Path, text_column: &str) -> Result<Table, TrainError> {
    crate::memory::check_file(path)?;
    let bytes =
        std::fs::read(path).map_err(|source| TrainError::Io { path: path.into(), source })?;
    parse_table_with(&bytes, path, Some(text_column))
}

/// [`parse_table`], with an optional text column (see [`read_table_with`]).
///
/// # Errors
///
/// [`TrainError::Data`] for a malformed cell, rows of different lengths, or a missing
/// `text_column`.
pub fn parse_table_with(
    bytes: &[u8],
    path: &Path,
    text_column: Option<&str>,
) -> Result<Table, TrainError> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(bytes);
    let mut header: Option<Vec<String>> = None;
    let mut cols = None;
    let mut data = Vec::new();
    // The text column's index, once the header has named it.
    let mut text_at: Option<usize> = None;
    let mut text = Vec::new();
    for (i, record) in reader.records().enumerate() {
        let line = i + 1;
        let record = record.map_err(|e| TrainError::data(path, format!("line {line}: {e}")))?;
        if record.iter().all(str::is_empty) {
            continue;
        }
        if let Some(t) = text_at {
            text.push(record.get(t).unwrap_or_default().to_owned());
        }
        let parsed: Result<Vec<f64>, usize> = record
            .iter()
            .enumerate()
            .filter(|&(j, _)| Some(j) != text_at)
            .map(|(j, f)| f.parse::<f64>().map_err(|_| j))
            .collect();
        match parsed {
            Ok(values) => {
                match cols {
                    None => cols = Some(values.len()),
                    Some(c) if c != values.len() => {
                        return Err(TrainError::data(
                            path,
                            format!(
                                "line {line} has {} columns, earlier rows have {c}",
                                values.len()
                            ),
                        ));
                    }
                    _ => {}
                }
                data.extend(values);
            }
            // A header names every column: a first row with a cell that is, or starts like, a
            // number ("0.1x") is a data row with a typo, not a header (it would silently lose a
            // row).
            Err(_) if cols.is_none() && header.is_none() && !record.iter().any(looks_numeric) => {
                let names: Vec<String> = record.iter().map(str::to_owned).collect();
                text_at =
                    text_column.and_then(|t| names.iter().position(|n| n.eq_ignore_ascii_case(t)));
                cols = Some(record.len() - usize::from(text_at.is_some()));
                header = Some(match text_at {
                    Some(t) => names
                        .into_iter()
                        .enumerate()
                        .filter(|&(j, _)| j != t)
                        .map(|(_, n)| n)
                        .collect(),
                    None => names,
                });
            }
            Err(j) => {
                let hint = if cols.is_none() && header.is_none() {
                    " (a header row holds only names, a data row only numbers)"
                } else {
                    ""
                };
                return Err(TrainError::data(
                    path,
                    format!(
                        "line {line}, column {}: '{}' is not a number{hint}",
                        j + 1,
                        &record[j]
                    ),
                ));
            }
        }
    }
    let cols = cols.unwrap_or(0);
    if data.is_empty() {
        return Err(TrainError::data(path, "no data rows"));
    }
    Ok(Table { header, cols, data, text: text_at.map(|_| text) })
}

/// Whether a cell is a number or starts like one: a digit, or a sign or point before one.
fn looks_numeric(cell: &str) -> bool {
    if cell.parse::<f64>().is_ok() {
        return true;
    }
    let b = cell.as_bytes();
    let digit_at = |i: usize| b.get(i).is_some_and(u8::is_ascii_digit);
    match b.first() {
        Some(c) if c.is_ascii_digit() => true,
        Some(b'+' | b'-') => digit_at(1) || (b.get(1) == Some(&b'.') && digit_at(2)),
        Some(b'.') => digit_at(1),
        _ => false,
    }
}

/// Writes a numeric table as CSV text.
pub fn table_text(header: Option<&[String]>, cols: usize, data: &[f64]) -> String {
    let mut out = String::new();
    if let Some(h) = header {
        out.push_str(&h.join(","));
        out.push('\n');
    }
    for row in data.chunks(cols.max(1)) {
        let cells: Vec<String> = row.iter().map(|v| format!("{v:e}")).collect();
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    out
}
