//! What to do with the losing side of each conflict, once a pass has chosen the winners:
//! rewrite it ([`Strategy::Relabel`], the pass' own output), remove its stretches
//! ([`Strategy::DropSegments`]) or remove its whole episodes ([`Strategy::DropEpisodes`], what
//! LeRobot's quality tools, cleanlab or DemInf do to a flagged episode).
//!
//! The *losing rows* are the rows of every stretch relabelled from one option to another
//! ([`CorrectionReport::stretches`]); under the thesis' per-dimension rule, which reports no
//! stretches, they are the rows whose action the pass changed.
//!
//! - **drop-segments** removes the losing rows and nothing else. A stretch at the start or
//!   the end of a trajectory truncates it; one in the middle splits it in two, and the part
//!   after the gap becomes a new trajectory (a fresh id above every existing one, given in
//!   order of the original trajectories), so no learner sees a transition across the gap.
//!   Every kept row keeps its step number and its original row number.
//! - **drop-episodes** removes every trajectory with at least one losing row.
//!   [`Resolved::dropped_episodes`] lists them; [`lerobot_episode_indices`] writes that list
//!   as `lerobot-edit-dataset --operation.type delete_episodes --operation.episode_indices`
//!   takes it (LeRobot's episode indices are Concord's trajectory ids when the dataset was
//!   read from LeRobot).
//!
//! Neither drop leaves a dataset without rows: that is an error.

use std::collections::BTreeSet;

use concord_data::Dataset;
use serde::Serialize;

use crate::{Cleaned, CorrectionReport, OptionsError};

/// How the losing side of a conflict is resolved.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Strategy {
    /// Rewrite the losing stretches to the winning option (the pass' output).
    #[default]
    Relabel,
    /// Remove the losing stretches' rows, splitting or truncating their trajectories.
    DropSegments,
    /// Remove every episode with a losing stretch.
    DropEpisodes,
}

/// A dataset after a [`Strategy`].
#[derive(Clone, Debug)]
pub struct Resolved {
    /// The strategy applied.
    pub strategy: Strategy,
    /// The resolved dataset.
    pub data: Dataset,
    /// Positions in the pass' input of the rows not in `data`, ascending.
    pub dropped_rows: Vec<usize>,
    /// Trajectories removed whole, ascending (drop-episodes only).
    pub dropped_episodes: Vec<u32>,
    /// Trajectories a dropped stretch cut in the middle (drop-segments only).
    pub splits: Vec<Split>,
}

/// A trajectory cut by a dropped stretch: the rows after the gap form a new trajectory.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct Split {
    /// The original trajectory (it keeps the rows before the first gap).
    pub trajectory: u32,
    /// The new trajectory of the rows after the gap.
    pub new_trajectory: u32,
    /// The new trajectory's first step.
    pub first_step: u32,
}

/// Applies `strategy` to the pass `cleaned` made of `original` (the same rows in the same
/// order, as [`option_classes`](crate::option_classes) returns them).
pub fn resolve(
    original: &Dataset,
    cleaned: &Cleaned,
    strategy: Strategy,
) -> Result<Resolved, OptionsError> {
    if original.len() != cleaned.data.len() || original.states() != cleaned.data.states() {
        return Err(OptionsError::Config(
            "the pass must be of the original's rows, in the original's order".into(),
        ));
    }
    let losing = losing_rows(&cleaned.report, original.len());
    match strategy {
        Strategy::Relabel => Ok(Resolved {
            strategy,
            data: cleaned.data.clone(),
            dropped_rows: Vec::new(),
            dropped_episodes: Vec::new(),
            splits: Vec::new(),
        }),
        Strategy::DropSegments => drop_segments(original, &losing),
        Strategy::DropEpisodes => drop_episodes(original, &losing),
    }
}

/// Per row, whether it belongs to a losing stretch (module docs).
fn losing_rows(report: &CorrectionReport, rows: usize) -> Vec<bool> {
    let mut losing = vec![false; rows];
    if report.stretches.is_empty() {
        for change in &report.changes {
            losing[change.row] = true;
        }
    } else {
        for stretch in report
            .stretches
            .iter()
            .filter(|s| s.from_option != s.to_option)
        {
            for &r in &stretch.rows {
                losing[r] = true;
            }
        }
    }
    losing
}

