//! Tag (Pineau, Gordon & Thrun 2003): a robot must tag an opponent that moves away from it
//! on a 29-cell map, a 10 x 2 corridor (rows y = 0, 1) with a 3 x 3 room on columns 5-7
//! (rows y = 2..4). Moving costs 1, tagging pays 10 when both share a cell (and ends the
//! episode), else costs 10. Discount 0.95.
//!
//! The robot always knows its own cell and sees the opponent only when they share a cell.
//! After the robot's move the opponent moves away from the robot's previous cell: with
//! probability 0.4 along x, 0.4 along y, 0.2 it stays (Pineau et al.: it moves away with
//! probability 0.8). When both share the coordinate, "away" on that axis is either way with
//! equal chance; a move into a wall leaves it in place. Initially the robot's cell is
//! uniform and known, the opponent uniform over the 29 cells.
//!
//! Encoding: `state = robot * 30 + opponent`, opponent 29 = tagged (terminal).
//! Actions: 0 north, 1 south, 2 east, 3 west, 4 tag. Observations: `robot * 2 + seen`.

use crate::planning::pomdp::{
    Explicit, GroupRollout, GroupValue, MixedObservability, Obs, Pomdp, State, Step,
};
use crate::planning::tree::Particle;
use rand::{Rng, RngCore};

pub const TAG: usize = 4;
const CELLS: usize = 29;
const TAGGED: usize = 29;

#[derive(Debug, Clone)]
pub struct Tag {
    pub discount: f64,
    coords: Vec<(i32, i32)>,
    /// `neighbour[c][d]`: the cell one step from c in direction d (north, south, east,
    /// west), or c itself at a wall.
    neighbour: Vec<[usize; 4]>,
    /// The opponent's move distribution per `(robot, opponent)`, `opp_moves[opp_offset[i]..
    /// opp_offset[i + 1]]` with `i = robot * CELLS + opponent`: precomputed so that a step
    /// allocates nothing.
    opp_moves: Vec<(usize, f64)>,
    opp_offset: Vec<u32>,
    /// The same moves as branch-free draw tables, per `robot * CELLS + opponent`: the
    /// cumulative probabilities of all moves but the last (summed in the order
    /// [`draw_with_rest`](crate::planning::pomdp::draw_with_rest) sums them, padded with
    /// infinity) and the cells (padded with the last). A draw with `u` takes the cell at
    /// the count of thresholds `<= u`: the move `draw_with_rest` picks, without a search or
    /// a division.
    opp_draw: Vec<([f64; 4], [u8; 5])>,
}

impl Default for Tag {
    fn default() -> Self {
        let mut coords = Vec::with_capacity(CELLS);
        for y in 0..5 {
            for x in 0..10 {
                if y < 2 || (5..=7).contains(&x) {
                    coords.push((x, y));
                }
            }
        }
        let find = |x: i32, y: i32| coords.iter().position(|&c| c == (x, y));
        let neighbour = (0..CELLS)
            .map(|c| {
                let (x, y) = coords[c];
                [(0, 1), (0, -1), (1, 0), (-1, 0)].map(|(dx, dy)| find(x + dx, y + dy).unwrap_or(c))
            })
            .collect();
        let mut t = Tag {
            discount: 0.95,
            coords,
            neighbour,
            opp_moves: Vec::new(),
            opp_offset: vec![0],
            opp_draw: Vec::new(),
        };
        let mut buf = Vec::with_capacity(5);
        for r in 0..CELLS {
            for o in 0..CELLS {
                t.opponent_moves(r, o, &mut buf);
                t.opp_moves.extend_from_slice(&buf);
                t.opp_offset.push(t.opp_moves.len() as u32);
                let (mut cum, mut cells) = ([f64::INFINITY; 4], [0u8; 5]);
                let mut acc = 0.0;
                for (i, &(c, p)) in buf.iter().enumerate() {
                    if i + 1 < buf.len() {
                        cum[i] = acc + p;
                    }
                    acc += p;
                    cells[i] = c as u8;
                }
                for i in buf.len()..5 {
                    cells[i] = cells[buf.len() - 1];
                }
                t.opp_draw.push((cum, cells));
            }
        }
        t
    }
}

const NORTH: usize = 0;
const SOUTH: usize = 1;
const EAST: usize = 2;
const WEST: usize = 3;

