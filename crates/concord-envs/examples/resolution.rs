//! The acceptance sweep of the default (joint) resolution: six families of generated
//! demonstration sets, each cleaned with `OptionClassConfig::default()` and no declared
//! ranges or velocities, judged by the conflict metric; and behavioural cloning on the
//! Obstacle2D benchmark-size sets, raw against cleaned, with continuous and rounded actions.
//!
//! ```text
//! cargo run --release -p concord-envs --example resolution -- [tuning|evaluation] [SETS] [bc [one-sided]]
//! cargo run --release -p concord-envs --example resolution -- time
//! ```
//!
//! `KEY=VALUE` arguments override the joint settings (`reach`, `opposition`, `moving`,
//! `max_gap`, `rounds`, `fork`, `fork_cosine`, `horizon`; for tuning sweeps) and
//! `only=TEXT` runs the families whose name contains `TEXT`. `time` times one single pass
//! over ~2,000 rows, thesis rule and joint.
//!
//! Seeds (docs/options.md): tuning sets are 1001..=1020, evaluation sets 1..=20 (1-5 are
//! the benchmark suite's). Defaults are chosen on tuning sets only. `SETS` (default 20)
//! runs the first sets of the split. Families: Obstacle2D with 20 and with 500
//! demonstrations, Obstacle2D with 7 extra state features and 5 extra action dimensions
//! (smooth functions of the state: arm joint angles, a gripper command), Reach3D, and Fork
//! (the `reaching` kind: shared forward motion, lateral branches; see [`fork`]), and Fork
//! among agreeing joints (the same with 4-9 more joints both branches move alike; see
//! [`agreeing_joints`]). Each
//! set varies its generator with its seed: action noise 0.02/0.05/0.08, demonstrator speed
//! 1/0.85/0.7, starts over `[0.4, 0.6]` or `[0.35, 0.65]`; sides are drawn per trajectory.
//! A set succeeds when no converging opposite pair is left, no row is invented, stalled
//! rows are at most 2% of the conflict set and changes outside it at most 25% of it.
//! `bc` adds, per set of Obstacle2D with 20 demonstrations, the successes of 25 rollouts of
//! a clone (default budget) trained raw and cleaned, on the continuous world and with the
//! clone's actions rounded to {-1, 0, 1} (the discrete world). `one-sided` makes every BC
//! demonstrator pass on the right: nothing conflicts, so the table shows what a clone of
//! each set's demonstrators can do at best.

use std::process::ExitCode;

use concord_data::progress::Silent;
use concord_data::{Dataset, Matrix};
use concord_envs::{
    ActionKind, BcConfig, Demonstrator, DemonstratorConfig, Env, EnvError, EnvSpec, Expert,
    Obstacle2D, Obstacle2DConfig, Reach3D, Reach3DConfig, Side, behavioural_cloning, conflict_rule,
    evaluate, generate_dataset,
};
use concord_options::{
    JointParams, OptionClassConfig, PairRule, Resolution, correction_outcome, mean_step_length,
    option_classes,
};

/// Seeds of evaluation rollouts: every clone faces the same starts.
const ROLLOUT_SEED: u64 = 100;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let tuning = args.iter().any(|a| a == "tuning");
    let bc = args.iter().any(|a| a == "bc");
    let one_sided = args.iter().any(|a| a == "one-sided");
    if args.iter().any(|a| a == "time") {
        return match time_single_pass() {
            Ok(()) => ExitCode::SUCCESS,
            Err(err) => {
                eprintln!("resolution: {err}");
                ExitCode::FAILURE
            }
        };
    }
    let sets = args
        .iter()
        .find_map(|a| a.parse::<u64>().ok())
        .unwrap_or(20);
    let mut params = JointParams::default();
    let mut only = None;
    for arg in &args {
        let Some((key, value)) = arg.split_once('=') else {
            continue;
        };
        let number = value.parse::<f64>().unwrap_or(f64::NAN);
        match key {
            "reach" => params.reach = number,
            "opposition" => params.opposition = number,
            "moving" => params.moving = number,
            "max_gap" => params.max_gap = number as u32,
            "rounds" => params.rounds = number as usize,
            "fork" => params.fork = number,
            "fork_cosine" => params.fork_cosine = number,
            "horizon" => params.horizon = number as u32,
            "only" => only = Some(value.to_owned()),
            _ => {
                eprintln!("resolution: unknown setting {key}");
                return ExitCode::from(2);
            }
        }
    }
    let config = OptionClassConfig {
        resolution: Resolution::Joint(params),
        ..OptionClassConfig::default()
    };
    match run(
        &config,
        only.as_deref(),
        tuning,
        sets,
        bc.then_some(one_sided),
    ) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(err) => {
            eprintln!("resolution: {err}");
            ExitCode::FAILURE
        }
    }
}

