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
    /// Conflicts below this never enter: see [`TopK::with_floor`].
    floor: f64,
    heap: BinaryHeap<Ranked>,
}

impl TopK {
    /// An empty list that will keep `k` pairs.
    pub(crate) fn new(k: usize) -> Self {
        Self::with_floor(k, 0.0)
    }

    /// An empty list that refuses conflicts below `floor`. A tile starts from the floor
    /// of the merged list so far ([`TopK::floor`]): a pair below it can never enter the
    /// merged list (its floor only rises), so dropping it early changes nothing but the
    /// work, while pairs equal to it still enter and ties are settled by the merge.
    pub(crate) fn with_floor(k: usize, floor: f64) -> Self {
        Self {
            k,
            floor,
            // `k` comes from the user (`--top`): reserve for at most 1024, grow past that.
            heap: BinaryHeap::with_capacity(k.min(1024) + 1),
        }
    }

    /// The lowest conflict that could still enter: the worst kept one once the list is
    /// full, otherwise the list's own floor.
    pub(crate) fn floor(&self) -> f64 {
        match self.heap.peek() {
            Some(worst) if self.heap.len() >= self.k => worst.conflict.max(self.floor),
            _ => self.floor,
        }
    }

    /// Whether a pair with this conflict could enter the list: the cheap test the kernel
    /// makes once per row before looking at single pairs. Zero conflicts never enter.
    pub(crate) fn admits(&self, conflict: f64) -> bool {
        conflict > 0.0
            && conflict >= self.floor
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
    fn a_floor_drops_only_what_could_never_enter() {
        let pairs = [
            (0.5, 4, 5),
            (0.9, 7, 1),
            (0.5, 2, 3),
            (0.7, 2, 9),
            (0.2, 0, 1),
        ];
        let mut whole = TopK::new(2);
        for &(c, i, j) in &pairs[..2] {
            whole.offer(Ranked::new(c, i, j));
        }
        assert_eq!(whole.floor(), 0.5);
        let mut later = TopK::with_floor(2, whole.floor());
        for &(c, i, j) in &pairs[2..] {
            later.offer(Ranked::new(c, i, j));
        }
        assert_eq!(later.sorted().len(), 2, "0.2 is below the floor");
        let mut reference = TopK::new(2);
        for &(c, i, j) in &pairs {
            reference.offer(Ranked::new(c, i, j));
        }
        whole.absorb(later);
        assert_eq!(whole.sorted(), reference.sorted());
    }

    #[test]
    fn zero_k_keeps_nothing() {
        let mut top = TopK::new(0);
        top.offer(Ranked::new(1.0, 0, 1));
        assert!(top.sorted().is_empty());
    }
}
