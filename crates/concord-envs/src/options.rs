//! The bridge to `concord-options`: the Option Class step as HG-DAgger's [`Corrector`], and
//! the conflict metric's pair rule for an environment's data.

use concord_data::Dataset;
use concord_data::progress::Silent;
use concord_options::{
    OptionClassConfig, OptionsError, PairRule, mean_step_length, option_classes,
};

use crate::{CorrectionError, Corrector, EnvSpec};

/// The Option Class step (SPEC §7) as a [`Corrector`]: every call cleans the raw aggregate
/// it is given from scratch, which is the iterative mode's label reset.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OptionClassStep {
    /// The settings of every pass (`OptionClassConfig::default()` is the recommended one).
    pub config: OptionClassConfig,
}

impl Corrector for OptionClassStep {
    fn correct(&mut self, aggregate: &Dataset) -> Result<Dataset, CorrectionError> {
        Ok(option_classes(aggregate, &self.config, &Silent)?.data)
    }
}

/// The opposing-pair rule of the thesis' Table 4.4 for data recorded in an environment with
/// `spec`: radius 1.5 mean step lengths of `data` (on normalised states), and every action
/// the velocity of its state coordinate, so only converging pairs count.
pub fn conflict_rule(spec: &EnvSpec, data: &Dataset) -> Result<PairRule, OptionsError> {
    let velocity = spec.velocity_map().into_iter().map(Some).collect();
    Ok(PairRule::new(1.5 * mean_step_length(data)?, velocity))
}
