//! HG-DAgger (Kelly et al. 2018) with a simulated human teacher.
//!
//! The novice drives; the teacher watches and takes control when it sees trouble coming,
//! and only what the teacher does while in control is recorded. Because the teacher is a
//! [`Demonstrator`] that draws a *fresh* side for every intervention, the aggregate holds
//! conflicting corrections, exactly like the thesis' human-gathered data: the correction
//! step (the Option Class algorithm) runs on it before every retraining.

use std::error::Error;

use concord_data::Dataset;
use rand::rngs::ChaCha8Rng;
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::ensure;
use crate::generate::segments_to_dataset;
use crate::{
    BcConfig, BcPolicy, Demonstrator, Env, EnvError, Episode, Expert, Outcome, Side,
    behavioural_cloning, record_demonstrations,
};

/// The error a [`Corrector`] may return.
pub type CorrectionError = Box<dyn Error + Send + Sync>;

/// The data-cleaning step that runs on the aggregate before every retraining.
///
/// It always receives the *uncorrected* aggregate (the label-reset rule of the iterative
/// Option Class mode: every pass corrects the original labels), and what it returns is
/// only used to train the novice. Any `FnMut(&Dataset) -> Result<Dataset, E>` is a
/// corrector; [`NoCorrection`] trains on the raw aggregate.
pub trait Corrector {
    /// The dataset to train on, made from the raw `aggregate`.
    fn correct(&mut self, aggregate: &Dataset) -> Result<Dataset, CorrectionError>;
}

/// Trains on the aggregate as recorded: HG-DAgger without a correction step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NoCorrection;

impl Corrector for NoCorrection {
    fn correct(&mut self, aggregate: &Dataset) -> Result<Dataset, CorrectionError> {
        Ok(aggregate.clone())
    }
}

impl<F, E> Corrector for F
where
    F: FnMut(&Dataset) -> Result<Dataset, E>,
    E: Into<CorrectionError>,
{
    fn correct(&mut self, aggregate: &Dataset) -> Result<Dataset, CorrectionError> {
        self(aggregate).map_err(Into::into)
    }
}

/// The schedule of an HG-DAgger run and the simulated teacher's gating rule.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HgDaggerConfig {
    /// Full teacher demonstrations the first novice is trained on (default 3).
    pub initial_demonstrations: usize,
    /// Rounds of novice episodes under supervision, each followed by a retraining
    /// (default 5).
    pub rounds: usize,
    /// Novice episodes per round (default 5).
    pub episodes_per_round: usize,
    /// The teacher takes over when the novice, left alone, would collide within this many
    /// steps (default 5).
    pub collision_horizon: usize,
    /// Steps over which the teacher judges progress (default 20).
    pub stall_window: usize,
    /// The teacher also takes over when the agent moved less than this many step lengths
    /// over the last `stall_window` novice steps (default 4: a fifth of full speed).
    pub stall_distance: f64,
    /// Steps the teacher keeps control once it took it; after that it hands back as soon
    /// as the novice's look-ahead is collision-free (default 10).
    pub hold_steps: usize,
    /// How every novice is trained (default: [`BcConfig::default`] with 150 epochs,
    /// since an aggregate of a few demonstrations and corrections has few batches per
    /// epoch).
    pub bc: BcConfig,
}

impl Default for HgDaggerConfig {
    fn default() -> Self {
        Self {
            initial_demonstrations: 3,
            rounds: 5,
            episodes_per_round: 5,
            collision_horizon: 5,
            stall_window: 20,
            stall_distance: 4.0,
            hold_steps: 10,
            bc: BcConfig {
                epochs: 150,
                ..BcConfig::default()
            },
        }
    }
}

