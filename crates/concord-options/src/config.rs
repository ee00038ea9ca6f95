//! What the Option Class step can be told: a plain struct with defaults.

use concord_cluster::{Bandwidth, Kernel};
use concord_uncertainty::Training;

use crate::OptionsError;

/// How rows are scored for conflict (thesis §4.2.2 and its Chapter 5.1 extensions).
#[derive(Clone, Debug, PartialEq)]
pub enum Detector {
    /// The heteroscedastic split network's predicted variance per action dimension: high
    /// where demonstrations of the same state disagree (aleatoric uncertainty). The default.
    SplitNet(Training),
    /// The Conflict Value Algorithm's per-point maximum conflict (thesis §3.2.1).
    CvaMax {
        /// Width of the state kernel, on min-max normalised states.
        sigma: f64,
    },
    /// The Conflict Value Algorithm's per-point mean conflict.
    CvaMean {
        /// Width of the state kernel, on min-max normalised states.
        sigma: f64,
    },
    /// One minus a softmax classifier's confidence (discrete actions only).
    Classifier(Training),
    /// The mean of the normalised split-network scores of `seeds` networks trained with
    /// seeds `seed, seed + 1, ...`: one unlucky initialisation no longer decides which rows
    /// are selected (the thesis' Table 4.4 blames most of its failures on that).
    Consensus {
        /// The schedule of every member.
        training: Training,
        /// How many networks vote (at least 1).
        seeds: usize,
    },
}

impl Default for Detector {
    fn default() -> Self {
        Detector::SplitNet(Training::default())
    }
}

impl Detector {
    /// A short name for reports.
    pub fn name(&self) -> &'static str {
        match self {
            Detector::SplitNet(_) => "split-net variance",
            Detector::CvaMax { .. } => "CVA per-point max",
            Detector::CvaMean { .. } => "CVA per-point mean",
            Detector::Classifier(_) => "classifier confidence",
            Detector::Consensus { .. } => "split-net consensus",
        }
    }
}

/// Which normalised scores select a row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Threshold {
    /// `s_i >= t`, with `t` in `[0, 1]` (the thesis tunes it per dataset).
    Fixed(f64),
    /// Otsu's threshold on the scores' histogram: the cut that best separates the scores
    /// into a low and a high group (maximal between-group variance). No tuning. The default.
    Auto,
}

/// How an option class's one label is chosen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LabelSelector {
    /// The most frequent value (ties: the smallest value).
    Greedy,
    /// A value drawn with probability proportional to its frequency (seeded per class).
    Proportional,
    /// The highest peak of a kernel density of the class's actions (thesis Fig. 4.3). On a
    /// discrete dimension the density is taken over its levels, so this is greedy with
    /// neighbouring levels smoothed in.
    KdePeak {
        /// Kernel (cosine by default, as the thesis).
        kernel: Kernel,
        /// Bandwidth; `Bandwidth::Fixed(h)` is in units of the action range (`h = 0.1` is a
        /// tenth of `high - low`).
        bandwidth: Bandwidth,
        /// Grid points over the action range (at least 3).
        grid: usize,
    },
}

impl Default for LabelSelector {
    fn default() -> Self {
        LabelSelector::KdePeak {
            kernel: Kernel::Cosine,
            bandwidth: Bandwidth::Fixed(0.1),
            grid: 201,
        }
    }
}

/// Whether action dimensions are corrected one by one or as one joint label.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Coupling {
    /// Each action dimension has its own scores, classes and labels. The default.
    #[default]
    Independent,
    /// The action columns form one one-hot (or otherwise joint) discrete action: one set of
    /// classes over the combined score, and per class one whole action row as its label, the
    /// candidate whose rows the detector is least uncertain about.
    CoDependent,
}

