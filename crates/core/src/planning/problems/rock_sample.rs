//! RockSample(n, k) (Smith & Simmons 2004): a rover on an n x n grid with k rocks of unknown
//! quality. Sampling a good rock pays 10 (the rock turns bad), a bad one costs 10; leaving
//! the grid eastwards pays 10 and ends the episode. `check_i` senses rock i correctly with
//! probability (1 + eta) / 2, eta = 2^(-d / d0), d the Euclidean distance, d0 = 20.
//! Discount 0.95.
//!
//! Layouts: (7, 8) and (11, 11) use the published rock positions; other sizes, (15, 15)
//! included, place rocks with a fixed seeded generator (the literature draws them at random
//! too, so published (15, 15) figures are over unspecified layouts). Moving north, south or
//! west off the grid and sampling where no rock lies are illegal: the robot stays and gets
//! -100 (as in the DESPOT reference implementation).
//!
//! Encoding: `state = (y * n + x) << k | good_mask`; the exit state is `n * n << k`.
//! Actions: 0 north, 1 east, 2 south, 3 west, 4 sample, 5 + i check rock i.
//! Observations: 0 none, 1 good, 2 bad.

use crate::error::{CoreError, Result};
use crate::planning::pomdp::{
    Explicit, GroupPolicy, GroupRollout, GroupValue, MixedObservability, Obs, Pomdp, State, Step,
};
use crate::planning::tree::Particle;
use rand::{Rng, RngCore, SeedableRng};
use rand_pcg::Pcg64;

pub const NORTH: usize = 0;
pub const EAST: usize = 1;
pub const SOUTH: usize = 2;
pub const WEST: usize = 3;
pub const SAMPLE: usize = 4;
const ILLEGAL: f64 = -100.0;

#[derive(Debug, Clone)]
pub struct RockSample {
    pub n: usize,
    pub k: usize,
    pub start: (usize, usize),
    pub rocks: Vec<(usize, usize)>,
    pub half_efficiency_distance: f64,
    pub discount: f64,
    /// `rock_at[y * n + x]`: the rock on that cell, if any.
    rock_at: Vec<Option<usize>>,
    /// `after[r << k | mask]`: optimal MDP value standing on rock r's cell with good rocks
    /// `mask` left (r not in mask), i.e. after sampling r (exact subset dynamic programme).
    after: Vec<f64>,
    /// `gpow[d] = discount^d` for every distance on the grid (no `powi` in hot loops).
    gpow: Vec<f64>,
    /// `accuracy[(y * n + x) * k + r]`: sensor accuracy of checking rock r from (x, y).
    accuracy: Vec<f64>,
    /// The MDP value of every non-exit state, when there are at most [`UPPER_TABLE_MAX`]
    /// (one load per scenario instead of a pass over the good rocks); empty otherwise.
    upper: Vec<f64>,
}

/// Most states whose MDP values [`RockSample`] tabulates (8 MiB): (7, 8) and (11, 11) are
/// tabulated, (15, 15) is not.
pub const UPPER_TABLE_MAX: usize = 1 << 20;

/// `SPREAD[b]`: the 8 bits of `b` moved to the low bit of 8 nibbles, so adding spread masks
/// counts 8 rocks at once (up to 15 particles before a nibble overflows).
static SPREAD: [u32; 256] = spread_table();

const fn spread_table() -> [u32; 256] {
    let mut t = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut b = 0;
        while b < 8 {
            if (i >> b) & 1 == 1 {
                t[i] |= 1 << (4 * b);
            }
            b += 1;
        }
        i += 1;
    }
    t
}