impl HgDaggerConfig {
    fn validate(&self) -> Result<(), EnvError> {
        const OWNER: &str = "HgDaggerConfig";
        for (field, value) in [
            ("initial_demonstrations", self.initial_demonstrations),
            ("collision_horizon", self.collision_horizon),
            ("stall_window", self.stall_window),
        ] {
            ensure(value >= 1, OWNER, field, || "must be at least 1".into())?;
        }
        let d = self.stall_distance;
        ensure(d.is_finite() && d >= 0.0, OWNER, "stall_distance", || {
            format!("must be a non-negative number, got {d}")
        })
    }
}

/// Why the teacher took control.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Trigger {
    /// The novice would have collided within the look-ahead horizon.
    Collision,
    /// The agent had stopped making progress.
    Stall,
}

/// One period of teacher control.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Intervention {
    /// Novice episode (within its round) it happened in.
    pub episode: usize,
    /// Episode step at which the teacher took over.
    pub start_step: usize,
    /// Why.
    pub trigger: Trigger,
    /// The side the teacher committed to for this intervention.
    pub side: Side,
    /// The recorded corrective pairs `(state, executed action)`.
    pub pairs: Vec<(Vec<f64>, Vec<f64>)>,
}

/// What happened in one round.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HgDaggerRound {
    /// 0-based round.
    pub round: usize,
    /// Times the teacher took over in this round's episodes.
    pub interventions: usize,
    /// Steps the teacher controlled (the rows this round added).
    pub teacher_steps: usize,
    /// Steps the novice controlled.
    pub novice_steps: usize,
    /// How each episode ended (with the teacher's help).
    pub outcomes: Vec<Outcome>,
    /// Every intervention, in episode order.
    pub details: Vec<Intervention>,
    /// Rows of the aggregate after this round's corrections were added.
    pub aggregate_rows: usize,
}

/// The result of [`hg_dagger`].
#[derive(Clone, Debug, PartialEq)]
pub struct HgDaggerRun {
    /// The final novice, trained on the corrected final aggregate.
    pub novice: BcPolicy,
    /// Every round, in order.
    pub rounds: Vec<HgDaggerRound>,
    /// Everything the teacher recorded, uncorrected: the initial demonstrations first, then
    /// one trajectory per intervention.
    pub aggregate: Dataset,
    /// What the final novice was trained on (the corrector's last output).
    pub training_data: Dataset,
}

impl HgDaggerRun {
    /// Interventions per round, the learning curve of an HG-DAgger run.
    pub fn interventions_per_round(&self) -> Vec<usize> {
        self.rounds.iter().map(|r| r.interventions).collect()
    }
}