fn drop_segments(original: &Dataset, losing: &[bool]) -> Result<Resolved, OptionsError> {
    let mut next_id = original.trajectory().iter().max().map_or(0, |&m| m + 1);
    let mut ids = original.trajectory().to_vec();
    let mut splits = Vec::new();
    for (trajectory, mut rows) in original.trajectory_rows() {
        rows.sort_by_key(|&r| original.step()[r]);
        // Kept rows after a dropped one start a new part; the first part keeps the id.
        let (mut current, mut seen_kept, mut gap) = (trajectory, false, false);
        for r in rows {
            if losing[r] {
                gap = seen_kept;
                continue;
            }
            if gap {
                current = next_id;
                next_id += 1;
                splits.push(Split {
                    trajectory,
                    new_trajectory: current,
                    first_step: original.step()[r],
                });
                gap = false;
            }
            seen_kept = true;
            ids[r] = current;
        }
    }
    let kept = kept_rows(losing)?;
    let data = original
        .select_rows(&kept)?
        .to_builder()
        .trajectory(kept.iter().map(|&r| ids[r]).collect())
        .build()?;
    Ok(Resolved {
        strategy: Strategy::DropSegments,
        data,
        dropped_rows: dropped(losing),
        dropped_episodes: Vec::new(),
        splits,
    })
}

fn drop_episodes(original: &Dataset, losing: &[bool]) -> Result<Resolved, OptionsError> {
    let episodes: BTreeSet<u32> = (0..original.len())
        .filter(|&r| losing[r])
        .map(|r| original.trajectory()[r])
        .collect();
    let gone: Vec<bool> = original
        .trajectory()
        .iter()
        .map(|t| episodes.contains(t))
        .collect();
    let kept = kept_rows(&gone)?;
    Ok(Resolved {
        strategy: Strategy::DropEpisodes,
        data: original.select_rows(&kept)?,
        dropped_rows: dropped(&gone),
        dropped_episodes: episodes.into_iter().collect(),
        splits: Vec::new(),
    })
}

fn kept_rows(gone: &[bool]) -> Result<Vec<usize>, OptionsError> {
    let kept: Vec<usize> = (0..gone.len()).filter(|&r| !gone[r]).collect();
    if kept.is_empty() {
        return Err(OptionsError::Unsupported(
            "every row belongs to a losing stretch: dropping would leave no data (use relabel)"
                .into(),
        ));
    }
    Ok(kept)
}

fn dropped(gone: &[bool]) -> Vec<usize> {
    (0..gone.len()).filter(|&r| gone[r]).collect()
}

/// `episodes` as `lerobot-edit-dataset --operation.type delete_episodes
/// --operation.episode_indices` takes them: `"[0, 2, 5]"`.
pub fn lerobot_episode_indices(episodes: &[u32]) -> String {
    let list: Vec<String> = episodes.iter().map(u32::to_string).collect();
    format!("[{}]", list.join(", "))
}

#[cfg(test)]
mod tests {
    use super::*;
    use concord_data::Matrix;
    use proptest::prelude::{Just, any, prop, prop_assert, prop_assert_eq, proptest};
    use proptest::strategy::Strategy as _;

    /// Two trajectories of five steps (ids 3 and 8), rows in step order.
    fn two() -> Dataset {
        let states: Vec<[f64; 1]> = (0..10).map(|i| [f64::from(i)]).collect();
        Dataset::builder(
            Matrix::from_rows(&states).unwrap(),
            Matrix::from_rows(&[[1.0]; 10]).unwrap(),
        )
        .trajectory(vec![3, 3, 3, 3, 3, 8, 8, 8, 8, 8])
        .step(vec![0, 1, 2, 3, 4, 0, 1, 2, 3, 4])
        .build()
        .unwrap()
    }

    fn mask(rows: &[usize]) -> Vec<bool> {
        (0..10).map(|r| rows.contains(&r)).collect()
    }

