//! A kd-tree over states with a run-time number of columns.
//!
//! The tree stores a copy of the points in tree order (row-major, contiguous per leaf) with
//! the original row of each, and an axis-aligned bounding box per node. Nodes split at the
//! middle position of their range along the axis of widest spread, so the shape of the tree
//! is a pure function of the number of points and the build is deterministic (halves are
//! partitioned independently, in parallel above a size threshold).
//!
//! Exactness: every query compares *squared* distances `sum_j (q_j - p_j)^2`, summed in
//! column order. The pruning bounds (distance to a node's box, distance to its farthest
//! corner, the box's diagonal) are summed the same way from per-column terms that are never
//! larger (or, for the far bounds, never smaller) than the corresponding point terms, and
//! IEEE rounding is monotone, so a node is skipped or taken whole only when every point in
//! it would have been. Results are therefore identical to a brute-force scan with the same
//! arithmetic, ties at exactly the radius included.

use concord_data::Matrix;
use rayon::join;

use crate::ClusterError;

/// Points per leaf. Measured on the bench sizes: 8 and 32 were both slower for the DBSCAN
/// and nearest-neighbour workloads than 16.
const LEAF_SIZE: usize = 16;

/// Below this many points a subtree is partitioned on the calling thread.
const PARALLEL_BUILD_MIN: usize = 1 << 15;

/// One result of a nearest or radius query.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Neighbour {
    /// Row of the neighbour in the indexed matrix.
    pub row: usize,
    /// Euclidean distance from the query.
    pub distance: f64,
}

/// A node covers tree positions `start..end`; `left == 0` marks a leaf, otherwise its
/// children are `left` and `left + 1` (the root is 0, so no child is ever 0).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Node {
    pub(crate) start: usize,
    pub(crate) end: usize,
    pub(crate) left: usize,
}

impl Node {
    pub(crate) fn children(&self) -> Option<(usize, usize)> {
        (self.left != 0).then_some((self.left, self.left + 1))
    }
}

/// An exact spatial index over the rows of a [`Matrix`], for k-nearest and radius queries
/// in any number of columns (fastest for the 1-10 columns of typical states).
#[derive(Clone, Debug)]
pub struct KdTree {
    dim: usize,
    /// Points in tree order, row-major.
    points: Vec<f64>,
    /// Original row of each tree position.
    rows: Vec<usize>,
    nodes: Vec<Node>,
    /// Per node: `dim` lower bounds followed by `dim` upper bounds.
    bounds: Vec<f64>,
}

impl KdTree {
    /// Indexes the rows of `states`. Fails if a value is NaN or infinite.
    pub fn new(states: &Matrix) -> Result<Self, ClusterError> {
        check_finite(states)?;
        let dim = states.cols();
        let mut order: Vec<usize> = (0..states.rows()).collect();
        partition(&mut order, states.as_slice(), dim);
        let mut points = Vec::with_capacity(states.as_slice().len());
        for &row in &order {
            points.extend_from_slice(states.row(row));
        }
        let mut tree = Self {
            dim,
            points,
            rows: order,
            nodes: Vec::new(),
            bounds: Vec::new(),
        };
        if !tree.rows.is_empty() {
            let root = tree.push_node(0, tree.rows.len());
            tree.build_subtree(root);
        }
        Ok(tree)
    }

    /// Number of indexed points.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Whether the index holds no points.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// Number of coordinates per point.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The `k` points nearest to `query`, nearest first (ties by row). Fewer when the index
    /// holds fewer than `k` points. Among points tied at exactly the k-th distance, which
    /// ones are returned depends on the tree (deterministically), not on the row order.
    pub fn nearest(&self, query: &[f64], k: usize) -> Result<Vec<Neighbour>, ClusterError> {
        self.check_query(query)?;
        if k == 0 || self.is_empty() {
            return Ok(Vec::new());
        }
        let mut best = KBest::new(k);
        self.knn_node(0, query, None, &mut best);
        Ok(self.sorted_neighbours(best.items))
    }

    /// All points within Euclidean `radius` of `query` (distance <= radius), nearest first,
    /// ties by row.
    pub fn within(&self, query: &[f64], radius: f64) -> Result<Vec<Neighbour>, ClusterError> {
        let r2 = self.check_radius_query(query, radius)?;
        let mut found = Vec::new();
        if !self.is_empty() {
            self.for_each_within(0, query, r2, &mut |pos| {
                found.push((squared_distance(query, self.point(pos)), pos));
            });
        }
        Ok(self.sorted_neighbours(found))
    }

