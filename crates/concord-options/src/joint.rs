//! Joint, trajectory-coherent, range-free resolution (the default; `docs/options.md`).
//!
//! 1. **Motion.** Every row's action is mapped to the state change it causes, by a ridge
//!    regression of the next normalised state's change on the standardised joint action,
//!    fitted over consecutive steps of the trajectories. The map is linear in the action,
//!    so a rewritten action moves the way its demonstrator's did: the same test judges the
//!    original and the corrected data.
//! 2. **Conflict.** Two rows of different trajectories within `reach` mean step lengths of
//!    each other (normalised states) conflict when both move (at least `moving` times the
//!    median motion), their motions oppose (cosine at most `-opposition`) and they converge
//!    (in the components where their motions oppose, the relative motion closes the gap
//!    between them), so a policy that averages them is pulled to the middle and stalls.
//!    Scale-free: every bar is a ratio of the data's own motions and step lengths, no
//!    declared range is read.
//!    Two rows also conflict when they **fork**: their motions differ without opposing
//!    (cosine at most `fork_cosine`, above `-opposition`), they cross (their relative motion
//!    closes the gap), each keeps its motion over its next steps (a branch, not the last
//!    step before a turn), and their trajectories part: within `horizon` steps each one's
//!    path leaves the other's by more than `fork` radii. A policy that averages them goes
//!    between the branches, where no demonstrator went.
//! 3. **Classes.** Conflicting rows, and conflicting rows within `reach` of each other, form
//!    one option class per connected region.
//! 4. **Options.** Each trajectory's rows in a class form stretches (contiguous steps, gaps
//!    of at most `max_gap` filled); stretches that move the same way (positive cosine of
//!    their mean motions) are one option. A class without a head-on pair (a fork's) is
//!    grouped, voted and rewritten on the motions *across* its mean flow, which its branches
//!    share; in later rounds a row such a class rewrote skips the path tests (its recorded
//!    future is the losing branch's, no longer where it goes).
//! 5. **Vote.** The option shown by the most trajectories in and around the class (rows
//!    within `reach` that move its way count for it) wins; ties go to more rows, then to the
//!    option found first.
//! 6. **Rewrite.** In every other option's stretch, each row that opposes the winner takes
//!    the whole joint action of a row within twice the conflict radius that moves the
//!    winner's way and reverses the row's own motion: the one differing in the fewest
//!    dimensions beyond the data's noise, then the nearest. A value already within the
//!    data's noise of that action (per dimension: the larger of a quarter of its standard
//!    deviation and its median change between consecutive steps) keeps its own noise.
//! 7. **Settle.** A row with no such source keeps its action (it is *stuck*); a row that
//!    would then meet it head on follows its way instead (its own original action if that
//!    already does, else the likest demonstrated one within twice the radius that does), and
//!    so on outwards. The winner's region ends in a cut the data shows, not in pairs no
//!    rewrite can resolve; rows taken from the winner to the stuck option are stretches too.
//! 8. **Growth.** Conflicts are measured again on the rewritten data; the rows still in
//!    conflict join (and merge) their classes, and steps 4-7 run again from the original
//!    actions, until no conflict is left, nothing new joins, or `rounds` rounds ran.

use concord_cluster::KdTree;
use concord_data::{Dataset, Matrix};
use rayon::prelude::*;

use crate::label::LabelReason;
use crate::metrics::median;
use crate::report::{BehaviourOption, Change, HistogramBin, OptionClass, ScoreStats, Stretch};
use crate::{JointParams, OptionsError};

/// What one joint pass found, over the rows of the (canonically ordered) dataset it saw.
pub(crate) struct JointResolution {
    /// The corrected actions.
    pub actions: Matrix,
    /// The option classes, with their options and winners.
    pub classes: Vec<OptionClass>,
    /// Every changed value.
    pub changes: Vec<Change>,
    /// The relabelled stretches.
    pub stretches: Vec<Stretch>,
    /// Per row, its conflicting partners in the original data.
    pub partners: Vec<usize>,
    /// Rows in conflict in the original data, ascending.
    pub seeds: Vec<usize>,
    /// Rows of every class, ascending.
    pub members: Vec<usize>,
    /// The conflict radius on normalised states.
    pub radius: f64,
    /// Rows that joined in growth rounds.
    pub grown: usize,
}

