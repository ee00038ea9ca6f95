//! Where rows are neighbours: min-max normalised states, each group (task) kept apart.

use concord_data::{Dataset, Matrix, Normaliser};

use crate::OptionsError;

/// How far apart two groups sit on the extra axis of [`neighbour_space`]: normalised states
/// lie in `[0, 1]`, so no radius the resolution or the judge uses reaches across.
const GROUP_GAP: f64 = 1e3;

/// `data`'s states normalised by `normaliser`, with one more column when `data` holds more
/// than one group: the group's rank times [`GROUP_GAP`]. Demonstrations of different tasks
/// (LeRobot's `task_index`) answer different questions, so they are never neighbours:
/// never a conflicting pair, never in one class, never a vote or a source for each other.
/// The column is constant along a trajectory, so state changes and distances within a
/// group are those of the states alone.
pub(crate) fn neighbour_space(
    data: &Dataset,
    normaliser: &Normaliser,
) -> Result<Matrix, OptionsError> {
    let states = normaliser.apply(data.states())?;
    let mut ranks: Vec<u32> = data.group().to_vec();
    ranks.sort_unstable();
    ranks.dedup();
    if ranks.len() < 2 {
        return Ok(states);
    }
    let cols = states.cols() + 1;
    let mut values = Vec::with_capacity(states.rows() * cols);
    for (row, group) in states.iter_rows().zip(data.group()) {
        values.extend_from_slice(row);
        let rank = ranks.binary_search(group).unwrap_or(0);
        values.push(rank as f64 * GROUP_GAP);
    }
    Ok(Matrix::new(states.rows(), cols, values)?)
}
