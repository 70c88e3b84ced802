//! k-nearest-neighbour baseline (the paper's 1-NN and 10-NN): contexts compared after scaling
//! each dimension by its training standard deviation; the prediction is the mean of the k
//! neighbours' vectors, a sample is one neighbour drawn uniformly.

use faer::Mat;
use rand::RngExt;

use crate::data::SampleSet;
use crate::error::TrainError;

/// A fitted k-NN predictor (it keeps the training set).
#[derive(Debug, Clone)]
pub struct Knn {
    k: usize,
    scale: Vec<f64>,
    data: SampleSet,
}

/// k-NN's parameters, to check before a fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct KnnParams {
    /// Neighbours per query.
    pub k: usize,
}

/// [`KnnParams`] that passed [`KnnParams::check`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct KnnValidParams(KnnParams);

impl KnnParams {
    /// `k` neighbours.
    pub fn new(k: usize) -> Self {
        KnnParams { k }
    }

    /// Checks the parameters: at least one neighbour.
    ///
    /// # Errors
    ///
    /// [`TrainError::InvalidParameter`] when k is 0.
    pub fn check(self) -> Result<KnnValidParams, TrainError> {
        if self.k == 0 {
            return Err(TrainError::param("k", "must be at least 1"));
        }
        Ok(KnnValidParams(self))
    }
}

impl KnnValidParams {
    /// The checked parameters.
    pub fn get(&self) -> &KnnParams {
        &self.0
    }
}

impl Knn {
    /// Keeps `data` for queries with `k` neighbours ([`KnnParams`] checked, then fitted).
    ///
    /// # Errors
    ///
    /// [`TrainError::InvalidParameter`] when k is 0 or larger than the number of samples.
    pub fn fit(data: &SampleSet, k: usize) -> Result<Knn, TrainError> {
        Knn::fit_checked(data, &KnnParams::new(k).check()?)
    }

    pub(crate) fn fit_checked(
        data: &SampleSet,
        params: &KnnValidParams,
    ) -> Result<Knn, TrainError> {
        let k = params.get().k;
        if k > data.len() {
            return Err(TrainError::param(
                "k",
                format!("{k} neighbours but only {} samples", data.len()),
            ));
        }
        let n = data.len() as f64;
        let scale = (0..data.context_dim())
            .map(|j| {
                let col: Vec<f64> = (0..data.len()).map(|i| data.contexts[(i, j)]).collect();
                let mean = col.iter().sum::<f64>() / n;
                let sd = (col.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
                if sd > 0.0 { 1.0 / sd } else { 0.0 }
            })
            .collect();
        Ok(Knn { k, scale, data: data.clone() })
    }

    /// Indices of the k nearest training samples, nearest first (ties by index).
    pub fn neighbours(&self, context: &[f64]) -> Vec<usize> {
        let mut d: Vec<(f64, usize)> = (0..self.data.len())
            .map(|i| {
                let dist = (0..self.scale.len())
                    .map(|j| ((self.data.contexts[(i, j)] - context[j]) * self.scale[j]).powi(2))
                    .sum::<f64>();
                (dist, i)
            })
            .collect();
        d.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        d.iter().take(self.k).map(|x| x.1).collect()
    }

    /// Mean of the neighbours' vectors.
    pub fn predict(&self, context: &[f64]) -> Vec<f64> {
        let nb = self.neighbours(context);
        let w = self.data.sample_dim();
        (0..w)
            .map(|j| nb.iter().map(|&i| self.data.samples[(i, j)]).sum::<f64>() / nb.len() as f64)
            .collect()
    }

    /// One neighbour's vector, drawn uniformly.
    pub fn sample(&self, context: &[f64], rng: &mut impl rand::Rng) -> Vec<f64> {
        let nb = self.neighbours(context);
        let i = nb[rng.random_range(0..nb.len())];
        (0..self.data.sample_dim()).map(|j| self.data.samples[(i, j)]).collect()
    }

    /// Predictions for every row of `contexts`.
    pub fn predict_all(&self, contexts: &Mat<f64>) -> Mat<f64> {
        let rows: Vec<Vec<f64>> = (0..contexts.nrows())
            .map(|i| {
                self.predict(&(0..contexts.ncols()).map(|j| contexts[(i, j)]).collect::<Vec<_>>())
            })
            .collect();
        Mat::from_fn(rows.len(), self.data.sample_dim(), |i, j| rows[i][j])
    }
}
