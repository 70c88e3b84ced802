//! The learners' one entry point, in the shape of linfa's `Fit`: parameters that passed their
//! `check` fit a data set.

use crate::data::SampleSet;
use crate::em::{self, EmFit};
use crate::error::TrainError;
use crate::knn::{Knn, KnnValidParams};
use crate::mlcur::{self, MlCurFit};
use crate::params::{EmValidParams, MlCurValidParams};

/// Checked parameters that fit a [`SampleSet`].
pub trait Fit {
    /// What a fit gives.
    type Object;

    /// Fits `data` with these parameters.
    ///
    /// # Errors
    ///
    /// The learner's: [`TrainError::Infeasible`] when the data cannot support the fit,
    /// [`TrainError::Memory`] when it would pass the memory limit.
    fn fit(&self, data: &SampleSet) -> Result<Self::Object, TrainError>;
}

impl Fit for MlCurValidParams {
    type Object = MlCurFit;

    fn fit(&self, data: &SampleSet) -> Result<MlCurFit, TrainError> {
        mlcur::fit(data, self)
    }
}

impl Fit for EmValidParams {
    type Object = EmFit;

    fn fit(&self, data: &SampleSet) -> Result<EmFit, TrainError> {
        em::fit(data, self)
    }
}

impl Fit for KnnValidParams {
    type Object = Knn;

    fn fit(&self, data: &SampleSet) -> Result<Knn, TrainError> {
        Knn::fit_checked(data, self)
    }
}

impl Fit for crate::nn::MdnValidParams {
    type Object = crate::nn::mdn::MdnFit;

    fn fit(&self, data: &SampleSet) -> Result<Self::Object, TrainError> {
        crate::nn::mdn::fit(data, self)
    }
}

impl Fit for crate::nn::FlowValidParams {
    type Object = crate::nn::flow::FlowFit;

    fn fit(&self, data: &SampleSet) -> Result<Self::Object, TrainError> {
        crate::nn::flow::fit(data, self)
    }
}

impl Fit for crate::nn::EimValidParams {
    type Object = crate::nn::eim::EimFit;

    fn fit(&self, data: &SampleSet) -> Result<Self::Object, TrainError> {
        crate::nn::eim::fit(data, self)
    }
}