fn layout(n: usize, k: usize) -> ((usize, usize), Vec<(usize, usize)>) {
    match (n, k) {
        (7, 8) => (
            (0, 3),
            vec![
                (2, 0),
                (0, 1),
                (3, 1),
                (6, 3),
                (2, 4),
                (3, 4),
                (5, 5),
                (1, 6),
            ],
        ),
        (11, 11) => (
            (0, 5),
            vec![
                (0, 3),
                (0, 7),
                (1, 8),
                (2, 4),
                (3, 3),
                (3, 8),
                (4, 3),
                (5, 8),
                (6, 1),
                (9, 3),
                (9, 9),
            ],
        ),
        _ => {
            let mut rng = Pcg64::seed_from_u64(0x5eed_0000 + (n * 100 + k) as u64);
            let mut rocks = Vec::with_capacity(k);
            while rocks.len() < k {
                let c = (rng.gen_range(0..n), rng.gen_range(0..n));
                if !rocks.contains(&c) {
                    rocks.push(c);
                }
            }
            ((0, n / 2), rocks)
        }
    }
}

impl RockSample {
    /// RockSample(n, k) with the standard layout; `n` in 2..=32, `k` in 1..=16.
    pub fn new(n: usize, k: usize) -> Result<Self> {
        if !(2..=32).contains(&n) {
            return Err(CoreError::model(
                "n",
                format!("grid size must be in 2..=32, got {n}"),
            ));
        }
        if !(1..=16).contains(&k) || k > n * n {
            return Err(CoreError::model(
                "k",
                format!("rock count must be in 1..=16 and at most n * n, got {k}"),
            ));
        }
        let (start, rocks) = layout(n, k);
        Ok(Self::with_layout(n, start, rocks))
    }

    /// A custom layout (positions `(x, y)`, distinct, inside the grid).
    pub fn with_layout(n: usize, start: (usize, usize), rocks: Vec<(usize, usize)>) -> Self {
        let k = rocks.len();
        let mut rock_at = vec![None; n * n];
        for (i, &(x, y)) in rocks.iter().enumerate() {
            rock_at[y * n + x] = Some(i);
        }
        let mut rs = RockSample {
            n,
            k,
            start,
            rocks,
            half_efficiency_distance: 20.0,
            discount: 0.95,
            rock_at,
            after: Vec::new(),
            gpow: Vec::new(),
            accuracy: Vec::new(),
            upper: Vec::new(),
        };
        rs.gpow = (0..=2 * n).map(|d| rs.discount.powi(d as i32)).collect();
        rs.accuracy = (0..n * n)
            .flat_map(|c| (0..k).map(move |r| (c, r)))
            .map(|(c, r)| rs.sensor_accuracy_exact(c % n, c / n, r))
            .collect();
        rs.after = rs.subset_dp();
        if (n * n) << k <= UPPER_TABLE_MAX {
            rs.upper = (0..(n * n) << k)
                .map(|s| {
                    let (x, y, mask) = rs.decode(s as State);
                    rs.mdp_value(x, y, mask).0
                })
                .collect();
        }
        rs
    }

    fn exit_state(&self) -> State {
        ((self.n * self.n) as u64) << self.k
    }
    fn decode(&self, s: State) -> (usize, usize, u64) {
        let pos = (s >> self.k) as usize;
        (pos % self.n, pos / self.n, s & ((1u64 << self.k) - 1))
    }
    fn encode(&self, x: usize, y: usize, mask: u64) -> State {
        (((y * self.n + x) as u64) << self.k) | mask
    }
    fn dist(a: (usize, usize), b: (usize, usize)) -> i32 {
        (a.0 as i32 - b.0 as i32).abs() + (a.1 as i32 - b.1 as i32).abs()
    }
    #[inline]
    fn sensor_accuracy(&self, x: usize, y: usize, rock: usize) -> f64 {
        self.accuracy[(y * self.n + x) * self.k + rock]
    }
    fn sensor_accuracy_exact(&self, x: usize, y: usize, rock: usize) -> f64 {
        let (rx, ry) = self.rocks[rock];
        let d = ((x as f64 - rx as f64).powi(2) + (y as f64 - ry as f64).powi(2)).sqrt();
        0.5 * (1.0 + 2f64.powf(-d / self.half_efficiency_distance))
    }