    /// Calls `visit` with every indexed point within Euclidean `radius` of `query` (distance
    /// <= radius), in tree order: the points of [`KdTree::within`], neither collected nor
    /// sorted, for callers whose result does not depend on the order (most of a dense
    /// query's cost is the sort).
    pub fn visit_within(
        &self,
        query: &[f64],
        radius: f64,
        mut visit: impl FnMut(Neighbour),
    ) -> Result<(), ClusterError> {
        let r2 = self.check_radius_query(query, radius)?;
        if !self.is_empty() {
            self.for_each_within(0, query, r2, &mut |pos| {
                visit(Neighbour {
                    row: self.rows[pos],
                    distance: squared_distance(query, self.point(pos)).sqrt(),
                });
            });
        }
        Ok(())
    }

    /// How many points lie within Euclidean `radius` of `query` (distance <= radius).
    pub fn count_within(&self, query: &[f64], radius: f64) -> Result<usize, ClusterError> {
        let r2 = self.check_radius_query(query, radius)?;
        Ok(self.count_within_squared(query, r2, usize::MAX))
    }

    /// Whether any indexed point lies within Euclidean `radius` of `query` (distance <=
    /// radius, as [`KdTree::within`]); stops at the first one found.
    pub fn any_within(&self, query: &[f64], radius: f64) -> Result<bool, ClusterError> {
        let r2 = self.check_radius_query(query, radius)?;
        Ok(self.count_within_squared(query, r2, 1) >= 1)
    }

    fn check_query(&self, query: &[f64]) -> Result<(), ClusterError> {
        if query.len() != self.dim {
            return Err(ClusterError::DimensionMismatch {
                expected: self.dim,
                got: query.len(),
            });
        }
        match query.iter().position(|v| !v.is_finite()) {
            Some(index) => Err(ClusterError::NonFiniteQuery {
                index,
                value: query[index],
            }),
            None => Ok(()),
        }
    }

    fn check_radius_query(&self, query: &[f64], radius: f64) -> Result<f64, ClusterError> {
        self.check_query(query)?;
        squared_radius("radius", radius)
    }

    /// `(squared distance, tree position)` pairs as neighbours, nearest first, ties by row.
    fn sorted_neighbours(&self, items: Vec<(f64, usize)>) -> Vec<Neighbour> {
        let mut out: Vec<Neighbour> = items
            .into_iter()
            .map(|(d2, pos)| Neighbour {
                row: self.rows[pos],
                distance: d2.sqrt(),
            })
            .collect();
        out.sort_by(|a, b| a.distance.total_cmp(&b.distance).then(a.row.cmp(&b.row)));
        out
    }

    // ---- crate-internal access, in tree positions ----

    pub(crate) fn point(&self, pos: usize) -> &[f64] {
        &self.points[pos * self.dim..(pos + 1) * self.dim]
    }

    pub(crate) fn row_of(&self, pos: usize) -> usize {
        self.rows[pos]
    }

    pub(crate) fn node(&self, id: usize) -> Node {
        self.nodes[id]
    }

    pub(crate) fn node_count(&self) -> usize {
        self.nodes.len()
    }

    fn lower(&self, id: usize) -> &[f64] {
        let at = 2 * self.dim * id;
        &self.bounds[at..at + self.dim]
    }

    fn upper(&self, id: usize) -> &[f64] {
        let at = 2 * self.dim * id + self.dim;
        &self.bounds[at..at + self.dim]
    }

    /// Squared distance from `q` to the box of node `id`: a lower bound of the squared
    /// distance to every point in it, in the same arithmetic.
    pub(crate) fn box_distance2(&self, id: usize, q: &[f64]) -> f64 {
        let mut sum = 0.0;
        for ((&x, &lo), &hi) in q.iter().zip(self.lower(id)).zip(self.upper(id)) {
            let d = axis_gap(x, lo, hi);
            sum += d * d;
        }
        sum
    }

    /// Whether node `id`'s box lies farther than `r2` (squared) from `q`. The same sum as
    /// [`KdTree::box_distance2`], in the same order, stopped as soon as it exceeds `r2`:
    /// the terms are non-negative, so the answer is exactly `box_distance2 > r2`, without
    /// the remaining columns (most of them when states have tens of columns).
    pub(crate) fn box_beyond(&self, id: usize, q: &[f64], r2: f64) -> bool {
        let mut sum = 0.0;
        for ((&x, &lo), &hi) in q.iter().zip(self.lower(id)).zip(self.upper(id)) {
            let d = axis_gap(x, lo, hi);
            sum += d * d;
            if sum > r2 {
                return true;
            }
        }
        false
    }