/// How far a class reaches beyond the rows the threshold selected (thesis Chapter 5.1: the
/// selected set covers the core of a conflict region, the failures sit at its fringe).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Growth {
    /// Hysteresis: rows scoring at least `hysteresis * t` (and `hysteresis * min_strength`)
    /// join the selected set when they are within `eps` of it (directly or through other
    /// such rows). `1.0` turns it off. Default 0.25.
    pub hysteresis: f64,
    /// Fringe: once a class has its label, the rows within `eps` of the class whose action
    /// sits on the side of the label's strongest rejected alternative (nearer to it than to
    /// the label by at least half their distance; with [`Replacement::Split`], of the value
    /// their side of the cut does not take) join the class and take its label; they
    /// would otherwise keep doing the rejected alternative right next to the corrected
    /// region. One ring only: following the alternative further runs along whole
    /// trajectories, far past the conflict.
    pub fringe: bool,
    /// The fringe ring's radius as a multiple of `eps` (positive). Default 1.25: only rows
    /// that still do the other alternative join, so a slightly wider ring flips nothing
    /// that agrees. On the Obstacle2D benchmark (thesis Table 4.4, 25 runs) a ring of one
    /// `eps` left two converging pairs at a class's corner in 3 runs (a right-going row
    /// 1.09 `eps` from the class); 1.25 and 1.5 resolved all 25.
    pub fringe_reach: f64,
}

impl Default for Growth {
    fn default() -> Self {
        Self {
            hysteresis: 0.25,
            fringe: true,
            fringe_reach: FRINGE_REACH,
        }
    }
}

/// [`Growth::fringe_reach`]'s default.
const FRINGE_REACH: f64 = 1.25;

/// What a class's label replaces.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Replacement {
    /// Every disagreeing row of the class takes the one label (the thesis).
    Single,
    /// Smooth replacement (thesis §5.1): when the action is the velocity of a state
    /// coordinate (estimated from consecutive steps of the trajectories), the class is split
    /// across that coordinate where the fewest values change, and each part takes the label
    /// that points away from the split — the left part goes left, the right part goes right —
    /// so nothing converges at the border. Falls back to `Single` where no coordinate follows
    /// the action. The default: on Obstacle2D's benchmark data one label per class either
    /// leaves converging pairs at the class border or changes the other side's sidesteps far
    /// beyond the conflict (measured in `docs/options.md`).
    #[default]
    Split,
}

/// Which algorithm resolves the conflicts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Resolution {
    /// Joint, trajectory-coherent and range-free (the default; `docs/options.md`): classes
    /// are regions where demonstrations of different trajectories move in opposing,
    /// converging directions; options are the behaviours of whole trajectory stretches; one
    /// option wins per class by a vote of trajectories, and every rewritten row copies the
    /// joint action of a nearby row of the winner (where there is none, the row keeps its
    /// action and its neighbours follow it). Reads none of the detector, threshold,
    /// DBSCAN, selector, coupling, replacement, growth or strength settings.
    Joint(JointParams),
    /// The thesis' rule (SPEC §7): a detector's scores, a threshold, DBSCAN and one label
    /// per class and action dimension, configured by the other fields.
    Thesis,
}

impl Default for Resolution {
    fn default() -> Self {
        Resolution::Joint(JointParams::default())
    }
}

/// The joint resolution's settings; every one is a ratio of the data's own scales.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointParams {
    /// Two rows can conflict when their normalised states are within this many mean step
    /// lengths of the demonstrations (positive). Default 1.5.
    pub reach: f64,
    /// Their motions must oppose: cosine at most `-opposition` (in `[0, 1)`). Default 0.3.
    pub opposition: f64,
    /// Both must move: motion at least this fraction of the median motion (in `[0, 1]`).
    /// Default 0.25.
    pub moving: f64,
    /// A trajectory's stretch in a class bridges gaps of up to this many steps. Default 3.
    pub max_gap: u32,
    /// Most growth rounds (at least 1). Default 8.
    pub rounds: usize,
    /// Forks: two rows whose motions differ (cosine at most `fork_cosine`, not opposing)
    /// and converge across each other also conflict when their trajectories part: within
    /// `horizon` steps each one's path leaves the other's by more than `fork` conflict
    /// radii. `0` switches forks off. Default 3.
    pub fork: f64,
    /// The cosine below which two motions may fork (in `(-opposition, 1)`). Default 0.7.
    pub fork_cosine: f64,
    /// Steps of each trajectory's future the fork test compares. Default 20.
    pub horizon: u32,
}

