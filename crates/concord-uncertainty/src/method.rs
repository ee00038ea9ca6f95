//! Choosing an estimator by name (the command line's `--method`).

use std::fmt;
use std::str::FromStr;

use crate::{
    DropoutConfig, Ensemble, EnsembleConfig, McDropout, SplitConfig, SplitNetwork, Training,
    UncertaintyEstimator,
};

/// The four estimators, by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Method {
    /// [`SplitNetwork`], diagonal variance: aleatoric uncertainty, finds conflicts.
    Split,
    /// [`Ensemble::anchored`]: epistemic uncertainty.
    Anchored,
    /// [`McDropout`]: epistemic uncertainty.
    Dropout,
    /// [`Ensemble`] (vanilla): epistemic uncertainty.
    Ensemble,
}

impl Method {
    /// Every method, in the order the command line lists them.
    pub const ALL: [Method; 4] = [
        Method::Split,
        Method::Anchored,
        Method::Dropout,
        Method::Ensemble,
    ];

    /// The command-line name.
    pub fn as_str(self) -> &'static str {
        match self {
            Method::Split => "split",
            Method::Anchored => "anchored",
            Method::Dropout => "dropout",
            Method::Ensemble => "ensemble",
        }
    }

    /// An unfitted estimator with default settings and the given `training` schedule.
    pub fn estimator(self, training: Training) -> Box<dyn UncertaintyEstimator> {
        match self {
            Method::Split => Box::new(SplitNetwork::new(SplitConfig {
                training,
                ..SplitConfig::default()
            })),
            Method::Anchored => Box::new(Ensemble::anchored(EnsembleConfig {
                training,
                ..EnsembleConfig::default()
            })),
            Method::Dropout => Box::new(McDropout::new(DropoutConfig {
                training,
                ..DropoutConfig::default()
            })),
            Method::Ensemble => Box::new(Ensemble::new(EnsembleConfig {
                training,
                ..EnsembleConfig::default()
            })),
        }
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Method::ALL
            .into_iter()
            .find(|m| m.as_str() == s)
            .ok_or_else(|| {
                format!("unknown method '{s}'; one of split, anchored, dropout, ensemble")
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_unknown_names_list_the_choices() {
        for m in Method::ALL {
            assert_eq!(m.as_str().parse::<Method>(), Ok(m));
            assert_eq!(m.to_string(), m.as_str());
            assert!(!m.estimator(Training::default()).is_fitted());
        }
        let err = "gp".parse::<Method>().unwrap_err();
        assert!(
            err.contains("'gp'") && err.contains("split, anchored, dropout, ensemble"),
            "{err}"
        );
        assert_eq!(
            Method::Anchored.estimator(Training::default()).name(),
            "anchored ensemble"
        );
    }
}
