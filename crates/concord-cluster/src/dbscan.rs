//! DBSCAN (Ester et al. 1996) with scikit-learn's semantics and a deterministic numbering.

use concord_data::Matrix;
use rayon::prelude::*;

use crate::ClusterError;
use crate::kdtree::{KdTree, squared_radius, within};

/// Core points processed per batch of the linking pass: their neighbour lists are gathered
/// in parallel, then merged serially, which bounds the memory held at once.
const LINK_BATCH: usize = 1 << 16;

/// Marks "no point" / "no cluster" in the per-node and per-point tables.
const NONE: usize = usize::MAX;

/// What a point is to DBSCAN.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PointKind {
    /// At least `min_pts` points (itself included) lie within `eps`.
    Core,
    /// Not core, but within `eps` of a core point.
    Border,
    /// Neither: belongs to no cluster.
    Noise,
}

/// A point's place in a [`Clustering`]: its kind and, unless it is noise, its cluster.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Membership {
    /// A core point of the given cluster.
    Core(usize),
    /// A border point, attached to the given cluster.
    Border(usize),
    /// Noise: in no cluster.
    Noise,
}

impl Membership {
    /// The cluster, unless noise.
    pub fn cluster(self) -> Option<usize> {
        match self {
            Self::Core(c) | Self::Border(c) => Some(c),
            Self::Noise => None,
        }
    }

    /// Core, border or noise.
    pub fn kind(self) -> PointKind {
        match self {
            Self::Core(_) => PointKind::Core,
            Self::Border(_) => PointKind::Border,
            Self::Noise => PointKind::Noise,
        }
    }
}

/// The result of [`dbscan`]: one [`Membership`] per input row, in row order.
///
/// Clusters are numbered `0..n_clusters()` in the order of their first core point by row
/// index, so the numbering does not depend on the spatial index or the thread count.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Clustering {
    members: Vec<Membership>,
    n_clusters: usize,
}

impl Clustering {
    /// Number of points (rows of the input).
    pub fn len(&self) -> usize {
        self.members.len()
    }

    /// Whether the input had no rows.
    pub fn is_empty(&self) -> bool {
        self.members.is_empty()
    }

    /// Number of clusters.
    pub fn n_clusters(&self) -> usize {
        self.n_clusters
    }

    /// Every row's membership, in row order.
    pub fn memberships(&self) -> &[Membership] {
        &self.members
    }

    /// Row `row`'s membership. Panics if `row >= len()`, like slice indexing.
    pub fn membership(&self, row: usize) -> Membership {
        self.members[row]
    }

    /// Row `row`'s cluster, `None` for noise. Panics if `row >= len()`.
    pub fn label(&self, row: usize) -> Option<usize> {
        self.members[row].cluster()
    }

    /// Every row's cluster (`None` for noise), in row order.
    pub fn labels(&self) -> Vec<Option<usize>> {
        self.members.iter().map(|m| m.cluster()).collect()
    }

    /// The rows of each cluster (core and border), ascending, indexed by cluster number.
    pub fn clusters(&self) -> Vec<Vec<usize>> {
        let mut out = vec![Vec::new(); self.n_clusters];
        for (row, m) in self.members.iter().enumerate() {
            if let Some(c) = m.cluster() {
                out[c].push(row);
            }
        }
        out
    }

    /// The noise rows, ascending.
    pub fn noise(&self) -> Vec<usize> {
        (0..self.len())
            .filter(|&row| self.members[row] == Membership::Noise)
            .collect()
    }
}

/// Clusters the rows of `states` with DBSCAN.
///
/// Semantics (those of `sklearn.cluster.DBSCAN(eps, min_samples=min_pts)`):
/// - two rows are neighbours when their Euclidean distance is `<= eps` (tested as
///   `sum_j (a_j - b_j)^2 <= eps^2` in `f64`, as scikit-learn's kd-tree does); a row is its
///   own neighbour;
/// - a row is *core* when it has at least `min_pts` neighbours;
/// - clusters are the connected components of core rows under the neighbour relation,
///   numbered in the order of their first core row by row index;
/// - a non-core row with a core neighbour is a *border* row of the lowest-numbered cluster
///   among its core neighbours; any other row is *noise*.
///
/// Deterministic and identical for any number of rayon threads. Errors when `eps` is
/// negative or not finite, `min_pts` is 0, or a state is not finite.
///
/// ```
/// use concord_cluster::{Membership, dbscan};
/// use concord_data::Matrix;
///
/// let states = Matrix::from_rows(&[[0.0], [5.0], [0.1], [5.1], [0.2], [9.0], [5.3]])?;
/// let c = dbscan(&states, 0.15, 2)?;
/// assert_eq!(c.n_clusters(), 2);
/// assert_eq!(c.membership(0), Membership::Core(0));
/// assert_eq!(c.membership(1), Membership::Core(1));
/// assert_eq!(c.membership(6), Membership::Noise);
/// assert_eq!(c.clusters(), vec![vec![0, 2, 4], vec![1, 3]]);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn dbscan(states: &Matrix, eps: f64, min_pts: usize) -> Result<Clustering, ClusterError> {
    let r2 = squared_radius("eps", eps)?;
    if min_pts == 0 {
        return Err(ClusterError::InvalidMinPts);
    }
    let tree = KdTree::new(states)?;
    Ok(cluster_tree(&tree, r2, min_pts))
}