impl Default for JointParams {
    fn default() -> Self {
        Self {
            reach: 1.5,
            opposition: 0.3,
            moving: 0.25,
            max_gap: 3,
            rounds: 8,
            fork: 3.0,
            fork_cosine: 0.7,
            horizon: 20,
        }
    }
}

impl JointParams {
    fn validate(&self) -> Result<(), OptionsError> {
        let bad = |what: String| Err(OptionsError::Config(what));
        if !(self.reach.is_finite() && self.reach > 0.0) {
            return bad(format!("reach must be positive, got {}", self.reach));
        }
        if !(0.0..1.0).contains(&self.opposition) {
            return bad(format!("opposition {} is outside [0, 1)", self.opposition));
        }
        if !(0.0..=1.0).contains(&self.moving) {
            return bad(format!("moving {} is outside [0, 1]", self.moving));
        }
        if self.rounds == 0 {
            return bad("the joint resolution needs at least one round".into());
        }
        if !(self.fork.is_finite() && self.fork >= 0.0) {
            return bad(format!("fork must be at least 0, got {}", self.fork));
        }
        if !(self.fork_cosine > -self.opposition && self.fork_cosine < 1.0) {
            return bad(format!(
                "fork_cosine {} is outside (-opposition, 1)",
                self.fork_cosine
            ));
        }
        Ok(())
    }
}

/// Everything the Option Class step can be told. `Default` is the recommended setting.
#[derive(Clone, Debug, PartialEq)]
pub struct OptionClassConfig {
    /// The algorithm; the fields below up to `spread_tolerance` configure
    /// [`Resolution::Thesis`] only.
    pub resolution: Resolution,
    /// How rows are scored.
    pub detector: Detector,
    /// Which scores select a row.
    pub threshold: Threshold,
    /// DBSCAN's radius is `eps = d * mf`, `d` the mean nearest-neighbour distance of the
    /// normalised states. Default 6: on trajectories that share a sampling grid `d` is far
    /// below one step length, and the thesis' small multipliers shatter one conflict region
    /// into fragments (measured on Obstacle2D-like data: 9/10 seeds resolved at 6, with one
    /// region split in three at 4).
    pub mf: f64,
    /// The smallest option class (and DBSCAN's `min_pts`, the point itself included).
    /// Default 3.
    pub min_cluster: usize,
    /// How a class's label is chosen.
    pub selector: LabelSelector,
    /// Rows whose score on the absolute scale (1 = two demonstrations at opposite ends of
    /// the action range; see the crate docs) is below this are never selected, whatever the
    /// threshold. Normalising to `[0, 1]` makes the strongest row of *every* dimension score
    /// 1, so without a floor a dimension free of conflicts still yields classes (for example
    /// where demonstrators start a turn one step apart). Default 0.3: above the 0.25 of an
    /// even split between a full and a zero action, below the 1.0 of an even split between
    /// opposite ones. `0` turns it off.
    pub min_strength: f64,
    /// Per dimension or joint.
    pub coupling: Coupling,
    /// One label per class, or a split that follows the action's direction.
    pub replacement: Replacement,
    /// Reach beyond the selected rows.
    pub growth: Growth,
    /// A cluster of continuous actions with a single density peak is still an option class
    /// when its actions spread over more than this fraction of the action range; and a class
    /// row whose continuous value lies within half of it from the label already agrees and
    /// keeps its value. Default 0.25.
    pub spread_tolerance: f64,
    /// Warm-start the detector network from the previous pass in iterative mode. Default on.
    pub warm_start: bool,
    /// Seed of every random draw (network initialisation and batches, proportional labels).
    pub seed: u64,
}

