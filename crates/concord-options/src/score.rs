//! Step 1-2 of the algorithm: a conflict score per row (and action dimension), normalised to
//! `[0, 1]`, and the threshold that selects rows.

use concord_conflict::{ConflictConfig, Normalisation, Sigma, conflict_report};
use concord_data::progress::Progress;
use concord_data::{Dataset, Matrix};
use concord_uncertainty::{
    Prediction, SoftmaxClassifier, SplitConfig, SplitNetwork, Training, UncertaintyEstimator,
};

use crate::{Coupling, Detector, OptionsError, Threshold};

/// The fitted networks of a detector, kept between passes so the iterative mode can warm
/// start them. Empty for the CVA detectors, which have nothing to learn.
#[derive(Default)]
pub(crate) struct DetectorState {
    estimators: Vec<SplitNetwork>,
    classifiers: Vec<SoftmaxClassifier>,
}

/// The detector's per-row scores, `rows x channels`: one channel per action dimension
/// ([`Coupling::Independent`]) or one joint channel ([`Coupling::CoDependent`]). In
/// [`Cleaned::scores`](crate::Cleaned::scores) the rows are in the caller's order.
#[derive(Clone, Debug, PartialEq)]
pub struct RowScores {
    /// Each column min-max normalised to `[0, 1]` over the dataset (SPEC §7 step 2): what the
    /// [`Threshold`] is compared with.
    pub normalised: Matrix,
    /// On an absolute scale where 1 is the strongest possible conflict (two demonstrations
    /// at the opposite ends of the action range), what
    /// [`OptionClassConfig::min_strength`](crate::OptionClassConfig::min_strength) is
    /// compared with: the split network's predicted variance over `((high - low) / 2)^2`
    /// (for [`Detector::Consensus`] the mean over its networks), the square of the CVA
    /// conflict (its action distance is a fraction of the range), a classifier's
    /// `1 - confidence` over its maximum `1 - 1/C`. A joint channel takes the mean over the
    /// action dimensions.
    pub strength: Matrix,
    /// With [`Detector::SplitNet`] or [`Detector::Consensus`], the networks' prediction
    /// (`rows x action dimensions`, in the actions' units; a consensus averages its
    /// networks' means and variances; no full covariances): what the split-network
    /// `strength` is derived from. `None` for the other detectors.
    pub prediction: Option<Prediction>,
}

impl RowScores {
    /// All zero and without a prediction: the scores of a dataset too small to be scored.
    pub(crate) fn unscored(rows: usize, channels: usize) -> Self {
        Self {
            normalised: Matrix::zeros(rows, channels),
            strength: Matrix::zeros(rows, channels),
            prediction: None,
        }
    }

    /// The same scores with row `p` moved to row `order[p]`, for a caller that reorders the
    /// pass' rows; an error unless `order` is a permutation of the rows.
    pub fn reordered(&self, order: &[usize]) -> Result<Self, OptionsError> {
        check_permutation(order, self.normalised.rows())?;
        Ok(Self {
            normalised: reorder_rows(&self.normalised, order),
            strength: reorder_rows(&self.strength, order),
            prediction: self.prediction.as_ref().map(|p| Prediction {
                mean: reorder_rows(&p.mean, order),
                variance: reorder_rows(&p.variance, order),
                covariance: None,
            }),
        })
    }
}

/// An error unless `order` holds each of `0..rows` exactly once.
pub(crate) fn check_permutation(order: &[usize], rows: usize) -> Result<(), OptionsError> {
    let shape = |m: String| OptionsError::Data(concord_data::DataError::Shape(m));
    if order.len() != rows {
        return Err(shape(format!(
            "a row order of {} entries for {rows} rows",
            order.len()
        )));
    }
    let mut seen = vec![false; rows];
    for &r in order {
        if r >= rows || std::mem::replace(&mut seen[r], true) {
            return Err(shape(format!(
                "row {r} is out of range or repeated in the row order"
            )));
        }
    }
    Ok(())
}

/// `m` with row `p` moved to row `order[p]` (`order` a permutation of `m`'s rows, checked by
/// the caller).
pub(crate) fn reorder_rows(m: &Matrix, order: &[usize]) -> Matrix {
    let mut out = Matrix::zeros(m.rows(), m.cols());
    for (p, &row) in order.iter().enumerate() {
        out.row_mut(row).copy_from_slice(m.row(p));
    }
    out
}

pub(crate) fn scores(
    data: &Dataset,
    detector: &Detector,
    coupling: Coupling,
    seed: u64,
    state: &mut DetectorState,
    warm: bool,
    progress: &dyn Progress,
) -> Result<RowScores, OptionsError> {
    let (raw, prediction) = raw_scores(data, detector, coupling, seed, state, warm, progress)?;
    let strength = match coupling {
        Coupling::CoDependent if raw.cols() > 1 => {
            let joint: Vec<f64> = raw
                .iter_rows()
                .map(|r| r.iter().sum::<f64>() / r.len() as f64)
                .collect();
            Matrix::new(joint.len(), 1, joint)?
        }
        _ => raw,
    };
    Ok(RowScores {
        normalised: normalise_columns(&strength),
        strength,
        prediction,
    })
}