/// DBSCAN over an index, in four passes: neighbour counts (parallel, each count stopping
/// at `min_pts`), links between core points (parallel neighbour search, serial union),
/// numbering by first core row (serial), and border attachment (parallel).
fn cluster_tree(tree: &KdTree, r2: f64, min_pts: usize) -> Clustering {
    let n = tree.len();
    let counts: Vec<usize> = (0..n)
        .into_par_iter()
        .map(|pos| tree.count_within_squared(tree.point(pos), r2, min_pts))
        .collect();
    let core: Vec<bool> = counts.iter().map(|&c| c >= min_pts).collect();
    let cores = CoreIndex::new(tree, &core, r2);
    let mut sets = DisjointSets::new(n);
    if n > 0 {
        cores.unite_cliques(tree, 0, &mut sets);
    }
    for start in (0..n).step_by(LINK_BATCH) {
        let batch: Vec<Vec<usize>> = (start..n.min(start + LINK_BATCH))
            .into_par_iter()
            .map(|pos| cores.linked_cores(tree, pos, r2))
            .collect();
        for (pos, linked) in (start..).zip(batch) {
            for other in linked {
                sets.union(pos, other);
            }
        }
    }
    let mut pos_of_row = vec![0; n];
    for pos in 0..n {
        pos_of_row[tree.row_of(pos)] = pos;
    }
    let mut cluster_of_root = vec![NONE; n];
    let mut cluster_of = vec![NONE; n];
    let mut n_clusters = 0;
    for &pos in &pos_of_row {
        if core[pos] {
            let root = sets.find(pos);
            if cluster_of_root[root] == NONE {
                cluster_of_root[root] = n_clusters;
                n_clusters += 1;
            }
            cluster_of[pos] = cluster_of_root[root];
        }
    }
    let border: Vec<usize> = (0..n)
        .into_par_iter()
        .map(|pos| {
            // A count of 1 is the point itself: no core point can be near.
            if core[pos] || counts[pos] < 2 {
                NONE
            } else {
                cores.lowest_cluster_near(tree, pos, r2, &cluster_of)
            }
        })
        .collect();
    let members = pos_of_row
        .iter()
        .map(|&pos| match (core[pos], border[pos]) {
            (true, _) => Membership::Core(cluster_of[pos]),
            (false, NONE) => Membership::Noise,
            (false, c) => Membership::Border(c),
        })
        .collect();
    Clustering {
        members,
        n_clusters,
    }
}

/// Which tree nodes hold core points, and which are *cliques* (box diagonal <= eps, so all
/// their points are pairwise neighbours). All core points of a clique are united up front;
/// a query that covers a whole clique then needs only one representative of it. This keeps
/// heavily duplicated states (`eps = 0` over repeated rows) linear instead of quadratic.
struct CoreIndex<'a> {
    core: &'a [bool],
    /// Per node: the first core position in its range, or `NONE`.
    rep: Vec<usize>,
    clique: Vec<bool>,
}

impl<'a> CoreIndex<'a> {
    fn new(tree: &KdTree, core: &'a [bool], r2: f64) -> Self {
        let count = tree.node_count();
        let mut rep = vec![NONE; count];
        // Children come after their parent, so a reverse sweep sees them first.
        for id in (0..count).rev() {
            let node = tree.node(id);
            rep[id] = match node.children() {
                Some((a, b)) => {
                    if rep[a] == NONE {
                        rep[b]
                    } else {
                        rep[a]
                    }
                }
                None => (node.start..node.end).find(|&p| core[p]).unwrap_or(NONE),
            };
        }
        let clique = (0..count).map(|id| tree.diagonal2(id) <= r2).collect();
        Self { core, rep, clique }
    }

    /// Unites the core points of every outermost clique below node `id`.
    fn unite_cliques(&self, tree: &KdTree, id: usize, sets: &mut DisjointSets) {
        if self.rep[id] == NONE {
            return;
        }
        let node = tree.node(id);
        if self.clique[id] {
            for pos in node.start..node.end {
                if self.core[pos] {
                    sets.union(self.rep[id], pos);
                }
            }
        } else if let Some((a, b)) = node.children() {
            self.unite_cliques(tree, a, sets);
            self.unite_cliques(tree, b, sets);
        }
    }

    /// Core points within eps of core point `pos` that, together, reach every core point
    /// within eps of it through the cliques' prior unions. Empty when `pos` is not core.
    fn linked_cores(&self, tree: &KdTree, pos: usize, r2: f64) -> Vec<usize> {
        let mut linked = Vec::new();
        if self.core[pos] {
            self.for_each_core_near(tree, 0, tree.point(pos), r2, &mut |other| {
                if other != pos {
                    linked.push(other);
                }
            });
        }
        linked
    }

