//! LaserTag (Somani, Ye, Hsu & Lee 2013; the third benchmark of Ye et al., JAIR 2017): Tag
//! on a 7 x 11 grid with 8 obstacles, where the robot does not know its own cell and senses
//! with a laser range finder in 8 directions instead.
//!
//! The facts follow the reference C++ DESPOT's example model (AdaCompNUS/despot,
//! `examples/cpp_models/tag/src/laser_tag`), which `benchmarks/check_laser_tag.py` compares
//! transition by transition and observation by observation:
//! * cells are numbered row by row (`y` then `x`) skipping obstacles; `state = robot * N +
//!   opponent` (N cells), plus one terminal state `N * N` (tagged);
//! * actions 0 north (+y), 1 east (+x), 2 south, 3 west, 4 tag; a move into a wall or an
//!   obstacle stays; moving costs 1, tagging pays 10 on the opponent's cell (and ends the
//!   episode), else costs 10; discount 0.95;
//! * the opponent moves away from the robot's cell before the robot's move as in Tag: 0.4
//!   along x (0.2 each way when level), 0.4 along y (likewise), 0.2 stays, a blocked move
//!   staying;
//! * after the step the laser measures, in each of the 8 directions (N, E, S, W, NE, SE, SW,
//!   NW), the distance `d * |dir|` to the first obstacle, map edge or the opponent (`d` the
//!   number of steps to it); reading `r` (an integer, `0 <= r < distance`) has probability
//!   `2 (Phi(min(distance, r + 1) - distance) - Phi(r - distance))`, `Phi` the normal CDF of
//!   standard deviation 2.5 with the reference's approximate error function (Abramowitz &
//!   Stegun 7.1.26) (the lower term dropped at `r = 0`): the distance shortened by
//!   the absolute value of a Gaussian noise, cut at 0 and rounded down. The 8 readings are
//!   independent given the state; the observation packs them 7 bits each (direction `i` in
//!   bits `7i..7i+7`). On the opponent's cell the observation is 101 in every direction.
//! * Initially the robot and the opponent are on independent uniform cells.
//!
//! The reference draws its map at random from the run's seed (`RandomMap(7, 11, 8)`);
//! [`LaserTag::default`] is the map it draws with root seed 0, and the benchmarks give the
//! reference the same map through a parameter file, so both plan on one map.

use crate::error::{CoreError, Result};
use crate::planning::pomdp::{draw_with_rest, Explicit, Obs, Pomdp, State, Step};
use rand::{Rng, RngCore};

pub const TAG_ACTION: usize = 4;
const BEAMS: usize = 8;
const BITS: u32 = 7;
const SAME_CELL_READING: u64 = 101;
const NOISE_SIGMA: f64 = 2.5;
/// N, E, S, W, NE, SE, SW, NW.
const DIRS: [(i32, i32); 8] = [
    (0, 1),
    (1, 0),
    (0, -1),
    (-1, 0),
    (1, 1),
    (1, -1),
    (-1, -1),
    (-1, 1),
];

/// The map of [`LaserTag::default`], row `y = 0` first (`#` an obstacle).
pub const DEFAULT_MAP: [&str; 7] = [
    "....#......",
    "#..........",
    "#.#......#.",
    "......#....",
    "...........",
    "...#....#..",
    "...........",
];

#[derive(Debug, Clone)]
pub struct LaserTag {
    pub discount: f64,
    rows: usize,
    cols: usize,
    /// `grid[y * cols + x]`: the cell index, or -1 for an obstacle.
    grid: Vec<i32>,
    coords: Vec<(i32, i32)>,
    /// `trans[s * 5 + a]`: `(next, p)`, the opponent's cells in increasing order.
    trans: Vec<Vec<(State, f64)>>,
    /// `prob[s * 8 + d][r]`: the probability of reading `r` on beam `d` at state `s` (kept
    /// apart from `cum`: differences of cumulative sums near 1 lose the small ones).
    prob: Vec<Vec<f64>>,
    /// `cum[s * 8 + d]`: their cumulative sums, for drawing.
    cum: Vec<Vec<f64>>,
    map: Vec<String>,
}

impl Default for LaserTag {
    fn default() -> Self {
        LaserTag::from_map(&DEFAULT_MAP).expect("the default map is valid")
    }
}