    /// Optimal fully observable value at cell `(x, y)` with good rocks `mask`, and the rock
    /// to visit next (`None`: head east). Moves are deterministic, so the MDP optimum is a
    /// best order of visits: go to rock r (Manhattan distance d), sample it (reward 10 at
    /// step d) and continue from there; or exit (reward 10 after n - x moves).
    fn mdp_value(&self, x: usize, y: usize, mask: u64) -> (f64, Option<usize>) {
        let g = self.discount;
        let mut best = 10.0 * self.gpow[self.n - 1 - x];
        let mut target = None;
        let mut m = mask;
        while m != 0 {
            let r = m.trailing_zeros() as usize;
            m &= m - 1;
            let d = Self::dist((x, y), self.rocks[r]);
            let v = self.gpow[d as usize]
                * (10.0 + g * self.after[(r << self.k) | (mask & !(1 << r)) as usize]);
            if v > best + 1e-12 {
                best = v;
                target = Some(r);
            }
        }
        (best, target)
    }

    fn subset_dp(&self) -> Vec<f64> {
        let k = self.k;
        let mut after = vec![0.0; k << k];
        // Masks in increasing order: every strict subset comes first.
        for mask in 0..(1u64 << k) {
            for r in 0..k {
                if mask & (1 << r) != 0 {
                    continue;
                }
                let (x, y) = self.rocks[r];
                after[(r << k) | mask as usize] = self.mdp_value_with(&after, x, y, mask);
            }
        }
        after
    }

    fn mdp_value_with(&self, after: &[f64], x: usize, y: usize, mask: u64) -> f64 {
        let g = self.discount;
        let mut best = 10.0 * self.gpow[self.n - 1 - x];
        let mut m = mask;
        while m != 0 {
            let r = m.trailing_zeros() as usize;
            m &= m - 1;
            let d = Self::dist((x, y), self.rocks[r]);
            best = best.max(
                self.gpow[d as usize]
                    * (10.0 + g * after[(r << self.k) | (mask & !(1 << r)) as usize]),
            );
        }
        best
    }

    /// The most likely state under independent per-rock marginals (each rock good when most
    /// particles say so), at the particles' common position: the mode used by the mode-MDP
    /// default policy, since the joint mode of 2^k rock patterns is rarely repeated.
    pub fn marginal_mode(&self, particles: &[State]) -> State {
        let first = particles[0];
        if self.is_terminal(first) {
            return first;
        }
        let counts = good_counts(particles.iter().copied());
        (first & !((1u64 << self.k) - 1)) | self.majority(&counts, particles.len())
    }

    /// The rocks good in more than half of `n` particles, given their good counts.
    fn majority(&self, counts: &[usize; 16], n: usize) -> u64 {
        let mut mask = 0u64;
        for (r, &c) in counts.iter().enumerate().take(self.k) {
            if 2 * c > n {
                mask |= 1 << r;
            }
        }
        mask
    }