/// Runs the joint resolution over `data`.
pub(crate) fn resolve(
    data: &Dataset,
    states: &Matrix,
    tree: &KdTree,
    params: &JointParams,
    histogram: impl Fn(&[usize], usize) -> Vec<HistogramBin>,
) -> Result<JointResolution, OptionsError> {
    let world = World::new(data, states, tree, params)?;
    let n = data.len();
    let original = data.actions();
    let mut in_class = vec![false; n];
    let mut sets = UnionFind::new(n);
    let mut current = original.clone();
    let mut plan = Plan::default();
    let mut partners = vec![0usize; n];
    let mut seeds = Vec::new();
    let mut grown = 0;
    // Rows of pairs that meet head on (the others' pairs are forks).
    let mut met = vec![false; n];
    let mut search: Option<Search> = None;
    for round in 0..params.rounds {
        let found = world.conflicts(&current, &plan.forked, search.as_ref())?;
        let pairs: Vec<(usize, usize)> = found.pairs.iter().map(|&(i, j, _)| (i, j)).collect();
        for &(i, j, head_on) in &found.pairs {
            if head_on {
                met[i] = true;
                met[j] = true;
            }
        }
        search = Some(found);
        if round == 0 {
            for &(i, j) in &pairs {
                partners[i] += 1;
                partners[j] += 1;
            }
            seeds = (0..n).filter(|&r| partners[r] > 0).collect();
        }
        let mut fresh = Vec::new();
        let mut grew = false;
        for &(i, j) in &pairs {
            for r in [i, j] {
                if !in_class[r] {
                    in_class[r] = true;
                    fresh.push(r);
                }
            }
            grew |= sets.union(i, j);
        }
        // One region, one class: conflicting rows near each other belong together even
        // where no pair links them directly. The neighbours are found in parallel, a chunk
        // of rows at a time (bounded memory); the sets they join do not depend on the order
        // of the unions.
        for chunk in fresh.chunks(1024) {
            let near: Vec<Vec<usize>> = chunk
                .par_iter()
                .map(|&r| {
                    let mut rows = Vec::new();
                    tree.visit_within(states.row(r), world.radius, |nb| {
                        if in_class[nb.row] {
                            rows.push(nb.row);
                        }
                    })?;
                    Ok(rows)
                })
                .collect::<Result<_, OptionsError>>()?;
            for (&r, near) in chunk.iter().zip(near) {
                for j in near {
                    sets.union(r, j);
                }
            }
        }
        if round > 0 {
            grown += fresh.len();
        }
        if !grew && fresh.is_empty() {
            break;
        }
        plan = world.plan(&mut sets, &in_class, &met)?;
        current = world.settle(&mut plan)?;
    }
    for stretch in &mut plan.stretches {
        stretch.rewritten = stretch
            .rows
            .iter()
            .filter(|&&r| current.row(r) != original.row(r))
            .count();
    }
    let names = data.action_names();
    let mut changes = Vec::new();
    let mut classes = Vec::new();
    let max_partners = partners.iter().copied().max().unwrap_or(0).max(1) as f64;
    for (id, class) in plan.classes.iter().enumerate() {
        for &r in &class.rows {
            for (k, name) in names.iter().enumerate() {
                let (old, new) = (original.get(r, k), current.get(r, k));
                if old != new {
                    changes.push(Change {
                        row: r,
                        original_row: data.original_row()[r],
                        trajectory: data.trajectory()[r],
                        dimension: k,
                        name: name.clone(),
                        old,
                        new,
                        class: id,
                    });
                }
            }
        }
        let mut trajectories: Vec<u32> = class.rows.iter().map(|&r| data.trajectory()[r]).collect();
        trajectories.sort_unstable();
        trajectories.dedup();
        let winner = &class.options[class.winner];
        let rejected = class
            .options
            .iter()
            .filter(|o| o.id != class.winner)
            .max_by_key(|o| (o.support, o.rows, usize::MAX - o.id))
            .map(|o| o.mean_action.clone());
        classes.push(OptionClass {
            id,
            dimensions: names.to_vec(),
            original_rows: class.rows.iter().map(|&r| data.original_row()[r]).collect(),
            rows: class.rows.clone(),
            trajectories,
            fringe_rows: class.fill,
            histogram: (0..names.len())
                .map(|k| histogram(&class.rows, k))
                .collect(),
            label: winner.mean_action.clone(),
            rejected,
            reason: LabelReason::Vote {
                support: winner.support,
                trajectories: winner.trajectories.len(),
                options: class.options.len(),
            },
            scores: ScoreStats::of(
                class
                    .rows
                    .iter()
                    .map(|&r| partners[r] as f64 / max_partners),
            ),
            options: class.options.clone(),
            winner: Some(class.winner),
        });
    }
    changes.sort_by_key(|c| (c.row, c.dimension));
    let mut members: Vec<usize> = plan.classes.iter().flat_map(|c| c.rows.clone()).collect();
    members.sort_unstable();
    Ok(JointResolution {
        actions: current,
        classes,
        changes,
        stretches: plan.stretches,
        partners,
        seeds,
        members,
        radius: world.radius,
        grown,
    })
}

/// The data's own scales and the motion model, fixed for the whole pass.
struct World<'a> {
    data: &'a Dataset,
    states: &'a Matrix,
    tree: &'a KdTree,
    params: &'a JointParams,
    /// Per row, its trajectory's rows in step order and its place there.
    place: Vec<(usize, usize)>,
    trajectories: Vec<Vec<usize>>,
    /// Standardisation of each action column: mean and 1/std (0 for a constant column).
    centre: Vec<f64>,
    inverse_spread: Vec<f64>,
    /// The motion map: `(action_dim + 1) x motion_dim`, row-major; `None` without
    /// consecutive steps (the standardised action is its own motion).
    map: Option<Vec<f64>>,
    motion_dim: usize,
    /// Conflict radius on normalised states.
    radius: f64,
    /// A row moves when its motion's norm reaches this.
    moving: f64,
    /// Per action dimension, the data's noise scale.
    tolerance: Vec<f64>,
}

impl<'a> World<'a> {
    fn new(
        data: &'a Dataset,
        states: &'a Matrix,
        tree: &'a KdTree,
        params: &'a JointParams,
    ) -> Result<Self, OptionsError> {
        let (n, p) = (data.len(), data.action_dim());
        let mut trajectories: Vec<Vec<usize>> = data
            .trajectory_rows()
            .into_iter()
            .map(|(_, mut rows)| {
                rows.sort_by_key(|&r| (data.step()[r], r));
                rows
            })
            .collect();
        trajectories.sort_by_key(|rows| rows[0]);
        let mut place = vec![(0, 0); n];
        for (t, rows) in trajectories.iter().enumerate() {
            for (i, &r) in rows.iter().enumerate() {
                place[r] = (t, i);
            }
        }
        let actions = data.actions();
        let (mut centre, mut inverse_spread) = (vec![0.0; p], vec![0.0; p]);
        for k in 0..p {
            let mean = actions.column(k).sum::<f64>() / n as f64;
            let var = actions.column(k).map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64;
            centre[k] = mean;
            inverse_spread[k] = if var > 0.0 { 1.0 / var.sqrt() } else { 0.0 };
        }
        let steps: Vec<(usize, usize)> = trajectories
            .iter()
            .flat_map(|rows| rows.windows(2).map(|w| (w[0], w[1])))
            .collect();
        let mut world = Self {
            data,
            states,
            tree,
            params,
            place,
            trajectories,
            centre,
            inverse_spread,
            map: None,
            motion_dim: p,
            radius: 0.0,
            moving: 0.0,
            tolerance: vec![0.0; p],
        };
        let step_length = if steps.is_empty() {
            tree.mean_nn_distance()?
        } else {
            world.map = Some(world.fit_motion(&steps));
            world.motion_dim = data.state_dim();
            steps
                .iter()
                .map(|&(a, b)| distance(states.row(a), states.row(b)))
                .sum::<f64>()
                / steps.len() as f64
        };
        world.radius = params.reach * step_length;
        let norms: Vec<f64> = (0..n)
            .map(|r| norm(&world.motion(actions.row(r))))
            .collect();
        world.moving = params.moving * median(norms);
        world.tolerance = (0..p)
            .map(|k| {
                let changes = steps
                    .iter()
                    .map(|&(a, b)| (actions.get(a, k) - actions.get(b, k)).abs())
                    .collect();
                (0.25 / world.inverse_spread[k].max(f64::MIN_POSITIVE)).max(median(changes))
            })
            .map(|t| if t.is_finite() { t } else { 0.0 })
            .collect();
        Ok(world)
    }

