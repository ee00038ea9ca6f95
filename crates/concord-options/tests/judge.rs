//! The honest judge on the default pass, as properties over seeded Obstacle2D-like data:
//! every rewritten joint action is within the data's tolerance of an action demonstrated
//! near its state (no invented row), and a second pass over the output changes nothing.

mod common;

use concord_data::progress::Silent;
use concord_options::{
    OptionClassConfig, PairRule, correction_outcome, mean_step_length, option_classes,
};
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(12))]

    #[test]
    fn the_default_pass_invents_nothing_and_is_idempotent(seed in 0u64..10_000, n in 8u32..30) {
        let data = common::obstacle_demos(n, seed, None);
        let config = OptionClassConfig { seed, ..OptionClassConfig::default() };
        let cleaned = option_classes(&data, &config, &Silent).unwrap();
        let rule = PairRule::new(1.5 * mean_step_length(&data).unwrap(), vec![Some(0), Some(1)]);
        let outcome = correction_outcome(&data, &cleaned.data, &rule).unwrap();
        prop_assert_eq!(outcome.invented, 0, "invented rows {:?}", outcome.invented_rows);
        let again = option_classes(&cleaned.data, &config, &Silent).unwrap();
        prop_assert!(again.report.changes.is_empty(), "a second pass changed {} values", again.report.changes.len());
    }
}
