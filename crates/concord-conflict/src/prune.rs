//! Pruned mode: a kd-tree whose leaves are the blocks, and only the leaf pairs whose
//! bounding boxes come within the cutoff distance.
//!
//! The tree reorders the points so that every leaf is a contiguous run of positions;
//! evaluating a leaf pair is then an ordinary tile. A leaf pair is skipped when the boxes
//! are further apart than `r`, where `exp(-r^2 / (2 sigma^2 N)) = tolerance`: every pair in
//! it then has weight below the tolerance. Pairs inside an evaluated leaf pair are all
//! computed exactly, whatever their weight, so the bound is conservative.
//!
//! Written here rather than taken from kiddo: the engine needs leaves as contiguous,
//! chunk-aligned position ranges with their bounding boxes, and a box-to-box query,
//! none of which a point kd-tree exposes; the tree is a median split, about 60 lines.

use std::ops::Range;

use rayon::prelude::*;

use crate::engine::{Partners, Plan};
use crate::layout::{Columns, LANES};
use crate::{Sigma, Tolerance};

/// Points per leaf at most. Smaller leaves prune more closely, larger ones make longer,
/// faster tiles; see the crate docs for the measurement behind this value.
pub(crate) const LEAF: usize = 128;

/// A node of the tree: the bounding box of its points and its run of positions.
struct Node {
    lo: Vec<f64>,
    hi: Vec<f64>,
    positions: Range<usize>,
    children: Option<Box<(Node, Node)>>,
    /// Index of the leaf among all leaves in position order (leaves only).
    leaf: usize,
}

/// The squared (unnormalised) state distance below which a pair's weight is at least
/// `tolerance`. A relative margin of `1e-9` covers rounding, so that a pair farther than
/// this has a computed weight below the tolerance too.
pub(crate) fn cutoff_squared(sigma: Sigma, tolerance: Tolerance, n_states: usize) -> f64 {
    let s = sigma.get();
    -2.0 * s * s * n_states as f64 * tolerance.get().ln() * (1.0 + 1e-9)
}

/// The position order (position `p` holds row `order[p]`) and the plan of leaf pairs
/// within `cutoff2` of each other.
pub(crate) fn plan(columns: &Columns, cutoff2: f64) -> (Vec<usize>, Plan) {
    let mut order: Vec<usize> = (0..columns.len()).collect();
    let mut root = build(columns, &mut order, 0);
    number_leaves(&mut root, &mut 0);
    let mut leaves = Vec::new();
    collect_leaves(&root, &mut leaves);
    let blocks: Vec<Range<usize>> = leaves.iter().map(|n| n.positions.clone()).collect();
    let partners = leaves
        .par_iter()
        .map(|leaf| {
            let mut near = Vec::new();
            collect_near(&root, leaf, cutoff2, &mut near);
            near
        })
        .collect();
    (order, Plan::new(blocks, Partners::Listed(partners)))
}

/// Splits `order` (the rows at positions `start..start + order.len()`) at a median of the
/// widest box side, with the split point a multiple of `LANES` so that every leaf but the
/// last holds whole chunks.
fn build(columns: &Columns, order: &mut [usize], start: usize) -> Node {
    let n_states = columns.n_states();
    let (mut lo, mut hi) = (
        vec![f64::INFINITY; n_states],
        vec![f64::NEG_INFINITY; n_states],
    );
    for k in 0..n_states {
        let column = columns.state(k);
        for &row in order.iter() {
            lo[k] = lo[k].min(column[row]);
            hi[k] = hi[k].max(column[row]);
        }
    }
    let positions = start..start + order.len();
    if order.len() <= LEAF {
        return Node {
            lo,
            hi,
            positions,
            children: None,
            leaf: 0,
        };
    }
    let widest = (0..n_states)
        .max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b])).then(b.cmp(&a)))
        .unwrap_or(0);
    let column = columns.state(widest);
    let half = (order.len() / 2 / LANES).max(1) * LANES;
    order.select_nth_unstable_by(half, |&a, &b| {
        column[a].total_cmp(&column[b]).then(a.cmp(&b))
    });
    let (left, right) = order.split_at_mut(half);
    let children = rayon::join(
        || build(columns, left, start),
        || build(columns, right, start + half),
    );
    Node {
        lo,
        hi,
        positions,
        children: Some(Box::new(children)),
        leaf: 0,
    }
}

fn number_leaves(node: &mut Node, next: &mut usize) {
    match node.children.as_deref_mut() {
        Some((left, right)) => {
            number_leaves(left, next);
            number_leaves(right, next);
        }
        None => {
            node.leaf = *next;
            *next += 1;
        }
    }
}

fn collect_leaves<'t>(node: &'t Node, leaves: &mut Vec<&'t Node>) {
    match node.children.as_deref() {
        Some((left, right)) => {
            collect_leaves(left, leaves);
            collect_leaves(right, leaves);
        }
        None => leaves.push(node),
    }
}

/// Appends, in ascending order, every leaf from `leaf` on whose box is within `cutoff2`
/// of `leaf`'s box.
fn collect_near(node: &Node, leaf: &Node, cutoff2: f64, near: &mut Vec<usize>) {
    if box_distance_squared(node, leaf) > cutoff2 || node.positions.end <= leaf.positions.start {
        return;
    }
    match node.children.as_deref() {
        Some((left, right)) => {
            collect_near(left, leaf, cutoff2, near);
            collect_near(right, leaf, cutoff2, near);
        }
        None => near.push(node.leaf),
    }
}

/// A lower bound on the squared distance of any point of `a` to any point of `b`. Box
/// bounds are point coordinates, so in floating point too it never exceeds the distance
/// the kernel computes for a pair.
fn box_distance_squared(a: &Node, b: &Node) -> f64 {
    let mut sum = 0.0;
    for k in 0..a.lo.len() {
        let gap = (b.lo[k] - a.hi[k]).max(a.lo[k] - b.hi[k]).max(0.0);
        sum += gap * gap;
    }
    sum
}
