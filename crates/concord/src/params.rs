//! What a cleaning can be told, checked once: [`CleanParams`] (plain, serialisable, every
//! field defaulted) `-> check() ->` [`Cleaner`] (valid by construction).
//!
//! The parameters are recorded whole in every report ([`crate::schema::Report::config`]), so
//! `CleanParams` read back from a report and checked again gives a `Cleaner` that reproduces
//! it bit for bit.

use concord_options::{
    Detector, LabelSelector, OptionClassConfig, Replacement, Resolution, Threshold, Training,
};
use serde::{Deserialize, Serialize};

use crate::ConfigError;

/// Which resolution algorithm runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ResolutionKind {
    /// Joint, trajectory-coherent, range-free resolution (docs/options.md). The default.
    #[default]
    Joint,
    /// The thesis' per-dimension rule: detector scores, threshold, DBSCAN, one label per
    /// class and dimension (the detector, threshold, `mf`, selection and replacement
    /// settings apply only here).
    Thesis,
}

/// How rows are scored for conflict.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DetectorKind {
    /// The split network's predicted variance (aleatoric uncertainty). The default.
    #[default]
    Ue,
    /// The Conflict Value Algorithm's per-point maximum conflict.
    Cva,
    /// The mean split-network score of five networks with consecutive seeds.
    Consensus,
    /// One minus a softmax classifier's confidence (discrete actions only).
    Classifier,
}

impl DetectorKind {
    /// The name the CLI and the Python package take (`ue`, `cva`, `consensus`,
    /// `classifier`).
    pub fn as_str(self) -> &'static str {
        match self {
            DetectorKind::Ue => "ue",
            DetectorKind::Cva => "cva",
            DetectorKind::Consensus => "consensus",
            DetectorKind::Classifier => "classifier",
        }
    }
}

/// How an option class's one label is chosen.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Selection {
    /// The most frequent value.
    Greedy,
    /// A value drawn with probability proportional to its frequency (seeded).
    Proportional,
    /// The highest kernel-density peak. The default.
    #[default]
    Kde,
}

/// What a class's label replaces.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReplacementKind {
    /// Cut the class across the state its action moves; each part points away from the cut.
    /// The default.
    #[default]
    Split,
    /// One label for the whole class (the thesis' rule).
    Single,
}

/// Number of networks of [`DetectorKind::Consensus`].
pub const CONSENSUS_SEEDS: usize = 5;

/// Everything a cleaning can be told. `Default` is the recommended setting (the CLI's
/// defaults); unknown keys are refused when deserialising, so a typo is an error, not a
/// silently ignored setting.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CleanParams {
    /// Which resolution algorithm runs.
    pub resolution: ResolutionKind,
    /// How rows are scored (thesis resolution).
    pub detector: DetectorKind,
    /// Threshold on normalised scores in `[0, 1]`; `None` (JSON `null`) is automatic
    /// (Otsu's cut).
    pub threshold: Option<f64>,
    /// DBSCAN radius multiplier: `eps` = mean nearest-neighbour distance times `mf`.
    pub mf: f64,
    /// How each class's label is chosen.
    pub select: Selection,
    /// What the label replaces.
    pub replacement: ReplacementKind,
    /// Seed of every random draw.
    pub seed: u64,
    /// Epochs of the detector network per stage; `None`: 500 and at least 4000 steps.
    pub epochs: Option<u32>,
    /// Width of the state kernel of the CVA detector, on min-max normalised states.
    pub cva_sigma: f64,
    /// Warm-start the detector network between passes of an iterative session.
    pub warm_start: bool,
}

impl Default for CleanParams {
    fn default() -> Self {
        let config = OptionClassConfig::default();
        Self {
            resolution: ResolutionKind::Joint,
            detector: DetectorKind::Ue,
            threshold: None,
            mf: config.mf,
            select: Selection::Kde,
            replacement: ReplacementKind::Split,
            seed: 0,
            epochs: None,
            cva_sigma: 0.05,
            warm_start: config.warm_start,
        }
    }
}

impl CleanParams {
    /// Checks every setting once: the only way to a [`Cleaner`].
    pub fn check(self) -> Result<Cleaner, ConfigError> {
        if let Some(t) = self.threshold
            && !(0.0..=1.0).contains(&t)
        {
            return Err(ConfigError::Threshold(t));
        }
        positive("mf", self.mf)?;
        positive("cva_sigma", self.cva_sigma)?;
        if self.epochs == Some(0) {
            return Err(ConfigError::ZeroEpochs);
        }
        let config = self.option_class_config();
        config
            .validate()
            .map_err(|e| ConfigError::Rejected(e.to_string()))?;
        Ok(Cleaner {
            params: self,
            config,
        })
    }

