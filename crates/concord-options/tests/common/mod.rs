//! A small Obstacle2D-like generator: demonstrators walk up a unit arena, sidestep a central
//! square obstacle to a side chosen per trajectory, then walk up again.

#![allow(dead_code)]

use concord_data::{ActionSpace, Dataset, Matrix};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};

/// Step length of the walk.
pub const STEP: f64 = 0.02;

/// `n` trajectories; the side is random per trajectory, or always `side` when given.
pub fn obstacle_demos(n: u32, seed: u64, side: Option<f64>) -> Dataset {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut states, mut actions, mut traj, mut steps) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for t in 0..n {
        let dir = side.unwrap_or(if rng.random_bool(0.5) { 1.0 } else { -1.0 });
        let (mut x, mut y): (f64, f64) = (rng.random_range(0.4..0.6), 0.05);
        let mut s = 0u32;
        while y < 0.95 && s < 200 {
            let blocked = y > 0.26 && y < 0.62 && (x - 0.5).abs() < 0.14;
            let (ax, ay): (f64, f64) = if blocked && y < 0.4 {
                (dir, 0.0)
            } else {
                (0.0, 1.0)
            };
            let noise = |rng: &mut ChaCha8Rng| rng.random_range(-0.05..0.05);
            let ax = (ax + noise(&mut rng)).clamp(-1.0, 1.0);
            let ay = (ay + noise(&mut rng)).clamp(-1.0, 1.0);
            states.push([x, y]);
            actions.push([ax, ay]);
            traj.push(t);
            steps.push(s);
            x += STEP * ax;
            y += STEP * ay;
            s += 1;
        }
    }
    Dataset::builder(
        Matrix::from_rows(&states).unwrap(),
        Matrix::from_rows(&actions).unwrap(),
    )
    .trajectory(traj)
    .step(steps)
    .state_names(vec!["x".into(), "y".into()])
    .action_names(vec!["a_x".into(), "a_y".into()])
    .action_space(ActionSpace::uniform_continuous(2, -1.0, 1.0).unwrap())
    .build()
    .unwrap()
}