impl Tag {
    #[cfg(test)]
    fn cell(&self, x: i32, y: i32) -> Option<usize> {
        self.coords.iter().position(|&c| c == (x, y))
    }
    /// Actions 0-3 are the directions of `neighbour`; tag (4) stays.
    #[inline]
    fn robot_move(&self, r: usize, action: usize) -> usize {
        if action < 4 {
            self.neighbour[r][action]
        } else {
            r
        }
    }
    /// `(next opponent cell, probability)` given the robot's cell before the move.
    fn opponent_moves(&self, robot: usize, opp: usize, out: &mut Vec<(usize, f64)>) {
        out.clear();
        let (rx, ry) = self.coords[robot];
        let (ox, oy) = self.coords[opp];
        // Away along an axis: one direction, or both (half the mass each) when level.
        let away = |r: i32, o: i32, plus: usize, minus: usize| match o.cmp(&r) {
            std::cmp::Ordering::Greater => (plus, None),
            std::cmp::Ordering::Less => (minus, None),
            std::cmp::Ordering::Equal => (plus, Some(minus)),
        };
        for (first, second) in [away(rx, ox, EAST, WEST), away(ry, oy, NORTH, SOUTH)] {
            match second {
                None => out.push((self.neighbour[opp][first], 0.4)),
                Some(d) => {
                    out.push((self.neighbour[opp][first], 0.2));
                    out.push((self.neighbour[opp][d], 0.2));
                }
            }
        }
        out.push((opp, 0.2));
    }
    #[inline]
    fn moves_of(&self, robot: usize, opp: usize) -> &[(usize, f64)] {
        let i = robot * CELLS + opp;
        &self.opp_moves[self.opp_offset[i] as usize..self.opp_offset[i + 1] as usize]
    }
    /// The opponent's next cell from `opp`, the robot on `robot` before its move, for the
    /// uniform `u`: the move `draw_with_rest` picks (every move has positive mass).
    #[inline]
    fn draw_opponent(&self, robot: usize, opp: usize, u: f64) -> usize {
        let (cum, cells) = &self.opp_draw[robot * CELLS + opp];
        let j = cum.iter().map(|&c| (c <= u) as usize).sum::<usize>();
        cells[j.min(4)] as usize
    }

    /// The belief-level rollout of one group (a shared robot cell and history) with the
    /// opponents' cells as bytes, the cell histogram kept while stepping (the mode needs no
    /// second pass) and the split by "seen" done in place. Same steps, random numbers and
    /// groups as the planner's generic rollout; `None` past the deadline.
    fn rollout_group(
        &self,
        req: &GroupRollout<'_>,
        buf: &mut [(u32, u8)],
        robot: usize,
        counts: &[u32; 30],
        depth: usize,
    ) -> Option<f64> {
        if buf.is_empty() || depth >= req.end {
            return Some(0.0);
        }
        if depth.is_multiple_of(4) && (req.cut)() {
            return None;
        }
        // The mode: the most frequent opponent cell, ties to the smallest state.
        let (mut best, mut best_n) = (0, 0);
        for (o, &c) in counts.iter().enumerate() {
            if c > best_n {
                (best, best_n) = (o, c);
            }
        }
        let a = req.policy.action(self, (robot * 30 + best) as State);
        let n = buf.len();
        let mut live = n;
        let reward = if a == TAG {
            // Opponents on the robot's cell are tagged (+10, terminal), the others cost 10.
            let caught = counts[robot] as usize;
            if caught > 0 {
                let mut i = 0;
                while i < live {
                    if buf[i].1 as usize == robot {
                        live -= 1;
                        buf.swap(i, live);
                    } else {
                        i += 1;
                    }
                }
            }
            10.0 * caught as f64 - 10.0 * (n - caught) as f64
        } else {
            -(n as f64)
        };
        let r2 = self.robot_move(robot, a);
        // Step in place: unseen scenarios gather at the front, seen ones at the back.
        let mut unseen = [0u32; 30];
        let (mut i, mut j) = (0, live);
        while i < j {
            let (sc, o) = buf[i];
            let o2 = self.draw_opponent(robot, o as usize, req.u(sc, depth));
            buf[i].1 = o2 as u8;
            if o2 == r2 {
                j -= 1;
                buf.swap(i, j);
            } else {
                unseen[o2] += 1;
                i += 1;
            }
        }
        let mut value = reward * req.discount_pow[depth];
        let (front, back) = buf[..live].split_at_mut(j);
        value += self.rollout_group(req, front, r2, &unseen, depth + 1)?;
        if !back.is_empty() {
            let mut seen = [0u32; 30];
            seen[r2] = back.len() as u32;
            value += self.rollout_group(req, back, r2, &seen, depth + 1)?;
        }
        Some(value)
    }

    fn obs_of(&self, robot: usize, opp: usize) -> Obs {
        (robot * 2 + (robot == opp || opp == TAGGED) as usize) as Obs
    }
}

