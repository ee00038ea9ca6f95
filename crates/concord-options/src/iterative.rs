//! Iterative mode: the Option Class step after every new demonstration (thesis §4.2.1).

use std::time::{Duration, Instant};

use concord_data::Dataset;
use concord_data::progress::Progress;

use crate::clean::{Cleaned, clean_with};
use crate::score::DetectorState;
use crate::{OptionClassConfig, OptionsError};

/// One pass of the iterative loop.
#[derive(Clone, Debug)]
pub struct Pass {
    /// The aggregate so far with its option classes relabelled: what the policy trains on;
    /// its scores and selections are per row of the aggregate ([`IterativeCleaner::original`]).
    pub cleaned: Cleaned,
    /// Whether the detector continued from the previous pass' weights.
    pub warm: bool,
    /// Wall time of the pass (detection, clustering and labelling).
    pub elapsed: Duration,
}

/// Takes one trajectory at a time and re-runs the whole Option Class step on the aggregate.
///
/// Labels are reset every pass: the aggregate keeps the *original* demonstrations and each
/// pass corrects those, so an early mistake never compounds; the corrected copy only trains
/// the policy. The detector network warm-starts from the previous pass when
/// [`OptionClassConfig::warm_start`] is on, so a pass after a new trajectory costs a few
/// epochs, not a full fit.
///
/// ```
/// use concord_data::{Dataset, Matrix, progress::Silent};
/// use concord_options::{Detector, Resolution, IterativeCleaner, OptionClassConfig};
///
/// let config = OptionClassConfig { resolution: Resolution::Thesis, detector: Detector::CvaMax { sigma: 0.1 }, ..OptionClassConfig::default() };
/// let mut cleaner = IterativeCleaner::new(config)?;
/// for t in 0..3u32 {
///     let states = Matrix::from_rows(&[[0.0], [0.5], [1.0]])?;
///     let actions = Matrix::from_rows(&[[1.0], [1.0], [1.0]])?;
///     // Row ids stay distinct across the aggregate (`concord::Session` numbers them for you).
///     let ids = (0..3).map(|s| 3 * t as usize + s).collect();
///     let demo = Dataset::builder(states, actions).trajectory(vec![t; 3]).original_row(ids).build()?;
///     let pass = cleaner.add_trajectory(&demo, &Silent)?;
///     assert_eq!(pass.cleaned.data.len(), 3 * (t as usize + 1));
/// }
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct IterativeCleaner {
    config: OptionClassConfig,
    original: Option<Dataset>,
    detector: DetectorState,
    passes: usize,
}

impl IterativeCleaner {
    /// A loop with no demonstrations yet.
    pub fn new(config: OptionClassConfig) -> Result<Self, OptionsError> {
        config.validate()?;
        Ok(Self {
            config,
            original: None,
            detector: DetectorState::default(),
            passes: 0,
        })
    }

    /// The uncorrected aggregate of every trajectory added so far.
    pub fn original(&self) -> Option<&Dataset> {
        self.original.as_ref()
    }

    /// Passes run so far.
    pub fn passes(&self) -> usize {
        self.passes
    }

    /// Adds `trajectory` (any rows; usually one new demonstration) to the aggregate and
    /// corrects the aggregate's original labels. Its row ids (`original_row`) must differ
    /// from every row id already in the aggregate (a `DataError` otherwise).
    pub fn add_trajectory(
        &mut self,
        trajectory: &Dataset,
        progress: &dyn Progress,
    ) -> Result<Pass, OptionsError> {
        let start = Instant::now();
        match &mut self.original {
            Some(all) => all.append(trajectory)?,
            None => self.original = Some(trajectory.clone()),
        }
        // Set just above.
        let all = self.original.as_ref().expect("aggregate exists");
        let warm = self.config.warm_start && self.passes > 0;
        let cleaned = clean_with(all, &self.config, &mut self.detector, warm, progress)?;
        self.passes += 1;
        Ok(Pass {
            cleaned,
            warm,
            elapsed: start.elapsed(),
        })
    }
}