    /// Ridge regression of the normalised state change on `[standardised action, 1]`.
    fn fit_motion(&self, steps: &[(usize, usize)]) -> Vec<f64> {
        let (p, d) = (self.data.action_dim() + 1, self.data.state_dim());
        let mut gram = vec![0.0; p * p];
        let mut cross = vec![0.0; p * d];
        let mut x = vec![0.0; p];
        for &(a, b) in steps {
            self.features(self.data.actions().row(a), &mut x);
            for i in 0..p {
                for j in 0..p {
                    gram[i * p + j] += x[i] * x[j];
                }
                for c in 0..d {
                    cross[i * d + c] += x[i] * (self.states.get(b, c) - self.states.get(a, c));
                }
            }
        }
        // A small ridge keeps collinear action columns (one-hot, functions of each other)
        // from making the system singular; it is relative to the data's own scale.
        let ridge = 1e-6 * steps.len() as f64;
        for i in 0..p {
            gram[i * p + i] += ridge;
        }
        solve_spd(&mut gram, &mut cross, p, d);
        cross
    }

    fn features(&self, action: &[f64], out: &mut [f64]) {
        for (k, &v) in action.iter().enumerate() {
            out[k] = (v - self.centre[k]) * self.inverse_spread[k];
        }
        out[action.len()] = 1.0;
    }

    /// The state change `action` causes (normalised states), or the standardised action.
    fn motion(&self, action: &[f64]) -> Vec<f64> {
        let p = action.len() + 1;
        let mut x = vec![0.0; p];
        self.features(action, &mut x);
        match &self.map {
            None => x[..action.len()].to_vec(),
            Some(map) => {
                let d = self.motion_dim;
                (0..d)
                    .map(|c| (0..p).map(|i| x[i] * map[i * d + c]).sum())
                    .collect()
            }
        }
    }

    fn motions(&self, actions: &Matrix) -> Vec<Vec<f64>> {
        (0..actions.rows())
            .map(|r| self.motion(actions.row(r)))
            .collect()
    }

    /// The conflicting pairs under `actions`. `forked`: rows a fork's class rewrote (their
    /// recorded futures no longer say where they go). With `previous` (the search of the
    /// last round), only pairs touching a row whose verdicts may have changed are tested
    /// again (see [`Search`]); the result is the same as without.
    fn conflicts(
        &self,
        actions: &Matrix,
        forked: &std::collections::BTreeSet<usize>,
        previous: Option<&Search>,
    ) -> Result<Search, OptionsError> {
        let n = actions.rows();
        let motion = self.motions(actions);
        let moving: Vec<bool> = motion.iter().map(|m| norm(m) >= self.moving).collect();
        let dirty = match previous {
            None => vec![true; n],
            Some(last) => self.dirty(&motion, forked, last),
        };
        let traj = self.data.trajectory();
        // Pairs `(i, j, head on)`, `i < j`, found from each dirty row, rows in parallel: a
        // pair is tested by its first row if that is dirty, else by its second. No search
        // writes what another reads, so the result is the same for any number of threads.
        let per_row: Vec<Vec<(usize, usize, bool)>> = (0..n)
            .into_par_iter()
            .with_min_len(256)
            .map(|d| {
                let mut found = Vec::new();
                if !dirty[d] || !moving[d] {
                    return Ok(found);
                }
                self.tree
                    .visit_within(self.states.row(d), self.radius, |nb| {
                        let e = nb.row;
                        if e == d || (e < d && dirty[e]) || !moving[e] || traj[d] == traj[e] {
                            return;
                        }
                        let (i, j) = (d.min(e), d.max(e));
                        // One cosine for both tests: this is the search's inner loop.
                        let c = cosine(&motion[i], &motion[j]);
                        if self.meet_at(c, i, j, &motion[i], &motion[j], nb.distance) {
                            found.push((i, j, true));
                        } else if self.fork(c, i, j, &motion, forked) {
                            found.push((i, j, false));
                        }
                    })?;
                Ok(found)
            })
            .collect::<Result<_, OptionsError>>()?;
        let kept = previous
            .into_iter()
            .flat_map(|last| &last.pairs)
            .filter(|&&(i, j, _)| !dirty[i] && !dirty[j]);
        let mut pairs: Vec<(usize, usize, bool)> =
            kept.copied().chain(per_row.into_iter().flatten()).collect();
        pairs.sort_unstable();
        Ok(Search {
            motion,
            forked: forked.clone(),
            pairs,
        })
    }

    /// Rows whose pairs may be judged differently than in `last`: a pair's verdict reads
    /// its two rows' motions (whether they move, oppose, converge, fork), whether a fork's
    /// class rewrote them, and the motions of their next `FORK_STEPS` steps (whether each
    /// keeps going); everything else it reads (states, trajectories, paths) is fixed.
    fn dirty(
        &self,
        motion: &[Vec<f64>],
        forked: &std::collections::BTreeSet<usize>,
        last: &Search,
    ) -> Vec<bool> {
        let changed: Vec<bool> = (0..motion.len())
            .map(|r| motion[r] != last.motion[r] || forked.contains(&r) != last.forked.contains(&r))
            .collect();
        (0..motion.len())
            .map(|r| {
                let (t, p) = self.place[r];
                let rows = &self.trajectories[t];
                rows[p..(p + 1 + FORK_STEPS).min(rows.len())]
                    .iter()
                    .any(|&s| changed[s])
            })
            .collect()
    }

    /// Whether rows `i` and `j` (at `distance`, both moving, of different trajectories)
    /// meet head on under motions `mi`, `mj`: they oppose and converge (their relative
    /// motion closes the gap `s_j - s_i`).
    fn meet(&self, i: usize, j: usize, mi: &[f64], mj: &[f64], distance: f64) -> bool {
        self.meet_at(cosine(mi, mj), i, j, mi, mj, distance)
    }