    #[test]
    fn a_middle_stretch_splits_its_trajectory_and_an_end_stretch_truncates() {
        let d = two();
        let r = drop_segments(&d, &mask(&[1, 2, 8, 9])).unwrap();
        assert_eq!(r.dropped_rows, vec![1, 2, 8, 9]);
        assert_eq!(r.data.trajectory(), &[3, 9, 9, 8, 8, 8]);
        assert_eq!(r.data.step(), &[0, 3, 4, 0, 1, 2]);
        assert_eq!(r.data.original_row(), &[0, 3, 4, 5, 6, 7]);
        assert_eq!(
            r.splits,
            vec![Split {
                trajectory: 3,
                new_trajectory: 9,
                first_step: 3
            }]
        );
        // A stretch at the start truncates too: no split.
        let r = drop_segments(&d, &mask(&[5, 6])).unwrap();
        assert!(r.splits.is_empty());
        assert_eq!(r.data.len(), 8);
    }

    /// Up to four trajectories of up to twelve steps, in shuffled row order, and a random
    /// losing mask.
    fn trajectories_and_mask() -> impl proptest::strategy::Strategy<Value = (Dataset, Vec<bool>)> {
        prop::collection::vec(1usize..12, 1..5)
            .prop_flat_map(|lengths| {
                let n: usize = lengths.iter().sum();
                (
                    Just(lengths),
                    prop::collection::vec(any::<bool>(), n),
                    Just((0..n).collect::<Vec<usize>>()).prop_shuffle(),
                )
            })
            .prop_map(|(lengths, losing, order)| {
                let mut traj = Vec::new();
                let mut step = Vec::new();
                for (t, &len) in lengths.iter().enumerate() {
                    for s in 0..len {
                        traj.push(t as u32 * 2);
                        step.push(s as u32);
                    }
                }
                let n = traj.len();
                let states: Vec<[f64; 1]> = (0..n).map(|i| [i as f64]).collect();
                let d = Dataset::builder(
                    Matrix::from_rows(&states).unwrap(),
                    Matrix::from_rows(&vec![[0.5]; n]).unwrap(),
                )
                .trajectory(traj)
                .step(step)
                .build()
                .unwrap()
                .select_rows(&order)
                .unwrap();
                (d, losing)
            })
    }

    proptest! {
        #[test]
        fn drop_segments_keeps_every_other_row_in_unbroken_runs((d, losing) in trajectories_and_mask()) {
            let Ok(r) = drop_segments(&d, &losing) else {
                prop_assert!(losing.iter().all(|&l| l));
                return Ok(());
            };
            prop_assert_eq!(r.data.len() + r.dropped_rows.len(), d.len());
            prop_assert!(r.dropped_rows.iter().all(|&i| losing[i]));
            // Every output trajectory is one unbroken run of one input trajectory: its
            // steps are consecutive and no losing row of that trajectory lies between them.
            for (_, rows) in r.data.trajectory_rows() {
                let mut steps: Vec<u32> = rows.iter().map(|&i| r.data.step()[i]).collect();
                steps.sort_unstable();
                prop_assert!(steps.windows(2).all(|w| w[1] == w[0] + 1), "{:?}", steps);
                let origin: BTreeSet<u32> = rows
                    .iter()
                    .map(|&i| d.trajectory()[d.original_row().iter().position(|&o| o == r.data.original_row()[i]).unwrap()])
                    .collect();
                prop_assert_eq!(origin.len(), 1);
            }
        }

        #[test]
        fn drop_episodes_keeps_exactly_the_episodes_without_a_losing_row((d, losing) in trajectories_and_mask()) {
            let losers: BTreeSet<u32> = (0..d.len()).filter(|&i| losing[i]).map(|i| d.trajectory()[i]).collect();
            match drop_episodes(&d, &losing) {
                Ok(r) => {
                    prop_assert_eq!(r.dropped_episodes, losers.iter().copied().collect::<Vec<_>>());
                    prop_assert!(r.data.trajectory().iter().all(|t| !losers.contains(t)));
                    prop_assert_eq!(r.data.len() + r.dropped_rows.len(), d.len());
                }
                Err(_) => prop_assert_eq!(losers.len(), d.trajectory_ids().len()),
            }
        }
    }

    #[test]
    fn a_losing_row_drops_its_whole_episode() {
        let d = two();
        let r = drop_episodes(&d, &mask(&[7])).unwrap();
        assert_eq!(r.dropped_episodes, vec![8]);
        assert_eq!(r.data.trajectory(), &[3; 5]);
        assert_eq!(lerobot_episode_indices(&[0, 2, 5]), "[0, 2, 5]");
        assert!(drop_episodes(&d, &mask(&[0, 9])).is_err());
    }
}