/// `Phi(x)` for standard deviation 2.5 with the reference's error function: Abramowitz &
/// Stegun (1964) formula 7.1.26, absolute error below 1.5e-7 (the exact `erf` moves the
/// reading probabilities by up to 2e-4 relative, so the reference's is used to match it).
fn normal_cdf(x: f64) -> f64 {
    0.5 * (1.0 + erf_7_1_26(x / (std::f64::consts::SQRT_2 * NOISE_SIGMA)))
}

/// Abramowitz & Stegun 7.1.26: `erf(x) ~ 1 - (a1 t + ... + a5 t^5) exp(-x^2)`,
/// `t = 1 / (1 + p x)`, for `x >= 0`, odd in `x`.
pub fn erf_7_1_26(x: f64) -> f64 {
    const P: f64 = 0.327_591_1;
    const A: [f64; 5] = [
        0.254_829_592,
        -0.284_496_736,
        1.421_413_741,
        -1.453_152_027,
        1.061_405_429,
    ];
    let ax = x.abs();
    let t = 1.0 / (1.0 + P * ax);
    let poly = ((((A[4] * t + A[3]) * t + A[2]) * t + A[1]) * t + A[0]) * t;
    let y = 1.0 - poly * (-ax * ax).exp();
    if x < 0.0 {
        -y
    } else {
        y
    }
}

impl LaserTag {
    /// A LaserTag on `map` (rows `y = 0, 1, ...`, `#` an obstacle, every other character a
    /// free cell; rows of equal length; at least two free cells).
    pub fn from_map(map: &[&str]) -> Result<Self> {
        let rows = map.len();
        let cols = map.first().map_or(0, |r| r.len());
        if rows == 0 || cols == 0 || map.iter().any(|r| r.len() != cols) {
            return Err(CoreError::model(
                "map",
                format!("expected rows of equal, non-zero length, got {rows} rows"),
            ));
        }
        let mut grid = vec![-1; rows * cols];
        let mut coords = Vec::new();
        for (y, row) in map.iter().enumerate() {
            for (x, ch) in row.bytes().enumerate() {
                if ch != b'#' {
                    grid[y * cols + x] = coords.len() as i32;
                    coords.push((x as i32, y as i32));
                }
            }
        }
        if coords.len() < 2 {
            return Err(CoreError::model("map", "needs at least two free cells"));
        }
        let mut m = LaserTag {
            discount: 0.95,
            rows,
            cols,
            grid,
            coords,
            trans: Vec::new(),
            prob: Vec::new(),
            cum: Vec::new(),
            map: map.iter().map(|s| s.to_string()).collect(),
        };
        let n = m.coords.len();
        for s in 0..n * n {
            let (r, o) = (s / n, s % n);
            let opp = m.opponent_moves(r, o);
            for a in 0..5 {
                if a == TAG_ACTION && r == o {
                    m.trans.push(vec![(m.tagged(), 1.0)]);
                    continue;
                }
                let r2 = m.robot_move(r, a);
                m.trans.push(
                    opp.iter()
                        .map(|&(o2, p)| ((r2 * n + o2) as State, p))
                        .collect(),
                );
            }
            for d in 0..BEAMS {
                let dist = m.laser_range(r, o, d);
                let mut acc = 0.0;
                let mut cum = Vec::new();
                let mut probs = Vec::new();
                let mut reading = 0;
                while (reading as f64) < dist {
                    let lo = reading as f64 - dist;
                    let hi = dist.min(reading as f64 + 1.0) - dist;
                    let p = 2.0 * (normal_cdf(hi) - if reading > 0 { normal_cdf(lo) } else { 0.0 });
                    acc += p;
                    cum.push(acc);
                    probs.push(p);
                    reading += 1;
                }
                m.cum.push(cum);
                m.prob.push(probs);
            }
        }
        Ok(m)
    }

