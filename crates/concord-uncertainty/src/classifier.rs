//! A softmax classifier and its confidence, for the discrete Option Class variant.

use concord_data::Matrix;
use concord_data::progress::Progress;
use concord_nn::{Architecture, Init, Loss, Network, Table, Trainer, softmax};
use serde::{Deserialize, Serialize};

use crate::UncertaintyError;
use crate::scaling::{Standardiser, check_finite};
use crate::training::{Phase, Purpose, Scaled, Training, train_stage};

#[derive(Serialize, Deserialize)]
struct Fitted {
    x: Standardiser,
    classes: Vec<f64>,
    net: Network<f32>,
    #[serde(skip)]
    trainer: Option<Trainer<f32>>,
}

/// Class probabilities for each query row.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClassPrediction {
    /// The class values, ascending (column order of `probabilities`).
    pub classes: Vec<f64>,
    /// `rows x classes` softmax probabilities.
    pub probabilities: Matrix,
}

impl ClassPrediction {
    /// Per row, the largest class probability: the classifier's confidence (Chernova &
    /// Veloso's measure; low confidence marks ambiguous demonstrations).
    pub fn confidence(&self) -> Vec<f64> {
        self.probabilities
            .iter_rows()
            .map(|p| p.iter().copied().fold(0.0, f64::max))
            .collect()
    }

    /// Per row, the most probable class value (the first on ties).
    pub fn labels(&self) -> Vec<f64> {
        self.probabilities
            .iter_rows()
            .map(|p| {
                let best = (0..p.len()).fold(0, |b, i| if p[i] > p[b] { i } else { b });
                self.classes[best]
            })
            .collect()
    }
}

/// A softmax classifier over the distinct values of a discrete action; inputs are
/// standardised inside, like every estimator here.
#[derive(Serialize, Deserialize)]
pub struct SoftmaxClassifier {
    training: Training,
    fitted: Option<Fitted>,
}

impl SoftmaxClassifier {
    /// An unfitted classifier.
    pub fn new(training: Training) -> Self {
        Self {
            training,
            fitted: None,
        }
    }

    /// The fitted class values, ascending.
    pub fn classes(&self) -> Option<&[f64]> {
        self.fitted.as_ref().map(|f| f.classes.as_slice())
    }

    /// Trains from fresh weights on rows `x` labelled `labels` (one class value per row).
    pub fn fit(
        &mut self,
        x: &Matrix,
        labels: &[f64],
        progress: &dyn Progress,
    ) -> Result<(), UncertaintyError> {
        self.training.validate()?;
        check_labels(x, labels)?;
        let mut classes = labels.to_vec();
        classes.sort_by(f64::total_cmp);
        classes.dedup();
        let t = &self.training;
        let arch = Architecture::mlp(x.cols(), &t.hidden, t.activation, classes.len());
        let net = Network::new(arch, Init::KaimingUniform, &mut t.rng(0, Purpose::Init))?;
        self.fitted = Some(Fitted {
            x: Standardiser::fit(x),
            classes,
            net,
            trainer: None,
        });
        self.train(x, labels, Phase::Full, progress)
    }

    /// Continues training on the grown data; a full fit when not fitted yet, or when the
    /// inputs' width or the set of classes changed.
    pub fn update(
        &mut self,
        x: &Matrix,
        labels: &[f64],
        progress: &dyn Progress,
    ) -> Result<(), UncertaintyError> {
        check_labels(x, labels)?;
        match &self.fitted {
            Some(f) if f.x.cols() == x.cols() && labels.iter().all(|l| f.classes.contains(l)) => {
                self.train(x, labels, Phase::Warm, progress)
            }
            _ => self.fit(x, labels, progress),
        }
    }

    fn train(
        &mut self,
        x: &Matrix,
        labels: &[f64],
        phase: Phase,
        progress: &dyn Progress,
    ) -> Result<(), UncertaintyError> {
        let t = &self.training;
        // `train` is only called with a fitted state.
        let f = self.fitted.as_mut().expect("fitted before training");
        let c = f.classes.len();
        let mut one_hot = vec![0.0f32; labels.len() * c];
        for (row, label) in one_hot.chunks_exact_mut(c).zip(labels) {
            // Every label is one of `classes` (checked by the callers).
            let k = f
                .classes
                .iter()
                .position(|v| v == label)
                .expect("known class");
            row[k] = 1.0;
        }
        let data = Scaled {
            x: f.x.apply(x),
            y: Table::new(labels.len(), c, one_hot)?,
        };
        let epochs = t.epochs_for(phase, labels.len());
        let steps = t.steps_for(phase, labels.len());
        progress.start("training classifier", epochs as u64);
        train_stage(
            &mut f.net,
            &mut f.trainer,
            || t.config(Loss::SoftmaxCrossEntropy, Vec::new()),
            || t.rng(0, Purpose::Train),
            None,
            &data,
            steps,
            progress,
        )?;
        progress.finish();
        Ok(())
    }

