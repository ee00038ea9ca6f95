//! What the Option Class step did, for people (JSON) and for tools (the changes as CSV).

use serde::Serialize;

use crate::LabelReason;

/// Everything one pass found and changed. Row numbers are the input file's (the dataset's
/// original row index); positions in the dataset are the `row` fields of [`Change`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CorrectionReport {
    /// Rows in the dataset.
    pub rows: usize,
    /// The detector that scored the rows.
    pub detector: String,
    /// Mean nearest-neighbour distance of the normalised states.
    pub mean_nn_distance: f64,
    /// DBSCAN's radius, `mean_nn_distance * mf`.
    pub eps: f64,
    /// One entry per channel: an action dimension, or the joint action.
    pub channels: Vec<ChannelSummary>,
    /// The option classes, numbered from 0 in the order they were found.
    pub classes: Vec<OptionClass>,
    /// Every changed value.
    pub changes: Vec<Change>,
    /// The relabelled stretches of trajectories, ordered by class, trajectory and first step
    /// (joint resolution only; empty under the thesis' per-dimension rule).
    pub stretches: Vec<Stretch>,
}

/// How one channel went.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ChannelSummary {
    /// The action columns of the channel (one, unless co-dependent).
    pub dimensions: Vec<String>,
    /// The threshold on normalised scores (`null` when nothing stood out).
    pub threshold: Option<f64>,
    /// Rows at or above the threshold.
    pub selected: usize,
    /// Rows added by hysteresis.
    pub hysteresis_added: usize,
    /// DBSCAN clusters among the selected rows.
    pub clusters: usize,
    /// Clusters that are option classes.
    pub classes: usize,
    /// Values changed.
    pub changed: usize,
}

impl ChannelSummary {
    /// Rows DBSCAN clustered: those at or above the threshold and those hysteresis added.
    pub fn clustered_rows(&self) -> usize {
        self.selected + self.hysteresis_added
    }
}

/// One option class: a cluster of conflicting rows and the label they now share.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct OptionClass {
    /// Its number in [`CorrectionReport::classes`].
    pub id: usize,
    /// The action columns it labels.
    pub dimensions: Vec<String>,
    /// Positions in the dataset of its rows, ascending (cluster rows, then fringe rows).
    pub rows: Vec<usize>,
    /// The input file's row numbers of the same rows, aligned with `rows`.
    pub original_rows: Vec<usize>,
    /// The trajectories its rows come from, ascending, without repeats.
    pub trajectories: Vec<u32>,
    /// How many of `rows` joined by fringe growth.
    pub fringe_rows: usize,
    /// The actions before correction, per dimension of the class.
    pub histogram: Vec<Vec<HistogramBin>>,
    /// The label, one value per dimension.
    pub label: Vec<f64>,
    /// The alternative the label replaced.
    pub rejected: Option<Vec<f64>>,
    /// Why this label.
    pub reason: LabelReason,
    /// The normalised scores of the cluster's rows.
    pub scores: ScoreStats,
    /// The behaviours demonstrated in the class (joint resolution; empty under the thesis'
    /// rule), numbered from 0: [`Stretch::from_option`] and [`Stretch::to_option`] index it.
    pub options: Vec<BehaviourOption>,
    /// The option every stretch of the class now follows (joint resolution).
    pub winner: Option<usize>,
}

/// One behaviour demonstrated inside an option class: the trajectories whose stretch in the
/// class moves the same way (a mode of the joint action, grouped per trajectory).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BehaviourOption {
    /// Its number in [`OptionClass::options`].
    pub id: usize,
    /// The trajectories whose stretch in the class shows it, ascending.
    pub trajectories: Vec<u32>,
    /// Class rows of those stretches.
    pub rows: usize,
    /// The mean joint action of those rows, in the actions' units.
    pub mean_action: Vec<f64>,
    /// The vote behind the winner: trajectories in and around the class that move this way.
    pub support: usize,
}

