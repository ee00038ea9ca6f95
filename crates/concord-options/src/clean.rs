//! The algorithm (SPEC §7 steps 1-6) over one whole dataset.

use std::collections::VecDeque;

use concord_cluster::{KdTree, dbscan};
use concord_data::progress::Progress;
use concord_data::{ActionDim, Dataset, Matrix, Normaliser};

use crate::label::{self, Verdict, on_rejected_side};
use crate::report::{
    Change, ChannelSummary, CorrectionReport, HistogramBin, OptionClass, ScoreStats,
};
use crate::score::{
    DetectorState, RowScores, check_permutation, reorder_rows, resolve_threshold, scores,
};
use crate::{Coupling, OptionClassConfig, OptionsError, Replacement, Resolution};

/// Bins of a continuous dimension's histogram in the report.
const HISTOGRAM_BINS: usize = 10;

/// A corrected dataset, the report of how it was corrected, and the per-row scores and
/// selections behind it. Row numbers here are positions in the caller's dataset.
#[derive(Clone, Debug)]
pub struct Cleaned {
    /// The input with every option class relabelled; rows, states and metadata unchanged.
    pub data: Dataset,
    /// What was found and changed.
    pub report: CorrectionReport,
    /// The detector's scores, one row per input row in the input's order (all zero, without
    /// a prediction, when the dataset has fewer rows than `min_cluster` and is not scored).
    pub scores: RowScores,
    /// The rows each channel selected, aligned with [`CorrectionReport::channels`] (empty
    /// when the dataset is not scored).
    pub selected: Vec<ChannelSelection>,
}

/// The rows one channel selected (SPEC §7 step 2), as positions in the caller's dataset,
/// ascending. Both are empty when the channel's threshold is `None`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ChannelSelection {
    /// Rows whose normalised score reaches the channel's threshold and whose strength reaches
    /// `min_strength`.
    pub seeds: Vec<usize>,
    /// `seeds` plus the rows hysteresis added: reachable from a seed in steps of at most
    /// `eps` through rows that reach `hysteresis` times both bars. DBSCAN clusters these.
    pub with_hysteresis: Vec<usize>,
}

impl ChannelSelection {
    /// The same selection with row `p` renumbered `order[p]` (see [`RowScores::reordered`]);
    /// an error unless `order` is a permutation that covers the selected rows.
    pub fn reordered(&self, order: &[usize]) -> Result<Self, OptionsError> {
        check_permutation(order, order.len())?;
        let moved = |rows: &[usize]| -> Result<Vec<usize>, OptionsError> {
            let mut out = rows
                .iter()
                .map(|&p| {
                    order.get(p).copied().ok_or_else(|| {
                        OptionsError::Data(concord_data::DataError::Shape(format!(
                            "selected row {p} is beyond the row order's {} rows",
                            order.len()
                        )))
                    })
                })
                .collect::<Result<Vec<usize>, _>>()?;
            out.sort_unstable();
            Ok(out)
        };
        Ok(Self {
            seeds: moved(&self.seeds)?,
            with_hysteresis: moved(&self.with_hysteresis)?,
        })
    }
}

/// Runs the Option Class step once over `data` (single-run mode).
///
/// Deterministic for a given `config.seed`, and independent of the row order: rows are
/// processed in the order of their original row numbers.
pub fn option_classes(
    data: &Dataset,
    config: &OptionClassConfig,
    progress: &dyn Progress,
) -> Result<Cleaned, OptionsError> {
    clean_with(data, config, &mut DetectorState::default(), false, progress)
}

