//! The tile kernel: all pairs between a block of rows and a block of columns.
//!
//! For each row `i` of the tile the kernel makes a few passes over the column block, each
//! a plain loop over contiguous slices that the compiler vectorises: squared state
//! distances (one pass per state column), weights (one [`exp_nonpos`] each), then per
//! dimension the conflicts and their fold into the row's and the columns' running sums and
//! maxima. Nothing on that path allocates or branches per pair: pairs outside the triangle
//! (on diagonal tiles) or past the block end (padding) get weight 0 and a penalty that
//! keeps them out of every maximum. The fold keeps `LANES` partial sums per row and adds
//! them up in a fixed order, so the result depends on the tiling only.

use std::ops::Range;

use crate::Sigma;
use crate::exp::exp_nonpos;
use crate::layout::{Columns, LANES, round_up};
use crate::topk::{Ranked, TopK};

/// Below every conflict (conflicts are `>= 0`): the starting maximum, and the key of a pair
/// that does not count.
pub(crate) const BELOW: f64 = -1.0;
/// The partner of a point that has not met any other point yet.
pub(crate) const NO_PARTNER: usize = usize::MAX;
/// [`NO_PARTNER`] as stored: partner positions are kept as `f64` (exact below `2^53`) so
/// that the fold's selects are all on one type and vectorise; above every position.
const UNMET: f64 = f64::INFINITY;

fn stored(position: usize) -> f64 {
    if position == NO_PARTNER {
        UNMET
    } else {
        position as f64
    }
}

fn position(stored: f64) -> usize {
    if stored == UNMET {
        NO_PARTNER
    } else {
        stored as usize
    }
}

/// Running per-point results for `dims` dimensions over `len` points: the sum of conflicts,
/// and the largest conflict with the position of a partner attaining it.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Extremes {
    len: usize,
    sum: Vec<f64>,
    max: Vec<f64>,
    arg: Vec<f64>,
}

impl Extremes {
    /// Nothing seen yet.
    pub(crate) fn new(dims: usize, len: usize) -> Self {
        Self {
            len,
            sum: vec![0.0; dims * len],
            max: vec![BELOW; dims * len],
            arg: vec![UNMET; dims * len],
        }
    }

    /// Number of points.
    pub(crate) fn len(&self) -> usize {
        self.len
    }

    /// `(sum, max, partner)` of point `p` in dimension `d`.
    pub(crate) fn get(&self, d: usize, p: usize) -> (f64, f64, usize) {
        let at = d * self.len + p;
        (self.sum[at], self.max[at], position(self.arg[at]))
    }

    /// Folds a partial result into point `p` of dimension `d`. Equal maxima keep the lower
    /// partner position, so the outcome does not depend on the order partials arrive in.
    pub(crate) fn merge(&mut self, d: usize, p: usize, (sum, max, arg): (f64, f64, usize)) {
        let (at, arg) = (d * self.len + p, stored(arg));
        self.sum[at] += sum;
        if max > self.max[at] || (max == self.max[at] && arg < self.arg[at]) {
            self.max[at] = max;
            self.arg[at] = arg;
        }
    }

    /// Room for `more` points that have not met anyone yet.
    pub(crate) fn grow(&mut self, more: usize) {
        let dims = self.sum.len() / self.len.max(1);
        let mut grown = Self::new(dims, self.len + more);
        for d in 0..dims {
            let (from, to) = (d * self.len..(d + 1) * self.len, d * grown.len);
            grown.sum[to..to + self.len].copy_from_slice(&self.sum[from.clone()]);
            grown.max[to..to + self.len].copy_from_slice(&self.max[from.clone()]);
            grown.arg[to..to + self.len].copy_from_slice(&self.arg[from]);
        }
        *self = grown;
    }

    /// The same results for points reordered: point `order[p]` of the result is point `p`
    /// here, and partner positions are mapped the same way.
    pub(crate) fn unpermuted(&self, order: &[usize]) -> Self {
        let dims = self.sum.len() / self.len.max(1);
        let mut out = Self::new(dims, self.len);
        for d in 0..dims {
            for (p, &row) in order.iter().enumerate() {
                let (from, to) = (d * self.len + p, d * self.len + row);
                out.sum[to] = self.sum[from];
                out.max[to] = self.max[from];
                out.arg[to] = stored(
                    order
                        .get(position(self.arg[from]))
                        .copied()
                        .unwrap_or(NO_PARTNER),
                );
            }
        }
        out
    }