    /// [`World::meet`] for motions whose cosine `c` is known.
    fn meet_at(&self, c: f64, i: usize, j: usize, mi: &[f64], mj: &[f64], distance: f64) -> bool {
        if c > -self.params.opposition {
            return false;
        }
        // Only the components in which the two motions oppose: what both share (the
        // forward speed of two sidesteps) moves neither towards the other.
        self.closing(i, j, mi, mj, |c| mi[c] * mj[c] < 0.0)
            || (self.map.is_none() && distance == 0.0)
    }

    /// Whether the relative motion of rows `i` and `j` closes the gap between them, summed
    /// over the state components `counted`.
    fn closing(
        &self,
        i: usize,
        j: usize,
        mi: &[f64],
        mj: &[f64],
        counted: impl Fn(usize) -> bool,
    ) -> bool {
        let closing: f64 = (0..self.motion_dim.min(self.states.cols()))
            .filter(|&c| counted(c))
            .map(|c| (mj[c] - mi[c]) * (self.states.get(j, c) - self.states.get(i, c)))
            .sum();
        closing < 0.0
    }

    /// Whether rows `i` and `j` (near each other, both moving, of different trajectories)
    /// fork: their motions differ without opposing, they cross each other, and their
    /// trajectories part — a policy that averages them goes between the two branches,
    /// where neither demonstrator went. A row that only starts a manoeuvre a step later
    /// than its neighbour follows the neighbour's path and does not part from it. `c`: the
    /// cosine of their motions.
    fn fork(
        &self,
        c: f64,
        i: usize,
        j: usize,
        motion: &[Vec<f64>],
        forked: &std::collections::BTreeSet<usize>,
    ) -> bool {
        if self.params.fork == 0.0 || self.map.is_none() {
            return false;
        }
        let (mi, mj) = (&motion[i], &motion[j]);
        // A row a fork's class rewrote no longer goes where its recorded future does: it
        // follows the winner's branch, so its disagreement with a neighbour is no shared path.
        let rewritten = |r: usize| forked.contains(&r);
        // Crossing: the relative motion closes the gap (every component: the branches'
        // shared motion is about the same for both, so it adds little either way).
        c <= self.params.fork_cosine
            && c > -self.params.opposition
            && self.closing(i, j, mi, mj, |_| true)
            && (rewritten(i)
                || rewritten(j)
                || (self.keeps_going(i, motion)
                    && self.keeps_going(j, motion)
                    && self.leaves(i, j)
                    && self.leaves(j, i)))
    }

    /// Whether row `r`'s trajectory keeps moving its way over the next steps: a branch, not
    /// the last step before a turn (a row still going forward beside a neighbour that has
    /// begun to sidestep is geometrically a fork, but its own next steps turn).
    fn keeps_going(&self, r: usize, motion: &[Vec<f64>]) -> bool {
        let (t, p) = self.place[r];
        let rows = &self.trajectories[t];
        let next = &rows[p + 1..(p + 1 + FORK_STEPS).min(rows.len())];
        !next.is_empty()
            && next
                .iter()
                .all(|&s| cosine(&motion[s], &motion[r]) >= FORK_PERSISTENCE)
    }

    /// Whether row `i`'s trajectory, within `horizon` steps, reaches a state farther than
    /// `fork` radii from every state of row `j`'s trajectory over twice that horizon.
    fn leaves(&self, i: usize, j: usize) -> bool {
        let h = self.params.horizon as usize;
        let ((ti, pi), (tj, pj)) = (self.place[i], self.place[j]);
        let (a, b) = (&self.trajectories[ti], &self.trajectories[tj]);
        let path = &b[pj..(pj + 2 * h + 1).min(b.len())];
        let bar = self.params.fork * self.radius;
        a[pi + 1..(pi + h + 1).min(a.len())].iter().any(|&r| {
            path.iter()
                .all(|&s| distance(self.states.row(r), self.states.row(s)) > bar)
        })
    }

    /// Classes, options, winners and rewrites for the current membership, from the original
    /// actions.
    /// A class without a pair that meets head on (`met`) is a fork's, resolved across its
    /// mean flow.
    fn plan(
        &self,
        sets: &mut UnionFind,
        in_class: &[bool],
        met: &[bool],
    ) -> Result<Plan, OptionsError> {
        let n = self.data.len();
        let original = self.data.actions();
        let motion = self.motions(original);
        let mut groups: Vec<Vec<usize>> = Vec::new();
        let mut slot = vec![usize::MAX; n];
        for r in (0..n).filter(|&r| in_class[r]) {
            let root = sets.find(r);
            if slot[root] == usize::MAX {
                slot[root] = groups.len();
                groups.push(Vec::new());
            }
            groups[slot[root]].push(r);
        }
        let mut owner: Vec<Option<usize>> = vec![None; n];
        for (g, rows) in groups.iter().enumerate() {
            rows.iter().for_each(|&r| owner[r] = Some(g));
        }
        let mut plan = Plan::default();
        for (g, rows) in groups.iter().enumerate() {
            // A fork: the branches share their motion along the class' mean flow; what
            // they disagree on is the motion across it.
            let across = || Motions::across(&motion, rows, self.motion_dim);
            let class = if rows.iter().any(|&r| met[r]) {
                match self.class(g, rows, &owner, &Motions::own(&motion), &mut plan)? {
                    Some(class) => Some(class),
                    None => self.class(g, rows, &owner, &across(), &mut plan)?,
                }
            } else {
                self.class(g, rows, &owner, &across(), &mut plan)?
            };
            plan.classes.extend(class);
        }
        Ok(plan)
    }