fn raw_scores(
    data: &Dataset,
    detector: &Detector,
    coupling: Coupling,
    seed: u64,
    state: &mut DetectorState,
    warm: bool,
    progress: &dyn Progress,
) -> Result<(Matrix, Option<Prediction>), OptionsError> {
    match detector {
        Detector::SplitNet(training) => split_scores(
            data,
            std::slice::from_ref(training),
            seed,
            state,
            warm,
            progress,
        ),
        Detector::Consensus { training, seeds } => {
            let members: Vec<Training> = (0..*seeds).map(|_| training.clone()).collect();
            split_scores(data, &members, seed, state, warm, progress)
        }
        Detector::CvaMax { sigma } | Detector::CvaMean { sigma } => {
            let config = ConflictConfig {
                sigma: Sigma::new(*sigma)?,
                normalisation: Normalisation::action_space(data)?,
                ..ConflictConfig::default()
            };
            let report = conflict_report(data, &config, progress)?;
            let take_max = matches!(detector, Detector::CvaMax { .. });
            let columns: Vec<Vec<f64>> = report
                .dimensions
                .iter()
                .map(|d| {
                    let c = if take_max {
                        &d.point_max
                    } else {
                        &d.point_mean
                    };
                    c.iter().map(|v| v * v).collect()
                })
                .collect();
            Ok((from_columns(data.len(), &columns)?, None))
        }
        Detector::Classifier(training) => Ok((
            classifier_scores(data, training, coupling, seed, state, warm, progress)?,
            None,
        )),
    }
}

/// The mean, over the members, of each member's predicted variance relative to the largest
/// possible, `((high - low) / 2)^2` per action dimension; and the members' mean prediction.
fn split_scores(
    data: &Dataset,
    members: &[Training],
    seed: u64,
    state: &mut DetectorState,
    warm: bool,
    progress: &dyn Progress,
) -> Result<(Matrix, Option<Prediction>), OptionsError> {
    if state.estimators.len() != members.len() {
        state.estimators = members
            .iter()
            .enumerate()
            .map(|(i, t)| {
                SplitNetwork::new(SplitConfig {
                    training: Training {
                        seed: seed.wrapping_add(i as u64),
                        ..t.clone()
                    },
                    ..SplitConfig::default()
                })
            })
            .collect();
    }
    let (x, y) = (data.states(), data.actions());
    let mut sum = Matrix::zeros(data.len(), data.action_dim());
    let mut mean = Matrix::zeros(data.len(), data.action_dim());
    for net in &mut state.estimators {
        if warm && net.is_fitted() {
            net.update(x, y, progress)?;
        } else {
            net.fit(x, y, progress)?;
        }
        let prediction = net.predict(x)?;
        for (s, v) in sum
            .as_mut_slice()
            .iter_mut()
            .zip(prediction.variance.as_slice())
        {
            *s += v;
        }
        for (s, m) in mean
            .as_mut_slice()
            .iter_mut()
            .zip(prediction.mean.as_slice())
        {
            *s += m;
        }
    }
    let members_f = members.len() as f64;
    let average = |m: &Matrix| {
        let mut out = m.clone();
        out.as_mut_slice().iter_mut().for_each(|v| *v /= members_f);
        out
    };
    let prediction = Prediction {
        mean: average(&mean),
        variance: average(&sum),
        covariance: None,
    };
    let scale: Vec<f64> = data
        .action_space()
        .dims()
        .iter()
        .map(|d| {
            let (lo, hi) = d.bounds();
            let half = (hi - lo) / 2.0;
            if half > 0.0 {
                1.0 / (half * half * members_f)
            } else {
                0.0
            }
        })
        .collect();
    let k = scale.len();
    for (i, s) in sum.as_mut_slice().iter_mut().enumerate() {
        *s *= scale[i % k];
    }
    Ok((sum, Some(prediction)))
}

/// `1 - confidence` of softmax classifiers: one per discrete dimension, or one over the
/// joint action rows when the dimensions are co-dependent.
fn classifier_scores(
    data: &Dataset,
    training: &Training,
    coupling: Coupling,
    seed: u64,
    state: &mut DetectorState,
    warm: bool,
    progress: &dyn Progress,
) -> Result<Matrix, OptionsError> {
    if let Some(k) = data
        .action_space()
        .dims()
        .iter()
        .position(|d| !d.is_discrete())
    {
        return Err(OptionsError::Unsupported(format!(
            "the classifier detector needs discrete actions, but '{}' is continuous",
            data.action_names()[k]
        )));
    }
    let labels: Vec<Vec<f64>> = match coupling {
        Coupling::Independent => (0..data.action_dim())
            .map(|k| data.actions().column(k).collect())
            .collect(),
        Coupling::CoDependent => vec![joint_class_ids(data.actions())],
    };
    if state.classifiers.len() != labels.len() {
        let training = Training {
            seed,
            ..training.clone()
        };
        state.classifiers = labels
            .iter()
            .map(|_| SoftmaxClassifier::new(training.clone()))
            .collect();
    }
    let mut columns = Vec::with_capacity(labels.len());
    for (classifier, labels) in state.classifiers.iter_mut().zip(&labels) {
        if warm && classifier.classes().is_some() {
            classifier.update(data.states(), labels, progress)?;
        } else {
            classifier.fit(data.states(), labels, progress)?;
        }
        let prediction = classifier.predict(data.states())?;
        let worst = 1.0 - 1.0 / prediction.classes.len() as f64;
        let scale = if worst > 0.0 { 1.0 / worst } else { 0.0 };
        columns.push(
            prediction
                .confidence()
                .into_iter()
                .map(|c| (1.0 - c) * scale)
                .collect::<Vec<f64>>(),
        );
    }
    Ok(from_columns(data.len(), &columns)?)
}