/// One single-run pass over about 2,000 Obstacle2D rows (the data of `cargo xtask bench
/// options`: SPEC demonstrators, seed 1), with the thesis' rule (the default before the joint
/// resolution) and with the joint default, timed in the same run.
fn time_single_pass() -> Result<(), Box<dyn std::error::Error>> {
    let env = Obstacle2D::new(Obstacle2DConfig::default())?;
    let data = generate_dataset(
        &env,
        &env.demonstrator(DemonstratorConfig::default())?,
        42,
        1,
    )?;
    for (name, resolution) in [
        ("thesis", Resolution::Thesis),
        ("joint", Resolution::default()),
    ] {
        let config = OptionClassConfig {
            resolution,
            ..OptionClassConfig::default()
        };
        let start = std::time::Instant::now();
        let cleaned = option_classes(&data, &config, &Silent)?;
        println!(
            "{name}: {} rows, {:.3} s, {} classes, {} changes",
            data.len(),
            start.elapsed().as_secs_f64(),
            cleaned.report.classes.len(),
            cleaned.report.changes.len()
        );
    }
    Ok(())
}

/// The seeds of a split.
fn seeds(tuning: bool, sets: u64) -> Vec<u64> {
    let first = if tuning { 1001 } else { 1 };
    (first..first + sets).collect()
}

fn run(
    config: &OptionClassConfig,
    only: Option<&str>,
    tuning: bool,
    sets: u64,
    bc: Option<bool>,
) -> Result<bool, Box<dyn std::error::Error>> {
    let split = if tuning { "tuning" } else { "evaluation" };
    println!(
        "{:?}, {split} sets {:?}",
        config.resolution,
        seeds(tuning, sets)
    );
    let mut all = true;
    for family in Family::ALL {
        if only.is_some_and(|o| !family.name().contains(o)) {
            continue;
        }
        let mut ok = 0;
        let mut lines = Vec::new();
        for &seed in &seeds(tuning, sets) {
            let (data, rule) = family.generate(seed)?;
            let cleaned = option_classes(&data, config, &Silent)?;
            let verdict = judge(&data, &cleaned.data, &rule)?;
            ok += usize::from(verdict.success);
            if !verdict.success {
                let report = &cleaned.report;
                let channel = &report.channels[0];
                lines.push(format!(
                    "  set {seed}: {}; {} classes, {} conflict rows + {} grown, {} stretches, {} rows rewritten",
                    verdict.describe(),
                    report.classes.len(),
                    channel.selected,
                    channel.hysteresis_added,
                    report.stretches.len(),
                    report.stretches.iter().map(|s| s.rewritten).sum::<usize>()
                ));
            }
        }
        let passed = ok * 20 >= 19 * seeds(tuning, sets).len();
        all &= passed;
        println!(
            "{:<34} {ok}/{} {}",
            family.name(),
            seeds(tuning, sets).len(),
            if passed { "pass" } else { "FAIL" }
        );
        lines.iter().for_each(|l| println!("{l}"));
    }
    if let Some(one_sided) = bc {
        all &= bc_table(config, tuning, sets, one_sided)?;
    }
    Ok(all)
}

