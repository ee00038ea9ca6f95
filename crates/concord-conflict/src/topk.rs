//! The `k` most conflicting pairs, kept in a bounded heap.
//!
//! Pairs are ranked by conflict (descending), then by `(i, j)` (ascending), a total order on
//! distinct pairs: whichever order tiles offer their pairs in, the kept set is the same.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// One unordered pair `i < j` (dataset rows) and its conflict.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Ranked {
    pub(crate) conflict: f64,
    pub(crate) i: usize,
    pub(crate) j: usize,
}

impl Ranked {
    /// The pair of rows `a` and `b`, in either order.
    pub(crate) fn new(conflict: f64, a: usize, b: usize) -> Self {
        Self {
            conflict,
            i: a.min(b),
            j: a.max(b),
        }
    }
}

/// `Greater` means worse (lower conflict, or equal conflict and a later pair), so that the
/// top of a max-heap is the pair to drop first.
impl Ord for Ranked {
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .conflict
            .total_cmp(&self.conflict)
            .then((self.i, self.j).cmp(&(other.i, other.j)))
    }
}

impl PartialOrd for Ranked {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Eq for Ranked {}

/// At most `k` best pairs.
#[derive(Clone, Debug)]
pub(crate) struct TopK {
    k: usize,
    heap: BinaryHeap<Ranked>,
}

impl TopK {
    /// An empty list that will keep `k` pairs.
    pub(crate) fn new(k: usize) -> Self {
        Self {
            k,
            heap: BinaryHeap::with_capacity(k + 1),
        }
    }

    /// Whether a pair with this conflict could enter the list: the cheap test the kernel
    /// makes once per row before looking at single pairs. Zero conflicts never enter.
    pub(crate) fn admits(&self, conflict: f64) -> bool {
        conflict > 0.0
            && (self.heap.len() < self.k
                || self
                    .heap
                    .peek()
                    .is_some_and(|worst| conflict >= worst.conflict))
    }

    /// Keeps `pair` if it is among the `k` best seen so far.
    pub(crate) fn offer(&mut self, pair: Ranked) {
        if !self.admits(pair.conflict) {
            return;
        }
        if self.heap.len() < self.k {
            self.heap.push(pair);
        } else if self.heap.peek().is_some_and(|worst| pair < *worst) {
            self.heap.pop();
            self.heap.push(pair);
        }
    }

    /// Offers every pair of `other`.
    pub(crate) fn absorb(&mut self, other: TopK) {
        for pair in other.heap {
            self.offer(pair);
        }
    }

    /// The kept pairs, best first.
    pub(crate) fn sorted(&self) -> Vec<Ranked> {
        self.heap.clone().into_sorted_vec()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_the_best_with_ties_broken_by_pair() {
        let mut top = TopK::new(3);
        for (c, i, j) in [
            (0.5, 4, 5),
            (0.9, 7, 1),
            (0.5, 2, 3),
            (0.0, 0, 1),
            (0.5, 2, 9),
        ] {
            top.offer(Ranked::new(c, i, j));
        }
        let kept: Vec<_> = top
            .sorted()
            .iter()
            .map(|p| (p.conflict, p.i, p.j))
            .collect();
        assert_eq!(kept, vec![(0.9, 1, 7), (0.5, 2, 3), (0.5, 2, 9)]);
        assert!(!top.admits(0.4) && top.admits(0.5));
    }

    #[test]
    fn zero_k_keeps_nothing() {
        let mut top = TopK::new(0);
        top.offer(Ranked::new(1.0, 0, 1));
        assert!(top.sorted().is_empty());
    }
}