    /// The detector networks' schedule: the library default with this seed, and with
    /// exactly `epochs` whole epochs (no minimum or maximum step count) when given.
    pub fn training(&self) -> Training {
        training(self.epochs, self.seed)
    }

    fn option_class_config(&self) -> OptionClassConfig {
        let training = self.training();
        OptionClassConfig {
            resolution: match self.resolution {
                ResolutionKind::Joint => Resolution::default(),
                ResolutionKind::Thesis => Resolution::Thesis,
            },
            detector: match self.detector {
                DetectorKind::Ue => Detector::SplitNet(training),
                DetectorKind::Cva => Detector::CvaMax {
                    sigma: self.cva_sigma,
                },
                DetectorKind::Consensus => Detector::Consensus {
                    training,
                    seeds: CONSENSUS_SEEDS,
                },
                DetectorKind::Classifier => Detector::Classifier(training),
            },
            threshold: self.threshold.map_or(Threshold::Auto, Threshold::Fixed),
            mf: self.mf,
            selector: match self.select {
                Selection::Greedy => LabelSelector::Greedy,
                Selection::Proportional => LabelSelector::Proportional,
                Selection::Kde => LabelSelector::default(),
            },
            replacement: match self.replacement {
                ReplacementKind::Split => Replacement::Split,
                ReplacementKind::Single => Replacement::Single,
            },
            warm_start: self.warm_start,
            seed: self.seed,
            ..OptionClassConfig::default()
        }
    }
}

/// The library's network schedule with `seed`, and with exactly `epochs` whole epochs per
/// stage (no minimum or maximum step count) when given: what `--epochs` and `--seed` mean
/// on every command.
pub fn training(epochs: Option<u32>, seed: u64) -> Training {
    let mut training = Training {
        seed,
        ..Training::default()
    };
    if let Some(e) = epochs {
        training.epochs = e as usize;
        training.min_steps = 0;
        training.max_steps = usize::MAX;
    }
    training
}

fn positive(name: &'static str, value: f64) -> Result<(), ConfigError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::NotPositive { name, value })
    }
}

/// Checked [`CleanParams`]: every entry point of the pipeline ([`Cleaner::clean`],
/// [`Cleaner::find_conflicts`], [`Cleaner::session`], [`Cleaner::audit`]) starts from one,
/// so none re-validates.
#[derive(Clone, Debug, PartialEq)]
pub struct Cleaner {
    params: CleanParams,
    config: OptionClassConfig,
}

impl Cleaner {
    /// The parameters it was checked from (what every report records).
    pub fn params(&self) -> &CleanParams {
        &self.params
    }

    /// The Option Class step's configuration these parameters give.
    pub fn option_class_config(&self) -> &OptionClassConfig {
        &self.config
    }
}

impl Default for Cleaner {
    fn default() -> Self {
        // The defaults are in every domain (tested).
        CleanParams::default()
            .check()
            .expect("default parameters are valid")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_check_and_match_the_option_class_defaults() {
        let cleaner = CleanParams::default().check().unwrap();
        let expected = OptionClassConfig::default();
        assert_eq!(cleaner.option_class_config(), &expected);
    }

    #[test]
    fn bad_settings_are_typed_errors() {
        let bad = |p: CleanParams| p.check().unwrap_err();
        assert_eq!(
            bad(CleanParams {
                threshold: Some(1.5),
                ..CleanParams::default()
            }),
            ConfigError::Threshold(1.5)
        );
        assert!(matches!(
            bad(CleanParams {
                mf: f64::NAN,
                ..CleanParams::default()
            }),
            ConfigError::NotPositive { name: "mf", .. }
        ));
        assert_eq!(
            bad(CleanParams {
                epochs: Some(0),
                ..CleanParams::default()
            }),
            ConfigError::ZeroEpochs
        );
    }

    #[test]
    fn params_round_trip_through_json_and_refuse_unknown_keys() {
        let params = CleanParams {
            detector: DetectorKind::Cva,
            threshold: Some(0.4),
            epochs: Some(30),
            seed: 7,
            ..CleanParams::default()
        };
        let json = serde_json::to_string(&params).unwrap();
        assert_eq!(serde_json::from_str::<CleanParams>(&json).unwrap(), params);
        let partial: CleanParams = serde_json::from_str(r#"{"seed": 3}"#).unwrap();
        assert_eq!(partial.seed, 3);
        assert!(serde_json::from_str::<CleanParams>(r#"{"sed": 3}"#).is_err());
    }
}