/// A generated family of demonstration sets.
#[derive(Clone, Copy)]
enum Family {
    Obstacle20,
    Obstacle500,
    ObstacleWide,
    Reach,
    Fork,
    ForkAgreeing,
}

impl Family {
    const ALL: [Family; 6] = [
        Family::Obstacle20,
        Family::Obstacle500,
        Family::ObstacleWide,
        Family::Reach,
        Family::Fork,
        Family::ForkAgreeing,
    ];

    fn name(self) -> &'static str {
        match self {
            Family::Obstacle20 => "Obstacle2D, 20 demonstrations",
            Family::Obstacle500 => "Obstacle2D, 500 demonstrations",
            Family::ObstacleWide => "Obstacle2D, 9-D states, 7-D actions",
            Family::Reach => "Reach3D, 20 demonstrations",
            Family::Fork => "Fork (reaching), 2-D or 9-D/7-D",
            Family::ForkAgreeing => "Fork among agreeing joints",
        }
    }

    fn generate(self, seed: u64) -> Result<(Dataset, PairRule), Box<dyn std::error::Error>> {
        let variant = Variant::of(seed);
        Ok(match self {
            Family::Obstacle20 | Family::Obstacle500 => {
                let n = if matches!(self, Family::Obstacle20) {
                    20
                } else {
                    500
                };
                let (env, data) = obstacle(variant, n, seed, ActionKind::Continuous)?;
                let rule = conflict_rule(env.spec(), &data)?;
                (data, rule)
            }
            Family::ObstacleWide => {
                let (_, data) = obstacle(variant, 20, seed, ActionKind::Continuous)?;
                let wide = widen(&data)?;
                let mut velocity = vec![Some(0), Some(1)];
                velocity.resize(wide.action_dim(), None);
                let rule = PairRule::new(1.5 * mean_step_length(&wide)?, velocity);
                (wide, rule)
            }
            Family::Reach => {
                let env = Reach3D::new(Reach3DConfig::default())?;
                let demonstrator = Demonstrator::new(
                    Paced {
                        inner: env
                            .demonstrator(DemonstratorConfig::default())?
                            .expert()
                            .clone(),
                        speed: variant.speed,
                    },
                    variant.demonstrator(),
                )?;
                let data = generate_dataset(&env, &demonstrator, 20, seed)?;
                let rule = conflict_rule(env.spec(), &data)?;
                (data, rule)
            }
            Family::Fork | Family::ForkAgreeing => {
                let data = fork(seed)?;
                let data = match self {
                    Family::ForkAgreeing => agreeing_joints(&data, seed)?,
                    _ if (seed / 2).is_multiple_of(2) => data,
                    _ => widen(&data)?,
                };
                let mut velocity = vec![Some(0), Some(1)];
                velocity.resize(data.action_dim(), None);
                let rule = PairRule::new(1.5 * mean_step_length(&data)?, velocity);
                (data, rule)
            }
        })
    }
}

/// How one set's generator differs from the SPEC's.
#[derive(Clone, Copy)]
struct Variant {
    noise: f64,
    speed: f64,
    start_x: [f64; 2],
    /// Every demonstrator passes on the right.
    one_sided: bool,
}

impl Variant {
    fn of(seed: u64) -> Self {
        Self {
            noise: [0.02, 0.05, 0.08][(seed % 3) as usize],
            speed: [1.0, 0.85, 0.7][((seed / 3) % 3) as usize],
            start_x: if seed.is_multiple_of(2) {
                [0.4, 0.6]
            } else {
                [0.35, 0.65]
            },
            one_sided: false,
        }
    }

    fn demonstrator(self) -> DemonstratorConfig {
        let sides = if self.one_sided {
            DemonstratorConfig::fixed(Side::Right)
        } else {
            DemonstratorConfig::default()
        };
        DemonstratorConfig {
            action_noise: self.noise,
            ..sides
        }
    }
}

/// An expert that moves at a fraction of its usual speed.
#[derive(Clone)]
struct Paced<X> {
    inner: X,
    speed: f64,
}

