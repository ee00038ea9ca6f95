//! Demonstration datasets: recorded trajectories of a demonstrator, as a [`Dataset`].

use concord_data::{Dataset, Matrix};

use crate::rollout::rollouts;
use crate::{Demonstrator, Env, EnvError, EnvSpec, Expert, Side, Trajectory};

/// The seeds of the benchmark suite's five datasets (thesis Tables 4.1-4.4: "Set 1".."Set 5").
pub const BENCHMARK_SEEDS: [u64; 5] = [1, 2, 3, 4, 5];

/// Trajectories per benchmark dataset.
pub const BENCHMARK_TRAJECTORIES: usize = 20;

/// One recorded demonstration and the side its demonstrator chose.
#[derive(Clone, Debug, PartialEq)]
pub struct Demonstration {
    /// The side (or goal) chosen for this trajectory: the ground truth a conflict
    /// resolution can be checked against.
    pub side: Side,
    /// What the demonstrator did.
    pub trajectory: Trajectory,
}

/// Records `n` demonstrations; demonstration `i` is rollout `i` of `seed` (its own random
/// stream for the start, the side and the noise), so the result is the same for any
/// number of threads.
pub fn record_demonstrations<E, X>(
    env: &E,
    demonstrator: &Demonstrator<X>,
    n: usize,
    seed: u64,
) -> Result<Vec<Demonstration>, EnvError>
where
    E: Env + Sync,
    X: Expert + Sync,
{
    env.spec().check_compatible(demonstrator.spec())?;
    Ok(rollouts(env, demonstrator, n, seed)?
        .into_iter()
        .map(|(trajectory, side)| Demonstration { side, trajectory })
        .collect())
}

/// The dataset of `n` demonstrations recorded with `seed`: one row per step (the state
/// before the step and the executed action), trajectory ids `0..n`, steps from 0, the
/// environment's column names and its action space (`[-1, 1]` or the levels `{-1, 0, 1}`).
pub fn generate_dataset<E, X>(
    env: &E,
    demonstrator: &Demonstrator<X>,
    n: usize,
    seed: u64,
) -> Result<Dataset, EnvError>
where
    E: Env + Sync,
    X: Expert + Sync,
{
    let demonstrations = record_demonstrations(env, demonstrator, n, seed)?;
    trajectories_to_dataset(env.spec(), demonstrations.iter().map(|d| &d.trajectory))
}

/// The benchmark suite: one dataset of [`BENCHMARK_TRAJECTORIES`] demonstrations per seed
/// of [`BENCHMARK_SEEDS`].
pub fn benchmark_suite<E, X>(
    env: &E,
    demonstrator: &Demonstrator<X>,
) -> Result<Vec<Dataset>, EnvError>
where
    E: Env + Sync,
    X: Expert + Sync,
{
    BENCHMARK_SEEDS
        .iter()
        .map(|&seed| generate_dataset(env, demonstrator, BENCHMARK_TRAJECTORIES, seed))
        .collect()
}

/// A dataset of trajectories recorded in the environment described by `spec`; trajectory
/// `i` (in iteration order) gets id `i`.
pub fn trajectories_to_dataset<'a>(
    spec: &EnvSpec,
    trajectories: impl IntoIterator<Item = &'a Trajectory>,
) -> Result<Dataset, EnvError> {
    segments_to_dataset(spec, trajectories.into_iter().map(Trajectory::pairs), 0, 0)
}

/// A dataset of state-action sequences: sequence `i` (in iteration order) gets trajectory
/// id `first_id + i` and steps from 0, and rows are numbered from `first_row` (so a batch
/// appended to an earlier dataset keeps distinct ids and original rows).
pub(crate) fn segments_to_dataset<'a, S>(
    spec: &EnvSpec,
    segments: impl IntoIterator<Item = S>,
    first_id: usize,
    first_row: usize,
) -> Result<Dataset, EnvError>
where
    S: IntoIterator<Item = (&'a [f64], &'a [f64])>,
{
    let (mut states, mut actions) = (Vec::new(), Vec::new());
    let (mut ids, mut steps) = (Vec::new(), Vec::new());
    for (i, segment) in segments.into_iter().enumerate() {
        let id = index(first_id + i, "trajectory id")?;
        for (step, (state, action)) in segment.into_iter().enumerate() {
            check_width(spec, state.len(), action.len())?;
            states.extend_from_slice(state);
            actions.extend_from_slice(action);
            ids.push(id);
            steps.push(index(step, "step")?);
        }
    }
    let rows = ids.len();
    let dataset = Dataset::builder(
        Matrix::new(rows, spec.state_dim(), states)?,
        Matrix::new(rows, spec.action_dim(), actions)?,
    )
    .trajectory(ids)
    .step(steps)
    .original_row((first_row..first_row + rows).collect())
    .state_names(spec.state_names())
    .action_names(spec.action_names())
    .action_space(spec.action_space())
    .build()?;
    Ok(dataset)
}

fn index(i: usize, what: &str) -> Result<u32, EnvError> {
    u32::try_from(i)
        .map_err(|_| EnvError::InvalidArgument(format!("{what} {i} does not fit in u32")))
}

fn check_width(spec: &EnvSpec, states: usize, actions: usize) -> Result<(), EnvError> {
    if states != spec.state_dim() {
        return Err(EnvError::StateDimension {
            env: spec.name().to_owned(),
            expected: spec.state_dim(),
            found: states,
        });
    }
    if actions != spec.action_dim() {
        return Err(EnvError::ActionDimension {
            env: spec.name().to_owned(),
            expected: spec.action_dim(),
            found: actions,
        });
    }
    Ok(())
}
