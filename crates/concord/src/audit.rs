//! [`Cleaner::audit`]: everything Concord can tell about a dataset without changing it, with
//! the split network trained once.

use concord_conflict::{ConflictConfig, ConflictReport, Normalisation, conflict_report};
use concord_data::Dataset;
use concord_data::progress::Progress;
use concord_options::Detector;
use concord_uncertainty::{Method, Prediction};

use crate::{Cleaner, Cleaning, ConflictSettings, Error};

/// What an audit found: the pairwise conflicts, the option classes the cleaning would form
/// (with the values it would change), and the split network's prediction per row.
#[derive(Clone, Debug)]
pub struct Audit {
    /// The Conflict Value Algorithm, with actions measured on their action space's range.
    pub conflicts: ConflictReport,
    /// The cleaning the same parameters give (nothing is written).
    pub cleaning: Cleaning,
    /// The split network's prediction, one row per input row.
    pub prediction: Prediction,
    /// The estimator that made the prediction.
    pub estimator: &'static str,
}

impl Cleaner {
    /// Audits `data`: conflicts by `conflict` (with actions normalised by the action space,
    /// as the CVA detector does), the option classes of [`Cleaner::clean`], and the split
    /// network's prediction.
    ///
    /// With the split-network detector the network is trained once: the cleaning's
    /// detector is the network `concord uncertainty --method split` would fit with the same
    /// schedule and seed. A second network is trained only when the rows are not in row-id
    /// order (the pass fits on rows sorted by id, so its prediction would differ), when the
    /// dataset is too small for the pass to score, or with another detector.
    pub fn audit(
        &self,
        data: &Dataset,
        conflict: &ConflictSettings,
        progress: &dyn Progress,
    ) -> Result<Audit, Error> {
        let step = "measuring pairwise conflicts";
        let config = ConflictConfig {
            normalisation: Normalisation::action_space(data)
                .map_err(|e| Error::conflict(step, e))?,
            ..conflict.config().clone()
        };
        let conflicts =
            conflict_report(data, &config, progress).map_err(|e| Error::conflict(step, e))?;
        let mut cleaning = self.clean_reporting(data, progress)?;
        let split_detector = matches!(self.option_class_config().detector, Detector::SplitNet(_));
        let in_id_order = data.original_row().is_sorted();
        let reused = cleaning
            .scores
            .prediction
            .take()
            .filter(|_| split_detector && in_id_order);
        let training = self.params().training();
        let (estimator, prediction) = match reused {
            Some(prediction) => (Method::Split.estimator(training).name(), prediction),
            None => fit_predict(Method::Split, training, data, progress)?,
        };
        Ok(Audit {
            conflicts,
            cleaning,
            prediction,
            estimator,
        })
    }
}

/// Trains `method` on `data` and predicts its rows: the estimator's name and the prediction
/// (what `concord uncertainty` prints).
pub fn fit_predict(
    method: Method,
    training: concord_uncertainty::Training,
    data: &Dataset,
    progress: &dyn Progress,
) -> Result<(&'static str, Prediction), Error> {
    let step = "training the uncertainty network";
    let mut estimator = method.estimator(training);
    estimator
        .fit(data.states(), data.actions(), progress)
        .map_err(|e| Error::uncertainty(step, e))?;
    let prediction = estimator
        .predict(data.states())
        .map_err(|e| Error::uncertainty("predicting with the uncertainty network", e))?;
    Ok((estimator.name(), prediction))
}