    /// Number of free cells.
    pub fn num_cells(&self) -> usize {
        self.coords.len()
    }
    /// The map, row `y = 0` first.
    pub fn map(&self) -> &[String] {
        &self.map
    }
    fn tagged(&self) -> State {
        (self.coords.len() * self.coords.len()) as State
    }
    fn cell_at(&self, x: i32, y: i32) -> Option<usize> {
        if x < 0 || y < 0 || x as usize >= self.cols || y as usize >= self.rows {
            return None;
        }
        let c = self.grid[y as usize * self.cols + x as usize];
        (c >= 0).then_some(c as usize)
    }
    fn robot_move(&self, r: usize, a: usize) -> usize {
        if a >= 4 {
            return r;
        }
        let (x, y) = self.coords[r];
        self.cell_at(x + DIRS[a].0, y + DIRS[a].1).unwrap_or(r)
    }
    /// The opponent's next cells (merged, increasing) with their probabilities.
    fn opponent_moves(&self, r: usize, o: usize) -> Vec<(usize, f64)> {
        let (rx, ry) = self.coords[r];
        let (ox, oy) = self.coords[o];
        let to = |dx: i32, dy: i32| self.cell_at(ox + dx, oy + dy).unwrap_or(o);
        let mut out: Vec<(usize, f64)> = Vec::with_capacity(5);
        let mut add = |c: usize, p: f64| match out.iter_mut().find(|x| x.0 == c) {
            Some(x) => x.1 += p,
            None => out.push((c, p)),
        };
        if ox == rx {
            add(to(1, 0), 0.2);
            add(to(-1, 0), 0.2);
        } else {
            add(to(if ox > rx { 1 } else { -1 }, 0), 0.4);
        }
        if oy == ry {
            add(to(0, 1), 0.2);
            add(to(0, -1), 0.2);
        } else {
            add(to(0, if oy > ry { 1 } else { -1 }), 0.4);
        }
        add(o, 0.2);
        out.sort_unstable_by_key(|x| x.0);
        out
    }
    /// The laser's distance from the robot's cell in direction `d` to the first obstacle,
    /// edge or the opponent.
    fn laser_range(&self, r: usize, o: usize, d: usize) -> f64 {
        let (x, y) = self.coords[r];
        let (dx, dy) = DIRS[d];
        let mut k = 1;
        loop {
            match self.cell_at(x + dx * k, y + dy * k) {
                Some(c) if c != o => k += 1,
                _ => break,
            }
        }
        k as f64 * ((dx * dx + dy * dy) as f64).sqrt()
    }
    /// The reading of beam `dir` in `obs`.
    pub fn reading(obs: Obs, dir: usize) -> u64 {
        (obs >> (dir as u32 * BITS)) & ((1 << BITS) - 1)
    }
    /// The observation on the opponent's cell (and after tagging).
    pub fn same_cell_obs() -> Obs {
        (0..BEAMS).fold(0, |o, d| o | (SAME_CELL_READING << (d as u32 * BITS)))
    }
    fn split(&self, s: State) -> (usize, usize) {
        let n = self.coords.len() as State;
        ((s / n) as usize, (s % n) as usize)
    }
    /// Readings drawn for state `s` (not terminal, robot and opponent apart) from 64 bits.
    fn draw_obs(&self, s: State, mut bits: u64) -> Obs {
        let mut obs = 0;
        for d in 0..BEAMS {
            bits = splitmix(bits);
            let v = (bits >> 11) as f64 / (1u64 << 53) as f64;
            let cum = &self.cum[s as usize * BEAMS + d];
            let r = cum.iter().position(|&c| v < c).unwrap_or(cum.len() - 1);
            obs |= (r as u64) << (d as u32 * BITS);
        }
        obs
    }
}