impl Pomdp for Tag {
    /// The robot and the opponent on independent uniform cells (the robot sees its own).
    fn initial_distribution(&self) -> Option<Vec<(State, f64)>> {
        let p = 1.0 / (CELLS * CELLS) as f64;
        Some(
            (0..CELLS)
                .flat_map(|r| (0..CELLS).map(move |o| ((r * 30 + o) as State, p)))
                .collect(),
        )
    }
    /// The robot's cell, and whether it shares it with the opponent: one observation.
    fn observation_distribution(
        &self,
        next: State,
        _action: usize,
        out: &mut Vec<(Obs, f64)>,
    ) -> bool {
        out.clear();
        out.push((self.obs_of((next / 30) as usize, (next % 30) as usize), 1.0));
        true
    }
    fn num_actions(&self) -> usize {
        5
    }
    fn discount(&self) -> f64 {
        self.discount
    }
    fn step(&self, state: State, action: usize, u: f64) -> Step {
        let (r, o) = ((state / 30) as usize, (state % 30) as usize);
        if o == TAGGED {
            return Step {
                next: state,
                obs: self.obs_of(r, o),
                reward: 0.0,
                terminal: true,
            };
        }
        if action == TAG && r == o {
            let next = (r * 30 + TAGGED) as State;
            return Step {
                next,
                obs: self.obs_of(r, TAGGED),
                reward: 10.0,
                terminal: true,
            };
        }
        let reward = if action == TAG { -10.0 } else { -1.0 };
        let r2 = self.robot_move(r, action);
        let o2 = self.draw_opponent(r, o, u);
        Step {
            next: (r2 * 30 + o2) as State,
            obs: self.obs_of(r2, o2),
            reward,
            terminal: false,
        }
    }
    fn obs_prob(&self, obs: Obs, next: State, _action: usize) -> f64 {
        let (r, o) = ((next / 30) as usize, (next % 30) as usize);
        (obs == self.obs_of(r, o)) as u8 as f64
    }
    fn initial_particles(&self, n: usize, rng: &mut dyn RngCore) -> Vec<State> {
        let robot = rng.gen_range(0..CELLS);
        (0..n)
            .map(|_| (robot * 30 + rng.gen_range(0..CELLS)) as State)
            .collect()
    }
    fn is_terminal(&self, state: State) -> bool {
        (state % 30) as usize == TAGGED
    }
    fn reward_range(&self) -> (f64, f64) {
        (-10.0, 10.0)
    }
    fn proposal(
        &self,
        next: State,
        _action: usize,
        obs: Obs,
        rng: &mut dyn RngCore,
    ) -> Option<State> {
        let r = (obs / 2) as usize;
        let seen = obs % 2 == 1;
        let o = (next % 30) as usize;
        let o2 = if seen {
            r
        } else if o == r || o == TAGGED {
            let pick = rng.gen_range(0..CELLS - 1);
            if pick >= r {
                pick + 1
            } else {
                pick
            }
        } else {
            o
        };
        Some((r * 30 + o2) as State)
    }
    fn mode_state_with(&self, particles: &[State], scratch: &mut Vec<State>) -> State {
        // Scenarios of one history share the robot's cell: count opponent cells, O(n).
        let robot = particles[0] / 30;
        let mut counts = [0u32; 30];
        for &s in particles {
            if s / 30 != robot {
                return crate::planning::pomdp::mode_by_sort(particles, scratch);
            }
            counts[(s % 30) as usize] += 1;
        }
        // Ties to the smallest state, as the default mode.
        let (mut best, mut best_n) = (0, 0);
        for (o, &c) in counts.iter().enumerate() {
            if c > best_n {
                (best, best_n) = (o, c);
            }
        }
        robot * 30 + best as State
    }
    fn group_rollout(&self, req: &GroupRollout<'_>, group: &[Particle]) -> GroupValue {
        let Some(first) = group.first() else {
            return GroupValue::Value(0.0);
        };
        let robot = (first.state / 30) as usize;
        let mut counts = [0u32; 30];
        let mut buf = Vec::with_capacity(group.len());
        for p in group {
            let (r, o) = ((p.state / 30) as usize, (p.state % 30) as usize);
            if r != robot || o == TAGGED {
                return GroupValue::Unsupported;
            }
            counts[o] += 1;
            buf.push((p.scenario, o as u8));
        }
        match self.rollout_group(req, &mut buf, robot, &counts, req.depth) {
            Some(v) => GroupValue::Value(v),
            None => GroupValue::Cut,
        }
    }
    fn explicit(&self) -> Option<&dyn Explicit> {
        Some(self)
    }
    fn mixed(&self) -> Option<&dyn MixedObservability> {
        Some(self)
    }
    fn name(&self) -> String {
        "Tag".into()
    }
    /// `robot cell * 2 + seen`.
    fn num_observations(&self) -> Option<u64> {
        Some(2 * CELLS as u64)
    }
}