    /// Class probabilities for every row of `x`.
    pub fn predict(&self, x: &Matrix) -> Result<ClassPrediction, UncertaintyError> {
        let f = self.fitted.as_ref().ok_or(UncertaintyError::NotFitted)?;
        if x.cols() != f.x.cols() {
            return Err(UncertaintyError::Shape(format!(
                "the classifier was fitted on {} input columns, the query has {}",
                f.x.cols(),
                x.cols()
            )));
        }
        check_finite(x, "inputs")?;
        let logits = f.net.predict(&f.x.apply(x))?;
        let c = f.classes.len();
        let mut probabilities = vec![0.0; x.rows() * c];
        let mut row = vec![0.0; c];
        for (p, l) in probabilities
            .chunks_exact_mut(c)
            .zip(logits.as_slice().chunks_exact(c))
        {
            for (r, &v) in row.iter_mut().zip(l) {
                *r = f64::from(v);
            }
            softmax(&row, p);
        }
        Ok(ClassPrediction {
            classes: f.classes.clone(),
            // `rows x c` values by construction.
            probabilities: Matrix::new(x.rows(), c, probabilities).expect("consistent shape"),
        })
    }
}

fn check_labels(x: &Matrix, labels: &[f64]) -> Result<(), UncertaintyError> {
    if x.rows() != labels.len() || labels.is_empty() || x.cols() == 0 {
        return Err(UncertaintyError::Shape(format!(
            "{} input rows of {} columns and {} labels: need equal, non-zero counts",
            x.rows(),
            x.cols(),
            labels.len()
        )));
    }
    check_finite(x, "inputs")?;
    if let Some(row) = labels.iter().position(|l| !l.is_finite()) {
        return Err(UncertaintyError::NonFinite {
            matrix: "labels",
            row,
            col: 0,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use concord_data::progress::Silent;

    fn training() -> Training {
        Training {
            hidden: vec![16, 16],
            min_steps: 800,
            epochs: 0,
            ..Training::default()
        }
    }

    #[test]
    fn confidence_is_high_on_clear_labels_and_near_a_half_where_labels_contradict() {
        // Class 0 left, class 2 right, and both classes at the same inputs in the middle.
        let mut xs: Vec<f64> = (0..10).map(|i| -2.0 + 0.1 * f64::from(i)).collect();
        let mut labels = vec![0.0; 10];
        xs.extend((0..10).map(|i| 1.1 + 0.1 * f64::from(i)));
        labels.extend([2.0; 10]);
        for x in [0.0, 0.1] {
            xs.extend([x, x, x, x]);
            labels.extend([0.0, 2.0, 0.0, 2.0]);
        }
        let x = Matrix::new(xs.len(), 1, xs).unwrap();
        let mut clf = SoftmaxClassifier::new(training());
        clf.fit(&x, &labels, &Silent).unwrap();
        assert_eq!(clf.classes(), Some(&[0.0, 2.0][..]));
        let p = clf
            .predict(&Matrix::from_rows(&[[-1.8], [1.8], [0.05]]).unwrap())
            .unwrap();
        let c = p.confidence();
        assert!(c[0] > 0.95 && c[1] > 0.95, "{c:?}");
        assert!(c[2] < 0.7, "{c:?}");
        assert_eq!(&p.labels()[..2], &[0.0, 2.0]);
        for row in p.probabilities.iter_rows() {
            assert!((row.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn update_with_an_unseen_class_refits_and_bad_labels_are_rejected() {
        let x = Matrix::from_rows(&[[0.0], [1.0], [2.0]]).unwrap();
        let mut clf = SoftmaxClassifier::new(Training {
            min_steps: 10,
            ..training()
        });
        assert!(matches!(clf.predict(&x), Err(UncertaintyError::NotFitted)));
        clf.update(&x, &[0.0, 1.0, 1.0], &Silent).unwrap();
        clf.update(&x, &[0.0, 1.0, 5.0], &Silent).unwrap();
        assert_eq!(clf.classes(), Some(&[0.0, 1.0, 5.0][..]));
        let err = clf.fit(&x, &[0.0, f64::NAN, 1.0], &Silent).unwrap_err();
        assert_eq!(err.to_string(), "labels row 1, column 0 is not finite");
        assert!(matches!(
            clf.fit(&x, &[0.0], &Silent),
            Err(UncertaintyError::Shape(_))
        ));
        let wide = Matrix::from_rows(&[[0.0, 1.0]]).unwrap();
        assert!(matches!(
            clf.predict(&wide),
            Err(UncertaintyError::Shape(_))
        ));
    }
}