/// Each distinct action row gets the index of its first appearance in sorted order, so the
/// id does not depend on row order.
fn joint_class_ids(actions: &Matrix) -> Vec<f64> {
    let mut distinct: Vec<&[f64]> = actions.iter_rows().collect();
    distinct.sort_by(|a, b| compare_rows(a, b));
    distinct.dedup();
    actions
        .iter_rows()
        .map(|r| {
            distinct
                .binary_search_by(|d| compare_rows(d, r))
                .map_or(0.0, |i| i as f64)
        })
        .collect()
}

/// Lexicographic total order on action rows.
pub(crate) fn compare_rows(a: &[f64], b: &[f64]) -> std::cmp::Ordering {
    a.iter()
        .zip(b)
        .map(|(x, y)| x.total_cmp(y))
        .find(|o| o.is_ne())
        .unwrap_or(std::cmp::Ordering::Equal)
}

fn from_columns(rows: usize, columns: &[Vec<f64>]) -> Result<Matrix, concord_data::DataError> {
    let k = columns.len();
    let mut data = vec![0.0; rows * k];
    for (j, column) in columns.iter().enumerate() {
        for (i, v) in column.iter().enumerate() {
            data[i * k + j] = *v;
        }
    }
    Matrix::new(rows, k, data)
}

/// Min-max per column; a constant column maps to 0.
fn normalise_columns(m: &Matrix) -> Matrix {
    let mut out = m.clone();
    for j in 0..m.cols() {
        let (lo, hi) = m
            .column(j)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            });
        let span = hi - lo;
        for i in 0..m.rows() {
            let v = if span > 0.0 {
                (m.get(i, j) - lo) / span
            } else {
                0.0
            };
            out.set(i, j, v);
        }
    }
    out
}

/// The threshold a [`Threshold`] resolves to on these normalised scores: `Some(t)` selects
/// `s >= t`; `None` selects nothing (all scores equal, so nothing stands out).
pub(crate) fn resolve_threshold(threshold: Threshold, scores: &[f64]) -> Option<f64> {
    match threshold {
        Threshold::Fixed(t) => Some(t),
        Threshold::Auto => otsu(scores),
    }
}

/// Otsu's method on the exact values (no binning): among all cuts between consecutive
/// distinct sorted values, the one maximising `w0 * w1 * (mu0 - mu1)^2`; returns the lowest
/// value of the upper group. Ties keep the lowest cut.
pub(crate) fn otsu(scores: &[f64]) -> Option<f64> {
    let mut sorted = scores.to_vec();
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len() as f64;
    let total: f64 = sorted.iter().sum();
    let mut below = 0.0;
    let mut best: Option<(f64, f64)> = None;
    for i in 1..sorted.len() {
        below += sorted[i - 1];
        if sorted[i] == sorted[i - 1] {
            continue;
        }
        let w0 = i as f64 / n;
        let w1 = 1.0 - w0;
        let mu0 = below / i as f64;
        let mu1 = (total - below) / (sorted.len() - i) as f64;
        let between = w0 * w1 * (mu0 - mu1) * (mu0 - mu1);
        if best.is_none_or(|(b, _)| between > b) {
            best = Some((between, sorted[i]));
        }
    }
    best.map(|(_, t)| t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn otsu_splits_two_groups() {
        let s = [0.0, 0.05, 0.1, 0.02, 0.9, 1.0, 0.95];
        assert_eq!(otsu(&s), Some(0.9));
        assert_eq!(otsu(&[0.3, 0.3]), None);
    }

    #[test]
    fn normalised_columns_span_zero_to_one() {
        let m = Matrix::from_rows(&[[1.0, 5.0], [3.0, 5.0], [2.0, 5.0]]).unwrap();
        let n = normalise_columns(&m);
        assert_eq!(n.column(0).collect::<Vec<_>>(), vec![0.0, 1.0, 0.5]);
        assert_eq!(n.column(1).collect::<Vec<_>>(), vec![0.0; 3]);
    }

    #[test]
    fn joint_ids_ignore_row_order() {
        let a = Matrix::from_rows(&[[0.0, 1.0], [1.0, 0.0], [0.0, 1.0]]).unwrap();
        assert_eq!(joint_class_ids(&a), vec![0.0, 1.0, 0.0]);
    }
}
