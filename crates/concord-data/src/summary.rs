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
        // Values are scaled by the largest magnitude first, so neither the sum nor the
        // squares overflow for finite data near +-1.7e308 (the scale is a power of two:
        // exact). Two passes: the one-pass formula loses everything to cancellation when
        // the mean is large compared with the spread.
        let scale = power_of_two_of(min.abs().max(max.abs()));
        let mean = if sum.is_finite() {
            sum / count
        } else {
            values.clone().map(|v| v / scale).sum::<f64>() / count * scale
        };
        let scaled_mean = mean / scale;
        let var = values
            .map(|v| {
                let d = v / scale - scaled_mean;
                d * d
            })
            .sum::<f64>()
            / count;
        Self {
            name: name.to_owned(),
            role,
            min,
            max,
            mean,
            std: var.sqrt() * scale,
        }
    }
}

/// The power of two of `x`'s exponent (1 for 0 and subnormals), to scale values into
/// `[-2, 2]`.
fn power_of_two_of(x: f64) -> f64 {
    if x < f64::MIN_POSITIVE {
        return 1.0;
    }
    // A normal float's biased exponent; the power keeps the exponent, with a zero mantissa.
    f64::from_bits(x.to_bits() & 0x7ff0_0000_0000_0000)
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

    #[test]
    fn summary_of_values_near_the_largest_float_is_finite() {
        let big = f64::MAX;
        let d = Dataset::builder(
            Matrix::from_rows(&[[big], [-big], [big], [-big]]).unwrap(),
            Matrix::from_rows(&[[1e-300], [3e-300], [1e-300], [3e-300]]).unwrap(),
        )
        .build()
        .unwrap();
        let s = d.summary();
        assert_eq!(s[0].mean, 0.0);
        approx::assert_relative_eq!(s[0].std, big, max_relative = 1e-12);
        approx::assert_relative_eq!(s[1].std, 1e-300, max_relative = 1e-9);
    }
}