/// One contiguous stretch of a trajectory inside an option class, and the option it was
/// relabelled from and to. Steps are the dataset's step numbers; `first_step..=last_step`
/// covers every row of the stretch, with no gap.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Stretch {
    /// The option class ([`OptionClass::id`]).
    pub class: usize,
    /// The trajectory.
    pub trajectory: u32,
    /// The stretch's first step.
    pub first_step: u32,
    /// The stretch's last step.
    pub last_step: u32,
    /// Positions in the dataset of its rows, in step order.
    pub rows: Vec<usize>,
    /// The option the trajectory showed here ([`OptionClass::options`]).
    pub from_option: usize,
    /// The class' winning option, which the stretch now follows.
    pub to_option: usize,
    /// Rows of the stretch whose action was rewritten (the others already did what the
    /// winner does, within the data's noise).
    pub rewritten: usize,
}

/// A histogram bin: `[low, high)` (the last bin is closed); for a discrete dimension one
/// bin per level, `low == high`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct HistogramBin {
    /// Lower edge (or the level).
    pub low: f64,
    /// Upper edge (or the level).
    pub high: f64,
    /// Values in the bin.
    pub count: usize,
}

/// Minimum, mean and maximum.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ScoreStats {
    /// Lowest score.
    pub min: f64,
    /// Mean score.
    pub mean: f64,
    /// Highest score.
    pub max: f64,
}

impl ScoreStats {
    pub(crate) fn of(values: impl Iterator<Item = f64>) -> Self {
        let (mut min, mut max, mut sum, mut n) = (f64::INFINITY, f64::NEG_INFINITY, 0.0, 0usize);
        for v in values {
            min = min.min(v);
            max = max.max(v);
            sum += v;
            n += 1;
        }
        Self {
            min,
            mean: sum / n.max(1) as f64,
            max,
        }
    }
}

/// One changed value.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Change {
    /// Position in the dataset.
    pub row: usize,
    /// The input file's row number.
    pub original_row: usize,
    /// The row's trajectory.
    pub trajectory: u32,
    /// Action column index.
    pub dimension: usize,
    /// Action column name.
    pub name: String,
    /// Value before.
    pub old: f64,
    /// Value after.
    pub new: f64,
    /// The option class that changed it.
    pub class: usize,
}

impl CorrectionReport {
    /// Values changed in action column `dimension`.
    pub fn changed_in(&self, dimension: usize) -> usize {
        self.changes
            .iter()
            .filter(|c| c.dimension == dimension)
            .count()
    }

    /// Per row of the dataset (`rows` of them), the id of the option class of action column
    /// `dimension` (by name) it belongs to, `None` for rows in no such class.
    pub fn class_of(&self, dimension: &str) -> Vec<Option<usize>> {
        let mut of = vec![None; self.rows];
        for class in self
            .classes
            .iter()
            .filter(|c| c.dimensions.iter().any(|d| d == dimension))
        {
            for &row in &class.rows {
                // Rows are dataset positions, below `self.rows` in a report the pass built;
                // `get_mut` keeps a hand-made inconsistent report from panicking.
                if let Some(slot) = of.get_mut(row) {
                    *slot = Some(class.id);
                }
            }
        }
        of
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn class(id: usize, dimensions: &[&str], rows: Vec<usize>) -> OptionClass {
        OptionClass {
            id,
            dimensions: dimensions.iter().map(|&d| d.to_owned()).collect(),
            original_rows: rows.clone(),
            rows,
            trajectories: vec![0],
            fringe_rows: 0,
            histogram: Vec::new(),
            label: vec![0.0; dimensions.len()],
            rejected: None,
            reason: LabelReason::Proportional { probability: 1.0 },
            scores: ScoreStats {
                min: 1.0,
                mean: 1.0,
                max: 1.0,
            },
            options: Vec::new(),
            winner: None,
        }
    }

    #[test]
    fn class_of_marks_the_rows_of_that_dimensions_classes() {
        let report = CorrectionReport {
            rows: 5,
            detector: "test".into(),
            mean_nn_distance: 0.1,
            eps: 0.1,
            channels: Vec::new(),
            classes: vec![
                class(0, &["a_x"], vec![0, 3]),
                class(1, &["a_y"], vec![1]),
                class(2, &["a_x"], vec![4]),
            ],
            changes: Vec::new(),
            stretches: Vec::new(),
        };
        assert_eq!(
            report.class_of("a_x"),
            [Some(0), None, None, Some(0), Some(2)]
        );
        assert_eq!(report.class_of("a_y"), [None, Some(1), None, None, None]);
        assert_eq!(report.class_of("other"), [None; 5]);
    }
}