impl<X: Expert> Expert for Paced<X> {
    fn spec(&self) -> &EnvSpec {
        self.inner.spec()
    }

    fn action(&self, state: &[f64], side: Side) -> Vec<f64> {
        let mut action = self.inner.action(state, side);
        action.iter_mut().for_each(|a| *a *= self.speed);
        action
    }
}

fn obstacle(
    variant: Variant,
    n: usize,
    seed: u64,
    kind: ActionKind,
) -> Result<(Obstacle2D, Dataset), EnvError> {
    let env = Obstacle2D::new(Obstacle2DConfig {
        start_x: variant.start_x,
        action_kind: kind,
        ..Obstacle2DConfig::default()
    })?;
    let demonstrator = Demonstrator::new(
        Paced {
            inner: env
                .demonstrator(DemonstratorConfig::default())?
                .expert()
                .clone(),
            speed: variant.speed,
        },
        variant.demonstrator(),
    )?;
    let data = generate_dataset(&env, &demonstrator, n, seed)?;
    Ok((env, data))
}

/// Fork demonstrations (the `reaching` kind of `cargo xtask bench pipeline`): every
/// demonstrator moves forward (`+y`) at a shared speed, and from `y = 0.3` to `y = 0.65`
/// passes an obstacle ahead on the left or the right (a coin per trajectory) by steering
/// sideways while still moving forward, then goes straight on to `y = 0.95`. The two
/// branches share their forward motion (cosine of `(±l, f)` between 0.2 and 0.6): a policy
/// that averages them drives straight into the obstacle. By seed: 20 or 50 demonstrators,
/// forward speed 0.8/0.9/1.0, lateral 0.55/0.6/0.65/0.7 (above 0.5, so the judge's
/// per-dimension pairs count it), action noise 0.02/0.05, starts over `x` in `[0.4, 0.6]`;
/// `2-D` states and actions, or widened to 9-D/7-D ([`widen`]) on every other pair of seeds.
fn fork(seed: u64) -> Result<Dataset, Box<dyn std::error::Error>> {
    use rand::{RngExt, SeedableRng, rngs::ChaCha8Rng};
    use rand_distr::{Distribution, Normal};
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xf0_4c);
    let demonstrators = [20, 50][((seed / 4) % 2) as usize];
    let forward: f64 = [0.8, 0.9, 1.0][((seed / 3) % 3) as usize];
    let lateral: f64 = [0.55, 0.6, 0.65, 0.7][(seed % 4) as usize];
    let noise: Normal<f64> = Normal::new(0.0, [0.02, 0.05][(seed % 2) as usize])?;
    let (mut states, mut actions, mut trajectory, mut step) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for t in 0..demonstrators {
        let side = if rng.random_range(0..2) == 0 {
            1.0
        } else {
            -1.0
        };
        let (mut x, mut y): (f64, f64) = (rng.random_range(0.4..0.6), rng.random_range(0.02..0.06));
        let mut k = 0u32;
        while y < 0.95 && k < 200 {
            let lat: f64 = if (0.3..0.65).contains(&y) {
                side * lateral
            } else {
                0.0
            };
            let a = [
                (lat + noise.sample(&mut rng)).clamp(-1.0, 1.0),
                (forward + noise.sample(&mut rng)).clamp(-1.0, 1.0),
            ];
            states.extend_from_slice(&[x, y]);
            actions.extend_from_slice(&a);
            trajectory.push(t as u32);
            step.push(k);
            x += 0.02 * a[0];
            y += 0.02 * a[1];
            k += 1;
        }
    }
    let n = trajectory.len();
    Ok(
        Dataset::builder(Matrix::new(n, 2, states)?, Matrix::new(n, 2, actions)?)
            .trajectory(trajectory)
            .step(step)
            .state_names(vec!["x".into(), "y".into()])
            .action_names(vec!["a_x".into(), "a_y".into()])
            .build()?,
    )
}

