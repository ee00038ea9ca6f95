//! Normalised data in the engine's layout: column after column (struct of arrays), each
//! column padded so that a tile may always read whole SIMD chunks.

use concord_data::{Matrix, Normaliser};

use crate::{ConflictError, Normalisation};

/// Width of the fixed-size chunks the kernel works on. A constant (not the machine's SIMD
/// width) so that the order of every reduction, and so every result, is the same on every
/// machine.
pub(crate) const LANES: usize = 8;

/// Rounds `n` up to a whole number of chunks.
pub(crate) fn round_up(n: usize) -> usize {
    n.div_ceil(LANES) * LANES
}

/// The state and action normalisers a computation uses.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Normalisers {
    pub(crate) states: Normaliser,
    pub(crate) actions: Normaliser,
}

impl Normalisers {
    /// Fits or checks the normalisers for `states` and `actions`.
    pub(crate) fn for_data(
        how: &Normalisation,
        states: &Matrix,
        actions: &Matrix,
    ) -> Result<Self, ConflictError> {
        match how {
            Normalisation::FitData => Ok(Self {
                states: Normaliser::fit(states)?,
                actions: Normaliser::fit(actions)?,
            }),
            Normalisation::Fixed {
                states: s,
                actions: a,
            } => {
                for (matrix, norm, data) in [("states", s, states), ("actions", a, actions)] {
                    if norm.cols() != data.cols() {
                        return Err(ConflictError::NormaliserColumns {
                            matrix,
                            found: norm.cols(),
                            expected: data.cols(),
                        });
                    }
                }
                Ok(Self {
                    states: s.clone(),
                    actions: a.clone(),
                })
            }
        }
    }

    /// Whether every value of `states` and `actions` lies within the fitted bounds, so
    /// that refitting on data including them would give the same normalisers.
    pub(crate) fn contain(&self, states: &Matrix, actions: &Matrix) -> bool {
        within(&self.states, states) && within(&self.actions, actions)
    }
}

fn within(norm: &Normaliser, data: &Matrix) -> bool {
    data.iter_rows().all(|row| {
        row.iter()
            .zip(norm.low().iter().zip(norm.high()))
            .all(|(v, (lo, hi))| lo <= v && v <= hi)
    })
}

/// Normalised states and actions, column-major, `len` real rows per column followed by at
/// least `LANES` zeros of padding (`stride` values per column in all).
#[derive(Clone, Debug)]
pub(crate) struct Columns {
    len: usize,
    stride: usize,
    n_states: usize,
    n_actions: usize,
    states: Vec<f64>,
    actions: Vec<f64>,
}

impl Columns {
    /// Normalises `states` and `actions` (same number of rows) into the engine's layout.
    pub(crate) fn new(states: &Matrix, actions: &Matrix, norms: &Normalisers) -> Self {
        let mut columns = Self {
            len: 0,
            stride: 0,
            n_states: states.cols(),
            n_actions: actions.cols(),
            states: Vec::new(),
            actions: Vec::new(),
        };
        columns.append(states, actions, norms);
        columns
    }

    /// Appends normalised rows, growing the storage geometrically so that a run of appends
    /// costs amortised O(rows added) copying.
    pub(crate) fn append(&mut self, states: &Matrix, actions: &Matrix, norms: &Normalisers) {
        let old = self.len;
        let len = old + states.rows();
        if len + LANES > self.stride {
            self.restride(round_up(len.max(2 * self.stride)) + LANES);
        }
        self.len = len;
        fill(&mut self.states, self.stride, old, states, &norms.states);
        fill(&mut self.actions, self.stride, old, actions, &norms.actions);
    }

    fn restride(&mut self, stride: usize) {
        let copy = |data: &[f64], cols: usize| {
            let mut out = vec![0.0; cols * stride];
            for k in 0..cols {
                out[k * stride..k * stride + self.len]
                    .copy_from_slice(&data[k * self.stride..k * self.stride + self.len]);
            }
            out
        };
        self.states = copy(&self.states, self.n_states);
        self.actions = copy(&self.actions, self.n_actions);
        self.stride = stride;
    }