    /// One class: its stretches, options, winner and rewrites (added to `plan`); `None` when
    /// its stretches show one behaviour only.
    fn class(
        &self,
        group: usize,
        rows: &[usize],
        owner: &[Option<usize>],
        motion: &Motions<'_>,
        plan: &mut Plan,
    ) -> Result<Option<PlannedClass>, OptionsError> {
        let original = self.data.actions();
        let step = self.data.step();
        // Stretches: per trajectory, runs of class rows with gaps of at most `max_gap`
        // steps, the gaps filled with the trajectory's rows no other class owns.
        // (The stretches are sorted by their first row below, so the trajectories' order
        // here does not matter.)
        let mut by_trajectory: std::collections::BTreeMap<usize, Vec<usize>> =
            std::collections::BTreeMap::new();
        for &r in rows {
            let (t, i) = self.place[r];
            by_trajectory.entry(t).or_default().push(i);
        }
        let mut stretches: Vec<Vec<usize>> = Vec::new();
        let mut fill = 0;
        for (t, mut places) in by_trajectory {
            places.sort_unstable();
            let traj = &self.trajectories[t];
            let mut run: Vec<usize> = vec![traj[places[0]]];
            for w in places.windows(2) {
                let gap = step[traj[w[1]]].saturating_sub(step[traj[w[0]]]);
                let fillable = (w[0] + 1..w[1]).all(|i| owner[traj[i]].is_none_or(|o| o == group));
                if gap <= self.params.max_gap + 1 && fillable {
                    for i in w[0] + 1..=w[1] {
                        if owner[traj[i]].is_none() {
                            fill += 1;
                        }
                        run.push(traj[i]);
                    }
                } else {
                    stretches.push(std::mem::take(&mut run));
                    run.push(traj[w[1]]);
                }
            }
            stretches.push(run);
        }
        stretches.sort_by_key(|s| s[0]);
        // Options: stretches whose mean motions point the same way.
        let mut directions: Vec<Vec<f64>> = Vec::new();
        let mut option_of = Vec::with_capacity(stretches.len());
        let mut order: Vec<usize> = (0..stretches.len()).collect();
        order.sort_by_key(|&s| (usize::MAX - stretches[s].len(), stretches[s][0]));
        let mut assigned = vec![0usize; stretches.len()];
        for &s in &order {
            let mean = mean_of(stretches[s].iter().map(|&r| motion.of(r)), self.motion_dim);
            let best = directions
                .iter()
                .enumerate()
                .map(|(o, d)| (o, cosine(&mean, d)))
                .filter(|&(_, c)| c > 0.0)
                .max_by(|a, b| a.1.total_cmp(&b.1));
            let o = match best {
                Some((o, _)) => {
                    let len = stretches[s].len() as f64;
                    directions[o]
                        .iter_mut()
                        .zip(&mean)
                        .for_each(|(d, m)| *d += len * m);
                    o
                }
                None => {
                    let len = stretches[s].len() as f64;
                    directions.push(mean.iter().map(|m| len * m).collect());
                    directions.len() - 1
                }
            };
            assigned[s] = o;
        }
        option_of.extend(assigned);
        if directions.len() < 2 {
            return Ok(None);
        }
        let best_option = |m: &[f64]| {
            directions
                .iter()
                .enumerate()
                .map(|(o, d)| (o, cosine(m, d)))
                .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)))
                .filter(|&(_, c)| c > 0.0)
                .map(|(o, _)| o)
        };
        // The vote: trajectories of each option's stretches, and those of the moving rows
        // around the class that move an option's way.
        let mut voters: Vec<Vec<u32>> = vec![Vec::new(); directions.len()];
        let traj = self.data.trajectory();
        for (s, rows) in stretches.iter().enumerate() {
            voters[option_of[s]].push(traj[rows[0]]);
        }
        let member: std::collections::HashSet<usize> =
            stretches.iter().flatten().copied().collect();
        for j in self.near(rows)? {
            if member.contains(&j) {
                continue;
            }
            let m = motion.of(j);
            if norm(&m) < self.moving {
                continue;
            }
            if let Some(o) = best_option(&m) {
                voters[o].push(traj[j]);
            }
        }
        let mut options: Vec<BehaviourOption> = Vec::with_capacity(directions.len());
        for (o, voters) in voters.iter_mut().enumerate() {
            voters.sort_unstable();
            voters.dedup();
            let own: Vec<usize> = stretches
                .iter()
                .enumerate()
                .filter(|&(s, _)| option_of[s] == o)
                .flat_map(|(_, rows)| rows.iter().copied())
                .collect();
            let mut trajectories: Vec<u32> = own.iter().map(|&r| traj[r]).collect();
            trajectories.sort_unstable();
            trajectories.dedup();
            options.push(BehaviourOption {
                id: o,
                trajectories,
                rows: own.len(),
                mean_action: mean_of(own.iter().map(|&r| original.row(r)), original.cols()),
                support: voters.len(),
            });
        }
        let winner = options
            .iter()
            .max_by_key(|o| (o.support, o.rows, usize::MAX - o.id))
            .map(|o| o.id)
            .unwrap_or(0);
        // The rows that move the winner's way, in its stretches or anywhere else (a
        // demonstrator of the winning option just outside the class): the actions a rewrite
        // may copy.
        // Asked of the same rows again and again (every rewritten row's neighbours): each
        // row's answer is kept.
        let known = std::cell::RefCell::new(std::collections::HashMap::new());
        let winner_like = |r: usize| {
            *known.borrow_mut().entry(r).or_insert_with(|| {
                let m = motion.of(r);
                norm(&m) >= self.moving
                    && best_option(&m) == Some(winner)
                    && cosine(&m, &directions[winner]) >= self.params.opposition
            })
        };
        // Whether any row at all moves the winner's way: the winner's own stretches first
        // (they nearly always hold one), every row only when they do not.
        let mut winner_rows = stretches
            .iter()
            .zip(&option_of)
            .filter(|&(_, &o)| o == winner)
            .flat_map(|(rows, _)| rows.iter().copied());
        if !(winner_rows.any(winner_like) || (0..self.data.len()).any(winner_like)) {
            return Ok(None);
        }
        let class_id = plan.classes.len();
        let mut class_rows: Vec<usize> = member.iter().copied().collect();
        class_rows.sort_unstable();
        for (s, rows) in stretches.iter().enumerate() {
            let from = option_of[s];
            if from == winner {
                continue;
            }
            for &r in rows {
                // Only what opposes the winner is the conflict; a row that goes forward
                // like every option keeps its action.
                let m = motion.of(r);
                let across_still = motion.is_across() && norm(&m) < self.moving;
                if across_still || cosine(&m, &directions[winner]) > -self.params.opposition {
                    continue;
                }
                // The source must reverse the row's motion, the conflict's other side: a
                // winner's row that only goes forward would trade the conflict for a third
                // behaviour.
                let reverses = |s: usize| cosine(&motion.of(s), &m) <= -self.params.opposition;
                let Some(source) = self.likest_within(r, |s| winner_like(s) && reverses(s))? else {
                    plan.stuck.push((r, class_id, from));
                    continue;
                };
                let new = self.copied(r, source);
                if new.as_slice() != original.row(r) {
                    plan.rewrites.insert(r, new);
                    if motion.is_across() {
                        plan.forked.insert(r);
                    }
                }
            }
            plan.stretches.push(Stretch {
                class: class_id,
                trajectory: traj[rows[0]],
                first_step: step[rows[0]],
                last_step: step[rows[rows.len() - 1]],
                rows: rows.clone(),
                from_option: from,
                to_option: winner,
                // Counted once the rewrites have settled.
                rewritten: 0,
            });
        }
        Ok(Some(PlannedClass {
            rows: class_rows,
            directions,
            fill,
            options,
            winner,
        }))
    }
}