/// Fork demonstrations ([`fork`]) whose arm has more joints that every demonstrator moves
/// the same way on both branches, as a 7-DoF arm's other joints do while its end steers
/// left or right (the bench's `reaching` kind): the conflict is confined to the lateral
/// dimension while the others agree, and the whole motions' cosine rises with the agreeing
/// joints. By seed: 4, 6 or 9 more joints (states `q2..`, each moved by its action,
/// `q += 0.02 a`), a shared speed of 0.5/0.7/0.9 scaled per joint by a factor in
/// `[0.8, 1.2]` drawn once per set, action noise 0.03, starts in `[0, 0.1]` per trajectory.
fn agreeing_joints(data: &Dataset, seed: u64) -> Result<Dataset, Box<dyn std::error::Error>> {
    use rand::{RngExt, SeedableRng, rngs::ChaCha8Rng};
    use rand_distr::{Distribution, Normal};
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xa9_ee);
    let joints = [4, 6, 9][(seed % 3) as usize];
    let base: f64 = [0.5, 0.7, 0.9][((seed / 3) % 3) as usize];
    let speed: Vec<f64> = (0..joints)
        .map(|_| base * rng.random_range(0.8..1.2))
        .collect();
    let noise: Normal<f64> = Normal::new(0.0, 0.03)?;
    let (states_in, actions_in) = (data.states(), data.actions());
    let (mut states, mut actions) = (Vec::new(), Vec::new());
    let mut q = vec![0.0; joints];
    for r in 0..data.len() {
        if r == 0 || data.trajectory()[r] != data.trajectory()[r - 1] {
            q.iter_mut().for_each(|v| *v = rng.random_range(0.0..0.1));
        }
        states.extend_from_slice(states_in.row(r));
        states.extend_from_slice(&q);
        actions.extend_from_slice(actions_in.row(r));
        for (v, s) in q.iter_mut().zip(&speed) {
            let a = (s + noise.sample(&mut rng)).clamp(-1.0, 1.0);
            actions.push(a);
            *v += 0.02 * a;
        }
    }
    let names = |first: [&str; 2], prefix: &str| -> Vec<String> {
        let mut v: Vec<String> = first.iter().map(|s| (*s).to_owned()).collect();
        v.extend((0..joints).map(|k| format!("{prefix}{}", k + 2)));
        v
    };
    Ok(Dataset::builder(
        Matrix::new(data.len(), 2 + joints, states)?,
        Matrix::new(data.len(), 2 + joints, actions)?,
    )
    .trajectory(data.trajectory().to_vec())
    .step(data.step().to_vec())
    .state_names(names(["x", "y"], "q"))
    .action_names(names(["a_x", "a_y"], "a_q"))
    .build()?)
}

/// Obstacle2D data with seven more state features and five more action dimensions, all
/// smooth functions of the position: a two-link arm's joint angles reaching `(x, y)` from
/// below the arena, their sines and cosines and products, and as actions the joint-angle
/// targets, a gripper command that closes above the obstacle, and two wrist angles.
fn widen(data: &Dataset) -> Result<Dataset, Box<dyn std::error::Error>> {
    const LINK: f64 = 0.8;
    let (mut states, mut actions) = (Vec::new(), Vec::new());
    for r in 0..data.len() {
        let (x, y) = (data.states().get(r, 0), data.states().get(r, 1));
        let (dx, dy) = (x - 0.5, y + 0.2);
        let reach = (dx * dx + dy * dy).sqrt();
        let elbow = ((reach * reach - 2.0 * LINK * LINK) / (2.0 * LINK * LINK))
            .clamp(-1.0, 1.0)
            .acos();
        let shoulder = dy.atan2(dx) - (LINK * elbow.sin()).atan2(LINK + LINK * elbow.cos());
        states.extend_from_slice(&[
            x,
            y,
            shoulder,
            elbow,
            shoulder.sin(),
            elbow.cos(),
            x * y,
            x * x,
            (2.0 * y).sin(),
        ]);
        let a = data.actions().row(r);
        actions.extend_from_slice(&[
            a[0],
            a[1],
            shoulder,
            elbow,
            (4.0 * (y - 0.7)).tanh(),
            0.4 * (3.0 * x + 2.0 * y).sin(),
            0.3 * (4.0 * y).cos(),
        ]);
    }
    let names = |prefix: &str, first: &[&str], n: usize| -> Vec<String> {
        let mut v: Vec<String> = first.iter().map(|s| (*s).to_owned()).collect();
        v.extend((first.len()..n).map(|i| format!("{prefix}{i}")));
        v
    };
    Ok(Dataset::builder(
        Matrix::new(data.len(), 9, states)?,
        Matrix::new(data.len(), 7, actions)?,
    )
    .trajectory(data.trajectory().to_vec())
    .step(data.step().to_vec())
    .state_names(names("f", &["x", "y"], 9))
    .action_names(names("u", &["a_x", "a_y"], 7))
    .build()?)
}