pub(crate) fn clean_with(
    data: &Dataset,
    config: &OptionClassConfig,
    state: &mut DetectorState,
    warm: bool,
    progress: &dyn Progress,
) -> Result<Cleaned, OptionsError> {
    config.validate()?;
    let order = canonical_order(data);
    let sorted = data.select_rows(&order)?;
    let mut report = CorrectionReport {
        rows: data.len(),
        detector: config.detector.name().to_owned(),
        mean_nn_distance: 0.0,
        eps: 0.0,
        channels: Vec::new(),
        classes: Vec::new(),
        changes: Vec::new(),
        stretches: Vec::new(),
    };
    let channels: Vec<Vec<usize>> = match (config.resolution, config.coupling) {
        (Resolution::Joint(_), _) | (_, Coupling::CoDependent) => {
            vec![(0..data.action_dim()).collect()]
        }
        (Resolution::Thesis, Coupling::Independent) => {
            (0..data.action_dim()).map(|k| vec![k]).collect()
        }
    };
    if data.len() < config.min_cluster {
        return Ok(Cleaned {
            data: data.clone(),
            report,
            scores: RowScores::unscored(data.len(), channels.len()),
            selected: Vec::new(),
        });
    }
    if let Resolution::Joint(params) = &config.resolution {
        return joint_pass(data, &sorted, &order, params, report);
    }
    let scores = scores(
        &sorted,
        &config.detector,
        config.coupling,
        config.seed,
        state,
        warm,
        progress,
    )?;
    let states = Normaliser::fit(sorted.states())?.apply(sorted.states())?;
    let tree = KdTree::new(&states)?;
    report.mean_nn_distance = tree.mean_nn_distance()?;
    report.eps = report.mean_nn_distance * config.mf;
    let velocity = match config.replacement {
        Replacement::Single => vec![None; data.action_dim()],
        Replacement::Split => velocity_map(&sorted, &states),
    };
    let mut actions = sorted.actions().clone();
    let mut selected = Vec::with_capacity(channels.len());
    for (c, dims) in channels.iter().enumerate() {
        let channel = Channel {
            data: &sorted,
            states: &states,
            tree: &tree,
            scores: scores.normalised.column(c).collect(),
            strength: scores.strength.column(c).collect(),
            dims,
            index: c,
            eps: report.eps,
            velocity: &velocity,
            config,
        };
        let (summary, selection) = channel.run(&mut actions, &mut report)?;
        report.channels.push(summary);
        // Back from the canonical order to the caller's.
        selected.push(selection.reordered(&order)?);
    }
    let mut cleaned = finish(data, &order, &actions, report)?;
    cleaned.scores = scores.reordered(&order)?;
    cleaned.selected = selected;
    Ok(cleaned)
}

/// The joint resolution over `sorted` (`data` in canonical `order`), mapped back to the
/// caller's row order. Its one channel is the joint action; its per-row score is the number
/// of conflicting partners, normalised by the largest.
fn joint_pass(
    data: &Dataset,
    sorted: &Dataset,
    order: &[usize],
    params: &crate::JointParams,
    mut report: CorrectionReport,
) -> Result<Cleaned, OptionsError> {
    let states = crate::space::neighbour_space(sorted, &Normaliser::fit(sorted.states())?)?;
    let tree = KdTree::new(&states)?;
    report.mean_nn_distance = tree.mean_nn_distance()?;
    let dims = sorted.action_space().dims();
    let resolved = crate::joint::resolve(sorted, &states, &tree, params, |rows, k| {
        histogram(rows.iter().map(|&r| sorted.actions().get(r, k)), &dims[k])
    })?;
    report.eps = resolved.radius;
    let most = resolved.partners.iter().copied().max().unwrap_or(0).max(1) as f64;
    let score: Vec<f64> = resolved.partners.iter().map(|&p| p as f64 / most).collect();
    let score = Matrix::new(score.len(), 1, score)?;
    report.channels.push(ChannelSummary {
        dimensions: data.action_names().to_vec(),
        threshold: None,
        selected: resolved.seeds.len(),
        hysteresis_added: resolved.grown,
        clusters: resolved.classes.len(),
        classes: resolved.classes.len(),
        changed: resolved.changes.len(),
    });
    let moved = |rows: &[usize]| -> Vec<usize> {
        let mut out: Vec<usize> = rows.iter().map(|&p| order[p]).collect();
        out.sort_unstable();
        out
    };
    let selection = ChannelSelection {
        seeds: moved(&resolved.seeds),
        with_hysteresis: moved(&resolved.members),
    };
    report.classes = resolved.classes;
    report.changes = resolved.changes;
    report.stretches = resolved.stretches;
    for stretch in &mut report.stretches {
        stretch.rows.iter_mut().for_each(|r| *r = order[*r]);
    }
    report
        .stretches
        .sort_by_key(|s| (s.class, s.trajectory, s.first_step));
    let mut cleaned = finish(data, order, &resolved.actions, report)?;
    cleaned.scores = RowScores {
        normalised: score.clone(),
        strength: score,
        prediction: None,
    }
    .reordered(order)?;
    cleaned.selected = vec![selection];
    Ok(cleaned)
}