/// Runs HG-DAgger in `env` with `teacher` as the simulated human, `corrector` as the
/// correction step, seeded by `seed`.
///
/// 1. The teacher records `initial_demonstrations` full demonstrations (a random side
///    each, per its [`crate::SideChoice`]).
/// 2. Before every training the aggregate goes through `corrector`; a novice is trained on
///    the result by [`behavioural_cloning`].
/// 3. In each round the novice drives `episodes_per_round` episodes. Before every novice
///    step the teacher looks `collision_horizon` steps ahead along the novice's own policy
///    and checks the progress over the last `stall_window` novice steps; on a predicted
///    collision or a stall it takes over with a freshly drawn side, for at least
///    `hold_steps` steps and until the look-ahead is clear again. Its state-action pairs
///    are appended to the aggregate as one trajectory per intervention.
/// 4. After the last round the final novice is trained.
///
/// Episodes of a round run in parallel, each from its own random stream, so the run is the
/// same for any number of threads.
pub fn hg_dagger<E, X>(
    env: &E,
    teacher: &Demonstrator<X>,
    config: &HgDaggerConfig,
    corrector: &mut dyn Corrector,
    seed: u64,
) -> Result<HgDaggerRun, EnvError>
where
    E: Env + Sync,
    X: Expert + Sync,
{
    config.validate()?;
    let spec = env.spec();
    spec.check_compatible(teacher.spec())?;
    let demos = record_demonstrations(env, teacher, config.initial_demonstrations, seed)?;
    let mut aggregate =
        segments_to_dataset(spec, demos.iter().map(|d| d.trajectory.pairs()), 0, 0)?;
    let mut next_id = demos.len();
    let mut rounds = Vec::with_capacity(config.rounds);
    let (mut novice, mut training_data) = retrain(&aggregate, config, corrector, seed, 0)?;
    for round in 0..config.rounds {
        let episodes: Vec<Gated> = (0..config.episodes_per_round)
            .into_par_iter()
            .map(|episode| {
                let stream = ((round as u64 + 1) << 32) | episode as u64;
                gated_episode(env, teacher, &novice, config, seed, stream, episode)
            })
            .collect::<Result<_, _>>()?;
        let details: Vec<Intervention> = episodes
            .iter()
            .flat_map(|e| e.interventions.iter().cloned())
            .collect();
        let teacher_steps = details.iter().map(|i| i.pairs.len()).sum();
        if !details.is_empty() {
            let added = segments_to_dataset(
                spec,
                details
                    .iter()
                    .map(|i| i.pairs.iter().map(|(s, a)| (s.as_slice(), a.as_slice()))),
                next_id,
                aggregate.len(),
            )?;
            aggregate.append(&added)?;
            next_id += details.len();
        }
        rounds.push(HgDaggerRound {
            round,
            interventions: details.len(),
            teacher_steps,
            novice_steps: episodes.iter().map(|e| e.steps).sum::<usize>() - teacher_steps,
            outcomes: episodes.iter().map(|e| e.outcome).collect(),
            details,
            aggregate_rows: aggregate.len(),
        });
        (novice, training_data) = retrain(&aggregate, config, corrector, seed, round + 1)?;
    }
    Ok(HgDaggerRun {
        novice,
        rounds,
        aggregate,
        training_data,
    })
}

/// Corrects the aggregate and trains novice number `generation` on it.
fn retrain(
    aggregate: &Dataset,
    config: &HgDaggerConfig,
    corrector: &mut dyn Corrector,
    seed: u64,
    generation: usize,
) -> Result<(BcPolicy, Dataset), EnvError> {
    let data = corrector
        .correct(aggregate)
        .map_err(|source| EnvError::Correction {
            rounds: generation,
            source,
        })?;
    // Each generation's network gets its own seed, derived so that it shares no stream
    // with the demonstrations or the episodes of the same run seed.
    let mut seeds = ChaCha8Rng::seed_from_u64(seed);
    seeds.set_stream(u64::MAX - generation as u64);
    let novice = behavioural_cloning(&data, &config.bc, seeds.next_u64())?;
    Ok((novice, data))
}

/// One supervised novice episode.
struct Gated {
    steps: usize,
    outcome: Outcome,
    interventions: Vec<Intervention>,
}

