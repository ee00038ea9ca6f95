//! The Conflict Value Algorithm (Ledesma et al. 2018; thesis §3.2.1): which demonstrations
//! contradict each other, and how much.
//!
//! Two rows conflict when their states are alike and their actions are not. On data
//! normalised per column to `[0, 1]`:
//!
//! - `delta_ij = sqrt( (1/N) sum_k (x_ik - x_jk)^2 )`, the RMS state distance;
//! - `eps_ij = |y_ik - y_jk|` per action dimension `k`, or jointly
//!   `eps_ij = ||y_i - y_j||_2 / sqrt(K)`;
//! - `c_ij = eps_ij * exp(-delta_ij^2 / (2 sigma^2))`, `sigma = 0.1` by default (thesis
//!   Eq. 3.4 prints the exponent without its minus sign, a typo).
//!
//! ```
//! use concord_conflict::{ConflictConfig, conflict_report};
//! use concord_data::{Dataset, Matrix, progress::Silent};
//!
//! // Rows 0 and 1 are in nearly the same state but steer opposite ways.
//! let data = Dataset::builder(
//!     Matrix::from_rows(&[[0.50, 0.20], [0.51, 0.20], [0.0, 1.0], [1.0, 0.0]])?,
//!     Matrix::from_rows(&[[-1.0], [1.0], [1.0], [1.0]])?,
//! ).build()?;
//! let report = conflict_report(&data, &ConflictConfig::default(), &Silent)?;
//! let steer = &report.dimensions[0];
//! assert_eq!((steer.top_pairs[0].i, steer.top_pairs[0].j), (0, 1));
//! assert_eq!(steer.point_partner[1], Some(0));
//! assert!(steer.point_max[0] > 0.99 && steer.point_max[2] < 1e-3);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Main items: [`conflict_report`] → [`ConflictReport`] (per dimension: [`DimensionConflict`]
//! with per-point maxima, partners and means, the matrix mean, the top [`ConflictPair`]s
//! and an [`ErrorBound`]); [`ConflictConfig`] ([`Sigma`], [`Mode`], [`Normalisation`]);
//! [`ConflictTracker`] for incremental updates; [`conflict_matrix`] for the full matrix;
//! [`conflict_value`] and friends for single pairs; [`ConflictError`].
//!
//! # How it is computed
//!
//! `docs/conflict.md` has the details. In short: the normalised data are stored column by
//! column; the upper triangle is cut into 256 x 256 tiles evaluated on rayon by a
//! branch-free, vectorised kernel (its own `exp`, within 2 ulp of the C library); per-tile
//! results go into fixed slots merged serially in plan order, so the report is bitwise the
//! same for any number of threads, and memory is `O(M (N + K))`. Results equal the naive
//! double loop (kept in the tests) to `1e-12` relative. [`Mode::Pruned`] skips tile pairs
//! a kd-tree proves to have weights below a tolerance, and every output then carries its
//! [`ErrorBound`]. [`ConflictTracker::append`] adds a trajectory of `m` rows in
//! `O(m M (N + K))` work, and recomputes (saying so) only when the rows move the fitted
//! normalisation bounds.
//!
//! No dependency beyond the workspace's rayon, serde and thiserror: the kd-tree of pruned
//! mode is written here (see `prune.rs` for why a point kd-tree crate does not fit).
//!
//! # Measured
//!
//! `cargo xtask bench conflict` (release build, 2 rayon threads), 12 Dec 2026, on the
//! project's 2-core machine (AVX-512, so the kernel runs its AVX-512 variant), load average
//! about 1.2. CPU seconds are all threads together. Synthetic demonstrations: smooth
//! random-walk trajectories of 500 steps in the unit cube, `K = 2` actions.
//!
//! | run | wall | CPU | note |
//! |---|---|---|---|
//! | naive double loop, `M = 20,000`, `N = 8` | 11.0 s | 11.0 s | one thread, C `exp`, all `M^2` ordered pairs |
//! | tiled exact, same data, same run | 0.57 s | 1.09 s | ratio 19.2 wall, 10.1 CPU; largest relative difference `2.0e-14` |
//! | exact, `M = 100,000`, `N = 8` | 13.9 s | 26.6 s | `5.0e9` pairs, `3.6e8` pairs/s; goal 15 s |
//! | pruned, `M = 1,000,000`, `N = 4`, `sigma = 0.01`, `t = 1e-3` | 15.8 s | 29.1 s | 1.1 % of the `5e11` pairs evaluated; bounds: `point_max` `1e-3`, `point_mean` `1.0e-3`, `matrix_mean` `9.9e-4`; goal 60 s |
//!
//! The pruned run uses `sigma = 0.01`: at the default `0.1` the cutoff radius of a `1e-3`
//! tolerance is a third of the unit cube's side, so on data filling the cube most pairs
//! are within it and pruning cannot skip much. Instruction sets, same machine, `bench
//! conflict --quick` (exact at `M = 10,000`): baseline x86-64 (SSE2) 2.05e8 pairs/s, AVX2
//! (`-C target-cpu=native`, which prefers 256-bit vectors) 2.95e8, AVX-512 variant 3.26e8.
//! Each tile's top-pair list starts from the floor of the merged list so far
//! ([`ConflictReport`] is unchanged by it): pruned `--quick` CPU 0.65 s -> 0.54 s.

mod config;
mod engine;
mod error;
mod exp;
mod kernel;
mod layout;
mod matrix;
mod measure;
mod prune;
mod report;
mod topk;
mod tracker;

pub use config::{ConflictConfig, Mode, Normalisation, Sigma, Tolerance};
pub use error::ConflictError;
pub use matrix::{ConflictMatrix, conflict_matrix};
pub use measure::{Dimension, action_dissimilarity, conflict_value, state_distance, state_weight};
pub use report::{ConflictPair, ConflictReport, DimensionConflict, ErrorBound};
pub use tracker::{ConflictTracker, conflict_report};