/// SplitMix64 (Steele, Lea & Flood 2014): a bijective mixer, here one uniform `u` becomes the
/// independent uniforms of the 8 readings.
fn splitmix(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Pomdp for LaserTag {
    fn num_actions(&self) -> usize {
        5
    }
    fn discount(&self) -> f64 {
        self.discount
    }
    fn step(&self, state: State, action: usize, u: f64) -> Step {
        if state == self.tagged() {
            return Step {
                next: state,
                obs: Self::same_cell_obs(),
                reward: 0.0,
                terminal: true,
            };
        }
        let (r, o) = self.split(state);
        let reward = match (action, r == o) {
            (TAG_ACTION, true) => 10.0,
            (TAG_ACTION, false) => -10.0,
            _ => -1.0,
        };
        let (next, rest) = draw_with_rest(&self.trans[state as usize * 5 + action], u);
        if next == self.tagged() {
            return Step {
                next,
                obs: Self::same_cell_obs(),
                reward,
                terminal: true,
            };
        }
        let (r2, o2) = self.split(next);
        let obs = if r2 == o2 {
            Self::same_cell_obs()
        } else {
            self.draw_obs(next, rest.to_bits() ^ u.to_bits().rotate_left(32))
        };
        Step {
            next,
            obs,
            reward,
            terminal: false,
        }
    }
    fn obs_prob(&self, obs: Obs, next: State, _action: usize) -> f64 {
        if next >= self.tagged() {
            return f64::from(u8::from(obs == Self::same_cell_obs()));
        }
        let (r, o) = self.split(next);
        if r == o {
            return f64::from(u8::from(obs == Self::same_cell_obs()));
        }
        let mut p = 1.0;
        for d in 0..BEAMS {
            let probs = &self.prob[next as usize * BEAMS + d];
            match probs.get(Self::reading(obs, d) as usize) {
                Some(&q) => p *= q,
                None => return 0.0,
            }
        }
        p
    }
    fn initial_particles(&self, n: usize, rng: &mut dyn RngCore) -> Vec<State> {
        let cells = self.coords.len();
        (0..n)
            .map(|_| (rng.gen_range(0..cells) * cells + rng.gen_range(0..cells)) as State)
            .collect()
    }
    fn initial_distribution(&self) -> Option<Vec<(State, f64)>> {
        let n = self.tagged();
        Some((0..n).map(|s| (s, 1.0 / n as f64)).collect())
    }
    fn is_terminal(&self, state: State) -> bool {
        state == self.tagged()
    }
    fn reward_range(&self) -> (f64, f64) {
        (-10.0, 10.0)
    }
    /// A state that explains `obs` when no particle does: the particle's opponent with a
    /// robot cell drawn in proportion to `Pr(obs | cell, opponent)`, else any state drawn in
    /// proportion to `Pr(obs | state)` (the readings pin the robot's cell; the opponent is
    /// the belief's guess).
    fn proposal(
        &self,
        next: State,
        action: usize,
        obs: Obs,
        rng: &mut dyn RngCore,
    ) -> Option<State> {
        let n = self.coords.len();
        if next >= self.tagged() {
            return None;
        }
        let (_, o) = self.split(next);
        if obs == Self::same_cell_obs() {
            return Some((o * n + o) as State);
        }
        let pick = |cands: &mut dyn Iterator<Item = State>, rng: &mut dyn RngCore| {
            let w: Vec<(State, f64)> = cands.map(|s| (s, self.obs_prob(obs, s, action))).collect();
            let total: f64 = w.iter().map(|x| x.1).sum();
            if total <= 0.0 {
                return None;
            }
            let mut u = rng.gen::<f64>() * total;
            for &(s, p) in &w {
                if u < p {
                    return Some(s);
                }
                u -= p;
            }
            w.iter().rev().find(|x| x.1 > 0.0).map(|x| x.0)
        };
        pick(&mut (0..n).map(|c| (c * n + o) as State), rng)
            .or_else(|| pick(&mut (0..self.tagged()), rng))
    }
    fn explicit(&self) -> Option<&dyn Explicit> {
        Some(self)
    }
    fn name(&self) -> String {
        "LaserTag".to_string()
    }
    fn contains_state(&self, state: State) -> bool {
        state <= self.tagged()
    }
}

impl Explicit for LaserTag {
    fn num_states(&self) -> usize {
        self.coords.len() * self.coords.len() + 1
    }
    fn transitions(&self, state: State, action: usize, out: &mut Vec<(State, f64)>) {
        out.clear();
        if state >= self.tagged() {
            out.push((state, 1.0));
        } else {
            out.extend_from_slice(&self.trans[state as usize * 5 + action]);
        }
    }
    fn reward(&self, state: State, action: usize) -> f64 {
        if state >= self.tagged() {
            return 0.0;
        }
        let (r, o) = self.split(state);
        match (action, r == o) {
            (TAG_ACTION, true) => 10.0,
            (TAG_ACTION, false) => -10.0,
            _ => -1.0,
        }
    }
}

#[cfg(test)]
mod tests;
