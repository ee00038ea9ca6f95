//! The naive reference: the definition of SPEC §3 as a double loop over all `M^2` ordered
//! pairs, with the per-pair functions of `concord_conflict::measure` and the C library's
//! `exp`. It shares nothing with the engine beyond those three one-line functions and the
//! report types: no layout, no tiling, no accumulators, no top-k heap.
//!
//! `cargo xtask bench conflict` includes this very file (by `#[path]`) to time the engine
//! against it, so the reference the tests trust is the one the ratio is measured on.

use concord_conflict::{
    ConflictConfig, ConflictPair, ConflictReport, Dimension, DimensionConflict, ErrorBound, Mode,
    Normalisation, action_dissimilarity, conflict_value, state_distance,
};
use concord_data::{Dataset, Matrix, Normaliser};

/// The exact report of `data` under `config` (its `mode` is ignored), pair by pair.
pub fn naive_report(data: &Dataset, config: &ConflictConfig) -> ConflictReport {
    let (x, y) = normalised(data, &config.normalisation);
    let mut measured: Vec<(String, Dimension)> = data
        .action_names()
        .iter()
        .enumerate()
        .map(|(k, name)| (name.clone(), Dimension::Action(k)))
        .collect();
    if config.joint {
        measured.push(("joint".to_owned(), Dimension::Joint));
    }
    let mut dimensions: Vec<DimensionConflict> = measured
        .into_iter()
        .map(|(name, dimension)| naive_dimension(data, &x, &y, name, dimension, config))
        .collect();
    let joint = if config.joint { dimensions.pop() } else { None };
    let m = data.len() as u64;
    ConflictReport {
        sigma: config.sigma,
        rows: data.len(),
        mode: Mode::Exact,
        evaluated_pairs: m * (m - 1) / 2,
        recomputed: false,
        dimensions,
        joint,
    }
}

fn normalised(data: &Dataset, how: &Normalisation) -> (Matrix, Matrix) {
    let (states, actions) = match how {
        Normalisation::FitData => (
            Normaliser::fit(data.states()).unwrap(),
            Normaliser::fit(data.actions()).unwrap(),
        ),
        Normalisation::Fixed { states, actions } => (states.clone(), actions.clone()),
    };
    (
        states.apply(data.states()).unwrap(),
        actions.apply(data.actions()).unwrap(),
    )
}

fn naive_dimension(
    data: &Dataset,
    x: &Matrix,
    y: &Matrix,
    name: String,
    dimension: Dimension,
    config: &ConflictConfig,
) -> DimensionConflict {
    let m = data.len();
    let mut point_max = vec![0.0; m];
    let mut point_partner = vec![None; m];
    let mut sums = vec![0.0; m];
    let mut top: Vec<ConflictPair> = Vec::new();
    for i in 0..m {
        for j in (0..m).filter(|&j| j != i) {
            let delta = state_distance(x.row(i), x.row(j));
            let eps = action_dissimilarity(y.row(i), y.row(j), dimension);
            let c = conflict_value(delta, eps, config.sigma);
            sums[i] += c;
            if point_partner[i].is_none() || c > point_max[i] {
                point_max[i] = c;
                point_partner[i] = Some(j);
            }
            if i < j && c > 0.0 {
                offer(&mut top, config.top_k, pair(data, i, j, c));
            }
        }
    }
    let others = m.saturating_sub(1).max(1) as f64;
    DimensionConflict {
        name,
        matrix_mean: sums.iter().sum::<f64>() / (m * m) as f64,
        point_max,
        point_partner,
        point_mean: sums.iter().map(|s| s / others).collect(),
        top_pairs: top,
        error_bound: ErrorBound::default(),
    }
}

fn pair(data: &Dataset, i: usize, j: usize, conflict: f64) -> ConflictPair {
    ConflictPair {
        i,
        j,
        conflict,
        original_i: data.original_row()[i],
        original_j: data.original_row()[j],
        trajectory_i: data.trajectory()[i],
        trajectory_j: data.trajectory()[j],
    }
}

/// Inserts `pair` into `top` (highest conflict first, ties by `(i, j)`), keeping `k`.
fn offer(top: &mut Vec<ConflictPair>, k: usize, pair: ConflictPair) {
    let at = top.partition_point(|p| {
        p.conflict > pair.conflict || (p.conflict == pair.conflict && (p.i, p.j) < (pair.i, pair.j))
    });
    if at < k {
        top.insert(at, pair);
        top.truncate(k);
    }
}