    fn dimension_mut(&mut self, d: usize) -> (&mut [f64], &mut [f64], &mut [f64]) {
        let range = d * self.len..(d + 1) * self.len;
        (
            &mut self.sum[range.clone()],
            &mut self.max[range.clone()],
            &mut self.arg[range],
        )
    }
}

/// What one tile contributes.
pub(crate) struct TileResult {
    /// One entry per row of the tile.
    pub(crate) rows: Extremes,
    /// One entry per column of the tile (and a few padding entries past its end).
    pub(crate) cols: Extremes,
    /// The tile's best pairs per dimension.
    pub(crate) top: Vec<TopK>,
}

/// Per-row buffers, one value per column of the tile.
struct Scratch {
    weight: Vec<f64>,
    penalty: Vec<f64>,
    conflict: Vec<f64>,
    joint_squares: Vec<f64>,
}

impl Scratch {
    fn new(width: usize) -> Self {
        Self {
            weight: vec![0.0; width],
            penalty: vec![0.0; width],
            conflict: vec![0.0; width],
            joint_squares: vec![0.0; width],
        }
    }
}

/// Everything the tiles of one computation share.
pub(crate) struct Kernel<'a> {
    columns: &'a Columns,
    /// Dataset row of each position (positions are permuted in pruned mode).
    index: &'a [usize],
    /// `-1 / (2 sigma^2 N)`: the weight is `exp(neg_scale * squared distance)`.
    neg_scale: f64,
    /// `1 / K` when the joint dimension is computed.
    joint_scale: Option<f64>,
    top_k: usize,
    /// Always one of [`Isa::supported`]: what makes the `unsafe` calls in `run` sound.
    isa: Isa,
}

/// The widest vector instruction set the CPU running the kernel has.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Isa {
    #[cfg(target_arch = "x86_64")]
    Avx512,
    #[cfg(target_arch = "x86_64")]
    Avx2,
    Baseline,
}

impl Isa {
    /// Every variant this CPU can run, widest first; `Baseline` always.
    fn supported() -> Vec<Self> {
        let mut isas = Vec::new();
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                isas.push(Self::Avx512);
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                isas.push(Self::Avx2);
            }
        }
        isas.push(Self::Baseline);
        isas
    }

    fn detect() -> Self {
        Self::supported()[0]
    }
}

impl<'a> Kernel<'a> {
    /// A kernel over `columns`, whose position `p` is dataset row `index[p]`.
    pub(crate) fn new(
        columns: &'a Columns,
        index: &'a [usize],
        sigma: Sigma,
        joint: bool,
        top_k: usize,
    ) -> Self {
        let s = sigma.get();
        Self {
            columns,
            index,
            neg_scale: -1.0 / (2.0 * s * s * columns.n_states() as f64),
            joint_scale: joint.then(|| 1.0 / columns.n_actions() as f64),
            top_k,
            isa: Isa::detect(),
        }
    }

    /// Number of dimensions: one per action column, plus the joint one.
    pub(crate) fn dims(&self) -> usize {
        self.columns.n_actions() + usize::from(self.joint_scale.is_some())
    }