/// Runs the novice with the teacher watching, from a start and a teacher stream drawn
/// from `(seed, stream)`.
fn gated_episode<E: Env, X: Expert>(
    env: &E,
    teacher: &Demonstrator<X>,
    novice: &BcPolicy,
    config: &HgDaggerConfig,
    seed: u64,
    stream: u64,
    episode_index: usize,
) -> Result<Gated, EnvError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    let mut episode = env.reset(rng.next_u64());
    let stall = config.stall_distance * env.spec().step_length();
    let mut interventions: Vec<Intervention> = Vec::new();
    let mut in_control: Option<usize> = None;
    // States since the novice last got control: what the stall rule looks at.
    let mut watched = vec![episode.state().to_vec()];
    loop {
        let state = episode.state().to_vec();
        // The look-ahead starts with the novice's action in this state: kept for the step.
        let mut novice_action = None;
        match in_control {
            None => {
                let (action, collides) = look_ahead(&episode, novice, config.collision_horizon)?;
                novice_action = Some(action);
                let trigger = if collides {
                    Some(Trigger::Collision)
                } else if stalled(&watched, config.stall_window, stall) {
                    Some(Trigger::Stall)
                } else {
                    None
                };
                if let Some(trigger) = trigger {
                    in_control = Some(0);
                    interventions.push(Intervention {
                        episode: episode_index,
                        start_step: episode.steps(),
                        trigger,
                        side: teacher.choose_side(&mut rng),
                        pairs: Vec::new(),
                    });
                }
            }
            Some(held) if held >= config.hold_steps => {
                let (action, collides) = look_ahead(&episode, novice, config.collision_horizon)?;
                if !collides {
                    novice_action = Some(action);
                    in_control = None;
                    watched = vec![state.clone()];
                }
            }
            Some(_) => {}
        }
        let step = match (in_control.as_mut(), interventions.last_mut()) {
            (Some(held), Some(current)) => {
                let action = teacher.action(&state, current.side, &mut rng)?;
                let step = episode.step(&action)?;
                current.pairs.push((state, step.info.action.clone()));
                *held += 1;
                step
            }
            _ => {
                let action = match novice_action {
                    Some(action) => action,
                    None => novice.predict(&state)?,
                };
                let step = episode.step(&action)?;
                watched.push(step.state.clone());
                step
            }
        };
        if let Some(outcome) = step.info.outcome() {
            return Ok(Gated {
                steps: episode.steps(),
                outcome,
                interventions,
            });
        }
    }
}

/// The novice's action in the episode's current state, and whether the novice, driving
/// alone from there, collides within `horizon` steps (a look-ahead on a copy of the
/// episode).
fn look_ahead<E: Env>(
    episode: &Episode<'_, E>,
    novice: &BcPolicy,
    horizon: usize,
) -> Result<(Vec<f64>, bool), EnvError> {
    let first = novice.predict(episode.state())?;
    let mut ahead = episode.clone();
    for t in 0..horizon {
        let action = if t == 0 {
            first.clone()
        } else {
            novice.predict(ahead.state())?
        };
        let step = ahead.step(&action)?;
        if step.info.collision {
            return Ok((first, true));
        }
        if step.done {
            return Ok((first, false));
        }
    }
    Ok((first, false))
}

/// Whether the last `window` moves of `states` covered less than `distance`.
fn stalled(states: &[Vec<f64>], window: usize, distance: f64) -> bool {
    if states.len() <= window {
        return false;
    }
    let (now, then) = (
        &states[states.len() - 1],
        &states[states.len() - 1 - window],
    );
    let moved = now
        .iter()
        .zip(then)
        .map(|(a, b)| (a - b) * (a - b))
        .sum::<f64>()
        .sqrt();
    moved < distance
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stalling_needs_a_full_window_of_little_movement() {
        let still = vec![vec![0.5, 0.5]; 21];
        assert!(stalled(&still, 20, 0.08));
        assert!(!stalled(&still[..20], 20, 0.08), "window not full yet");
        let moving: Vec<Vec<f64>> = (0..21).map(|i| vec![0.5, 0.02 * f64::from(i)]).collect();
        assert!(!stalled(&moving, 20, 0.08));
    }

    #[test]
    fn closures_are_correctors() {
        let data = segments_to_dataset(
            crate::Obstacle2D::new(crate::Obstacle2DConfig::default())
                .unwrap()
                .spec(),
            [[([0.5, 0.1].as_slice(), [0.0, 1.0].as_slice())]],
            0,
            0,
        )
        .unwrap();
        let mut calls = 0;
        let mut count = |d: &Dataset| -> Result<Dataset, EnvError> {
            calls += 1;
            Ok(d.clone())
        };
        assert_eq!(count.correct(&data).unwrap(), data);
        let mut failing = |_: &Dataset| -> Result<Dataset, String> { Err("no".into()) };
        assert_eq!(failing.correct(&data).unwrap_err().to_string(), "no");
        assert_eq!(NoCorrection.correct(&data).unwrap(), data);
        assert_eq!(calls, 1);
    }
}