/// Maps a pass over the canonical order back to the caller's: class rows, changes and the
/// corrected actions.
fn finish(
    data: &Dataset,
    order: &[usize],
    actions: &Matrix,
    mut report: CorrectionReport,
) -> Result<Cleaned, OptionsError> {
    for class in &mut report.classes {
        let mut pairs: Vec<(usize, usize)> = class
            .rows
            .iter()
            .map(|&p| order[p])
            .zip(class.original_rows.iter().copied())
            .collect();
        pairs.sort_unstable();
        (class.rows, class.original_rows) = pairs.into_iter().unzip();
    }
    for change in &mut report.changes {
        change.row = order[change.row];
    }
    report.changes.sort_by_key(|c| (c.row, c.dimension));
    Ok(Cleaned {
        data: data.with_actions(reorder_rows(actions, order))?,
        report,
        scores: RowScores::unscored(data.len(), 1),
        selected: Vec::new(),
    })
}

/// Positions sorted by original row number (then position): the order every step sees.
fn canonical_order(data: &Dataset) -> Vec<usize> {
    let mut order: Vec<usize> = (0..data.len()).collect();
    order.sort_by_key(|&i| (data.original_row()[i], i));
    order
}

/// One channel (an action dimension, or the joint action) of one pass.
struct Channel<'a> {
    data: &'a Dataset,
    states: &'a Matrix,
    tree: &'a KdTree,
    scores: Vec<f64>,
    strength: Vec<f64>,
    dims: &'a [usize],
    index: usize,
    eps: f64,
    /// Per action dimension, the state column it moves and the sign of that motion.
    velocity: &'a [Option<(usize, f64)>],
    config: &'a OptionClassConfig,
}