impl Explicit for Tag {
    fn num_states(&self) -> usize {
        CELLS * 30
    }
    fn transitions(&self, state: State, action: usize, out: &mut Vec<(State, f64)>) {
        out.clear();
        let (r, o) = ((state / 30) as usize, (state % 30) as usize);
        if o == TAGGED || (action == TAG && r == o) {
            out.push(((r * 30 + TAGGED) as State, 1.0));
            return;
        }
        let r2 = self.robot_move(r, action);
        out.extend(
            self.moves_of(r, o)
                .iter()
                .map(|&(o2, p)| ((r2 * 30 + o2) as State, p)),
        );
    }
    fn reward(&self, state: State, action: usize) -> f64 {
        let (r, o) = ((state / 30) as usize, (state % 30) as usize);
        match (o == TAGGED, action == TAG) {
            (true, _) => 0.0,
            (false, true) if r == o => 10.0,
            (false, true) => -10.0,
            (false, false) => -1.0,
        }
    }
}

/// The robot's cell is observed, the opponent's cell (or "tagged") is hidden.
impl MixedObservability for Tag {
    fn num_hidden(&self) -> usize {
        30
    }
    fn split(&self, state: State) -> (u64, usize) {
        (state / 30, (state % 30) as usize)
    }
    fn join(&self, observed: u64, hidden: usize) -> State {
        observed * 30 + hidden as u64
    }
    fn num_observed(&self) -> Option<u64> {
        Some(CELLS as u64)
    }
    fn initial_hidden(&self, rng: &mut dyn RngCore) -> (u64, Vec<f64>) {
        let mut p = vec![1.0 / CELLS as f64; 30];
        p[TAGGED] = 0.0;
        (rng.gen_range(0..CELLS) as u64, p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn map_has_29_cells_and_walls_block() {
        let t = Tag::default();
        assert_eq!(t.coords.len(), 29);
        let corner = t.cell(0, 0).unwrap();
        assert_eq!(t.robot_move(corner, 1), corner);
        assert_eq!(
            t.robot_move(t.cell(5, 1).unwrap(), 0),
            t.cell(5, 2).unwrap()
        );
    }

    #[test]
    fn counting_mode_matches_the_sorting_mode() {
        let t = Tag::default();
        let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
        let mut scratch = Vec::new();
        for n in [1usize, 2, 5, 40, 500] {
            let robot = rng.gen_range(0..CELLS) as State;
            let ps: Vec<State> = (0..n)
                .map(|_| robot * 30 + rng.gen_range(0..6) as State)
                .collect();
            let want = crate::planning::pomdp::mode_by_sort(&ps, &mut scratch);
            assert_eq!(t.mode_state_with(&ps, &mut scratch), want);
        }
        // Mixed robot cells fall back to the sorting mode.
        let ps = [30 + 2, 60 + 2, 60 + 2, 30 + 1];
        assert_eq!(t.mode_state(&ps), 62);
    }

    #[test]
    fn draw_tables_pick_the_move_draw_with_rest_picks() {
        let t = Tag::default();
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        for r in 0..CELLS {
            for o in 0..CELLS {
                let moves = t.moves_of(r, o);
                let mut us: Vec<f64> = (0..200).map(|_| rng.gen::<f64>()).collect();
                // The thresholds themselves and their neighbours.
                let mut acc = 0.0;
                for &(_, p) in moves {
                    acc += p;
                    us.extend([acc, acc - 1e-17, acc + 1e-17, 1.0 - f64::EPSILON]);
                }
                for u in us.into_iter().filter(|u| (0.0..1.0).contains(u)) {
                    let want = crate::planning::pomdp::draw_with_rest(moves, u).0;
                    assert_eq!(t.draw_opponent(r, o, u), want, "{r} {o} {u}");
                }
            }
        }
    }

    #[test]
    fn opponent_moves_sum_to_one_and_tag_rewards() {
        let t = Tag::default();
        let mut m = Vec::new();
        for r in 0..CELLS {
            for o in 0..CELLS {
                t.opponent_moves(r, o, &mut m);
                assert!((m.iter().map(|x| x.1).sum::<f64>() - 1.0).abs() < 1e-12);
            }
        }
        let s = (3 * 30 + 3) as State;
        let st = t.step(s, TAG, 0.3);
        assert!(st.terminal && st.reward == 10.0);
        assert_eq!(t.step((3 * 30 + 4) as State, TAG, 0.3).reward, -10.0);
    }
}