/// The verdict on one cleaned set.
struct Verdict {
    /// Per action dimension: conflict set, values changed, changed outside the set.
    per_dimension: Vec<(usize, usize, usize)>,
    conflict_set: usize,
    remaining: usize,
    overcorrected: usize,
    invented: usize,
    stalled: usize,
    success: bool,
}

impl Verdict {
    fn describe(&self) -> String {
        format!(
            "|O| {} remaining {} overcorrected {} invented {} stalled {} (|O|, changed, outside per dimension {:?})",
            self.conflict_set,
            self.remaining,
            self.overcorrected,
            self.invented,
            self.stalled,
            self.per_dimension
        )
    }
}

/// The success rule of issue 13, as `correction_outcome` judges it: no counted pair left, no
/// invented row, stalled rows at most 2% and changes outside the conflict set at most 25% of
/// it.
fn judge(
    original: &Dataset,
    cleaned: &Dataset,
    rule: &PairRule,
) -> Result<Verdict, Box<dyn std::error::Error>> {
    let outcome = correction_outcome(original, cleaned, rule)?;
    Ok(Verdict {
        per_dimension: outcome
            .dimensions
            .iter()
            .map(|d| (d.conflict_set, d.changed, d.overcorrected))
            .collect(),
        conflict_set: outcome.conflict_set,
        remaining: outcome.remaining,
        overcorrected: outcome.overcorrected,
        invented: outcome.invented,
        stalled: outcome.stalled,
        success: outcome.success,
    })
}

/// Raw against cleaned clones on the Obstacle2D sets of 20 demonstrations (all passing on
/// the right when `one_sided`).
fn bc_table(
    config: &OptionClassConfig,
    tuning: bool,
    sets: u64,
    one_sided: bool,
) -> Result<bool, Box<dyn std::error::Error>> {
    let bc = BcConfig::default();
    println!(
        "BC ({} epochs), successes of 25: raw -> cleaned, continuous | rounded",
        bc.epochs
    );
    let mut all = true;
    for &seed in &seeds(tuning, sets) {
        let variant = Variant {
            one_sided,
            ..Variant::of(seed)
        };
        let (env, data) = obstacle(variant, 20, seed, ActionKind::Continuous)?;
        let rounded = Obstacle2D::new(Obstacle2DConfig {
            action_kind: ActionKind::Discrete,
            ..*env.config()
        })?;
        let cleaned = option_classes(&data, config, &Silent)?.data;
        let raw_policy = behavioural_cloning(&data, &bc, seed)?;
        let clean_policy = behavioural_cloning(&cleaned, &bc, seed)?;
        let mut cells = Vec::new();
        for world in [&env, &rounded] {
            let raw = evaluate(&raw_policy, world, 25, ROLLOUT_SEED)?.successes;
            let clean = evaluate(&clean_policy, world, 25, ROLLOUT_SEED)?.successes;
            all &= clean >= 24 && clean > raw;
            cells.push(format!("{raw:>2} -> {clean:>2}"));
        }
        println!("  set {seed:>4}: {}", cells.join(" | "));
    }
    Ok(all)
}
