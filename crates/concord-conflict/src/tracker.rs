//! Full computations and the incremental [`ConflictTracker`].

use concord_data::progress::Progress;
use concord_data::{Dataset, Matrix};

use crate::engine::{self, Accumulators, Plan};
use crate::kernel::Kernel;
use crate::layout::{Columns, Normalisers};
use crate::prune;
use crate::report::{Outcome, Provenance};
use crate::topk::TopK;
use crate::{ConflictConfig, ConflictError, ConflictReport, Mode, Normalisation};

/// Computes the [`ConflictReport`] of `data`.
///
/// Work is `O(M^2 (N + K))` in exact mode, spread over the rayon thread pool; memory is
/// `O(M (N + K))`. `progress` hears about every tile (the CLI draws a bar from it; pass
/// [`concord_data::progress::Silent`] otherwise).
pub fn conflict_report(
    data: &Dataset,
    config: &ConflictConfig,
    progress: &dyn Progress,
) -> Result<ConflictReport, ConflictError> {
    Ok(ConflictTracker::new(data, config, progress)?.report())
}

/// The conflicts of a growing dataset, for the interactive loop: after each new trajectory
/// of `m` rows, [`ConflictTracker::append`] updates everything in `O(m M)` work instead of
/// recomputing `O(M^2)`.
///
/// The update equals a full recompute: per-point maxima, partners and top pairs exactly,
/// sums and means up to rounding (they add the same terms in another order). When the new
/// rows fall outside the data-fitted normalisation bounds, every normalised value changes;
/// the tracker then recomputes everything and the report says so (`recomputed`). With
/// [`Normalisation::Fixed`] bounds that never happens. In pruned mode the appended pairs
/// are evaluated exactly, so the reported bounds stay valid.
///
/// ```
/// use concord_conflict::{ConflictConfig, ConflictTracker, conflict_report};
/// use concord_data::{Dataset, Matrix, progress::Silent};
///
/// let first = Dataset::builder(
///     Matrix::from_rows(&[[0.0], [1.0], [0.5]])?,
///     Matrix::from_rows(&[[1.0], [-1.0], [0.0]])?,
/// ).build()?;
/// let next = Dataset::builder(
///     Matrix::from_rows(&[[0.5], [0.52]])?,
///     Matrix::from_rows(&[[1.0], [-1.0]])?,
/// ).trajectory(vec![1, 1]).original_row(vec![3, 4]).build()?; // row ids stay distinct
///
/// let config = ConflictConfig::default();
/// let mut tracker = ConflictTracker::new(&first, &config, &Silent)?;
/// tracker.append(&next, &Silent)?;
/// let report = tracker.report();
/// assert!(!report.recomputed); // within the bounds of the first trajectory
///
/// let mut all = first.clone();
/// all.append(&next)?;
/// let full = conflict_report(&all, &config, &Silent)?;
/// assert_eq!(report.dimensions[0].point_max, full.dimensions[0].point_max);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Clone, Debug)]
pub struct ConflictTracker {
    config: ConflictConfig,
    states: Matrix,
    actions: Matrix,
    column_names: Vec<String>,
    provenance: Provenance,
    norms: Normalisers,
    columns: Columns,
    acc: Accumulators,
    top: Vec<TopK>,
    recomputed: bool,
}

impl ConflictTracker {
    /// Computes the conflicts of `data` and keeps what later appends need.
    pub fn new(
        data: &Dataset,
        config: &ConflictConfig,
        progress: &dyn Progress,
    ) -> Result<Self, ConflictError> {
        let norms = Normalisers::for_data(&config.normalisation, data.states(), data.actions())?;
        let columns = Columns::new(data.states(), data.actions(), &norms);
        let (acc, top) = full(&columns, config, progress);
        Ok(Self {
            config: config.clone(),
            states: data.states().clone(),
            actions: data.actions().clone(),
            column_names: column_names(data),
            provenance: Provenance::of(data),
            norms,
            columns,
            acc,
            top,
            recomputed: false,
        })
    }

    /// Rows tracked so far.
    pub fn len(&self) -> usize {
        self.columns.len()
    }