impl World<'_> {
    /// Row `source`'s joint action for row `r`: a value already within the data's noise of
    /// the source's keeps the row's own.
    fn copied(&self, r: usize, source: usize) -> Vec<f64> {
        let original = self.data.actions();
        (0..original.cols())
            .map(|k| {
                let (own, theirs) = (original.get(r, k), original.get(source, k));
                if (own - theirs).abs() <= self.tolerance[k] {
                    own
                } else {
                    theirs
                }
            })
            .collect()
    }

    /// Settles the rewrites around the rows that cannot follow their class' winner (no
    /// winner's row near them to copy): such a row keeps its action, so a row that would
    /// meet it head on follows its way instead (its own original action when that already
    /// does, else the nearest demonstrated one that does), and so on outwards, one row at a
    /// time in a fixed order. The winner's region then ends in a cut the data itself
    /// shows (at 500 demonstrations, the obstacle's edge) rather than in pairs no rewrite
    /// can resolve. Only rows of the stuck row's class, or of none, follow it; those that
    /// leave their original for the stuck row's option become stretches of that class.
    /// Returns the actions after the rewrites.
    fn settle(&self, plan: &mut Plan) -> Result<Matrix, OptionsError> {
        let original = self.data.actions();
        let mut current = plan.apply(original);
        let original_motion = self.motions(original);
        let mut motion = self.motions(&current);
        let mut owner: Vec<Option<usize>> = vec![None; current.rows()];
        for (c, class) in plan.classes.iter().enumerate() {
            class.rows.iter().for_each(|&r| owner[r] = Some(c));
        }
        let mut holder: Vec<Option<(usize, usize)>> = vec![None; current.rows()];
        let mut queue = std::collections::VecDeque::new();
        for &(r, class, option) in &plan.stuck {
            holder[r] = Some((class, option));
            queue.push_back(r);
        }
        let traj = self.data.trajectory();
        let mut held = Vec::new();
        while let Some(p) = queue.pop_front() {
            let Some((class, option)) = holder[p] else {
                continue;
            };
            for nb in self.tree.within(self.states.row(p), self.radius)? {
                let q = nb.row;
                let free = holder[q].is_none() && owner[q].is_none_or(|o| o == class);
                if !free || traj[q] == traj[p] || norm(&motion[q]) < self.moving {
                    continue;
                }
                if !self.meet(p, q, &motion[p], &motion[q], nb.distance) {
                    continue;
                }
                let Some(new) = self.following(q, &motion[p], &original_motion)? else {
                    continue;
                };
                if new.as_slice() == original.row(q) {
                    plan.rewrites.remove(&q);
                } else {
                    held.push((q, class, option));
                    plan.rewrites.insert(q, new.clone());
                }
                for (k, v) in new.into_iter().enumerate() {
                    current.set(q, k, v);
                }
                motion[q] = self.motion(current.row(q));
                holder[q] = Some((class, option));
                queue.push_back(q);
            }
        }
        plan.hold(self, held, &original_motion);
        Ok(current)
    }

    /// The rows within the conflict radius of any of `rows`, ascending. Each row is asked once
    /// whether one of `rows` is that near (a tree of `rows` alone, stopping at the first):
    /// visiting every row's neighbourhood meets the same rows once per row near them, which
    /// in dense data is thousands of times each.
    fn near(&self, rows: &[usize]) -> Result<Vec<usize>, OptionsError> {
        let own = KdTree::new(&self.states.select_rows(rows))?;
        let found: Vec<Option<usize>> = (0..self.states.rows())
            .into_par_iter()
            .with_min_len(1024)
            .map(|j| {
                Ok(own
                    .any_within(self.states.row(j), self.radius)?
                    .then_some(j))
            })
            .collect::<Result<_, OptionsError>>()?;
        Ok(found.into_iter().flatten().collect())
    }

    /// The action row `q` takes to move `way`: its own original when that already does, else
    /// the likest demonstrated one near it that does.
    fn following(
        &self,
        q: usize,
        way: &[f64],
        original_motion: &[Vec<f64>],
    ) -> Result<Option<Vec<f64>>, OptionsError> {
        let follows = |s: usize| {
            norm(&original_motion[s]) >= self.moving
                && cosine(&original_motion[s], way) >= self.params.opposition
        };
        Ok(self.likest_within(q, follows)?.map(|s| self.copied(q, s)))
    }

    /// The row whose action replaces row `r`'s: among the rows within twice the conflict
    /// radius that `may` copy (none when there is none: no row is given an action
    /// demonstrated far from its state), the one whose action differs from `r`'s own in the
    /// fewest dimensions beyond the data's noise, then the nearest, then the lowest row. So
    /// a rewrite changes what the conflict is about and keeps what all options share.
    fn likest_within(
        &self,
        r: usize,
        may: impl Fn(usize) -> bool,
    ) -> Result<Option<usize>, OptionsError> {
        let actions = self.data.actions();
        let differing = |s: usize| {
            (0..actions.cols())
                .filter(|&k| (actions.get(r, k) - actions.get(s, k)).abs() > self.tolerance[k])
                .count()
        };
        // The least of a total order over the neighbours: their order of visit is free.
        let mut best: Option<(usize, f64, usize)> = None;
        self.tree
            .visit_within(self.states.row(r), 2.0 * self.radius, |nb| {
                if !may(nb.row) {
                    return;
                }
                let candidate = (differing(nb.row), nb.distance, nb.row);
                let better = best.is_none_or(|b| {
                    (candidate.0.cmp(&b.0))
                        .then(candidate.1.total_cmp(&b.1))
                        .then(candidate.2.cmp(&b.2))
                        .is_lt()
                });
                if better {
                    best = Some(candidate);
                }
            })?;
        Ok(best.map(|(_, _, s)| s))
    }
}