    /// Whether every point of node `id`'s box is within `r2` (squared) of `q`: whether the
    /// squared distance to the box's farthest corner (an upper bound of the squared distance
    /// to every point in it) is at most `r2`, summed in column order and stopped as soon as
    /// it exceeds `r2`.
    pub(crate) fn far_within(&self, id: usize, q: &[f64], r2: f64) -> bool {
        let mut sum = 0.0;
        for ((&x, &lo), &hi) in q.iter().zip(self.lower(id)).zip(self.upper(id)) {
            let d = (x - lo).max(hi - x);
            sum += d * d;
            if sum > r2 {
                return false;
            }
        }
        true
    }

    /// Squared diagonal of node `id`'s box: an upper bound of the squared distance between
    /// any two of its points.
    pub(crate) fn diagonal2(&self, id: usize) -> f64 {
        let mut sum = 0.0;
        for (&lo, &hi) in self.lower(id).iter().zip(self.upper(id)) {
            let d = hi - lo;
            sum += d * d;
        }
        sum
    }

    /// Squared distance from tree position `pos` to its nearest *other* point, or `None` in
    /// a tree of one point.
    pub(crate) fn nearest_other_distance2(&self, pos: usize) -> Option<f64> {
        let mut best = KBest::new(1);
        self.knn_node(0, self.point(pos), Some(pos), &mut best);
        best.items.first().map(|&(d2, _)| d2)
    }

    /// Counts points with squared distance <= `r2` from `q`, stopping once `limit` is
    /// reached (the result is then `>= limit`, otherwise exact).
    pub(crate) fn count_within_squared(&self, q: &[f64], r2: f64, limit: usize) -> usize {
        let mut count = 0;
        if !self.is_empty() {
            self.count_node(0, q, r2, limit, &mut count);
        }
        count
    }

    /// Calls `visit` with the tree position of every point with squared distance <= `r2`.
    fn for_each_within(&self, id: usize, q: &[f64], r2: f64, visit: &mut impl FnMut(usize)) {
        if self.box_beyond(id, q, r2) {
            return;
        }
        let node = self.nodes[id];
        if self.far_within(id, q, r2) {
            (node.start..node.end).for_each(visit);
            return;
        }
        match node.children() {
            Some((a, b)) => {
                self.for_each_within(a, q, r2, visit);
                self.for_each_within(b, q, r2, visit);
            }
            None => {
                for pos in node.start..node.end {
                    if within(q, self.point(pos), r2) {
                        visit(pos);
                    }
                }
            }
        }
    }

    fn count_node(&self, id: usize, q: &[f64], r2: f64, limit: usize, count: &mut usize) {
        if *count >= limit || self.box_beyond(id, q, r2) {
            return;
        }
        let node = self.nodes[id];
        if self.far_within(id, q, r2) {
            *count += node.end - node.start;
            return;
        }
        match node.children() {
            Some((a, b)) => {
                self.count_node(a, q, r2, limit, count);
                self.count_node(b, q, r2, limit, count);
            }
            None => {
                *count += (node.start..node.end)
                    .filter(|&pos| within(q, self.point(pos), r2))
                    .count();
            }
        }
    }

    fn knn_node(&self, id: usize, q: &[f64], exclude: Option<usize>, best: &mut KBest) {
        let node = self.nodes[id];
        let Some((a, b)) = node.children() else {
            for pos in node.start..node.end {
                if Some(pos) != exclude {
                    best.offer(squared_distance(q, self.point(pos)), pos);
                }
            }
            return;
        };
        let (da, db) = (self.box_distance2(a, q), self.box_distance2(b, q));
        let ((near, d_near), (far, d_far)) = if da <= db {
            ((a, da), (b, db))
        } else {
            ((b, db), (a, da))
        };
        if d_near < best.bound() {
            self.knn_node(near, q, exclude, best);
        }
        if d_far < best.bound() {
            self.knn_node(far, q, exclude, best);
        }
    }

    // ---- construction ----

    fn push_node(&mut self, start: usize, end: usize) -> usize {
        self.nodes.push(Node {
            start,
            end,
            left: 0,
        });
        self.bounds.resize(self.bounds.len() + 2 * self.dim, 0.0);
        self.nodes.len() - 1
    }

