//! Per-column summary statistics.

use serde::{Deserialize, Serialize};

use crate::Dataset;

/// Whether a column holds a state or an action.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// A state (input) column.
    State,
    /// An action (label) column.
    Action,
}

/// Minimum, maximum, mean and standard deviation of one column.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ColumnSummary {
    /// Column name.
    pub name: String,
    /// State or action.
    pub role: Role,
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// Arithmetic mean.
    pub mean: f64,
    /// Population standard deviation (divides by `M`, not `M - 1`).
    pub std: f64,
}

impl ColumnSummary {
    fn of(name: &str, role: Role, values: impl Iterator<Item = f64> + Clone) -> Self {
        let (mut n, mut min, mut max, mut sum) = (0usize, f64::INFINITY, f64::NEG_INFINITY, 0.0);
        for v in values.clone() {
            n += 1;
            min = min.min(v);
            max = max.max(v);
            sum += v;
        }
        let count = n as f64;
        let mean = sum / count;
        // Two passes: the one-pass formula loses everything to cancellation when the mean
        // is large compared with the spread.
        let var = values.map(|v| (v - mean) * (v - mean)).sum::<f64>() / count;
        Self {
            name: name.to_owned(),
            role,
            min,
            max,
            mean,
            std: var.sqrt(),
        }
    }
}

impl Dataset {
    /// Summary statistics of every state column, then every action column.
    pub fn summary(&self) -> Vec<ColumnSummary> {
        let states = self
            .state_names()
            .iter()
            .enumerate()
            .map(|(j, name)| ColumnSummary::of(name, Role::State, self.states().column(j)));
        let actions = self
            .action_names()
            .iter()
            .enumerate()
            .map(|(j, name)| ColumnSummary::of(name, Role::Action, self.actions().column(j)));
        states.chain(actions).collect()
    }
}

#[cfg(test)]
mod tests {
    use crate::{Dataset, Matrix};

    #[test]
    fn summary_matches_hand_computation() {
        let d = Dataset::builder(
            Matrix::from_rows(&[[1.0], [2.0], [3.0], [4.0]]).unwrap(),
            Matrix::from_rows(&[[1e9], [1e9], [1e9], [1e9 + 2.0]]).unwrap(),
        )
        .build()
        .unwrap();
        let s = d.summary();
        assert_eq!(s[0].mean, 2.5);
        approx::assert_relative_eq!(s[0].std, 1.25f64.sqrt());
        assert_eq!((s[1].min, s[1].max), (1e9, 1e9 + 2.0));
        approx::assert_relative_eq!(s[1].std, 0.75f64.sqrt(), epsilon = 1e-9);
    }
}
