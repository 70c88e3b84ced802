//! Training data: ready-made sample sets (context c_i, vector w_i) and demonstrations
//! (trajectory T_i x D, optional timestamps, a context each), read from numpy or CSV files with
//! their shapes, lengths and values checked.

pub mod csv;
pub mod npy;

use std::path::{Path, PathBuf};

use faer::Mat;

use crate::error::TrainError;

/// Pairs (c_i, w_i): contexts N x C and samples N x W.
#[derive(Debug, Clone, PartialEq)]
pub struct SampleSet {
    /// Contexts, one row per sample (C may be 0: an unconditional mixture).
    pub contexts: Mat<f64>,
    /// Samples (vectors to predict), one row per sample.
    pub samples: Mat<f64>,
}

fn matrix(rows: usize, cols: usize, data: &[f64]) -> Mat<f64> {
    Mat::from_fn(rows, cols, |i, j| data[i * cols + j])
}

/// Checks every value is finite, naming the array and the row of the first that is not.
pub(crate) fn check_finite(
    path: &Path,
    what: &str,
    cols: usize,
    data: &[f64],
) -> Result<(), TrainError> {
    if let Some(k) = data.iter().position(|v| !v.is_finite()) {
        let (row, col) = (k / cols.max(1), k % cols.max(1));
        return Err(TrainError::data(
            path,
            format!("{what}: row {row}, column {col} is {} (values must be finite)", data[k]),
        ));
    }
    Ok(())
}

impl SampleSet {
    /// Builds a sample set, checking shapes and finiteness (`path` names the source in errors).
    ///
    /// # Errors
    ///
    /// [`TrainError::Data`] when the two matrices have different row counts, no rows, or a
    /// non-finite value.
    pub fn new(contexts: Mat<f64>, samples: Mat<f64>, path: &Path) -> Result<Self, TrainError> {
        if contexts.nrows() != samples.nrows() {
            return Err(TrainError::data(
                path,
                format!(
                    "{} contexts but {} samples: every sample needs its context",
                    contexts.nrows(),
                    samples.nrows()
                ),
            ));
        }
        if samples.nrows() == 0 {
            return Err(TrainError::data(path, "no samples"));
        }
        if samples.ncols() == 0 {
            return Err(TrainError::data(path, "samples have 0 columns: nothing to predict"));
        }
        for (what, m) in [("contexts", &contexts), ("samples", &samples)] {
            for i in 0..m.nrows() {
                for j in 0..m.ncols() {
                    if !m[(i, j)].is_finite() {
                        return Err(TrainError::data(
                            path,
                            format!(
                                "{what}: row {i}, column {j} is {} (values must be finite)",
                                m[(i, j)]
                            ),
                        ));
                    }
                }
            }
        }
        Ok(SampleSet { contexts, samples })
    }

    /// Number of samples N.
    pub fn len(&self) -> usize {
        self.samples.nrows()
    }

    /// Whether there are no samples (never, for a checked set).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Context dimension C.
    pub fn context_dim(&self) -> usize {
        self.contexts.ncols()
    }

    /// Sample dimension W.
    pub fn sample_dim(&self) -> usize {
        self.samples.ncols()
    }

    /// Reads arrays `contexts_name` (N x C) and `samples_name` (N x W) from an `.npz` file.
    ///
    /// # Errors
    ///
    /// [`TrainError::Io`] when the file cannot be read; [`TrainError::Data`] for a missing array, a
    /// wrong dtype or shape, non-finite values, or row counts that disagree; [`TrainError::Memory`]
    /// when the arrays would pass the memory limit.
    pub fn from_npz(
        path: &Path,
        contexts_name: &str,
        samples_name: &str,
    ) -> Result<Self, TrainError> {
        Self::from_archive(&mut npy::Npz::open(path)?, path, contexts_name, samples_name)
    }

    /// [`SampleSet::from_npz`] on an archive already open (`path` names it in errors).
    ///
    /// # Errors
    ///
    /// [`TrainError::Data`] for a missing array, a wrong dtype or shape, non-finite values, or row
    /// counts that disagree; [`TrainError::Memory`] when the arrays would pass the memory limit.
    pub fn from_archive<R: std::io::Read + std::io::Seek>(
        npz: &mut npy::Npz<R>,
        path: &Path,
        contexts_name: &str,
        samples_name: &str,
    ) -> Result<Self, TrainError> {
        let (n, c, cd) = npz.array(contexts_name)?.into_matrix(path, contexts_name)?;
        let (m, w, sd) = npz.array(samples_name)?.into_matrix(path, samples_name)?;
        check_finite(path, contexts_name, c, &cd)?;
        check_finite(path, samples_name, w, &sd)?;
        Self::new(matrix(n, c, &cd), matrix(m, w, &sd), path)
    }

