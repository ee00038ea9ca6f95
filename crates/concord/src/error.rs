//! The crate's error type: one enum, each failure with the step it happened in.

use thiserror::Error;

/// A setting out of its domain, found by [`CleanParams::check`](crate::CleanParams::check)
/// or [`ConflictParams::check`](crate::ConflictParams::check).
#[derive(Clone, Debug, Error, PartialEq)]
pub enum ConfigError {
    /// A fixed threshold outside `[0, 1]`.
    #[error("threshold {0}: expected a number in [0, 1] or automatic")]
    Threshold(f64),
    /// A setting that must be a positive finite number.
    #[error("{name} must be a positive number, got {value}")]
    NotPositive {
        /// The setting.
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// `epochs: 0`.
    #[error("epochs must be at least 1")]
    ZeroEpochs,
    /// A pruning tolerance outside `(0, 1)`.
    #[error("pruning tolerance {0} is outside (0, 1)")]
    Tolerance(f64),
    /// A setting the pipeline's own check refused (its message says which).
    #[error("{0}")]
    Rejected(String),
}

/// Why a pipeline call failed.
#[derive(Debug, Error)]
pub enum Error {
    /// A bad setting.
    #[error("invalid setting: {0}")]
    Config(#[from] ConfigError),
    /// Bad input data: the message names the file, row and column where there is one.
    #[error(transparent)]
    Data(#[from] concord_data::DataError),
    /// The data do not fit the settings (for example a classifier on continuous actions).
    #[error("{0}")]
    Unsupported(String),
    /// A step of the pipeline failed; `step` says which ("scoring the rows with the split
    /// network", ...).
    #[error("while {step}: {source}")]
    Step {
        /// What was being done.
        step: &'static str,
        /// Why it failed.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

impl Error {
    /// Whether the caller's input (data or settings) is at fault, not the computation: the
    /// CLI exits with code 2 and Python raises a `ValueError` for these.
    pub fn is_input(&self) -> bool {
        matches!(
            self,
            Error::Config(_) | Error::Unsupported(_) | Error::Data(_)
        ) && !matches!(self, Error::Data(concord_data::DataError::Write { .. }))
    }

    /// An Option Class step error, with `step` as context where it is not the input's
    /// fault.
    pub(crate) fn options(step: &'static str, e: concord_options::OptionsError) -> Self {
        use concord_options::OptionsError;
        match e {
            OptionsError::Data(d) => Error::Data(d),
            OptionsError::Config(m) => Error::Config(ConfigError::Rejected(m)),
            OptionsError::Unsupported(m) => Error::Unsupported(m),
            OptionsError::Conflict(concord_conflict::ConflictError::Data(d)) => Error::Data(d),
            other => Error::Step {
                step,
                source: Box::new(other),
            },
        }
    }

    /// A conflict measure error: bad data stays a data error.
    pub(crate) fn conflict(step: &'static str, e: concord_conflict::ConflictError) -> Self {
        match e {
            concord_conflict::ConflictError::Data(d) => Error::Data(d),
            other => Error::Step {
                step,
                source: Box::new(other),
            },
        }
    }

    /// An uncertainty network error.
    pub(crate) fn uncertainty(
        step: &'static str,
        e: concord_uncertainty::UncertaintyError,
    ) -> Self {
        Error::Step {
            step,
            source: Box::new(e),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use concord_options::OptionsError;

    #[test]
    fn step_errors_say_what_was_being_done() {
        let e = Error::options(
            "scoring the rows with the split network",
            OptionsError::Uncertainty(concord_uncertainty::UncertaintyError::NotFitted),
        );
        assert!(
            e.to_string()
                .starts_with("while scoring the rows with the split network: "),
            "{e}"
        );
        assert!(!e.is_input());
        let e = Error::options(
            "cleaning",
            OptionsError::Unsupported("a classifier needs discrete actions".into()),
        );
        assert!(e.is_input());
    }
}