/// Steps over which a forking row must keep its motion, and the cosine it must keep.
const FORK_STEPS: usize = 3;
const FORK_PERSISTENCE: f64 = 0.9;

/// The motions a class is resolved on: the rows' own, or for a fork their parts across the
/// class' mean flow (what the branches share along it moves neither branch's way).
struct Motions<'m> {
    all: &'m [Vec<f64>],
    /// The class' mean flow, a unit vector (`None`: the rows' own motions).
    flow: Option<Vec<f64>>,
}

impl<'m> Motions<'m> {
    fn own(all: &'m [Vec<f64>]) -> Self {
        Self { all, flow: None }
    }

    fn across(all: &'m [Vec<f64>], rows: &[usize], width: usize) -> Self {
        let mean = mean_of(rows.iter().map(|&r| all[r].as_slice()), width);
        let length = norm(&mean);
        let flow = (length > 0.0).then(|| mean.iter().map(|m| m / length).collect());
        Self { all, flow }
    }

    fn is_across(&self) -> bool {
        self.flow.is_some()
    }

    /// Row `r`'s motion as this class sees it.
    fn of(&self, r: usize) -> std::borrow::Cow<'_, [f64]> {
        let own = self.all[r].as_slice();
        match &self.flow {
            None => std::borrow::Cow::Borrowed(own),
            Some(flow) => {
                let along: f64 = own.iter().zip(flow).map(|(m, f)| m * f).sum();
                own.iter().zip(flow).map(|(m, f)| m - along * f).collect()
            }
        }
    }
}

/// One round's conflict search, kept for the next: the motions and fork marks it judged,
/// and the pairs `(i, j, head on)` it found, `i < j`, ascending.
struct Search {
    motion: Vec<Vec<f64>>,
    forked: std::collections::BTreeSet<usize>,
    pairs: Vec<(usize, usize, bool)>,
}

/// The classes of one round and the rewrites they imply.
#[derive(Default)]
struct Plan {
    classes: Vec<PlannedClass>,
    stretches: Vec<Stretch>,
    rewrites: std::collections::BTreeMap<usize, Vec<f64>>,
    /// The rewritten rows of classes resolved across their flow (forks).
    forked: std::collections::BTreeSet<usize>,
    /// Rows that oppose their class' winner with no winner's row near them to copy: row,
    /// class, the option it keeps.
    stuck: Vec<(usize, usize, usize)>,
}

impl Plan {
    /// Records the rows `settle` gave a stuck row's option (row, class, option) other than
    /// their original action: they join the class and form stretches (runs of consecutive steps per trajectory) from
    /// the option their original motion follows to the one they now hold.
    fn hold(
        &mut self,
        world: &World<'_>,
        mut held: Vec<(usize, usize, usize)>,
        motion: &[Vec<f64>],
    ) {
        let (traj, step) = (world.data.trajectory(), world.data.step());
        held.sort_by_key(|&(r, class, _)| (class, traj[r], step[r], r));
        let mut runs: Vec<Vec<(usize, usize, usize)>> = Vec::new();
        for h in held {
            match runs.last_mut() {
                Some(run) if Self::continues(world, run[run.len() - 1], h) => run.push(h),
                _ => runs.push(vec![h]),
            }
        }
        for run in runs {
            let (first, class_id, to) = run[0];
            let class = &mut self.classes[class_id];
            let rows: Vec<usize> = run.iter().map(|h| h.0).collect();
            let from = mean_of(rows.iter().map(|&r| motion[r].as_slice()), world.motion_dim);
            let from = (0..class.directions.len())
                .max_by(|&a, &b| {
                    cosine(&from, &class.directions[a])
                        .total_cmp(&cosine(&from, &class.directions[b]))
                        .then(b.cmp(&a))
                })
                .unwrap_or(class.winner);
            class.rows.extend(&rows);
            class.rows.sort_unstable();
            class.rows.dedup();
            self.stretches.push(Stretch {
                class: class_id,
                trajectory: traj[first],
                first_step: step[first],
                last_step: step[rows[rows.len() - 1]],
                rewritten: 0,
                rows,
                from_option: from,
                to_option: to,
            });
        }
    }

    /// Whether held row `next` continues the run ending in `last`: same class, option and
    /// trajectory, the next step.
    fn continues(
        world: &World<'_>,
        last: (usize, usize, usize),
        next: (usize, usize, usize),
    ) -> bool {
        let (traj, step) = (world.data.trajectory(), world.data.step());
        last.1 == next.1
            && last.2 == next.2
            && traj[last.0] == traj[next.0]
            && step[next.0] == step[last.0] + 1
    }

    fn apply(&self, original: &Matrix) -> Matrix {
        let mut out = original.clone();
        for (r, action) in &self.rewrites {
            for (k, &v) in action.iter().enumerate() {
                out.set(*r, k, v);
            }
        }
        out
    }
}

struct PlannedClass {
    rows: Vec<usize>,
    /// Per option, its summed motion.
    directions: Vec<Vec<f64>>,
    fill: usize,
    options: Vec<BehaviourOption>,
    winner: usize,
}

/// Disjoint sets over row indices (union by size, path halving).
struct UnionFind {
    parent: Vec<usize>,
    size: Vec<usize>,
}

impl UnionFind {
    fn new(n: usize) -> Self {
        Self {
            parent: (0..n).collect(),
            size: vec![1; n],
        }
    }

    fn find(&mut self, mut x: usize) -> usize {
        while self.parent[x] != x {
            self.parent[x] = self.parent[self.parent[x]];
            x = self.parent[x];
        }
        x
    }

