//! The pipeline's entry points on a checked [`Cleaner`]: one pass ([`Cleaner::clean`]), one
//! pass per trajectory ([`Cleaner::clean_iteratively`], [`Session`]), and the per-row view
//! of either ([`Cleaning::row_conflicts`]).

use std::time::Duration;

use concord_data::progress::{Progress, Silent};
use concord_data::{Dataset, Matrix};
use concord_options::{Cleaned, IterativeCleaner, option_classes};

use crate::{CleanParams, Cleaner, Error, schema};

const STEP: &str = "finding the option classes";

/// A cleaned dataset and everything about how it was cleaned: the Option Class step's
/// [`Cleaned`] (its `data`, `report`, `scores` and `selected`, reached through `Deref`), the
/// parameters and the pass times. Every row number is a position in the input dataset (the
/// rows of `data` are the input's, in its order).
#[derive(Clone, Debug)]
pub struct Cleaning {
    /// The corrected data, report, per-row scores and selections.
    pub cleaned: Cleaned,
    /// The parameters that produced it.
    pub params: CleanParams,
    /// Wall time of every pass of an iterative cleaning (empty for a single pass).
    pub passes: Vec<Duration>,
}

impl std::ops::Deref for Cleaning {
    type Target = Cleaned;

    fn deref(&self) -> &Cleaned {
        &self.cleaned
    }
}

impl std::ops::DerefMut for Cleaning {
    fn deref_mut(&mut self) -> &mut Cleaned {
        &mut self.cleaned
    }
}

impl Cleaning {
    fn new(cleaned: Cleaned, params: &CleanParams, passes: Vec<Duration>) -> Self {
        Self {
            cleaned,
            params: params.clone(),
            passes,
        }
    }

    /// The published `report.json` (versioned; see [`schema::Report`]).
    pub fn report_view(&self) -> schema::Report {
        schema::Report::new(&self.report, &self.params)
    }

    /// The published `changes.csv` (see [`schema::write_changes_csv`]).
    pub fn write_changes_csv(&self, out: &mut impl std::io::Write) -> std::io::Result<()> {
        schema::write_changes_csv(&self.report, out)
    }

    /// One entry per input row, in the input's order: its id, trajectory and step, the
    /// detector's normalised score per action column, whether it is in an option class, and
    /// which class per action column.
    pub fn row_conflicts(&self) -> RowConflicts {
        let rows = self.data.len();
        let dimensions = self.data.action_names().to_vec();
        let class: Vec<Vec<Option<usize>>> = dimensions
            .iter()
            .map(|name| self.report.class_of(name))
            .collect();
        let is_conflict = (0..rows)
            .map(|i| class.iter().any(|c| c[i].is_some()))
            .collect();
        RowConflicts {
            row: self.data.original_row().to_vec(),
            trajectory: self.data.trajectory().to_vec(),
            step: self.data.step().to_vec(),
            channels: self
                .report
                .channels
                .iter()
                .map(|c| c.dimensions.join("+"))
                .collect(),
            score: self.scores.normalised.clone(),
            dimensions,
            is_conflict,
            class,
        }
    }
}

/// Per input row, what the Option Class step found (what `find_conflicts` returns).
#[derive(Clone, Debug, PartialEq)]
pub struct RowConflicts {
    /// The row's id (its row in the input file, or its position in memory).
    pub row: Vec<usize>,
    /// Trajectory (episode) ids.
    pub trajectory: Vec<u32>,
    /// Steps within the trajectory.
    pub step: Vec<u32>,
    /// The action columns.
    pub dimensions: Vec<String>,
    /// The score channels' names: one per action column (joint channels join theirs with
    /// `+`).
    pub channels: Vec<String>,
    /// `rows x channels`: the detector's score normalised to `[0, 1]` over the dataset.
    pub score: Matrix,
    /// Whether the row is in an option class of any action column.
    pub is_conflict: Vec<bool>,
    /// Per action column (outer), per row (inner): the id of its option class, if any.
    pub class: Vec<Vec<Option<usize>>>,
}

impl Cleaner {
    /// One pass over `data` (single-run mode), silently.
    pub fn clean(&self, data: &Dataset) -> Result<Cleaning, Error> {
        self.clean_reporting(data, &Silent)
    }

    /// One pass over `data`, reporting to `progress`.
    pub fn clean_reporting(
        &self,
        data: &Dataset,
        progress: &dyn Progress,
    ) -> Result<Cleaning, Error> {
        let cleaned = option_classes(data, self.option_class_config(), progress)
            .map_err(|e| Error::options(STEP, e))?;
        Ok(Cleaning::new(cleaned, self.params(), Vec::new()))
    }