    /// [`Pomdp::group_rollout`] for the belief-level policies that never check a rock (the
    /// MDP policy of the mode, "east", any fixed move): such a rollout observes nothing, so
    /// the group never splits, and it moves every scenario alike. What differs between
    /// scenarios is only which sampled rocks were good, so the rollout follows the mode
    /// state alone and charges each sample `10 (good - bad)` from the rocks' good counts:
    /// O(n + steps) instead of O(n steps). The mode stays the mode: sampling clears the
    /// rock in every scenario, and nothing else changes the counts.
    fn mode_rollout(&self, req: &GroupRollout<'_>, group: &[Particle]) -> GroupValue {
        let Some(first) = group.first() else {
            return GroupValue::Value(0.0);
        };
        let cell = first.state >> self.k;
        if first.state == self.exit_state() || group.iter().any(|p| p.state >> self.k != cell) {
            return GroupValue::Unsupported;
        }
        let n = group.len();
        let mut counts =
            if req.policy.needs_mode() || matches!(req.policy, GroupPolicy::Fixed(SAMPLE)) {
                good_counts(group.iter().map(|p| p.state))
            } else {
                [0; 16]
            };
        let mut mode = (cell << self.k) | self.majority(&counts, n);
        let mut value = 0.0;
        for t in req.depth..req.end {
            let a = req.policy.action(self, mode);
            if a > SAMPLE {
                return GroupValue::Unsupported; // a check splits the group: simulate it
            }
            let (x, y, mask) = self.decode(mode);
            let st = self.step(mode, a, 0.5);
            let total = match (a, self.rock_at[y * self.n + x]) {
                (SAMPLE, Some(r)) => {
                    // Good scenarios get 10, bad ones -10; the rock is bad in all after.
                    let good = counts[r] as f64;
                    counts[r] = 0;
                    10.0 * (2.0 * good - n as f64)
                }
                _ => st.reward * n as f64,
            };
            value += total * req.discount_pow[t];
            if st.terminal {
                break;
            }
            mode = (st.next & !((1u64 << self.k) - 1)) | (mask & self.majority(&counts, n));
        }
        GroupValue::Value(value)
    }
}

/// The good count of every rock over `states` with nibble counters (16 rocks in two u64s),
/// flushed to wide counts every 15 states: O(n) instead of O(n k).
fn good_counts(states: impl Iterator<Item = State>) -> [usize; 16] {
    let mut counts = [0usize; 16];
    let (mut lo, mut hi, mut pending) = (0u64, 0u64, 0);
    let flush = |counts: &mut [usize; 16], lo: u64, hi: u64| {
        for r in 0..8 {
            counts[r] += ((lo >> (4 * r)) & 0xf) as usize;
            counts[8 + r] += ((hi >> (4 * r)) & 0xf) as usize;
        }
    };
    for s in states {
        lo += SPREAD[(s & 0xff) as usize] as u64;
        hi += SPREAD[((s >> 8) & 0xff) as usize] as u64;
        pending += 1;
        if pending == 15 {
            flush(&mut counts, lo, hi);
            (lo, hi, pending) = (0, 0, 0);
        }
    }
    flush(&mut counts, lo, hi);
    counts
}