    /// The lowest cluster number among the core points within eps of `pos`, or `NONE`.
    fn lowest_cluster_near(
        &self,
        tree: &KdTree,
        pos: usize,
        r2: f64,
        cluster_of: &[usize],
    ) -> usize {
        let mut lowest = NONE;
        self.for_each_core_near(tree, 0, tree.point(pos), r2, &mut |other| {
            lowest = lowest.min(cluster_of[other]);
        });
        lowest
    }

    /// Visits core points within squared distance `r2` of `q` below node `id`: every such
    /// point, or for a clique wholly within reach, just its representative.
    fn for_each_core_near(
        &self,
        tree: &KdTree,
        id: usize,
        q: &[f64],
        r2: f64,
        visit: &mut impl FnMut(usize),
    ) {
        if self.rep[id] == NONE || tree.box_beyond(id, q, r2) {
            return;
        }
        if self.clique[id] && tree.far_within(id, q, r2) {
            visit(self.rep[id]);
            return;
        }
        let node = tree.node(id);
        match node.children() {
            Some((a, b)) => {
                self.for_each_core_near(tree, a, q, r2, visit);
                self.for_each_core_near(tree, b, q, r2, visit);
            }
            None => {
                for pos in node.start..node.end {
                    if self.core[pos] && within(q, tree.point(pos), r2) {
                        visit(pos);
                    }
                }
            }
        }
    }
}

/// Union-find over tree positions; the final partition, not the union order, is what the
/// numbering reads, so any order of unions gives the same clustering.
struct DisjointSets {
    parent: Vec<usize>,
}

impl DisjointSets {
    fn new(n: usize) -> Self {
        Self {
            parent: (0..n).collect(),
        }
    }

    fn find(&mut self, mut x: usize) -> usize {
        while self.parent[x] != x {
            self.parent[x] = self.parent[self.parent[x]];
            x = self.parent[x];
        }
        x
    }

    fn union(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            self.parent[ra.max(rb)] = ra.min(rb);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(xs: &[f64]) -> Matrix {
        Matrix::new(xs.len(), 1, xs.to_vec()).unwrap()
    }

    #[test]
    fn border_point_joins_the_lowest_numbered_cluster() {
        // Cores at 10 and 0 (4 neighbours each at eps = 5); 5 reaches both but has only 3.
        // The group at 10 comes first by row, so it is cluster 0.
        let m = line(&[10.0, 11.0, 12.0, 0.0, -1.0, -2.0, 5.0]);
        let c = dbscan(&m, 5.0, 4).unwrap();
        assert_eq!(c.n_clusters(), 2);
        assert_eq!(c.membership(0), Membership::Core(0));
        assert_eq!(c.membership(1), Membership::Border(0));
        assert_eq!(c.membership(3), Membership::Core(1));
        assert_eq!(c.membership(4), Membership::Border(1));
        assert_eq!(c.membership(6), Membership::Border(0));
    }

    #[test]
    fn distance_exactly_eps_is_a_neighbour() {
        let m = line(&[0.0, 0.5, 1.0, 3.0]);
        let c = dbscan(&m, 0.5, 2).unwrap();
        assert_eq!(c.labels(), vec![Some(0), Some(0), Some(0), None]);
        assert_eq!(c.membership(3).kind(), PointKind::Noise);
    }

    #[test]
    fn min_pts_one_makes_every_point_core() {
        let m = line(&[0.0, 10.0, 20.0]);
        let c = dbscan(&m, 1.0, 1).unwrap();
        assert_eq!(c.n_clusters(), 3);
        assert!(c.memberships().iter().all(|m| m.kind() == PointKind::Core));
        assert!(c.noise().is_empty());
    }

    #[test]
    fn eps_zero_clusters_exact_duplicates() {
        let m = line(&[1.0, 2.0, 1.0, 2.0, 3.0, 1.0]);
        let c = dbscan(&m, 0.0, 2).unwrap();
        assert_eq!(
            c.labels(),
            vec![Some(0), Some(1), Some(0), Some(1), None, Some(0)]
        );
    }

    #[test]
    fn many_duplicates_stay_one_cluster() {
        let mut xs = vec![0.0; 5000];
        xs.extend(vec![1.0; 5000]);
        let c = dbscan(&line(&xs), 0.0, 3).unwrap();
        assert_eq!(c.n_clusters(), 2);
        assert_eq!(c.clusters()[1].len(), 5000);
    }

    #[test]
    fn invalid_parameters_are_typed_errors() {
        let m = line(&[0.0, 1.0]);
        assert_eq!(dbscan(&m, 1.0, 0), Err(ClusterError::InvalidMinPts));
        for eps in [-1.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                dbscan(&m, eps, 3),
                Err(ClusterError::InvalidRadius { name: "eps", .. })
            ));
        }
        let bad = Matrix::new(2, 1, vec![0.0, f64::NAN]).unwrap();
        assert!(matches!(
            dbscan(&bad, 1.0, 1),
            Err(ClusterError::NonFiniteState { row: 1, .. })
        ));
    }

    #[test]
    fn empty_input_gives_empty_clustering() {
        let c = dbscan(&Matrix::zeros(0, 2), 1.0, 3).unwrap();
        assert!(c.is_empty());
        assert_eq!(c.n_clusters(), 0);
    }
}