impl Channel<'_> {
    fn run(
        &self,
        actions: &mut Matrix,
        report: &mut CorrectionReport,
    ) -> Result<(ChannelSummary, ChannelSelection), OptionsError> {
        let names: Vec<String> = self
            .dims
            .iter()
            .map(|&k| self.data.action_names()[k].clone())
            .collect();
        let mut summary = ChannelSummary {
            dimensions: names.clone(),
            threshold: resolve_threshold(self.config.threshold, &self.scores),
            selected: 0,
            hysteresis_added: 0,
            clusters: 0,
            classes: 0,
            changed: 0,
        };
        let Some(t) = summary.threshold else {
            return Ok((summary, ChannelSelection::default()));
        };
        let floor = self.config.min_strength;
        // Hysteresis lowers the floor with the threshold: a conflict's fringe is weaker than
        // its core on both scales.
        let passes = |i: usize, fraction: f64| {
            self.scores[i] >= t * fraction && self.strength[i] >= floor * fraction
        };
        let seeds: Vec<usize> = (0..self.scores.len()).filter(|&i| passes(i, 1.0)).collect();
        summary.selected = seeds.len();
        let hysteresis = self.config.growth.hysteresis;
        let selected = self.flood(&seeds, |j| passes(j, hysteresis))?;
        summary.hysteresis_added = selected.len() - summary.selected;
        let selection = ChannelSelection {
            seeds,
            with_hysteresis: selected,
        };
        let selected = &selection.with_hysteresis;
        if selected.len() < self.config.min_cluster {
            return Ok((summary, selection));
        }
        let clustering = dbscan(
            &self.states.select_rows(selected),
            self.eps,
            self.config.min_cluster,
        )?;
        let clusters: Vec<Vec<usize>> = clustering
            .clusters()
            .into_iter()
            .map(|c| c.into_iter().map(|i| selected[i]).collect())
            .collect();
        summary.clusters = clusters.len();

        let mut classes: Vec<(Vec<usize>, Verdict)> = Vec::new();
        for rows in clusters {
            let stream = ((self.index as u64) << 32) | classes.len() as u64;
            if let Some(verdict) = self.verdict(&rows, stream)? {
                classes.push((rows, verdict));
            }
        }
        summary.classes = classes.len();
        let mut owner: Vec<Option<usize>> = vec![None; self.scores.len()];
        for (c, (rows, _)) in classes.iter().enumerate() {
            rows.iter().for_each(|&r| owner[r] = Some(c));
        }
        for (c, (rows, verdict)) in classes.iter().enumerate() {
            // The cut is placed by the class's own rows; the fringe is then the ring of rows
            // that disagree with the value their side of the cut takes (without a cut: with
            // the one label), so a row just outside the class that still does the other
            // side's action is not left next to the corrected region.
            let split = self.split(rows, verdict);
            let fringe = match (&verdict.rejected, self.config.growth.fringe) {
                (Some(rejected), true) => self.ring(c, rows, &mut owner, |j| {
                    let value = self.action_row(j);
                    match &split {
                        Some(split) => {
                            let own = split.label_of(self.states.get(j, split.coordinate));
                            on_rejected_side(&value, &[own], &[split.other_of(own)])
                        }
                        None => on_rejected_side(&value, &verdict.label, rejected),
                    }
                })?,
                _ => Vec::new(),
            };
            let id = report.classes.len();
            let before = report.changes.len();
            let members: Vec<usize> = rows.iter().chain(&fringe).copied().collect();
            for &r in &members {
                for (&k, &label) in self.dims.iter().zip(&verdict.label) {
                    let old = actions.get(r, k);
                    let (new, disagrees) = match &split {
                        Some(split) => {
                            let new = split.label_of(self.states.get(r, split.coordinate));
                            // Beyond the cut the label is the rejected value and vice versa.
                            (
                                new,
                                self.disagrees(k, old, &[new], Some(&[split.other_of(new)])),
                            )
                        }
                        None => (
                            label,
                            self.disagrees(k, old, &verdict.label, verdict.rejected.as_deref()),
                        ),
                    };
                    if disagrees {
                        actions.set(r, k, new);
                        report.changes.push(Change {
                            row: r,
                            original_row: self.data.original_row()[r],
                            trajectory: self.data.trajectory()[r],
                            dimension: k,
                            name: self.data.action_names()[k].clone(),
                            old,
                            new,
                            class: id,
                        });
                    }
                }
            }
            summary.changed += report.changes.len() - before;
            report
                .classes
                .push(self.describe(id, rows, &fringe, verdict, names.clone()));
        }
        Ok((summary, selection))
    }

    /// With [`Replacement::Split`], on a single dimension that moves a state coordinate:
    /// the cut across that coordinate where the fewest rows change, each side labelled with
    /// the value that points away from the cut.
    fn split(&self, members: &[usize], verdict: &Verdict) -> Option<Split> {
        let ([k], Some(rejected)) = (self.dims, &verdict.rejected) else {
            return None;
        };
        let (coordinate, sign) = self.velocity[*k]?;
        let (label, other) = (verdict.label[0], rejected[0]);
        // The label's own side is the one it moves towards.
        let label_high = sign * (label - other) > 0.0;
        let mut by_position: Vec<(f64, i32)> = members
            .iter()
            .map(|&r| {
                let v = [self.data.actions().get(r, *k)];
                let near_other = on_rejected_side(&v, &[label], &[other]);
                let near_label = on_rejected_side(&v, &[other], &[label]);
                let x = self.states.get(r, coordinate);
                // +1: a row that must change if it ends on the label's side, -1: on the other.
                (x, i32::from(near_other) - i32::from(near_label))
            })
            .collect();
        by_position.sort_by(|a, b| a.0.total_cmp(&b.0));
        // With the cut before position p the low part takes `low`, the high part `high`; a
        // row changes when its value belongs to the other part. One pass from p = 0 (all
        // high) upwards, cutting only between distinct positions.
        let (low_value_sign, high_value_sign) = if label_high { (-1, 1) } else { (1, -1) };
        let n = by_position.len();
        let mut changes = by_position
            .iter()
            .filter(|e| e.1 == high_value_sign)
            .count();
        let mut best = (changes, 0);
        for p in 1..=n {
            let moved = by_position[p - 1].1;
            changes = changes + usize::from(moved == low_value_sign)
                - usize::from(moved == high_value_sign);
            if (p == n || by_position[p - 1].0 < by_position[p].0) && changes < best.0 {
                best = (changes, p);
            }
        }
        let at = match best.1 {
            0 => f64::NEG_INFINITY,
            p if p == n => f64::INFINITY,
            p => 0.5 * (by_position[p - 1].0 + by_position[p].0),
        };
        let (low, high) = if label_high {
            (other, label)
        } else {
            (label, other)
        };
        Some(Split {
            coordinate,
            at,
            low,
            high,
        })
    }

    /// Whether a class row's value `old` in dimension `k` must take the label. Discrete and
    /// joint labels replace every other value. A continuous value is kept when it lies within
    /// half the spread tolerance of the range from the label (demonstration noise around the
    /// chosen mode is not flattened) or, when the class has a rejected mode, when it is not on
    /// that mode's side (a third behaviour in the class, such as standing still, is not what
    /// the conflict is about).
    fn disagrees(&self, k: usize, old: f64, label: &[f64], rejected: Option<&[f64]>) -> bool {
        match &self.data.action_space().dims()[k] {
            ActionDim::Continuous { low, high } if self.dims.len() == 1 => {
                (old - label[0]).abs() > 0.5 * self.config.spread_tolerance * (high - low)
                    && rejected.is_none_or(|r| on_rejected_side(&[old], label, r))
            }
            _ => old != label[self.dims.iter().position(|&d| d == k).unwrap_or(0)],
        }
    }

    /// The channel's actions of row `r`.
    fn action_row(&self, r: usize) -> Vec<f64> {
        self.dims
            .iter()
            .map(|&k| self.data.actions().get(r, k))
            .collect()
    }

    fn verdict(&self, rows: &[usize], stream: u64) -> Result<Option<Verdict>, OptionsError> {
        if let [k] = *self.dims {
            let values: Vec<f64> = rows
                .iter()
                .map(|&r| self.data.actions().get(r, k))
                .collect();
            let dim = &self.data.action_space().dims()[k];
            label::one_dimension(
                &values,
                dim,
                self.config.selector,
                self.config.spread_tolerance,
                self.config.seed,
                stream,
            )
        } else {
            let action_rows: Vec<Vec<f64>> = rows.iter().map(|&r| self.action_row(r)).collect();
            let refs: Vec<&[f64]> = action_rows.iter().map(Vec::as_slice).collect();
            let scores: Vec<f64> = rows.iter().map(|&r| self.scores[r]).collect();
            Ok(label::joint(&refs, &scores))
        }
    }

    /// Rows reachable from `start` in steps of at most `eps` through rows that `admit`,
    /// ascending.
    fn flood(
        &self,
        start: &[usize],
        admit: impl Fn(usize) -> bool,
    ) -> Result<Vec<usize>, OptionsError> {
        let mut reached = vec![false; self.scores.len()];
        start.iter().for_each(|&r| reached[r] = true);
        let mut queue: VecDeque<usize> = start.iter().copied().collect();
        while let Some(r) = queue.pop_front() {
            for n in self.tree.within(self.states.row(r), self.eps)? {
                if !reached[n.row] && admit(n.row) {
                    reached[n.row] = true;
                    queue.push_back(n.row);
                }
            }
        }
        Ok((0..reached.len()).filter(|&r| reached[r]).collect())
    }

    /// The rows within `eps` of `rows` that no class owns and that `admit`, now owned by
    /// `class`: one ring around the class, not a flood (a flood follows the rejected
    /// alternative along whole trajectories, far past the conflict).
    fn ring(
        &self,
        class: usize,
        rows: &[usize],
        owner: &mut [Option<usize>],
        admit: impl Fn(usize) -> bool,
    ) -> Result<Vec<usize>, OptionsError> {
        let mut ring = Vec::new();
        let reach = self.eps * self.config.growth.fringe_reach;
        for &r in rows {
            for n in self.tree.within(self.states.row(r), reach)? {
                if owner[n.row].is_none() && admit(n.row) {
                    owner[n.row] = Some(class);
                    ring.push(n.row);
                }
            }
        }
        ring.sort_unstable();
        Ok(ring)
    }

    fn describe(
        &self,
        id: usize,
        rows: &[usize],
        fringe: &[usize],
        verdict: &Verdict,
        dimensions: Vec<String>,
    ) -> OptionClass {
        let mut all: Vec<usize> = rows.iter().chain(fringe).copied().collect();
        all.sort_unstable();
        let mut trajectories: Vec<u32> = all.iter().map(|&r| self.data.trajectory()[r]).collect();
        trajectories.sort_unstable();
        trajectories.dedup();
        OptionClass {
            id,
            dimensions,
            original_rows: all.iter().map(|&r| self.data.original_row()[r]).collect(),
            rows: all,
            trajectories,
            fringe_rows: fringe.len(),
            histogram: self
                .dims
                .iter()
                .map(|&k| {
                    histogram(
                        rows.iter().map(|&r| self.data.actions().get(r, k)),
                        &self.data.action_space().dims()[k],
                    )
                })
                .collect(),
            label: verdict.label.clone(),
            rejected: verdict.rejected.clone(),
            reason: verdict.reason.clone(),
            scores: ScoreStats::of(rows.iter().map(|&r| self.scores[r])),
            options: Vec::new(),
            winner: None,
        }
    }
}