    /// Reads contexts and samples from two CSV files (one row per sample).
    ///
    /// # Errors
    ///
    /// [`TrainError::Io`] when a file cannot be read; [`TrainError::Data`] for a malformed cell,
    /// non-finite values, or row counts that disagree.
    pub fn from_csv(contexts: &Path, samples: &Path) -> Result<Self, TrainError> {
        let c = csv::read_table(contexts)?;
        let s = csv::read_table(samples)?;
        check_finite(contexts, "contexts", c.cols, &c.data)?;
        check_finite(samples, "samples", s.cols, &s.data)?;
        Self::new(matrix(c.rows(), c.cols, &c.data), matrix(s.rows(), s.cols, &s.data), samples)
    }

    /// Reads a sample set by file extension: `.npz` (array names as given) or `.csv` pairs are
    /// handled by [`SampleSet::from_csv`].
    ///
    /// # Errors
    ///
    /// As [`SampleSet::from_npz`]; [`TrainError::Data`] for a file that is not `.npz` (a CSV
    /// sample set is two files: [`SampleSet::from_csv`]).
    pub fn from_file(
        path: &Path,
        contexts_name: &str,
        samples_name: &str,
    ) -> Result<Self, TrainError> {
        match path.extension().and_then(|e| e.to_str()) {
            Some("npz") => Self::from_npz(path, contexts_name, samples_name),
            _ => Err(TrainError::data(
                path,
                "expected an .npz archive holding a contexts and a samples array (a CSV sample set \
                 is two files, contexts and samples: SampleSet::from_csv)",
            )),
        }
    }

    /// The rows `idx`, in that order.
    pub fn select(&self, idx: &[usize]) -> SampleSet {
        SampleSet {
            contexts: Mat::from_fn(idx.len(), self.context_dim(), |i, j| {
                self.contexts[(idx[i], j)]
            }),
            samples: Mat::from_fn(idx.len(), self.sample_dim(), |i, j| self.samples[(idx[i], j)]),
        }
    }

    /// Writes the set as `.npz` bytes with arrays `contexts` and `samples`.
    pub fn to_npz_bytes(&self) -> Vec<u8> {
        let flat = |m: &Mat<f64>| -> Vec<f64> {
            (0..m.nrows()).flat_map(|i| (0..m.ncols()).map(move |j| m[(i, j)])).collect()
        };
        let (c, s) = (flat(&self.contexts), flat(&self.samples));
        npy::npz_bytes(&[
            ("contexts", self.len(), self.context_dim(), &c),
            ("samples", self.len(), self.sample_dim(), &s),
        ])
    }
}

/// One demonstration: a joint trajectory and its context.
#[derive(Debug, Clone, PartialEq)]
pub struct Demonstration {
    /// T x D joint positions.
    pub trajectory: Mat<f64>,
    /// Time stamps of the T rows (seconds, increasing), if recorded.
    pub timestamps: Option<Vec<f64>>,
    /// The context.
    pub context: Vec<f64>,
}

/// Writes demonstrations as the `.npz` [`demos_from_npz`] reads: `trajectories` (stacked),
/// `lengths`, `contexts` and, when every demonstration has them, `timestamps`.
pub fn demos_to_npz_bytes(demos: &[Demonstration]) -> Vec<u8> {
    let d = demos.first().map_or(0, |x| x.trajectory.ncols());
    let c = demos.first().map_or(0, |x| x.context.len());
    let traj: Vec<f64> = demos
        .iter()
        .flat_map(|x| {
            let m = &x.trajectory;
            (0..m.nrows()).flat_map(move |i| (0..m.ncols()).map(move |j| m[(i, j)]))
        })
        .collect();
    let lengths: Vec<f64> = demos.iter().map(|x| x.trajectory.nrows() as f64).collect();
    let contexts: Vec<f64> = demos.iter().flat_map(|x| x.context.iter().copied()).collect();
    let total = traj.len() / d.max(1);
    let stamps: Option<Vec<f64>> =
        demos.iter().map(|x| x.timestamps.clone()).collect::<Option<Vec<_>>>().map(|v| v.concat());
    let mut arrays: Vec<(&str, usize, usize, &[f64])> = vec![
        ("trajectories", total, d, &traj),
        ("lengths", demos.len(), 1, &lengths),
        ("contexts", demos.len(), c, &contexts),
    ];
    if let Some(s) = &stamps {
        arrays.push(("timestamps", s.len(), 1, s));
    }
    npy::npz_bytes(&arrays)
}