impl Pomdp for RockSample {
    /// The robot at its start cell, every rock good or bad with equal chance.
    fn initial_distribution(&self) -> Option<Vec<(State, f64)>> {
        let p = 1.0 / (1u64 << self.k) as f64;
        Some(
            (0..1u64 << self.k)
                .map(|m| (self.encode(self.start.0, self.start.1, m), p))
                .collect(),
        )
    }
    fn num_actions(&self) -> usize {
        5 + self.k
    }
    fn discount(&self) -> f64 {
        self.discount
    }
    fn step(&self, state: State, action: usize, u: f64) -> Step {
        let exit = self.exit_state();
        if state == exit {
            return Step {
                next: exit,
                obs: 0,
                reward: 0.0,
                terminal: true,
            };
        }
        let (x, y, mask) = self.decode(state);
        let stay = |reward| Step {
            next: state,
            obs: 0,
            reward,
            terminal: false,
        };
        match action {
            NORTH if y + 1 < self.n => stay(0.0).moved(self.encode(x, y + 1, mask)),
            SOUTH if y > 0 => stay(0.0).moved(self.encode(x, y - 1, mask)),
            WEST if x > 0 => stay(0.0).moved(self.encode(x - 1, y, mask)),
            EAST if x + 1 < self.n => stay(0.0).moved(self.encode(x + 1, y, mask)),
            EAST => Step {
                next: exit,
                obs: 0,
                reward: 10.0,
                terminal: true,
            },
            NORTH | SOUTH | WEST => stay(ILLEGAL),
            SAMPLE => match self.rock_at[y * self.n + x] {
                Some(r) if mask & (1 << r) != 0 => {
                    stay(10.0).moved(self.encode(x, y, mask & !(1 << r)))
                }
                Some(_) => stay(-10.0),
                None => stay(ILLEGAL),
            },
            a => {
                let r = a - 5;
                let good = mask & (1 << r) != 0;
                let correct = u < self.sensor_accuracy(x, y, r);
                Step {
                    obs: if good == correct { 1 } else { 2 },
                    ..stay(0.0)
                }
            }
        }
    }
    fn obs_prob(&self, obs: Obs, next: State, action: usize) -> f64 {
        if action < 5 || next == self.exit_state() {
            return (obs == 0) as u8 as f64;
        }
        let (x, y, mask) = self.decode(next);
        let r = action - 5;
        let p = self.sensor_accuracy(x, y, r);
        let good = mask & (1 << r) != 0;
        match obs {
            1 => {
                if good {
                    p
                } else {
                    1.0 - p
                }
            }
            2 => {
                if good {
                    1.0 - p
                } else {
                    p
                }
            }
            _ => 0.0,
        }
    }
    fn initial_particles(&self, n: usize, rng: &mut dyn RngCore) -> Vec<State> {
        let full = (1u64 << self.k) - 1;
        (0..n)
            .map(|_| self.encode(self.start.0, self.start.1, rng.next_u64() & full))
            .collect()
    }
    fn is_terminal(&self, state: State) -> bool {
        state == self.exit_state()
    }
    fn reward_range(&self) -> (f64, f64) {
        (ILLEGAL, 10.0)
    }
    fn proposal(
        &self,
        next: State,
        action: usize,
        obs: Obs,
        _rng: &mut dyn RngCore,
    ) -> Option<State> {
        // Repair a propagated particle: set the checked rock to what the sensor reported.
        if action < 5 || next == self.exit_state() || obs == 0 {
            return None;
        }
        let bit = 1u64 << (action - 5);
        Some(if obs == 1 { next | bit } else { next & !bit })
    }
    fn explicit(&self) -> Option<&dyn Explicit> {
        Some(self)
    }
    fn mixed(&self) -> Option<&dyn MixedObservability> {
        Some(self)
    }
    fn mdp_upper_bound(&self, state: State) -> Option<f64> {
        if self.is_terminal(state) {
            return Some(0.0);
        }
        if let Some(&v) = self.upper.get(state as usize) {
            return Some(v);
        }
        let (x, y, mask) = self.decode(state);
        Some(self.mdp_value(x, y, mask).0)
    }
    fn mdp_action(&self, state: State) -> Option<usize> {
        if self.is_terminal(state) {
            return Some(EAST);
        }
        let (x, y, mask) = self.decode(state);
        Some(match self.mdp_value(x, y, mask).1 {
            None => EAST,
            Some(r) => {
                let (rx, ry) = self.rocks[r];
                if rx > x {
                    EAST
                } else if rx < x {
                    WEST
                } else if ry > y {
                    NORTH
                } else if ry < y {
                    SOUTH
                } else {
                    SAMPLE
                }
            }
        })
    }
    fn mode_state(&self, particles: &[State]) -> State {
        self.marginal_mode(particles)
    }
    fn mode_state_with(&self, particles: &[State], _scratch: &mut Vec<State>) -> State {
        self.marginal_mode(particles)
    }
    fn group_rollout(&self, req: &GroupRollout<'_>, group: &[Particle]) -> GroupValue {
        self.mode_rollout(req, group)
    }
    fn name(&self) -> String {
        format!("RockSample({}, {})", self.n, self.k)
    }
    /// 0 none, 1 good, 2 bad.
    fn num_observations(&self) -> Option<u64> {
        Some(3)
    }
}

