//! The bridge to `concord-options`: the Option Class step as HG-DAgger's [`Corrector`], and
//! the conflict metric's pair rule for an environment's data.

use concord_data::Dataset;
use concord_data::progress::Silent;
use concord_options::{
    OptionClassConfig, OptionsError, PairRule, Replacement, mean_step_length, option_classes,
};

use crate::{ActionKind, CorrectionError, Corrector, EnvSpec};

/// The Option Class step (SPEC §7) as a [`Corrector`]: every call cleans the raw aggregate
/// it is given from scratch, which is the iterative mode's label reset.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OptionClassStep {
    /// The settings of every pass (`OptionClassConfig::default()` is the recommended one for
    /// continuous agents; [`OptionClassStep::for_actions`] picks by action kind).
    pub config: OptionClassConfig,
}

impl OptionClassStep {
    /// The step for agents with `kind` actions: the recommended configuration, but one
    /// label per class ([`Replacement::Single`], the thesis' rule) for discrete agents.
    ///
    /// [`Replacement::Split`] cuts a class into a left-going and a right-going part. A
    /// continuous clone drifts away from the cut; a discrete one rounds the outputs near it
    /// to a lateral 0 and drives straight on (HG-DAgger on discrete Obstacle2D, seeds 1-5:
    /// 25, 25, 19, 21 and 19 successes of 25 with `Split`, 25 on every seed with `Single`).
    pub fn for_actions(kind: ActionKind) -> Self {
        let replacement = match kind {
            ActionKind::Continuous => Replacement::Split,
            ActionKind::Discrete => Replacement::Single,
        };
        Self {
            config: OptionClassConfig {
                replacement,
                ..OptionClassConfig::default()
            },
        }
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn discrete_agents_get_one_label_per_class_and_nothing_else_changes() {
        let continuous = OptionClassStep::for_actions(ActionKind::Continuous);
        assert_eq!(continuous, OptionClassStep::default());
        let discrete = OptionClassStep::for_actions(ActionKind::Discrete);
        assert_eq!(discrete.config.replacement, Replacement::Single);
        assert_eq!(
            OptionClassConfig {
                replacement: Replacement::Split,
                ..discrete.config
            },
            OptionClassConfig::default()
        );
    }
}