/// Reads demonstrations from an `.npz` file: `trajectories` (sum T_i x D, the demonstrations
/// stacked) with `lengths` (N integers T_i), or `trajectories` N x T x D (equal lengths, no
/// `lengths` needed); `contexts` (N x C) and optionally `timestamps` (sum T_i values, or N x T).
///
/// # Errors
///
/// [`TrainError::Io`] when the file cannot be read; [`TrainError::Data`] for missing or
/// contradicting arrays (trajectories, lengths, contexts, timestamps), wrong shapes or non-finite
/// values.
pub fn demos_from_npz(path: &Path, contexts_name: &str) -> Result<Vec<Demonstration>, TrainError> {
    demos_from_archive(&mut npy::Npz::open(path)?, path, contexts_name)
}

/// [`demos_from_npz`] on an archive already open (`path` names it in errors).
///
/// # Errors
///
/// [`TrainError::Data`] for missing or contradicting arrays (trajectories, lengths, contexts,
/// timestamps), wrong shapes or non-finite values.
pub fn demos_from_archive<R: std::io::Read + std::io::Seek>(
    npz: &mut npy::Npz<R>,
    path: &Path,
    contexts_name: &str,
) -> Result<Vec<Demonstration>, TrainError> {
    let (n, c, cd) = npz.array(contexts_name)?.into_matrix(path, contexts_name)?;
    check_finite(path, contexts_name, c, &cd)?;
    let trajectories = npz.array("trajectories")?;
    // numpy's usual layout, (n_demos, T, D) of equal lengths, stands for n stacked
    // demonstrations of T rows each.
    let equal = match trajectories.shape.as_slice() {
        &[count, t, _] => Some((count, t)),
        _ => None,
    };
    let (total, d, td) = match trajectories.shape.as_slice() {
        &[count, t, d] => {
            let rows = count.checked_mul(t).ok_or_else(|| {
                TrainError::data(path, "trajectories: the shape's row count overflows")
            })?;
            (rows, d, trajectories.data)
        }
        _ => trajectories.into_matrix(path, "trajectories")?,
    };
    check_finite(path, "trajectories", d, &td)?;
    let lengths = match (equal, npz.contains("lengths")) {
        (Some((count, t)), false) => vec![t as f64; count],
        (Some((count, t)), true) => {
            let lengths = npz.array("lengths")?.data;
            if lengths.len() != count || lengths.iter().any(|&l| l != t as f64) {
                return Err(TrainError::data(
                    path,
                    format!(
                        "trajectories has shape ({count}, {t}, {d}), equal lengths of {t}, but \
                         'lengths' says otherwise: drop 'lengths', or stack demonstrations of \
                         different lengths as (sum T_i, D) with their lengths"
                    ),
                ));
            }
            lengths
        }
        (None, _) if !npz.contains("lengths") => {
            return Err(TrainError::data(
                path,
                "no 'lengths' array: give the demonstrations as a 3-D 'trajectories' array \
                 (n_demos, T, D), or stacked (sum T_i, D) with 'lengths' (n_demos)",
            ));
        }
        (None, _) => npz.array("lengths")?.data,
    };
    let stamps =
        if npz.contains("timestamps") { Some(npz.array("timestamps")?.data) } else { None };
    if let Some(s) = &stamps {
        check_finite(path, "timestamps", 1, s)?;
    }
    if lengths.len() != n {
        return Err(TrainError::data(path, format!("{} lengths for {n} contexts", lengths.len())));
    }
    let mut start = 0usize;
    let mut demos = Vec::with_capacity(n);
    for (i, &len) in lengths.iter().enumerate() {
        if !(len >= 1.0 && len.fract() == 0.0) {
            return Err(TrainError::data(
                path,
                format!("lengths: row {i} is {len}, expected a count >= 1"),
            ));
        }
        // Compared as floats first: a length of 1e30 would wrap start + len.
        if len > (total - start) as f64 {
            return Err(TrainError::data(
                path,
                format!("lengths sum past the {total} rows of 'trajectories' at demonstration {i}"),
            ));
        }
        let len = len as usize;
        let timestamps = match &stamps {
            Some(s) if s.len() == total => Some(s[start..start + len].to_vec()),
            Some(s) => {
                return Err(TrainError::data(
                    path,
                    format!("{} timestamps for {total} trajectory rows", s.len()),
                ));
            }
            None => None,
        };
        demos.push(Demonstration {
            trajectory: Mat::from_fn(len, d, |t, j| td[(start + t) * d + j]),
            timestamps,
            context: cd[i * c..(i + 1) * c].to_vec(),
        });
        start += len;
    }
    if start != total {
        return Err(TrainError::data(
            path,
            format!("lengths sum to {start}, 'trajectories' has {total} rows"),
        ));
    }
    check_demos(path, &demos)?;
    Ok(demos)
}

