//! Tiles on rayon, reduced in a fixed order.
//!
//! A [`Plan`] cuts the positions into blocks and says which block pairs `(a, b)`, `a <= b`,
//! to evaluate. Tiles are taken in plan order, `BATCH` at a time; a batch runs in parallel,
//! each tile writing its partial results into its own slot, and the slots are then merged
//! serially in plan order. Which thread ran which tile never shows in the result: the
//! order of every floating-point addition is fixed by the plan alone.

use std::ops::Range;

use concord_data::progress::Progress;
use rayon::prelude::*;

use crate::kernel::{Extremes, Kernel, TileResult};
use crate::topk::TopK;

/// Rows (and columns) of a tile in exact mode. A tile's working set (`N + K` columns of
/// the block, four buffers, the column accumulators) stays within a core's L1/L2 cache.
pub(crate) const BLOCK: usize = 256;
/// Tiles computed between two merges: bounds the memory held in partial results, and is
/// fixed (not tied to the number of threads) so the merge order is too.
const BATCH: usize = 256;

/// Which block pairs a computation evaluates.
pub(crate) enum Partners {
    /// Every `b >= max(a, first)`: all pairs when `first` is 0, and only those involving a
    /// block from `first` on (the appended rows) otherwise.
    From(usize),
    /// Explicit, ascending partner lists per block (pruned mode).
    Listed(Vec<Vec<usize>>),
}

/// Blocks of positions and the block pairs to evaluate.
pub(crate) struct Plan {
    blocks: Vec<Range<usize>>,
    partners: Partners,
}

impl Plan {
    /// A plan over explicit blocks.
    pub(crate) fn new(blocks: Vec<Range<usize>>, partners: Partners) -> Self {
        Self { blocks, partners }
    }

    /// Blocks of [`BLOCK`] positions over `0..len`, with all pairs that involve a position
    /// from `first_new` on (all pairs when `first_new` is 0).
    pub(crate) fn uniform(len: usize, first_new: usize) -> Self {
        let cut = |range: Range<usize>| {
            range
                .clone()
                .step_by(BLOCK)
                .map(move |s| s..(s + BLOCK).min(range.end))
        };
        let mut blocks: Vec<_> = cut(0..first_new).collect();
        let first_block = blocks.len();
        blocks.extend(cut(first_new..len));
        Self::new(blocks, Partners::From(first_block))
    }

    fn partners(&self, a: usize) -> Box<dyn Iterator<Item = usize> + '_> {
        match &self.partners {
            Partners::From(first) => Box::new(a.max(*first)..self.blocks.len()),
            Partners::Listed(lists) => Box::new(lists[a].iter().copied()),
        }
    }

    fn tiles(&self) -> impl Iterator<Item = (Range<usize>, Range<usize>)> + '_ {
        (0..self.blocks.len()).flat_map(move |a| {
            self.partners(a)
                .map(move |b| (self.blocks[a].clone(), self.blocks[b].clone()))
        })
    }

    fn tile_count(&self) -> u64 {
        (0..self.blocks.len())
            .map(|a| self.partners(a).count() as u64)
            .sum()
    }
}

/// Per-position results of a computation so far.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Accumulators {
    /// Sums and maxima per dimension.
    pub(crate) extremes: Extremes,
    /// How many partners each position has been evaluated against.
    pub(crate) evaluated: Vec<u64>,
}

impl Accumulators {
    /// Nothing evaluated yet.
    pub(crate) fn new(dims: usize, len: usize) -> Self {
        Self {
            extremes: Extremes::new(dims, len),
            evaluated: vec![0; len],
        }
    }

    /// Room for `more` new positions.
    pub(crate) fn grow(&mut self, more: usize) {
        self.extremes.grow(more);
        self.evaluated.resize(self.evaluated.len() + more, 0);
    }

    /// Results indexed by dataset row instead of position: position `p` is row `order[p]`.
    pub(crate) fn unpermuted(&self, order: &[usize]) -> Self {
        let mut evaluated = vec![0; order.len()];
        for (p, &row) in order.iter().enumerate() {
            evaluated[row] = self.evaluated[p];
        }
        Self {
            extremes: self.extremes.unpermuted(order),
            evaluated,
        }
    }

    fn absorb(&mut self, rows: &Range<usize>, cols: &Range<usize>, tile: &TileResult) {
        let diagonal = rows == cols;
        let dims = tile.top.len();
        for d in 0..dims {
            for (p, i) in rows.clone().enumerate() {
                self.extremes.merge(d, i, tile.rows.get(d, p));
            }
            for (p, j) in cols.clone().enumerate() {
                self.extremes.merge(d, j, tile.cols.get(d, p));
            }
        }
        for i in rows.clone() {
            self.evaluated[i] += if diagonal {
                rows.end - i - 1
            } else {
                cols.len()
            } as u64;
        }
        for j in cols.clone() {
            self.evaluated[j] += if diagonal { j - rows.start } else { rows.len() } as u64;
        }
    }
}

/// Evaluates every tile of `plan` and folds the results into `acc` and `top`.
pub(crate) fn run(
    plan: &Plan,
    kernel: &Kernel<'_>,
    acc: &mut Accumulators,
    top: &mut [TopK],
    progress: &dyn Progress,
) {
    progress.start("conflicts", plan.tile_count());
    let mut tiles = plan.tiles().peekable();
    while tiles.peek().is_some() {
        let batch: Vec<_> = tiles.by_ref().take(BATCH).collect();
        let floors: Vec<f64> = top.iter().map(TopK::floor).collect();
        let results: Vec<TileResult> = batch
            .par_iter()
            .map(|(rows, cols)| {
                let result = kernel.run(rows.clone(), cols.clone(), &floors);
                progress.advance(1);
                result
            })
            .collect();
        for ((rows, cols), result) in batch.iter().zip(results) {
            acc.absorb(rows, cols, &result);
            for (kept, tile_top) in top.iter_mut().zip(result.top) {
                kept.absorb(tile_top);
            }
        }
    }
    progress.finish();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_plans_cover_every_pair_once() {
        for (len, first) in [(1, 0), (300, 0), (600, 257), (513, 512)] {
            let plan = Plan::uniform(len, first);
            let mut seen = vec![vec![0u8; len]; len];
            for (rows, cols) in plan.tiles() {
                for i in rows.clone() {
                    for j in cols.clone() {
                        if rows != cols || i < j {
                            seen[i.min(j)][i.max(j)] += 1;
                        }
                    }
                }
            }
            for (i, row) in seen.iter().enumerate() {
                for (j, &count) in row.iter().enumerate().skip(i + 1) {
                    let expected = u8::from(j >= first);
                    assert_eq!(count, expected, "len {len}, first {first}: ({i}, {j})");
                }
            }
        }
    }
}