/// Counts per level (discrete) or over [`HISTOGRAM_BINS`] equal bins of the range.
fn histogram(values: impl Iterator<Item = f64> + Clone, dim: &ActionDim) -> Vec<HistogramBin> {
    match dim {
        ActionDim::Discrete { levels } => levels
            .iter()
            .map(|&l| HistogramBin {
                low: l,
                high: l,
                count: values.clone().filter(|&v| v == l).count(),
            })
            .collect(),
        ActionDim::Continuous { low, high } => {
            let width = (high - low) / HISTOGRAM_BINS as f64;
            let mut bins: Vec<HistogramBin> = (0..HISTOGRAM_BINS)
                .map(|b| HistogramBin {
                    low: low + b as f64 * width,
                    high: low + (b + 1) as f64 * width,
                    count: 0,
                })
                .collect();
            for v in values {
                let b = (((v - low) / width).floor().max(0.0) as usize).min(HISTOGRAM_BINS - 1);
                bins[b].count += 1;
            }
            bins
        }
    }
}

/// A class cut across the state coordinate its action moves.
struct Split {
    coordinate: usize,
    at: f64,
    low: f64,
    high: f64,
}

impl Split {
    fn label_of(&self, x: f64) -> f64 {
        if x < self.at { self.low } else { self.high }
    }