impl Default for OptionClassConfig {
    fn default() -> Self {
        Self {
            resolution: Resolution::default(),
            detector: Detector::default(),
            threshold: Threshold::Auto,
            mf: 6.0,
            min_cluster: 3,
            min_strength: 0.3,
            selector: LabelSelector::default(),
            coupling: Coupling::Independent,
            replacement: Replacement::Split,
            growth: Growth::default(),
            spread_tolerance: 0.25,
            warm_start: true,
            seed: 0,
        }
    }
}

impl OptionClassConfig {
    /// Checks every setting's domain.
    pub fn validate(&self) -> Result<(), OptionsError> {
        let bad = |what: String| Err(OptionsError::Config(what));
        if let Resolution::Joint(params) = &self.resolution {
            params.validate()?;
        }
        if let Threshold::Fixed(t) = self.threshold
            && !(0.0..=1.0).contains(&t)
        {
            return bad(format!("threshold {t} is outside [0, 1]"));
        }
        if !(self.mf.is_finite() && self.mf > 0.0) {
            return bad(format!("mf must be positive, got {}", self.mf));
        }
        if self.min_cluster < 2 {
            return bad(format!(
                "min_cluster must be at least 2, got {}",
                self.min_cluster
            ));
        }
        if !(self.min_strength.is_finite() && self.min_strength >= 0.0) {
            return bad(format!(
                "min_strength must be >= 0, got {}",
                self.min_strength
            ));
        }
        if !(0.0..=1.0).contains(&self.growth.hysteresis) {
            return bad(format!(
                "hysteresis {} is outside [0, 1]",
                self.growth.hysteresis
            ));
        }
        if !(self.growth.fringe_reach.is_finite() && self.growth.fringe_reach > 0.0) {
            return bad(format!(
                "fringe reach must be positive, got {}",
                self.growth.fringe_reach
            ));
        }
        if !(self.spread_tolerance.is_finite() && self.spread_tolerance >= 0.0) {
            return bad(format!(
                "spread tolerance must be >= 0, got {}",
                self.spread_tolerance
            ));
        }
        match self.detector {
            Detector::CvaMax { sigma } | Detector::CvaMean { sigma }
                if !(sigma.is_finite() && sigma > 0.0) =>
            {
                return bad(format!("sigma must be positive, got {sigma}"));
            }
            Detector::Consensus { seeds: 0, .. } => {
                return bad("a consensus needs at least one seed".into());
            }
            Detector::SplitNet(ref t)
            | Detector::Classifier(ref t)
            | Detector::Consensus {
                training: ref t, ..
            } => {
                t.validate()?;
            }
            _ => {}
        }
        if let LabelSelector::KdePeak {
            bandwidth, grid, ..
        } = self.selector
        {
            if grid < 3 {
                return bad(format!("the KDE grid needs at least 3 points, got {grid}"));
            }
            if let Bandwidth::Fixed(h) = bandwidth
                && !(h.is_finite() && h > 0.0)
            {
                return bad(format!("KDE bandwidth must be positive, got {h}"));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn joint(change: impl Fn(&mut JointParams)) -> Result<(), OptionsError> {
        let mut params = JointParams::default();
        change(&mut params);
        OptionClassConfig {
            resolution: Resolution::Joint(params),
            ..OptionClassConfig::default()
        }
        .validate()
    }

    #[test]
    fn joint_settings_outside_their_domains_are_refused() {
        assert!(joint(|_| {}).is_ok());
        assert!(joint(|p| p.fork = 0.0).is_ok(), "0 switches forks off");
        type Change = fn(&mut JointParams);
        let refused: [(&str, Change); 8] = [
            ("reach", |p| p.reach = 0.0),
            ("opposition", |p| p.opposition = 1.0),
            ("moving", |p| p.moving = 1.5),
            ("round", |p| p.rounds = 0),
            ("fork", |p| p.fork = -1.0),
            ("fork", |p| p.fork = f64::NAN),
            ("fork_cosine", |p| p.fork_cosine = 1.0),
            ("fork_cosine", |p| p.fork_cosine = -0.3),
        ];
        for (name, change) in refused {
            let err = joint(change).unwrap_err().to_string();
            assert!(err.contains(name), "{name}: {err}");
        }
    }
}