    /// Joins the sets of `a` and `b`; whether they were apart.
    fn union(&mut self, a: usize, b: usize) -> bool {
        let (mut a, mut b) = (self.find(a), self.find(b));
        if a == b {
            return false;
        }
        if self.size[a] < self.size[b] {
            std::mem::swap(&mut a, &mut b);
        }
        self.parent[b] = a;
        self.size[a] += self.size[b];
        true
    }
}

/// Solves `A X = B` in place for a symmetric positive definite `A` (`p x p`) and `B`
/// (`p x d`), by Cholesky; `B` holds `X` afterwards.
fn solve_spd(a: &mut [f64], b: &mut [f64], p: usize, d: usize) {
    for j in 0..p {
        let mut diag = a[j * p + j];
        for k in 0..j {
            diag -= a[j * p + k] * a[j * p + k];
        }
        let diag = diag.max(f64::MIN_POSITIVE).sqrt();
        a[j * p + j] = diag;
        for i in j + 1..p {
            let mut v = a[i * p + j];
            for k in 0..j {
                v -= a[i * p + k] * a[j * p + k];
            }
            a[i * p + j] = v / diag;
        }
    }
    for c in 0..d {
        for i in 0..p {
            let mut v = b[i * d + c];
            for k in 0..i {
                v -= a[i * p + k] * b[k * d + c];
            }
            b[i * d + c] = v / a[i * p + i];
        }
        for i in (0..p).rev() {
            let mut v = b[i * d + c];
            for k in i + 1..p {
                v -= a[k * p + i] * b[k * d + c];
            }
            b[i * d + c] = v / a[i * p + i];
        }
    }
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

fn norm(a: &[f64]) -> f64 {
    a.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn cosine(a: &[f64], b: &[f64]) -> f64 {
    let (na, nb) = (norm(a), norm(b));
    if na == 0.0 || nb == 0.0 {
        return 0.0;
    }
    a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>() / (na * nb)
}

fn mean_of<R: AsRef<[f64]>>(rows: impl Iterator<Item = R>, width: usize) -> Vec<f64> {
    let mut sum = vec![0.0; width];
    let mut n = 0usize;
    for row in rows {
        sum.iter_mut().zip(row.as_ref()).for_each(|(s, v)| *s += v);
        n += 1;
    }
    sum.iter().map(|s| s / n.max(1) as f64).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    use proptest::prelude::*;
    use rand::rngs::ChaCha8Rng;
    use rand::{RngExt, SeedableRng};

    /// Trajectories up a unit arena that sidestep left or right on the way (forks), and a
    /// few coming down (head on with the others).
    fn crossing(seed: u64) -> Dataset {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (mut states, mut actions, mut traj, mut steps) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for t in 0..16u32 {
            let down = t % 5 == 4;
            let side = if rng.random_range(0..2) == 0 {
                0.8
            } else {
                -0.8
            };
            let (mut x, mut y): (f64, f64) =
                (rng.random_range(0.1..0.9), if down { 0.95 } else { 0.05 });
            for s in 0..60u32 {
                let ax = if (0.3..0.65).contains(&y) && !down {
                    side
                } else {
                    0.0
                };
                let ay = if down { -1.0 } else { 1.0 };
                let a = [
                    ax + rng.random_range(-0.02..0.02),
                    ay + rng.random_range(-0.02..0.02),
                ];
                states.push([x, y]);
                actions.push(a);
                traj.push(t);
                steps.push(s);
                x += 0.015 * a[0];
                y += 0.015 * a[1];
            }
        }
        Dataset::builder(
            Matrix::from_rows(&states).unwrap(),
            Matrix::from_rows(&actions).unwrap(),
        )
        .trajectory(traj)
        .step(steps)
        .build()
        .unwrap()
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]

        /// A round's search from the last one's finds exactly the pairs a full search
        /// finds, whatever rows the round rewrote or marked as forked.
        #[test]
        fn an_incremental_search_finds_the_full_search_pairs(
            seed in 0u64..1_000,
            rewrites in 0usize..80,
            marks in 0usize..200,
        ) {
            let data = crossing(seed);
            let tree = KdTree::new(data.states()).unwrap();
            let params = JointParams::default();
            let world = World::new(&data, data.states(), &tree, &params).unwrap();
            let none = std::collections::BTreeSet::new();
            let first = world.conflicts(data.actions(), &none, None).unwrap();
            // The property is about both kinds of pair; a draw without one (seed 56 has no
            // fork) cannot show it.
            prop_assume!(first.pairs.iter().any(|p| p.2) && first.pairs.iter().any(|p| !p.2));
            let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
            let mut actions = data.actions().clone();
            let mut forked = std::collections::BTreeSet::new();
            for _ in 0..rewrites {
                let (r, from) = (rng.random_range(0..data.len()), rng.random_range(0..data.len()));
                for k in 0..actions.cols() {
                    actions.set(r, k, data.actions().get(from, k));
                }
            }
            // Marks where the sidesteps begin and end: there, rows cross without parting,
            // and a mark makes them a fork's.
            let turning: Vec<usize> = (0..data.len())
                .filter(|&r| {
                    let y = data.states().get(r, 1);
                    (0.25..0.35).contains(&y) || (0.6..0.7).contains(&y)
                })
                .collect();
            for _ in 0..marks {
                forked.insert(turning[rng.random_range(0..turning.len())]);
            }
            let full = world.conflicts(&actions, &forked, None).unwrap();
            let incremental = world.conflicts(&actions, &forked, Some(&first)).unwrap();
            prop_assert_eq!(incremental.pairs, full.pairs);
        }
    }

    #[test]
    fn cholesky_solves_a_small_system() {
        // [[4, 2], [2, 3]] x = [2, 1] -> x = [0.5, 0].
        let mut a = vec![4.0, 2.0, 2.0, 3.0];
        let mut b = vec![2.0, 1.0];
        solve_spd(&mut a, &mut b, 2, 1);
        assert!((b[0] - 0.5).abs() < 1e-12 && b[1].abs() < 1e-12);
    }

    #[test]
    fn union_find_joins_sets() {
        let mut u = UnionFind::new(4);
        assert!(u.union(0, 1));
        assert!(!u.union(1, 0));
        assert!(u.union(2, 3));
        assert_ne!(u.find(0), u.find(2));
        u.union(1, 3);
        assert_eq!(u.find(0), u.find(2));
    }
}
