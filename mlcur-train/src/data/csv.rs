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
    /// Values, row-major.
    pub data: Vec<f64>,
}

impl Table {
    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.data.len().checked_div(self.cols).unwrap_or(0)
    }
}

/// Reads a numeric CSV file. Errors name the row (1-based, as an editor shows it) and column.
pub fn read_table(path: &Path) -> Result<Table, TrainError> {
    let bytes =
        std::fs::read(path).map_err(|source| TrainError::Io { path: path.into(), source })?;
    parse_table(&bytes, path)
}

/// Parses numeric CSV bytes (`path` names them in errors).
pub fn parse_table(bytes: &[u8], path: &Path) -> Result<Table, TrainError> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(bytes);
    let mut header = None;
    let mut cols = None;
    let mut data = Vec::new();
    for (i, record) in reader.records().enumerate() {
        let line = i + 1;
        let record = record.map_err(|e| TrainError::data(path, format!("line {line}: {e}")))?;
        if record.iter().all(str::is_empty) {
            continue;
        }
        let parsed: Result<Vec<f64>, usize> =
            record.iter().enumerate().map(|(j, f)| f.parse::<f64>().map_err(|_| j)).collect();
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
            Err(_) if cols.is_none() && header.is_none() => {
                header = Some(record.iter().map(str::to_owned).collect::<Vec<_>>());
                cols = Some(record.len());
            }
            Err(j) => {
                return Err(TrainError::data(
                    path,
                    format!("line {line}, column {}: '{}' is not a number", j + 1, &record[j]),
                ));
            }
        }
    }
    let cols = cols.unwrap_or(0);
    if data.is_empty() {
        return Err(TrainError::data(path, "no data rows"));
    }
    Ok(Table { header, cols, data })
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