    /// Always `false`: a tracker starts from a dataset, which has at least one row.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Adds the rows of `rows` (typically one new trajectory) after the tracked ones.
    ///
    /// Their columns must be the tracked dataset's, by name and order.
    pub fn append(&mut self, rows: &Dataset, progress: &dyn Progress) -> Result<(), ConflictError> {
        let found = column_names(rows);
        if found != self.column_names {
            return Err(ConflictError::AppendColumns {
                expected: self.column_names.clone(),
                found,
            });
        }
        let first_new = self.len();
        let refit = matches!(self.config.normalisation, Normalisation::FitData)
            && !self.norms.contain(rows.states(), rows.actions());
        self.states.append_rows(rows.states())?;
        self.actions.append_rows(rows.actions())?;
        let p = &mut self.provenance;
        p.original_row.extend_from_slice(rows.original_row());
        p.trajectory.extend_from_slice(rows.trajectory());
        self.recomputed = refit;
        if refit {
            self.norms =
                Normalisers::for_data(&self.config.normalisation, &self.states, &self.actions)?;
            self.columns = Columns::new(&self.states, &self.actions, &self.norms);
            (self.acc, self.top) = full(&self.columns, &self.config, progress);
        } else {
            self.columns
                .append(rows.states(), rows.actions(), &self.norms);
            self.acc.grow(rows.len());
            let index: Vec<usize> = (0..self.len()).collect();
            let kernel = kernel(&self.columns, &index, &self.config);
            let plan = Plan::uniform(self.len(), first_new);
            engine::run(&plan, &kernel, &mut self.acc, &mut self.top, progress);
        }
        Ok(())
    }

    /// The report for all rows tracked so far.
    pub fn report(&self) -> ConflictReport {
        let left_out_max = left_out_max(&self.columns, &self.config);
        Outcome {
            sigma: self.config.sigma,
            mode: self.config.mode,
            recomputed: self.recomputed,
            extremes: &self.acc.extremes,
            evaluated: &self.acc.evaluated,
            top: &self.top,
            left_out_max: &left_out_max,
            provenance: &self.provenance,
        }
        .report()
    }
}

pub(crate) fn kernel<'a>(
    columns: &'a Columns,
    index: &'a [usize],
    config: &ConflictConfig,
) -> Kernel<'a> {
    Kernel::new(columns, index, config.sigma, config.joint, config.top_k)
}

fn column_names(data: &Dataset) -> Vec<String> {
    data.state_names()
        .iter()
        .chain(data.action_names())
        .cloned()
        .collect()
}

/// All pairs of `columns` (or, in pruned mode, all pairs the spatial index keeps), with
/// results in row order.
fn full(
    columns: &Columns,
    config: &ConflictConfig,
    progress: &dyn Progress,
) -> (Accumulators, Vec<TopK>) {
    let len = columns.len();
    let dims = columns.n_actions() + usize::from(config.joint);
    let mut acc = Accumulators::new(dims, len);
    let mut top = vec![TopK::new(config.top_k); dims];
    match config.mode {
        Mode::Exact => {
            let index: Vec<usize> = (0..len).collect();
            let plan = Plan::uniform(len, 0);
            engine::run(
                &plan,
                &kernel(columns, &index, config),
                &mut acc,
                &mut top,
                progress,
            );
            (acc, top)
        }
        Mode::Pruned { tolerance } => {
            let cutoff2 = prune::cutoff_squared(config.sigma, tolerance, columns.n_states());
            let (order, plan) = prune::plan(columns, cutoff2);
            let permuted = columns.permuted(&order);
            let kernel = kernel(&permuted, &order, config);
            engine::run(&plan, &kernel, &mut acc, &mut top, progress);
            (acc.unpermuted(&order), top)
        }
    }
}

/// Per dimension, the largest conflict a pair left out by pruning can have: the tolerance
/// times the largest dissimilarity the data allow. Zero in exact mode.
fn left_out_max(columns: &Columns, config: &ConflictConfig) -> Vec<f64> {
    let tolerance = match config.mode {
        Mode::Exact => 0.0,
        Mode::Pruned { tolerance } => tolerance.get(),
    };
    let ranges: Vec<f64> = (0..columns.n_actions())
        .map(|k| columns.action_range(k))
        .collect();
    let mut out: Vec<f64> = ranges.iter().map(|r| tolerance * r).collect();
    if config.joint {
        let squares: f64 = ranges.iter().map(|r| r * r).sum();
        out.push(tolerance * (squares / ranges.len() as f64).sqrt());
    }
    out
}