    /// Creates the children of node `id` (recursively) and fills in its bounding box.
    fn build_subtree(&mut self, id: usize) {
        let Node { start, end, .. } = self.nodes[id];
        let dim = self.dim;
        let at = 2 * dim * id;
        if let Some(mid) = split_point(start, end) {
            let left = self.push_node(start, mid);
            self.push_node(mid, end);
            self.nodes[id].left = left;
            self.build_subtree(left);
            self.build_subtree(left + 1);
            for j in 0..dim {
                let (l, r) = (2 * dim * left, 2 * dim * (left + 1));
                self.bounds[at + j] = self.bounds[l + j].min(self.bounds[r + j]);
                self.bounds[at + dim + j] = self.bounds[l + dim + j].max(self.bounds[r + dim + j]);
            }
        } else {
            for j in 0..dim {
                let column = (start..end).map(|pos| self.points[pos * dim + j]);
                let (lo, hi) = column.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                    (lo.min(v), hi.max(v))
                });
                self.bounds[at + j] = lo;
                self.bounds[at + dim + j] = hi;
            }
        }
    }
}

/// The first NaN or infinite state, as an error naming its row and column.
pub(crate) fn check_finite(states: &Matrix) -> Result<(), ClusterError> {
    match states.first_non_finite() {
        Some((row, column)) => Err(ClusterError::NonFiniteState {
            row,
            column,
            value: states.get(row, column),
        }),
        None => Ok(()),
    }
}

/// Validates a radius and returns its square.
pub(crate) fn squared_radius(name: &'static str, radius: f64) -> Result<f64, ClusterError> {
    if radius.is_finite() && radius >= 0.0 {
        Ok(radius * radius)
    } else {
        Err(ClusterError::InvalidRadius {
            name,
            value: radius,
        })
    }
}

/// `sum_j (a_j - b_j)^2` in column order: the one distance every query and test uses.
#[inline]
pub(crate) fn squared_distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).fold(0.0, |sum, (x, y)| {
        let d = x - y;
        sum + d * d
    })
}

/// How far `x` lies outside `[lo, hi]` (0 inside): one column's share of a box distance.
pub(crate) fn axis_gap(x: f64, lo: f64, hi: f64) -> f64 {
    if x < lo {
        lo - x
    } else if x > hi {
        x - hi
    } else {
        0.0
    }
}

/// Whether `squared_distance(a, b) <= r2`, stopping once the partial sum (the same terms in
/// the same order, all non-negative) exceeds `r2`: the same answer, fewer columns read.
pub(crate) fn within(a: &[f64], b: &[f64], r2: f64) -> bool {
    let mut sum = 0.0;
    for (x, y) in a.iter().zip(b) {
        let d = x - y;
        sum += d * d;
        if sum > r2 {
            return false;
        }
    }
    true
}

/// Where a range of tree positions splits, or `None` for a leaf. Shared by the partition
/// and the node construction so both agree on the tree's shape.
fn split_point(start: usize, end: usize) -> Option<usize> {
    let len = end - start;
    (len > LEAF_SIZE).then_some(start + len / 2)
}

/// Reorders `order` (row indices) into tree order: each range is split at its middle
/// position, lower half below upper half along the axis of widest spread.
fn partition(order: &mut [usize], data: &[f64], dim: usize) {
    let Some(mid) = split_point(0, order.len()) else {
        return;
    };
    if let Some(axis) = widest_axis(order, data, dim) {
        order.select_nth_unstable_by(mid, |&a, &b| {
            data[a * dim + axis].total_cmp(&data[b * dim + axis])
        });
    }
    let parallel = order.len() >= PARALLEL_BUILD_MIN;
    let (low, high) = order.split_at_mut(mid);
    if parallel {
        join(|| partition(low, data, dim), || partition(high, data, dim));
    } else {
        partition(low, data, dim);
        partition(high, data, dim);
    }
}

/// The axis along which the rows in `order` spread most (the first on ties), or `None` for
/// zero columns.
fn widest_axis(order: &[usize], data: &[f64], dim: usize) -> Option<usize> {
    let mut lo = vec![f64::INFINITY; dim];
    let mut hi = vec![f64::NEG_INFINITY; dim];
    for &row in order {
        let point = &data[row * dim..(row + 1) * dim];
        for ((l, h), &v) in lo.iter_mut().zip(hi.iter_mut()).zip(point) {
            *l = l.min(v);
            *h = h.max(v);
        }
    }
    (0..dim).reduce(|best, j| {
        if hi[j] - lo[j] > hi[best] - lo[best] {
            j
        } else {
            best
        }
    })
}

/// The `k` smallest `(squared distance, position)` pairs seen so far, ascending.
struct KBest {
    k: usize,
    items: Vec<(f64, usize)>,
}