    /// The other side's label.
    fn other_of(&self, label: f64) -> f64 {
        if label == self.low {
            self.high
        } else {
            self.low
        }
    }
}

/// Per action dimension, the normalised state column whose step-to-step change follows the
/// action most closely (correlation at least 0.5 in magnitude) and the sign of that
/// relation; `None` when no column does, or the data has no consecutive steps.
fn velocity_map(data: &Dataset, states: &Matrix) -> Vec<Option<(usize, f64)>> {
    let (k, n) = (data.action_dim(), data.state_dim());
    let (mut cross, mut aa, mut dd) = (vec![0.0; k * n], vec![0.0; k], vec![0.0; n]);
    for (_, mut rows) in data.trajectory_rows() {
        rows.sort_by_key(|&r| data.step()[r]);
        for w in rows.windows(2) {
            for c in 0..n {
                let d = states.get(w[1], c) - states.get(w[0], c);
                dd[c] += d * d;
                for a in 0..k {
                    cross[a * n + c] += data.actions().get(w[0], a) * d;
                }
            }
            for (a, sum) in aa.iter_mut().enumerate() {
                *sum += data.actions().get(w[0], a).powi(2);
            }
        }
    }
    (0..k)
        .map(|a| {
            (0..n)
                .filter(|&c| aa[a] > 0.0 && dd[c] > 0.0)
                .map(|c| (c, cross[a * n + c] / (aa[a] * dd[c]).sqrt()))
                .max_by(|x, y| x.1.abs().total_cmp(&y.1.abs()))
                .filter(|&(_, r)| r.abs() >= 0.5)
                .map(|(c, r)| (c, r.signum()))
        })
        .collect()
}