    /// What [`Self::clean`] finds, per row: [`Cleaning::row_conflicts`].
    pub fn find_conflicts(
        &self,
        data: &Dataset,
        progress: &dyn Progress,
    ) -> Result<RowConflicts, Error> {
        Ok(self.clean_reporting(data, progress)?.row_conflicts())
    }

    /// Feeds `data`'s trajectories one at a time (in order of first appearance) to a
    /// [`Session`] and returns the last pass with its rows back in `data`'s order, as the
    /// interactive loop would have corrected the whole file.
    pub fn clean_iteratively(
        &self,
        data: &Dataset,
        progress: &dyn Progress,
    ) -> Result<Cleaning, Error> {
        let mut session = self.session();
        // Row `i` of the aggregate is row `position[i]` of `data`.
        let mut position = Vec::with_capacity(data.len());
        let mut times = Vec::new();
        let mut last = None;
        for (_, rows) in data.trajectory_rows() {
            let trajectory = data.select_rows(&rows)?;
            position.extend_from_slice(&rows);
            // File row ids are kept so each pass sees the rows in the file's order.
            let pass = session.add_keeping_ids(&trajectory, progress)?;
            times.push(pass.elapsed);
            last = Some(pass.cleaned);
        }
        // A dataset has at least one row, so at least one trajectory.
        let last = last.expect("at least one trajectory");
        let mut actions = data.actions().clone();
        for (i, &to) in position.iter().enumerate() {
            actions
                .row_mut(to)
                .copy_from_slice(last.data.actions().row(i));
        }
        let mut report = last.report;
        for change in &mut report.changes {
            change.row = position[change.row];
        }
        for class in &mut report.classes {
            for row in &mut class.rows {
                *row = position[*row];
            }
        }
        for stretch in &mut report.stretches {
            for row in &mut stretch.rows {
                *row = position[*row];
            }
        }
        let reorder = |e| Error::options("putting the rows back in the input's order", e);
        let cleaned = Cleaned {
            data: data.with_actions(actions)?,
            report,
            scores: last.scores.reordered(&position).map_err(reorder)?,
            selected: last
                .selected
                .iter()
                .map(|s| s.reordered(&position))
                .collect::<Result<_, _>>()
                .map_err(reorder)?,
        };
        Ok(Cleaning::new(cleaned, self.params(), times))
    }

    /// An interactive session: add one trajectory at a time ([`Session::add_trajectory`]).
    pub fn session(&self) -> Session {
        Session {
            // The configuration was validated by `CleanParams::check`.
            inner: IterativeCleaner::new(self.option_class_config().clone())
                .expect("a checked configuration"),
            params: self.params().clone(),
        }
    }
}

/// The Option Class step after every new trajectory (HG-DAgger-style correction): the
/// aggregate keeps the original labels and every pass corrects those, with the detector
/// warm-started from the previous pass.
pub struct Session {
    inner: IterativeCleaner,
    params: CleanParams,
}

/// One pass of a [`Session`].
#[derive(Clone, Debug)]
pub struct Pass {
    /// The aggregate so far, corrected, in the order rows were added.
    pub cleaning: Cleaning,
    /// Whether the detector continued from the previous pass' weights.
    pub warm: bool,
}

struct RawPass {
    cleaned: Cleaned,
    elapsed: Duration,
    warm: bool,
}

impl Session {
    /// Rows added so far.
    pub fn rows(&self) -> usize {
        self.inner.original().map_or(0, Dataset::len)
    }

    /// Passes run so far.
    pub fn passes(&self) -> usize {
        self.inner.passes()
    }

    /// Adds `trajectory` (usually one new demonstration) and corrects the whole aggregate.
    /// Its rows get the ids `rows()..rows() + trajectory.len()`: row ids are positions in
    /// the aggregate, unique whatever ids the trajectory carried.
    pub fn add_trajectory(
        &mut self,
        trajectory: &Dataset,
        progress: &dyn Progress,
    ) -> Result<Pass, Error> {
        let start = self.rows();
        let renumbered = trajectory
            .to_builder()
            .original_row((start..start + trajectory.len()).collect())
            .build()?;
        let pass = self.add_keeping_ids(&renumbered, progress)?;
        Ok(Pass {
            cleaning: Cleaning::new(pass.cleaned, &self.params, vec![pass.elapsed]),
            warm: pass.warm,
        })
    }

    fn add_keeping_ids(
        &mut self,
        trajectory: &Dataset,
        progress: &dyn Progress,
    ) -> Result<RawPass, Error> {
        let pass = self
            .inner
            .add_trajectory(trajectory, progress)
            .map_err(|e| Error::options(STEP, e))?;
        Ok(RawPass {
            cleaned: pass.cleaned,
            elapsed: pass.elapsed,
            warm: pass.warm,
        })
    }
}