/// How the demonstration files of a folder were paired with the rows of its `contexts.csv`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Pairing {
    /// By the `file` column of `contexts.csv`: each row names its demonstration's file.
    FileColumn,
    /// In natural order of the file names: numbers inside names compare as numbers, so
    /// `d2.csv` comes before `d10.csv`.
    NaturalOrder,
}

/// Demonstrations read from a folder of CSV files, with how they were paired.
#[derive(Debug, Clone)]
pub struct CsvDemos {
    /// The demonstrations, in the order of the rows of `contexts.csv`.
    pub demos: Vec<Demonstration>,
    /// The file of every demonstration.
    pub files: Vec<PathBuf>,
    /// The rule that paired them.
    pub pairing: Pairing,
}

/// A file name as runs of text and numbers, numbers compared by value (natural order): each
/// number by its length without leading zeros, then its digits, so no length overflows.
fn natural_key(name: &str) -> Vec<(String, usize, String)> {
    let mut key = Vec::new();
    let mut chars = name.chars().peekable();
    while chars.peek().is_some() {
        let text: String = std::iter::from_fn(|| chars.next_if(|c| !c.is_ascii_digit())).collect();
        let digits: String = std::iter::from_fn(|| chars.next_if(char::is_ascii_digit)).collect();
        let value = digits.trim_start_matches('0').to_owned();
        key.push((text, value.len(), value));
    }
    key
}

/// Reads demonstrations from a folder: `contexts.csv` (one row per demonstration) and one CSV per
/// demonstration (T rows x D joints; a column named `t` or `time` holds timestamps). A column
/// named `file` in `contexts.csv` names each row's demonstration file; without it, the files
/// pair with the rows in natural order of their names (`d2.csv` before `d10.csv`), and names
/// that natural order cannot tell apart (`d5.csv` and `d05.csv`) are refused.
///
/// # Errors
///
/// As [`read_csv_demos`].
pub fn demos_from_csv_dir(dir: &Path) -> Result<Vec<Demonstration>, TrainError> {
    read_csv_demos(dir).map(|d| d.demos)
}