    /// All pairs `(i, j)` with `i` in `rows` and `j` in `cols`; on a diagonal tile
    /// (`rows == cols`) only those with `i < j`. The tile's top pairs of dimension `d`
    /// start from `floors[d]` ([`TopK::with_floor`]).
    ///
    /// The default build targets baseline x86-64 (two `f64` lanes); on a CPU with AVX-512
    /// or AVX2 the same code runs compiled for that vector width. Rust never fuses a
    /// multiply and an add on its own, so every width performs the same IEEE operations in
    /// the same order and the results are bitwise identical (tested).
    pub(crate) fn run(&self, rows: Range<usize>, cols: Range<usize>, floors: &[f64]) -> TileResult {
        match self.isa {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `self.isa` is one of `Isa::supported()`, which lists this variant only
            // after checking that the CPU has every feature the function is compiled with.
            #[allow(unsafe_code)]
            Isa::Avx512 => unsafe { self.run_avx512(rows, cols, floors) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above.
            #[allow(unsafe_code)]
            Isa::Avx2 => unsafe { self.run_avx2(rows, cols, floors) },
            Isa::Baseline => self.run_portable(rows, cols, floors),
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn run_avx512(&self, rows: Range<usize>, cols: Range<usize>, floors: &[f64]) -> TileResult {
        self.run_portable(rows, cols, floors)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn run_avx2(&self, rows: Range<usize>, cols: Range<usize>, floors: &[f64]) -> TileResult {
        self.run_portable(rows, cols, floors)
    }

    /// [`Kernel::run`]'s body, inlined into each instruction-set variant.
    #[inline(always)]
    pub(crate) fn run_portable(
        &self,
        rows: Range<usize>,
        cols: Range<usize>,
        floors: &[f64],
    ) -> TileResult {
        let c0 = cols.start;
        let width = round_up(cols.len());
        let diagonal = rows == cols;
        let dims = self.dims();
        let mut scratch = Scratch::new(width);
        let mut out = TileResult {
            rows: Extremes::new(dims, rows.len()),
            cols: Extremes::new(dims, width),
            top: floors
                .iter()
                .map(|&floor| TopK::with_floor(self.top_k, floor))
                .collect(),
        };
        // Padding is excluded for the whole tile; on a diagonal tile the excluded prefix
        // `0..=i - c0` grows by one column per row, so one more penalty entry per row.
        scratch.penalty[cols.len()..width].fill(BELOW);
        for i in rows.clone() {
            self.weights(i, c0, &mut scratch.weight);
            scratch.weight[cols.len()..width].fill(0.0);
            if diagonal {
                scratch.penalty[i - c0] = BELOW;
                scratch.weight[..=i - c0].fill(0.0);
            }
            for d in 0..dims {
                self.conflicts(d, i, c0, &mut scratch);
                let best = fold_row(i, c0, &scratch, out.cols.dimension_mut(d));
                out.rows.merge(d, i - rows.start, best);
                let top = &mut out.top[d];
                if top.admits(best.1) {
                    for (j, &c) in scratch.conflict[..cols.len()].iter().enumerate() {
                        if top.admits(c) {
                            top.offer(Ranked::new(c, self.index[i], self.index[c0 + j]));
                        }
                    }
                }
            }
        }
        out
    }

    /// Row `i` against all rows, written to `out[d]` (`len` conflicts per dimension `d`; the
    /// diagonal entry is 0), computed exactly as the tiles compute them.
    pub(crate) fn full_row_into(&self, i: usize, out: &mut [&mut [f64]]) {
        let len = self.columns.len();
        let mut scratch = Scratch::new(round_up(len));
        self.weights(i, 0, &mut scratch.weight);
        for (d, row) in out.iter_mut().enumerate() {
            self.conflicts(d, i, 0, &mut scratch);
            row.copy_from_slice(&scratch.conflict[..len]);
        }
    }

    /// `weight[j] = exp(-|x_i - x_{c0+j}|^2 / (2 sigma^2 N))`. Squared distances are summed a
    /// chunk of `LANES` columns at a time, so they stay in registers across the state columns. They
    /// are summed in column order `k = 0..N`, the same for `(i, j)` as for `(j, i)`, which
    /// is what makes the computed matrix exactly symmetric.
    #[inline(always)]
    fn weights(&self, i: usize, c0: usize, weight: &mut [f64]) {
        for (q, w) in weight.chunks_exact_mut(LANES).enumerate() {
            let j0 = c0 + q * LANES;
            let mut squares = [0.0; LANES];
            for k in 0..self.columns.n_states() {
                let column = self.columns.state(k);
                let xi = column[i];
                for (acc, &x) in squares.iter_mut().zip(&column[j0..j0 + LANES]) {
                    let diff = xi - x;
                    *acc += diff * diff;
                }
            }
            w.copy_from_slice(&squares);
        }
        // A loop of its own over the whole slice: that is the shape the loop vectoriser
        // turns into SIMD `exp`; inside the chunk loop above it stays scalar.
        for w in weight.iter_mut() {
            *w = exp_nonpos(*w * self.neg_scale);
        }
    }

    /// `conflict[j]` of row `i` in dimension `d`, from the weights in `scratch`. Action
    /// dimensions come first, in order, and add their squared differences up for the joint
    /// dimension, which comes last.
    #[inline(always)]
    fn conflicts(&self, d: usize, i: usize, c0: usize, scratch: &mut Scratch) {
        let Scratch {
            weight,
            conflict,
            joint_squares,
            ..
        } = scratch;
        if d < self.columns.n_actions() {
            let full = self.columns.action(d);
            let (yi, column) = (full[i], &full[c0..]);
            for ((c, &w), &y) in conflict.iter_mut().zip(weight.iter()).zip(column) {
                *c = (yi - y).abs() * w;
            }
            if self.joint_scale.is_some() {
                if d == 0 {
                    joint_squares.fill(0.0);
                }
                for (s, &y) in joint_squares.iter_mut().zip(column) {
                    let diff = yi - y;
                    *s += diff * diff;
                }
            }
        } else if let Some(scale) = self.joint_scale {
            for ((c, &w), &s) in conflict
                .iter_mut()
                .zip(weight.iter())
                .zip(joint_squares.iter())
            {
                *c = (s * scale).sqrt() * w;
            }
        }
    }
}

/// Adds row `i`'s conflicts into the columns' running results and returns the row's
/// `(sum, max, partner position)` over the tile.
///
/// Everything here is `f64`, positions included, so that each comparison and select is one
/// vector instruction over the lanes: with a mix of `f64` and `usize` the compiler falls
/// back to scalar code with branches.
#[inline(always)]
fn fold_row(
    i: usize,
    c0: usize,
    scratch: &Scratch,
    (col_sum, col_max, col_arg): (&mut [f64], &mut [f64], &mut [f64]),
) -> (f64, f64, usize) {
    const OFFSET: [f64; LANES] = lane_offsets();
    let row = i as f64;
    let mut sum = [0.0; LANES];
    let mut max = [BELOW; LANES];
    let mut arg = [UNMET; LANES];
    let chunks = scratch
        .conflict
        .chunks_exact(LANES)
        .zip(scratch.penalty.chunks_exact(LANES))
        .zip(col_sum.chunks_exact_mut(LANES))
        .zip(col_max.chunks_exact_mut(LANES))
        .zip(col_arg.chunks_exact_mut(LANES));
    for (q, ((((c, pen), cs), cm), ca)) in chunks.enumerate() {
        let base = (c0 + q * LANES) as f64;
        for l in 0..LANES {
            let value = c[l];
            let key = value + pen[l];
            sum[l] += value;
            let row_better = key > max[l];
            max[l] = if row_better { key } else { max[l] };
            arg[l] = if row_better { base + OFFSET[l] } else { arg[l] };
            cs[l] += value;
            let col_better = key > cm[l];
            cm[l] = if col_better { key } else { cm[l] };
            ca[l] = if col_better { row } else { ca[l] };
        }
    }
    let mut best = (0.0, BELOW, UNMET);
    for l in 0..LANES {
        best.0 += sum[l];
        if max[l] > best.1 || (max[l] == best.1 && arg[l] < best.2) {
            best.1 = max[l];
            best.2 = arg[l];
        }
    }
    (best.0, best.1, position(best.2))
}

const fn lane_offsets() -> [f64; LANES] {
    let mut offsets = [0.0; LANES];
    let mut l = 0;
    while l < LANES {
        offsets[l] = l as f64;
        l += 1;
    }
    offsets
}

#[cfg(test)]
mod tests {
    use concord_data::Matrix;
    use rand::{RngExt, SeedableRng, rngs::ChaCha8Rng};

    use super::*;
    use crate::Normalisation;
    use crate::layout::Normalisers;

    fn random(rows: usize, cols: usize, rng: &mut ChaCha8Rng) -> Matrix {
        let values = (0..rows * cols)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        Matrix::new(rows, cols, values).unwrap()
    }

    /// `run_portable` called from here is compiled for the baseline; `run` with each
    /// variant this CPU supports must agree with it to the bit.
    #[test]
    fn every_instruction_set_gives_the_same_bits() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (states, actions) = (random(300, 3, &mut rng), random(300, 2, &mut rng));
        let norms = Normalisers::for_data(&Normalisation::FitData, &states, &actions).unwrap();
        let columns = Columns::new(&states, &actions, &norms);
        let index: Vec<usize> = (0..300).collect();
        let mut kernel = Kernel::new(&columns, &index, Sigma::new(0.3).unwrap(), true, 5);
        assert_eq!(kernel.isa, Isa::supported()[0]);
        let floors = [0.0, 0.0, 0.05];
        for isa in Isa::supported() {
            kernel.isa = isa;
            for (rows, cols) in [(0..256, 0..256), (0..256, 256..300), (256..300, 256..300)] {
                let fast = kernel.run(rows.clone(), cols.clone(), &floors);
                let portable = kernel.run_portable(rows, cols, &floors);
                assert_eq!(fast.rows, portable.rows, "{isa:?}");
                assert_eq!(fast.cols, portable.cols, "{isa:?}");
                for (a, b) in fast.top.iter().zip(&portable.top) {
                    assert_eq!(a.sorted(), b.sorted(), "{isa:?}");
                }
            }
        }
    }
}
