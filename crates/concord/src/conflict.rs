//! The Conflict Value Algorithm on its own: [`ConflictParams`] `-> check() ->`
//! [`ConflictSettings`], and [`find_pairwise_conflicts`].

use concord_conflict::{ConflictConfig, ConflictReport, Mode, Sigma, Tolerance, conflict_report};
use concord_data::Dataset;
use concord_data::progress::Progress;
use concord_options::{EpisodeConflict, PairRule, episode_conflicts, mean_step_length};
use serde::{Deserialize, Serialize};

use crate::{ConfigError, Error};

/// What the pairwise conflict measure can be told (the settings of `concord conflict`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ConflictParams {
    /// Width of the state weight `exp(-delta^2 / (2 sigma^2))`, in normalised RMS state
    /// distance. Default 0.1 (the thesis').
    pub sigma: f64,
    /// The most conflicting pairs listed per action column. Default 5.
    pub top_k: usize,
    /// Also measure the joint conflict over all action columns.
    pub joint: bool,
    /// Skip pairs whose state weight is below this tolerance in `(0, 1)`; `None` is exact.
    pub pruned: Option<f64>,
}

impl Default for ConflictParams {
    fn default() -> Self {
        Self {
            sigma: Sigma::DEFAULT.get(),
            top_k: 5,
            joint: false,
            pruned: None,
        }
    }
}

impl ConflictParams {
    /// Checks every setting once.
    pub fn check(self) -> Result<ConflictSettings, ConfigError> {
        let sigma = Sigma::new(self.sigma).map_err(|_| ConfigError::NotPositive {
            name: "sigma",
            value: self.sigma,
        })?;
        let mode = match self.pruned {
            None => Mode::Exact,
            Some(t) => Mode::Pruned {
                tolerance: Tolerance::new(t).map_err(|_| ConfigError::Tolerance(t))?,
            },
        };
        Ok(ConflictSettings {
            config: ConflictConfig {
                sigma,
                top_k: self.top_k,
                joint: self.joint,
                mode,
                ..ConflictConfig::default()
            },
            params: self,
        })
    }
}

/// Checked [`ConflictParams`].
#[derive(Clone, Debug, PartialEq)]
pub struct ConflictSettings {
    params: ConflictParams,
    config: ConflictConfig,
}

impl ConflictSettings {
    /// The parameters it was checked from.
    pub fn params(&self) -> &ConflictParams {
        &self.params
    }

    /// The measure's configuration (actions normalised by the data's own range).
    pub fn config(&self) -> &ConflictConfig {
        &self.config
    }
}

const STEP: &str = "measuring pairwise conflicts";

/// The radius of the judge's opposing pairs on normalised states: 1.5 mean step lengths
/// of the data's own trajectories (0.05 when no trajectory has two rows).
pub fn pair_radius(data: &Dataset) -> Result<f64, Error> {
    let step = mean_step_length(data).map_err(|e| Error::options("measuring step lengths", e))?;
    Ok(if step > 0.0 { 1.5 * step } else { 0.05 })
}

/// Which episodes conflict with which, and how strongly: opposing pairs within
/// [`pair_radius`] of each other, in any action column, of different episodes of one task.
pub fn find_episode_conflicts(data: &Dataset) -> Result<Vec<EpisodeConflict>, Error> {
    let rule = PairRule::new(pair_radius(data)?, vec![None; data.action_dim()]);
    episode_conflicts(data, &rule).map_err(|e| Error::options("summarising episodes", e))
}

/// The Conflict Value Algorithm over `data`: per action column the matrix mean, per-row
/// maxima and means, and the most conflicting pairs.
pub fn find_pairwise_conflicts(
    data: &Dataset,
    settings: &ConflictSettings,
    progress: &dyn Progress,
) -> Result<ConflictReport, Error> {
    conflict_report(data, &settings.config, progress).map_err(|e| Error::conflict(STEP, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_sigma_and_tolerance_are_typed_errors() {
        let bad_sigma = ConflictParams {
            sigma: 0.0,
            ..ConflictParams::default()
        };
        assert!(matches!(
            bad_sigma.check(),
            Err(ConfigError::NotPositive { name: "sigma", .. })
        ));
        let bad_tolerance = ConflictParams {
            pruned: Some(1.5),
            ..ConflictParams::default()
        };
        assert_eq!(bad_tolerance.check(), Err(ConfigError::Tolerance(1.5)));
    }
}
