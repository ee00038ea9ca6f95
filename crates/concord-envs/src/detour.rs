//! The sidestep manoeuvre both obstacle experts share: go forward, and when the obstacle is
//! ahead, step sideways to the committed side until clear of it.

use serde::{Deserialize, Serialize};

use crate::error::{ensure, ensure_positive};
use crate::{EnvError, Side};

/// How a demonstrator walks around an obstacle that blocks its forward path.
///
/// Coordinates are *lateral* (`x`, the side choice) and *forward* (`y`, towards the goal).
/// The demonstrator goes straight forward until the obstacle's near face is within
/// `lookahead`. While the obstacle is ahead it steps sideways at full speed, keeping a
/// forward speed of `sidestep_forward` where that still ends the sidestep short of the
/// near face (otherwise it steps purely sideways), until it is `clearance` beside the
/// obstacle; then it goes forward again. Below the obstacle its side is the committed one;
/// beside it (the obstacle's edge already passed) it moves away from the obstacle whatever
/// it committed to, so a teacher asked in any state never steers into it.
///
/// Because every start lies behind the obstacle and all sidesteps begin at the same forward
/// distance, left- and right-going demonstrations cross the same states there: the conflict
/// region the Option Class algorithm resolves.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DetourConfig {
    /// Lateral distance kept from the obstacle's side while passing it.
    pub clearance: f64,
    /// Forward distance before the obstacle's near face at which the sidestep begins.
    pub lookahead: f64,
    /// Forward speed (`[0, 1]`) during the sidestep: `0` steps purely sideways, larger
    /// values steer diagonally. The discrete variant rounds it (below 0.5: purely sideways).
    pub sidestep_forward: f64,
}

impl DetourConfig {
    pub(crate) fn validate(&self, owner: &'static str) -> Result<(), EnvError> {
        for (field, value) in [("clearance", self.clearance), ("lookahead", self.lookahead)] {
            ensure_positive(value, owner, field)?;
        }
        let forward = self.sidestep_forward;
        ensure(
            (0.0..=1.0).contains(&forward),
            owner,
            "sidestep_forward",
            || format!("must be in [0, 1], got {forward}"),
        )
    }
}

/// The obstacle as the sidestep sees it, in lateral/forward coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Detour {
    /// Lateral centre of the obstacle.
    pub(crate) centre: f64,
    /// Lateral half-width of the obstacle.
    pub(crate) half_width: f64,
    /// Forward coordinate of the near face.
    pub(crate) near: f64,
    /// Forward coordinate of the far face.
    pub(crate) far: f64,
    pub(crate) config: DetourConfig,
}

impl Detour {
    /// The `[lateral, forward]` action that takes the agent around the obstacle, or `None`
    /// where the obstacle is not in the way (the caller then goes on towards its goal).
    pub(crate) fn steer(&self, lateral: f64, forward: f64, side: Side) -> Option<[f64; 2]> {
        let offset = lateral - self.centre;
        let free = self.half_width + self.config.clearance;
        let in_the_way = offset.abs() < free
            && forward < self.far
            && forward >= self.near - self.config.lookahead;
        if !in_the_way {
            return None;
        }
        let direction = if offset.abs() <= self.half_width {
            side.sign()
        } else {
            offset.signum()
        };
        let remaining = free - direction * offset;
        let margin = self.config.clearance / 2.0;
        // Lateral speed is 1, so the sidestep gains `sidestep_forward * remaining` forward.
        let beside = forward >= self.near;
        let ends_short = forward + self.config.sidestep_forward * remaining <= self.near - margin;
        let forward_speed = if beside || ends_short {
            self.config.sidestep_forward
        } else {
            0.0
        };
        Some([direction, forward_speed])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> Detour {
        Detour {
            centre: 0.5,
            half_width: 0.1,
            near: 0.4,
            far: 0.6,
            config: DetourConfig {
                clearance: 0.06,
                lookahead: 0.18,
                sidestep_forward: 0.4,
            },
        }
    }

    #[test]
    fn steers_only_where_the_obstacle_is_in_the_way() {
        let d = square();
        assert_eq!(d.steer(0.5, 0.1, Side::Left), None, "far below");
        assert_eq!(d.steer(0.7, 0.5, Side::Left), None, "clear beside");
        assert_eq!(d.steer(0.5, 0.65, Side::Left), None, "past it");
        assert_eq!(d.steer(0.5, 0.25, Side::Left), Some([-1.0, 0.4]));
        assert_eq!(d.steer(0.5, 0.25, Side::Right), Some([1.0, 0.4]));
    }

    #[test]
    fn beside_the_obstacle_moves_away_whatever_the_side() {
        let d = square();
        assert_eq!(d.steer(0.63, 0.5, Side::Left), Some([1.0, 0.4]));
        assert_eq!(d.steer(0.37, 0.3, Side::Right), Some([-1.0, 0.4]));
    }

    #[test]
    fn close_to_the_near_face_steps_purely_sideways() {
        let d = square();
        assert_eq!(d.steer(0.5, 0.38, Side::Right), Some([1.0, 0.0]));
    }
}
