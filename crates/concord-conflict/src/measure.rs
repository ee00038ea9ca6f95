//! The measure itself, one pair at a time: the definition the engine is tested against.

use crate::Sigma;

/// Which action dissimilarity a conflict is measured on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dimension {
    /// One action column: `eps_ij = |y_ik - y_jk|`.
    Action(usize),
    /// All action columns at once: `eps_ij = ||y_i - y_j||_2 / sqrt(K)`, which is again in
    /// `[0, 1]` on normalised data.
    Joint,
}

/// The RMS distance between two normalised states, `delta_ij = sqrt(mean_k (x_ik - x_jk)^2)`
/// (thesis Eq. 3.1). Both slices must have the same, non-zero length.
pub fn state_distance(x_i: &[f64], x_j: &[f64]) -> f64 {
    debug_assert_eq!(x_i.len(), x_j.len());
    let squares: f64 = x_i.iter().zip(x_j).map(|(a, b)| (a - b) * (a - b)).sum();
    (squares / x_i.len() as f64).sqrt()
}

/// The dissimilarity of two normalised action vectors on `dimension`.
pub fn action_dissimilarity(y_i: &[f64], y_j: &[f64], dimension: Dimension) -> f64 {
    match dimension {
        Dimension::Action(k) => (y_i[k] - y_j[k]).abs(),
        Dimension::Joint => {
            let squares: f64 = y_i.iter().zip(y_j).map(|(a, b)| (a - b) * (a - b)).sum();
            squares.sqrt() / (y_i.len() as f64).sqrt()
        }
    }
}

/// The state weight `W(delta) = exp(-delta^2 / (2 sigma^2))` (thesis Eq. 3.3): 1 for the same
/// state, decaying with distance.
pub fn state_weight(delta: f64, sigma: Sigma) -> f64 {
    let s = sigma.get();
    (-(delta * delta) / (2.0 * s * s)).exp()
}

/// The conflict value `c_ij = eps_ij * exp(-delta_ij^2 / (2 sigma^2))`: large when two
/// similar states (small `delta`) carry different actions (large `eps`).
///
/// This is thesis Eq. 3.4 with its sign typo corrected: the printed exponent has no minus
/// sign, which would make the weight grow with distance, against Eq. 3.3 and the text.
///
/// ```
/// use concord_conflict::{conflict_value, Sigma};
///
/// let sigma = Sigma::DEFAULT;
/// assert_eq!(conflict_value(0.0, 1.0, sigma), 1.0); // same state, opposite actions
/// assert_eq!(conflict_value(0.3, 0.0, sigma), 0.0); // same action: no conflict
/// assert!(conflict_value(0.5, 1.0, sigma) < 1e-5); // far apart: no conflict either
/// ```
pub fn conflict_value(delta: f64, eps: f64, sigma: Sigma) -> f64 {
    eps * state_weight(delta, sigma)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_is_the_rms_over_columns() {
        assert_eq!(state_distance(&[0.0, 0.0], &[1.0, 1.0]), 1.0);
        assert_eq!(
            state_distance(&[0.0, 0.0, 0.0, 0.0], &[1.0, 0.0, 0.0, 0.0]),
            0.5
        );
    }

    #[test]
    fn joint_dissimilarity_is_normalised_by_the_dimension() {
        let (a, b) = ([0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0, 1.0]);
        assert_eq!(action_dissimilarity(&a, &b, Dimension::Joint), 1.0);
        assert_eq!(action_dissimilarity(&a, &b, Dimension::Action(2)), 1.0);
        assert_eq!(
            action_dissimilarity(&[0.25], &[1.0], Dimension::Joint),
            0.75
        );
    }

    #[test]
    fn weight_decays_with_distance() {
        let sigma = Sigma::new(0.1).unwrap();
        assert_eq!(state_weight(0.0, sigma), 1.0);
        let at_sigma = state_weight(0.1, sigma);
        assert!((at_sigma - (-0.5f64).exp()).abs() < 1e-15);
        assert!(state_weight(0.2, sigma) < at_sigma);
    }
}