trait Moved {
    fn moved(self, next: State) -> Self;
}
impl Moved for Step {
    fn moved(self, next: State) -> Self {
        Step { next, ..self }
    }
}

impl Explicit for RockSample {
    fn num_states(&self) -> usize {
        ((self.n * self.n) << self.k) + 1
    }
    fn transitions(&self, state: State, action: usize, out: &mut Vec<(State, f64)>) {
        out.clear();
        out.push((self.step(state, action, 0.5).next, 1.0));
    }
    fn reward(&self, state: State, action: usize) -> f64 {
        self.step(state, action, 0.5).reward
    }
}

/// Position observed (it is deterministic and known), rock qualities hidden. The exit
/// state is observed part `n * n` with hidden value 0.
impl MixedObservability for RockSample {
    fn num_hidden(&self) -> usize {
        1 << self.k
    }
    fn split(&self, state: State) -> (u64, usize) {
        (state >> self.k, (state & ((1u64 << self.k) - 1)) as usize)
    }
    fn join(&self, observed: u64, hidden: usize) -> State {
        (observed << self.k) | hidden as u64
    }
    /// The `n * n` cells and the exit.
    fn num_observed(&self) -> Option<u64> {
        Some((self.n * self.n) as u64 + 1)
    }
    fn initial_hidden(&self, _rng: &mut dyn RngCore) -> (u64, Vec<f64>) {
        let h = 1usize << self.k;
        (
            (self.start.1 * self.n + self.start.0) as u64,
            vec![1.0 / h as f64; h],
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sampling_and_exit_rewards() {
        let rs = RockSample::new(7, 8).unwrap();
        // Rock 1 at (0, 1): walk south twice from (0, 3) with rock 1 good.
        let s = rs.encode(0, 1, 0b10);
        let st = rs.step(s, SAMPLE, 0.5);
        assert_eq!(st.reward, 10.0);
        assert_eq!(rs.step(st.next, SAMPLE, 0.5).reward, -10.0);
        let st = rs.step(rs.encode(6, 0, 0), EAST, 0.5);
        assert!(st.terminal && st.reward == 10.0);
        assert_eq!(rs.step(rs.encode(0, 0, 0), WEST, 0.5).reward, ILLEGAL);
    }

    #[test]
    fn nibble_counted_mode_matches_per_rock_majority() {
        let rs = RockSample::new(15, 15).unwrap();
        let mut rng = Pcg64::seed_from_u64(11);
        for n in [1usize, 2, 14, 15, 16, 31, 500] {
            let ps: Vec<State> = (0..n)
                .map(|_| rs.encode(3, 4, rng.next_u64() & 0x7fff & rng.next_u64()))
                .collect();
            let mut want = 0u64;
            for r in 0..15 {
                let c = ps.iter().filter(|&&s| s >> r & 1 == 1).count();
                if 2 * c > n {
                    want |= 1 << r;
                }
            }
            assert_eq!(rs.marginal_mode(&ps), rs.encode(3, 4, want), "n = {n}");
        }
    }

    #[test]
    fn check_at_distance_zero_is_exact() {
        let rs = RockSample::new(7, 8).unwrap();
        let s = rs.encode(2, 0, 0b1);
        assert!((rs.obs_prob(1, s, 5) - 1.0).abs() < 1e-12);
        let far = rs.encode(6, 6, 0b1);
        let p = rs.obs_prob(1, far, 5);
        assert!(p > 0.5 && p < 1.0);
    }

    #[test]
    fn mdp_value_with_no_good_rocks_is_exit() {
        let rs = RockSample::new(7, 8).unwrap();
        let v = rs.mdp_upper_bound(rs.encode(0, 3, 0)).unwrap();
        assert!((v - 10.0 * 0.95f64.powi(6)).abs() < 1e-12);
        assert_eq!(rs.mdp_action(rs.encode(0, 3, 0)), Some(EAST));
    }
}
