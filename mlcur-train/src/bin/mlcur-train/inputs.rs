//! Reading the CLI's data arguments into sample sets and contexts.

use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use faer::Mat;
use mlcur_train::data::{self, SampleSet, npy};
use mlcur_train::promp_fit::{self, Projection, ProjectionParams};

/// Where training or test data comes from.
#[derive(clap::Args, Debug, Clone)]
pub struct DataArgs {
    /// Sample set: an .npz with a contexts array (N x C) and a samples array (N x W).
    #[arg(long, value_name = "FILE", conflicts_with = "demos")]
    pub samples: Option<PathBuf>,
    /// Contexts as CSV (one row per sample), with --samples-csv.
    #[arg(long, value_name = "FILE", requires = "samples_csv")]
    pub contexts_csv: Option<PathBuf>,
    /// Samples as CSV (one row per sample), with --contexts-csv.
    #[arg(long, value_name = "FILE", requires = "contexts_csv")]
    pub samples_csv: Option<PathBuf>,
    /// Demonstrations: an .npz (trajectories, lengths, contexts[, timestamps]) or a folder of CSV
    /// files (contexts.csv plus one file per demonstration), projected onto ProMP weights. In a
    /// folder, a 'file' column of contexts.csv names each row's file; without one, files pair
    /// with the rows in natural order (d2.csv before d10.csv).
    #[arg(long, value_name = "PATH")]
    pub demos: Option<PathBuf>,
    /// Name of the contexts array in .npz files.
    #[arg(long, default_value = "contexts")]
    pub contexts_name: String,
    /// Name of the samples array in .npz files.
    #[arg(long, default_value = "samples")]
    pub samples_name: String,
    /// Ignore the contexts: fit an unconditional Gaussian mixture over the samples (C = 0).
    #[arg(long)]
    pub unconditional: bool,
}

/// ProMP projection settings.
#[derive(clap::Args, Debug, Clone)]
pub struct ProMpArgs {
    /// Basis functions per joint.
    #[arg(long, default_value_t = 20)]
    pub basis: usize,
    /// How far the outer basis centres lie outside [0, 1].
    #[arg(long, default_value_t = 0.05)]
    pub basis_margin: f64,
    /// Basis overlap: width = spacing^2 / factor.
    #[arg(long, default_value_t = 2.0)]
    pub bandwidth_factor: f64,
    /// Ridge lambda of the projection.
    #[arg(long, default_value_t = 1e-6)]
    pub ridge: f64,
    /// Sample period (s) of demonstrations without timestamps, to store a duration.
    #[arg(long)]
    pub sample_period: Option<f64>,
}

impl ProMpArgs {
    /// The basis layout these flags give.
    pub fn spec(&self) -> promp_fit::BasisSpec {
        promp_fit::BasisSpec {
            count: self.basis,
            margin: self.basis_margin,
            bandwidth_factor: self.bandwidth_factor,
        }
    }

    /// Checks the basis as a model file of `scalar` would hold it, before any projection.
    pub fn check(&self, scalar: mlcur_core::ScalarType) -> Result<()> {
        let (centres, width) = self.spec().resolve()?;
        mlcur_train::ProMpSettings { joints: 1, centres, width, duration: None }.check(scalar)?;
        Ok(())
    }
}

/// What was loaded: a sample set, and the projection when it came from demonstrations.
pub struct Loaded {
    pub set: SampleSet,
    pub projection: Option<Projection>,
    pub source: String,
    /// How a folder's demonstration files were paired with the contexts.
    pub pairing: Option<String>,
}

impl Loaded {
    /// The summary's data line: the source and the shapes.
    pub fn data_line(&self) -> String {
        format!(
            "data       {} ({} samples, context {}, output {})",
            self.source,
            self.set.len(),
            self.set.context_dim(),
            self.set.sample_dim()
        )
    }
}

impl DataArgs {
    pub fn load(&self, promp: &ProMpArgs) -> Result<Loaded> {
        let mut loaded = self.load_conditional(promp)?;
        if self.unconditional {
            let samples = loaded.set.samples.clone();
            loaded.set =
                SampleSet::new(Mat::zeros(samples.nrows(), 0), samples, Path::new(&loaded.source))?;
        }
        Ok(loaded)
    }

