//! The thesis' Option Class step as written (SPEC §7, thesis §4.2): the configuration the
//! reproduction runs beside Concord's default, so a reader sees what the thesis' method does
//! on the same data under the same metric.

use concord_cluster::{Bandwidth, Kernel};

use crate::{
    Coupling, Detector, Growth, LabelSelector, OptionClassConfig, Replacement, Resolution,
    Threshold,
};

/// [`OptionClassConfig::thesis`]'s fixed threshold on the normalised scores. The thesis
/// tunes `t` per dataset and prints no value (its Appendix B.2 "increases" it to 0.75); 0.5
/// is the middle of the normalised range, fixed here before any measurement.
pub const THESIS_THRESHOLD: f64 = 0.5;

/// [`OptionClassConfig::thesis`]'s DBSCAN multiplier. The thesis prints no value of `mf`
/// either and calls it the less critical parameter; Concord's default (6) is kept so the two
/// configurations differ only in what the thesis specifies.
pub const THESIS_MF: f64 = 6.0;

impl OptionClassConfig {
    /// The thesis' Option Class step: the split-network detector, a fixed threshold
    /// ([`THESIS_THRESHOLD`]) on the normalised scores, `eps = d * mf` ([`THESIS_MF`]),
    /// DBSCAN with `min_pts = 3`, and every cluster with more than one action value an
    /// option class whose rows all take one label, the highest peak of a cosine kernel
    /// density. Nothing of Concord's additions: no strength floor, no hysteresis, no fringe,
    /// no spread tolerance, no split of the class, and the per-dimension class rule
    /// ([`Resolution::Thesis`]) instead of the default joint resolution.
    ///
    /// ```
    /// use concord_options::{OptionClassConfig, Replacement, Threshold};
    ///
    /// let thesis = OptionClassConfig::thesis(7);
    /// assert_eq!(thesis.threshold, Threshold::Fixed(0.5));
    /// assert_eq!(thesis.replacement, Replacement::Single);
    /// assert_eq!((thesis.min_strength, thesis.growth.hysteresis), (0.0, 1.0));
    /// assert!(!thesis.growth.fringe && thesis.validate().is_ok());
    /// ```
    pub fn thesis(seed: u64) -> Self {
        Self {
            resolution: Resolution::Thesis,
            detector: Detector::default(),
            threshold: Threshold::Fixed(THESIS_THRESHOLD),
            mf: THESIS_MF,
            min_cluster: 3,
            selector: LabelSelector::KdePeak {
                kernel: Kernel::Cosine,
                bandwidth: Bandwidth::Fixed(0.1),
                grid: 201,
            },
            min_strength: 0.0,
            coupling: Coupling::Independent,
            replacement: Replacement::Single,
            growth: Growth {
                hysteresis: 1.0,
                fringe: false,
                ..Growth::default()
            },
            spread_tolerance: 0.0,
            seed,
            ..Self::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_thesis_configuration_differs_from_the_default_in_every_addition() {
        let thesis = OptionClassConfig::thesis(3);
        let default = OptionClassConfig::default();
        assert_eq!(thesis.seed, 3);
        assert_ne!(thesis.threshold, default.threshold);
        assert_ne!(thesis.min_strength, default.min_strength);
        assert_ne!(thesis.growth, default.growth);
        assert_ne!(thesis.replacement, default.replacement);
        assert_ne!(thesis.spread_tolerance, default.spread_tolerance);
        assert_eq!(thesis.resolution, Resolution::Thesis);
        assert_eq!(thesis.detector, default.detector);
        assert_eq!(thesis.selector, default.selector);
    }
}