impl KBest {
    fn new(k: usize) -> Self {
        Self {
            k,
            items: Vec::with_capacity(k.min(1024) + 1),
        }
    }

    /// Candidates must be strictly closer than this to matter.
    fn bound(&self) -> f64 {
        if self.items.len() < self.k {
            f64::INFINITY
        } else {
            self.items[self.k - 1].0
        }
    }

    fn offer(&mut self, d2: f64, pos: usize) {
        if d2 < self.bound() {
            let at = self.items.partition_point(|&(d, _)| d <= d2);
            self.items.insert(at, (d2, pos));
            self.items.truncate(self.k);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid_points(n: usize) -> Matrix {
        let rows: Vec<[f64; 2]> = (0..n * n)
            .map(|i| [(i % n) as f64, (i / n) as f64])
            .collect();
        Matrix::from_rows(&rows).unwrap()
    }

    #[test]
    fn tree_order_is_a_permutation_with_tight_boxes() {
        let m = grid_points(20);
        let tree = KdTree::new(&m).unwrap();
        let mut rows = tree.rows.clone();
        rows.sort_unstable();
        assert_eq!(rows, (0..400).collect::<Vec<_>>());
        for pos in 0..tree.len() {
            assert_eq!(tree.point(pos), m.row(tree.row_of(pos)));
        }
        assert_eq!(tree.lower(0), &[0.0, 0.0]);
        assert_eq!(tree.upper(0), &[19.0, 19.0]);
        assert!(tree.node_count() > 400 / LEAF_SIZE);
    }

    #[test]
    fn radius_is_inclusive_and_sorted() {
        let tree = KdTree::new(&grid_points(10)).unwrap();
        let found = tree.within(&[5.0, 5.0], 1.0).unwrap();
        let rows: Vec<usize> = found.iter().map(|n| n.row).collect();
        assert_eq!(rows, vec![55, 45, 54, 56, 65]);
        assert_eq!(tree.count_within(&[5.0, 5.0], 1.0).unwrap(), 5);
        assert_eq!(tree.count_within(&[5.0, 5.0], 0.999).unwrap(), 1);
        assert_eq!(tree.count_within(&[50.0, 50.0], 1.0).unwrap(), 0);
    }

    #[test]
    fn nearest_breaks_ties_by_row_within_the_result() {
        let tree = KdTree::new(&grid_points(10)).unwrap();
        let found = tree.nearest(&[5.0, 5.0], 5).unwrap();
        assert_eq!(
            found[0],
            Neighbour {
                row: 55,
                distance: 0.0
            }
        );
        let rows: Vec<usize> = found[1..].iter().map(|n| n.row).collect();
        assert_eq!(rows, vec![45, 54, 56, 65]);
        assert_eq!(tree.nearest(&[0.0, 0.0], 1000).unwrap().len(), 100);
        assert!(tree.nearest(&[0.0, 0.0], 0).unwrap().is_empty());
    }

    #[test]
    fn bad_queries_are_errors() {
        let tree = KdTree::new(&grid_points(3)).unwrap();
        assert!(matches!(
            tree.nearest(&[0.0], 1),
            Err(ClusterError::DimensionMismatch {
                expected: 2,
                got: 1
            })
        ));
        assert!(matches!(
            tree.within(&[0.0, f64::NAN], 1.0),
            Err(ClusterError::NonFiniteQuery { index: 1, .. })
        ));
        assert!(matches!(
            tree.count_within(&[0.0, 0.0], -1.0),
            Err(ClusterError::InvalidRadius { name: "radius", .. })
        ));
        let bad = Matrix::new(2, 1, vec![0.0, f64::INFINITY]).unwrap();
        assert!(matches!(
            KdTree::new(&bad),
            Err(ClusterError::NonFiniteState {
                row: 1,
                column: 0,
                ..
            })
        ));
    }

    #[test]
    fn empty_and_zero_column_inputs_work() {
        let empty = KdTree::new(&Matrix::zeros(0, 3)).unwrap();
        assert!(empty.is_empty());
        assert!(empty.nearest(&[0.0; 3], 2).unwrap().is_empty());
        assert_eq!(empty.count_within(&[0.0; 3], 1.0).unwrap(), 0);
        let flat = KdTree::new(&Matrix::zeros(100, 0)).unwrap();
        assert_eq!(flat.count_within(&[], 0.0).unwrap(), 100);
        assert_eq!(flat.nearest_other_distance2(7), Some(0.0));
    }
}
