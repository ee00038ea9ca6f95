//! The geometric tools of Concord's Option Class step (thesis §4.2.3 and §4.2.6): the mean
//! nearest-neighbour distance `d` that sets DBSCAN's radius, DBSCAN itself, and the 1-D
//! kernel density and peak detection that pick one continuous label per cluster.
//!
//! ```
//! use concord_cluster::{Bandwidth, Grid, Kde, KdeConfig, PeakOptions, dbscan, find_peaks,
//!                       mean_nn_distance};
//! use concord_data::Matrix;
//!
//! // States of six demonstrations: two tight groups and a stray one.
//! let states = Matrix::from_rows(&[
//!     [0.0, 0.0], [0.1, 0.0], [0.0, 0.1], [1.0, 1.0], [1.1, 1.0], [5.0, 5.0],
//! ])?;
//! let eps = mean_nn_distance(&states)? * 0.5; // eps = d * mf
//! let clustering = dbscan(&states, eps, 2)?;
//! assert_eq!(clustering.clusters(), vec![vec![0, 1, 2], vec![3, 4]]);
//! assert_eq!(clustering.noise(), vec![5]);
//!
//! // The actions of cluster 0 disagree; the density's highest peak is the new label.
//! let actions = [-0.9, 0.8, 0.85];
//! let kde = Kde::new(&actions, KdeConfig { bandwidth: Bandwidth::Fixed(0.3), ..KdeConfig::default() })?;
//! let grid = Grid::new(-1.0, 1.0, 201)?;
//! let density = kde.evaluate(&grid);
//! let best = find_peaks(&density, PeakOptions::default())?[0];
//! assert!((grid.point(best.index) - 0.825).abs() < 0.011);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Main items:
//! - [`KdTree`]: an exact kd-tree over the rows of a [`concord_data::Matrix`] with any
//!   number of columns, with [`KdTree::nearest`] (k-nearest), [`KdTree::within`] and
//!   [`KdTree::count_within`] (radius, inclusive);
//! - [`mean_nn_distance`]: mean distance to the nearest *other* row (a duplicate row counts
//!   as 0), `O(M log M)`, bitwise identical for any number of threads;
//! - [`dbscan`] → [`Clustering`] of [`Membership`]s (core / border of a cluster, or noise);
//! - [`Kde`] with a [`Kernel`], a [`Bandwidth`] (explicit, Scott, Silverman) and optional
//!   weights, evaluated at a point or on a [`Grid`];
//! - [`find_peaks`] → [`Peak`]s (index, height, prominence), filtered by [`PeakOptions`];
//! - [`partition`] → [`Part`]s: rows cut by group, then by state-space cells with a halo,
//!   so radius-local work on a part's core rows equals the whole run (for datasets that do
//!   not fit one machine's memory or time);
//! - [`ClusterError`], the crate's one error type.
//!
//! # Semantics
//! The algorithms, the DBSCAN numbering rule and the bandwidth formulas are written out in
//! `docs/cluster.md`. In short:
//! - DBSCAN follows scikit-learn (`min_pts` counts the point itself, distance `<= eps`),
//!   numbers clusters by their first core row, and attaches a border row to the
//!   lowest-numbered cluster among its core neighbours — which is also what scikit-learn's
//!   row-order expansion does;
//! - kernels are scikit-learn's, including the strict support `|x - x_i| < h`;
//! - Scott / Silverman are scipy's `gaussian_kde` rules (`n_eff^(-1/5) sigma`,
//!   `(3 n_eff / 4)^(-1/5) sigma`, weighted, `sigma` with scipy's unbiased weighted
//!   variance), divided by the kernel's own standard deviation so every kernel smooths
//!   like the Gaussian the rules were derived for (for the Gaussian, exactly scipy);
//! - peaks and prominences are `scipy.signal.find_peaks` / `peak_prominences`, returned by
//!   height (ties by index).
//!
//! # The spatial index, and kiddo
//! [`KdTree`] is hand-written; `kiddo` 6.3 (pinned in the workspace) is used too, each
//! where it measured better. `cargo xtask bench cluster` runs both on the same queries in
//! one run (figures below):
//! - on uniform points kiddo is faster: 2.1x for the nearest other point in 3-D, 2.6x for
//!   radius counts in 2-D (single thread, 1,000,000 points). So [`mean_nn_distance`] uses
//!   kiddo for 1 to 8 columns (kiddo fixes the dimension at compile time; other widths use
//!   [`KdTree`]);
//! - on identical points kiddo's k-nearest search degrades to visiting every point per
//!   query (it does not prune boxes at distance equal to its bound): 307x slower than
//!   [`KdTree`] on 10,000 of them, i.e. quadratic. [`mean_nn_distance`] therefore groups
//!   exact duplicates first (they contribute 0 with no query) and queries kiddo over the
//!   distinct points only; both paths give bitwise the same result;
//! - DBSCAN stays on [`KdTree`]: it needs node-level access — per-node core
//!   representatives and *cliques* (boxes with diagonal `<= eps`, whose points are all
//!   neighbours) — which keeps dense and duplicated input linear where a neighbour list
//!   from a black-box radius query is quadratic.
//!
//! [`KdTree`] compares squared distances with pruning bounds that are provably conservative
//! under IEEE rounding, so its results equal a brute-force scan exactly, ties included;
//! kiddo's squared Euclidean distance is the same sum in the same order.
//!
//! # Performance
//! Measured with `cargo xtask bench cluster` (release), 12 Dec 2026, on the project's 2-core
//! machine with nothing else running (load average 0.4); ratios compare within the run.
//!
//! | workload | time |
//! |---|---|
//! | DBSCAN, 100,000 uniform 2-D points, eps 0.00564 (10.1 neighbours), `min_pts` 10 | 0.055 s (319 clusters) |
//! | DBSCAN, 1,000,000 uniform 2-D points, eps 0.00178 (10.0 neighbours), `min_pts` 10 | 0.67 s (2,947 clusters) |
//! | `mean_nn_distance`, 1,000,000 uniform 3-D points | 0.60 s (goal 5 s); over [`KdTree`] 0.89 s (1.49x), same bits |
//! | cosine KDE, 10,000 samples, 1,001-point grid | 0.42 ms (pointwise: 22x slower) |
//! | cosine KDE, 100,000 samples / 10,000 samples on 10,001 points | 4.0 ms / 0.60 ms |
//! | nearest other point, 1,000,000 3-D points, 1 thread: [`KdTree`] / kiddo | 1.97 s / 0.68 s |
//! | radius count at eps, 1,000,000 2-D points, 1 thread: [`KdTree`] / kiddo | 0.85 s / 0.45 s |
//! | nearest other point, 10,000 identical 2-D points, 1 thread: [`KdTree`] / kiddo | 1.1 ms / 0.14 s |
//!
//! The KDE rows show the grid sweep is linear, `O(n_samples + n_grid)`: ten times the
//! samples cost ten times as much (each enters and leaves the sliding window once), ten
//! times the grid points 1.4 times as much. The KDE rows were re-measured on 13 Dec with
//! `cargo xtask bench nn options cluster` (and with `bench cluster` alone: the same to 1 %),
//! after one run on 12 Dec had measured the cosine and Gaussian rows 12 times slower
//! (5.2 ms) with the same code and unchanged Epanechnikov/top-hat rows; three later runs did
//! not show it again.
//!
//! # Dependencies
//! `concord-data` (the `Matrix` input), `kiddo` (nearest-neighbour queries, above),
//! `rayon` (parallel queries), `thiserror`.

mod dbscan;
mod error;
mod kde;
mod kdtree;
mod nn;
mod partition;
mod peaks;

pub use dbscan::{Clustering, Membership, PointKind, dbscan};
pub use error::ClusterError;
pub use kde::{Bandwidth, GAUSSIAN_CUTOFF, Grid, Kde, KdeConfig, Kernel};
pub use kdtree::{KdTree, Neighbour};
pub use nn::mean_nn_distance;
pub use partition::{Part, PartitionConfig, partition};
pub use peaks::{Peak, PeakOptions, find_peaks};