    /// The same data with rows reordered: row `p` of the result is row `order[p]` here.
    pub(crate) fn permuted(&self, order: &[usize]) -> Self {
        let stride = round_up(order.len()) + LANES;
        let gather = |data: &[f64], cols: usize| {
            let mut out = vec![0.0; cols * stride];
            for k in 0..cols {
                let column = &data[k * self.stride..];
                for (slot, &row) in out[k * stride..].iter_mut().zip(order) {
                    *slot = column[row];
                }
            }
            out
        };
        Self {
            len: order.len(),
            stride,
            n_states: self.n_states,
            n_actions: self.n_actions,
            states: gather(&self.states, self.n_states),
            actions: gather(&self.actions, self.n_actions),
        }
    }

    /// Number of real rows.
    pub(crate) fn len(&self) -> usize {
        self.len
    }

    /// Number of state columns, `N`.
    pub(crate) fn n_states(&self) -> usize {
        self.n_states
    }

    /// Number of action columns, `K`.
    pub(crate) fn n_actions(&self) -> usize {
        self.n_actions
    }

    /// State column `k`, padding included.
    pub(crate) fn state(&self, k: usize) -> &[f64] {
        &self.states[k * self.stride..(k + 1) * self.stride]
    }

    /// Action column `k`, padding included.
    pub(crate) fn action(&self, k: usize) -> &[f64] {
        &self.actions[k * self.stride..(k + 1) * self.stride]
    }

    /// `max - min` of normalised action column `k`: the largest `eps` that column can give.
    pub(crate) fn action_range(&self, k: usize) -> f64 {
        let real = &self.action(k)[..self.len];
        let (lo, hi) = real
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
                (l.min(v), h.max(v))
            });
        if self.len == 0 { 0.0 } else { hi - lo }
    }
}

/// Writes the normalised columns of `data` into `out` (column-major, `stride` per column)
/// from row `start` on.
fn fill(out: &mut [f64], stride: usize, start: usize, data: &Matrix, norm: &Normaliser) {
    for (r, row) in data.iter_rows().enumerate() {
        for (k, &v) in row.iter().enumerate() {
            out[k * stride + start + r] = norm.forward(k, v);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn columns() -> (Columns, Normalisers) {
        let s = Matrix::from_rows(&[[0.0, 5.0], [2.0, 5.0], [1.0, 5.0]]).unwrap();
        let a = Matrix::from_rows(&[[1.0], [-1.0], [0.0]]).unwrap();
        let norms = Normalisers::for_data(&Normalisation::FitData, &s, &a).unwrap();
        (Columns::new(&s, &a, &norms), norms)
    }

    #[test]
    fn columns_are_normalised_and_padded() {
        let (c, _) = columns();
        assert_eq!(&c.state(0)[..4], &[0.0, 1.0, 0.5, 0.0]);
        assert_eq!(&c.state(1)[..3], &[0.0, 0.0, 0.0]);
        assert!(c.state(0).len() >= 3 + LANES);
        assert_eq!(c.action_range(0), 1.0);
        let p = c.permuted(&[2, 0, 1]);
        assert_eq!(&p.action(0)[..3], &[0.5, 1.0, 0.0]);
    }

    #[test]
    fn appends_keep_earlier_rows() {
        let (mut c, norms) = columns();
        let more = 20;
        let s = Matrix::new(more, 2, [1.0, 5.0].repeat(more)).unwrap();
        let a = Matrix::new(more, 1, vec![1.0; more]).unwrap();
        assert!(norms.contain(&s, &a));
        c.append(&s, &a, &norms);
        assert_eq!(c.len(), 23);
        assert_eq!(&c.state(0)[..4], &[0.0, 1.0, 0.5, 0.5]);
        assert!(c.state(0)[23..].iter().all(|v| *v == 0.0));
        let outside = Matrix::from_rows(&[[3.0, 5.0]]).unwrap();
        assert!(!norms.contain(&outside, &Matrix::from_rows(&[[0.0]]).unwrap()));
    }
}