/// [`demos_from_csv_dir`], also saying which file went with which row and why.
///
/// # Errors
///
/// [`TrainError::Io`] when the folder or a file cannot be read; [`TrainError::Data`] for a
/// malformed file, demonstrations of different joint counts, a contexts file that does not pair one
/// row with each demonstration, or an ambiguous pairing.
pub fn read_csv_demos(dir: &Path) -> Result<CsvDemos, TrainError> {
    let contexts_path = dir.join("contexts.csv");
    let contexts = csv::read_table_with(&contexts_path, "file")?;
    check_finite(&contexts_path, "contexts", contexts.cols, &contexts.data)?;
    let mut found: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|source| TrainError::Io { path: dir.into(), source })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension().is_some_and(|e| e == "csv")
                && p.file_name().is_some_and(|n| n != "contexts.csv")
        })
        .collect();
    let name =
        |p: &Path| p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let (files, pairing) = match &contexts.text {
        Some(listed) => {
            let mut files = Vec::with_capacity(listed.len());
            for (row, f) in listed.iter().enumerate() {
                let path = dir.join(f);
                if f.is_empty() || !found.contains(&path) {
                    return Err(TrainError::data(
                        &contexts_path,
                        format!(
                            "row {} names the file '{f}', which is not a .csv file in {}",
                            row + 1,
                            dir.display()
                        ),
                    ));
                }
                if files.contains(&path) {
                    return Err(TrainError::data(
                        &contexts_path,
                        format!("row {} names '{f}' a second time", row + 1),
                    ));
                }
                files.push(path);
            }
            if let Some(extra) = found.iter().find(|p| !files.contains(p)) {
                return Err(TrainError::data(
                    &contexts_path,
                    format!("no row names {}, a .csv file in {}", name(extra), dir.display()),
                ));
            }
            (files, Pairing::FileColumn)
        }
        None => {
            found.sort_by_cached_key(|p| natural_key(&name(p)));
            if let Some(w) =
                found.windows(2).find(|w| natural_key(&name(&w[0])) == natural_key(&name(&w[1])))
            {
                return Err(TrainError::data(
                    dir,
                    format!(
                        "{} and {} have the same place in natural order (they differ only in leading \
                         zeros): rename one, or add a 'file' column to contexts.csv naming each row's file",
                        name(&w[0]),
                        name(&w[1])
                    ),
                ));
            }
            (found, Pairing::NaturalOrder)
        }
    };
    if files.len() != contexts.rows() {
        return Err(TrainError::data(
            &contexts_path,
            format!(
                "{} contexts but {} demonstration files in {}",
                contexts.rows(),
                files.len(),
                dir.display()
            ),
        ));
    }
    let mut demos = Vec::new();
    for (i, f) in files.iter().enumerate() {
        let table = csv::read_table(f)?;
        check_finite(f, "trajectory", table.cols, &table.data)?;
        let time_col = table.header.as_ref().and_then(|h| {
            h.iter().position(|n| n.eq_ignore_ascii_case("t") || n.eq_ignore_ascii_case("time"))
        });
        let joints: Vec<usize> = (0..table.cols).filter(|&j| Some(j) != time_col).collect();
        let rows = table.rows();
        demos.push(Demonstration {
            trajectory: Mat::from_fn(rows, joints.len(), |t, j| {
                table.data[t * table.cols + joints[j]]
            }),
            timestamps: time_col
                .map(|tc| (0..rows).map(|t| table.data[t * table.cols + tc]).collect()),
            context: contexts.data[i * contexts.cols..(i + 1) * contexts.cols].to_vec(),
        });
    }
    check_demos(dir, &demos)?;
    Ok(CsvDemos { demos, files, pairing })
}

/// Checks demonstrations agree in joints and context dimension, and timestamps increase.
///
/// # Errors
///
/// [`TrainError::Data`] naming the first demonstration that is empty, has non-finite values, or a
/// joint or context count that differs from the first's.
pub fn check_demos(path: &Path, demos: &[Demonstration]) -> Result<(), TrainError> {
    let first = demos.first().ok_or_else(|| TrainError::data(path, "no demonstrations"))?;
    let (d, c) = (first.trajectory.ncols(), first.context.len());
    if d == 0 {
        return Err(TrainError::data(path, "demonstrations have 0 joints"));
    }
    for (i, demo) in demos.iter().enumerate() {
        if demo.trajectory.ncols() != d || demo.context.len() != c {
            return Err(TrainError::data(
                path,
                format!(
                    "demonstration {i} has {} joints and a {}-D context; demonstration 0 has {d} and {c}",
                    demo.trajectory.ncols(),
                    demo.context.len()
                ),
            ));
        }
        if demo.trajectory.nrows() == 0 {
            return Err(TrainError::data(path, format!("demonstration {i} has no time steps")));
        }
        if let Some(ts) = &demo.timestamps {
            if ts.len() != demo.trajectory.nrows() {
                return Err(TrainError::data(
                    path,
                    format!("demonstration {i}: timestamps and rows differ in length"),
                ));
            }
            // Finite (checked above), so <= is the negation of >.
            if let Some(t) = ts.windows(2).position(|w| w[1] <= w[0]) {
                return Err(TrainError::data(
                    path,
                    format!("demonstration {i}: timestamps must increase (row {})", t + 1),
                ));
            }
        }
    }
    Ok(())
}