    fn load_conditional(&self, promp: &ProMpArgs) -> Result<Loaded> {
        if let Some(path) = &self.samples {
            if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv")) {
                bail!(
                    "{}: --samples takes an .npz archive; for CSV pass two files, \
                     --contexts-csv CONTEXTS.csv --samples-csv SAMPLES.csv",
                    path.display()
                );
            }
            let set = SampleSet::from_file(path, &self.contexts_name, &self.samples_name)?;
            return Ok(Loaded {
                set,
                projection: None,
                source: path.display().to_string(),
                pairing: None,
            });
        }
        if let (Some(c), Some(s)) = (&self.contexts_csv, &self.samples_csv) {
            let set = SampleSet::from_csv(c, s)?;
            return Ok(Loaded {
                set,
                projection: None,
                source: s.display().to_string(),
                pairing: None,
            });
        }
        if let Some(path) = &self.demos {
            let (demos, pairing) = read_demos_paired(path, &self.contexts_name)?;
            let params = ProjectionParams {
                basis: promp.spec(),
                ridge: promp.ridge,
                sample_period: promp.sample_period,
            };
            let projection = promp_fit::project(&demos, &params)?;
            let set = projection.samples.clone();
            return Ok(Loaded {
                set,
                projection: Some(projection),
                source: path.display().to_string(),
                pairing,
            });
        }
        bail!("no data: pass --samples FILE.npz, --contexts-csv and --samples-csv, or --demos PATH")
    }
}

/// Reads demonstrations: an .npz archive, or a folder of CSV files.
pub fn read_demos(path: &Path, contexts_name: &str) -> Result<Vec<data::Demonstration>> {
    Ok(read_demos_paired(path, contexts_name)?.0)
}

/// [`read_demos`], and for a folder how its files were paired with the contexts.
fn read_demos_paired(
    path: &Path,
    contexts_name: &str,
) -> Result<(Vec<data::Demonstration>, Option<String>)> {
    if !path.is_dir() {
        return Ok((data::demos_from_npz(path, contexts_name)?, None));
    }
    let read = data::read_csv_demos(path)?;
    let name =
        |i: usize| read.files[i].file_name().map(|n| n.to_string_lossy()).unwrap_or_default();
    let last = read.files.len() - 1;
    let rule = match read.pairing {
        data::Pairing::FileColumn => "by the 'file' column of contexts.csv",
        data::Pairing::NaturalOrder => "in natural order of the file names",
    };
    let pairing = format!(
        "{} files paired with the rows of contexts.csv {rule}: row 1 {}, row {} {}",
        read.files.len(),
        name(0),
        last + 1,
        name(last)
    );
    Ok((read.demos, Some(pairing)))
}

/// Reads contexts for prediction: .npy (N x C), .npz (array `name`) or .csv.
pub fn read_contexts(path: &Path, name: &str) -> Result<Mat<f64>> {
    let (n, c, values) = match path.extension().and_then(|e| e.to_str()) {
        Some("npy") => npy::read_npy_file(path)?.into_matrix(path, "contexts")?,
        Some("npz") => npy::Npz::open(path)?.array(name)?.into_matrix(path, name)?,
        Some("csv") => {
            let t = data::csv::read_table(path)?;
            (t.rows(), t.cols, t.data)
        }
        _ => bail!("{}: expected a .npy, .npz or .csv file of contexts", path.display()),
    };
    if let Some(k) = values.iter().position(|v| !v.is_finite()) {
        bail!(
            "{}: contexts row {}, column {} is {} (must be finite)",
            path.display(),
            k / c.max(1),
            k % c.max(1),
            values[k]
        );
    }
    Ok(Mat::from_fn(n, c, |i, j| values[i * c + j]))
}

/// A matrix (N x W) as the bytes of an .npy or .csv file, by `path`'s extension.
pub fn matrix_bytes(path: &Path, m: &Mat<f64>) -> Result<Vec<u8>> {
    let flat: Vec<f64> =
        (0..m.nrows()).flat_map(|i| (0..m.ncols()).map(move |j| m[(i, j)])).collect();
    Ok(match path.extension().and_then(|e| e.to_str()) {
        Some("npy") => npy::npy_bytes(m.nrows(), m.ncols(), &flat),
        Some("csv") => data::csv::table_text(None, m.ncols(), &flat).into_bytes(),
        _ => bail!("{}: write a matrix as .npy or .csv", path.display()),
    })
}
