//! The robot partner's POMDP (thesis Sec. 5.4, mixed observability): the kitchen is observed,
//! the human's subtask `x_H` is hidden. One step: the human acts by the AMM's policy,
//! `a_H ~ pi(. | x_H, s_H)` (Eq. 4.2, `s_H` its own state with the held object), beside the
//! robot's action; the kitchen steps by the cooking rules; the subtask moves by
//! `x_H' ~ T_x(. | x_H, s_H, a_H)`. A behaviour-cloning human is the same model with one
//! subtask (`K = 1`), which makes "planning with the BC model" the same search.
//!
//! The state packs into 64 bits: each chef's cell (6 bits), orientation (2) and held object
//! (3); each of two pots' onions (2) and tick + 1 (5); three counter slots (counter index, 5
//! bits, and object, 3 bits; the lowest-indexed loaded counters, so a kitchen with more than
//! three loaded counters is seen through its first three); the subtask (3 bits, the top).
//!
//! Reward: the served soups' points plus, when `shaping > 0`, `shaping` times Overcooked's
//! shaped rewards for the team (3 an onion potted, 3 a dish taken, 5 a soup taken): planning
//! only, the score counts soups.

use super::chef::{greedy_action, Paths};
use super::game::{amm_state, step, Chef, GameState, Pot, Rules, NUM_ACTIONS, NUM_OBJECTS};
use super::layout::Layout;
use crate::error::{CoreError, Result};
use crate::planning::pomdp::draw_with_rest;
use crate::planning::{Explicit, MixedObservability, Obs, Pomdp, State, Step};
use crate::robot::HumanAmm;
use rand::{Rng, RngCore};

const SLOTS: usize = 3;
const X_SHIFT: u32 = 60;
const OBS_MASK: u64 = (1 << X_SHIFT) - 1;

/// The partner's POMDP.
#[derive(Debug, Clone)]
pub struct PartnerPomdp {
    pub layout: Layout,
    pub rules: Rules,
    pub paths: Paths,
    pub human: HumanAmm,
    /// Which chef the robot is (0 or 1); the human is the other.
    pub robot: usize,
    pub discount: f64,
    pub shaping: f64,
    /// The kitchen the search starts from (set each decision) and the subtask prior there.
    pub root: GameState,
    pub root_probs: Vec<f64>,
}

impl PartnerPomdp {
    pub fn new(
        layout: Layout,
        rules: Rules,
        human: HumanAmm,
        robot: usize,
        discount: f64,
        shaping: f64,
    ) -> Result<Self> {
        if robot > 1 {
            return Err(CoreError::config(
                "position",
                format!("expected 0 or 1, got {robot}"),
            ));
        }
        if !(discount > 0.0 && discount <= 1.0) {
            return Err(CoreError::config(
                "discount",
                format!("must lie in (0, 1], got {discount}"),
            ));
        }
        if !(shaping >= 0.0 && shaping.is_finite()) {
            return Err(CoreError::config(
                "shaping",
                format!("must be a number >= 0, got {shaping}"),
            ));
        }
        if !(1..=30).contains(&rules.cook_time) {
            return Err(CoreError::config(
                "cook_time",
                format!("must lie in 1..=30, got {}", rules.cook_time),
            ));
        }
        if layout.num_cells() > 64 || layout.pots.len() > 2 || layout.counters.len() > 32 {
            return Err(CoreError::config(
                "layout",
                format!(
                    "the partner packs at most 64 cells, 2 pots and 32 counters; '{}' has {}, {}, {}",
                    layout.name,
                    layout.num_cells(),
                    layout.pots.len(),
                    layout.counters.len()
                ),
            ));
        }
        let want = 4 * 4 * layout.num_cells();
        if human.num_states() != want
            || human.num_actions() != NUM_ACTIONS
            || human.num_latent() > 8
        {
            return Err(CoreError::model(
                "human",
                format!(
                    "expects an AMM over S = 16 x {} cells = {want} states (cell, orientation, held), \
                     6 actions and at most 8 subtasks; got S = {}, A = {}, K = {}",
                    layout.num_cells(),
                    human.num_states(),
                    human.num_actions(),
                    human.num_latent()
                ),
            ));
        }
        let paths = Paths::new(&layout);
        let root = GameState::start(&layout);
        let root_probs = human.b_x().to_vec();
        Ok(PartnerPomdp {
            layout,
            rules,
            paths,
            human,
            robot,
            discount,
            shaping,
            root,
            root_probs,
        })
    }

    pub fn num_latent(&self) -> usize {
        self.human.num_latent()
    }

    /// The observed part of a kitchen (as the search sees it: three counter slots).
    pub fn observe(&self, g: &GameState) -> u64 {
        let mut v = 0u64;
        let mut sh = 0;
        for c in &g.chefs {
            v |= (c.cell as u64) << sh | (c.ori as u64) << (sh + 6) | (c.held as u64) << (sh + 8);
            sh += 11;
        }
        for p in g.pots.iter().take(2) {
            v |= (p.onions as u64) << sh | ((p.tick + 1) as u64) << (sh + 2);
            sh += 7;
        }
        let mut n = 0;
        for (k, &o) in g
            .counters
            .iter()
            .enumerate()
            .take(self.layout.counters.len())
        {
            if o != 0 && n < SLOTS {
                v |= ((k as u64) | (o as u64) << 5) << sh;
                sh += 8;
                n += 1;
            }
        }
        v
    }

    /// `observed part -> kitchen` (the inverse of [`PartnerPomdp::observe`] on its image).
    pub fn kitchen(&self, obs: u64) -> GameState {
        let mut g = GameState::start(&self.layout);
        let mut sh = 0;
        for c in g.chefs.iter_mut() {
            *c = Chef {
                cell: (obs >> sh & 63) as u8,
                ori: (obs >> (sh + 6) & 3) as u8,
                held: (obs >> (sh + 8) & 7) as u8,
            };
            sh += 11;
        }
        for p in g.pots.iter_mut().take(2) {
            *p = Pot {
                onions: (obs >> sh & 3) as u8,
                tick: (obs >> (sh + 2) & 31) as i8 - 1,
            };
            sh += 7;
        }
        for _ in 0..SLOTS {
            let slot = obs >> sh & 255;
            let o = (slot >> 5) as u8;
            if o != 0 {
                g.counters[(slot & 31) as usize] = o;
            }
            sh += 8;
        }
        g
    }

    fn decode(&self, s: State) -> (GameState, usize) {
        (self.kitchen(s & OBS_MASK), (s >> X_SHIFT) as usize)
    }

    /// The human's action and next subtask drawn with one uniform, the kitchen stepped.
    fn advance(&self, g: &GameState, x: usize, a_r: usize, u: f64) -> (GameState, usize, f64) {
        let h = 1 - self.robot;
        let sh = amm_state(&g.chefs[h]);
        let pi = self.human.pi_row(x, sh);
        let (a_h, rest) = draw_index(pi, u);
        let (x2, _) = draw_index(self.human.t_x_row(x, sh, a_h), rest);
        let mut acts = [0u8; 2];
        acts[self.robot] = a_r as u8;
        acts[h] = a_h as u8;
        let (g2, r) = self.joint_step(g, acts);
        (g2, x2, r)
    }

    /// The kitchen after a joint action and the step's planning reward.
    pub fn joint_step(&self, g: &GameState, acts: [u8; 2]) -> (GameState, f64) {
        let (g2, ev) = step(&self.layout, &self.rules, g, acts);
        let mut r = ev.reward;
        if self.shaping > 0.0 {
            for i in 0..2 {
                r += self.shaping
                    * (3.0 * ev.potted[i] as u8 as f64
                        + 3.0 * ev.dish_pickup[i] as u8 as f64
                        + 5.0 * ev.soup_pickup[i] as u8 as f64);
            }
        }
        (g2, r)
    }

    /// The AMM forward filter over the human's subtask after one real step (Eq. 4.5's
    /// recursion): `b'(x') ∝ sum_x b(x) pi(a_H | x, s_H) T_x(x' | x, s_H, a_H)`; a step no
    /// subtask explains keeps the prior's propagation without the policy term.
    pub fn filter(&self, probs: &[f64], before: &GameState, a_h: usize) -> Result<Vec<f64>> {
        let k = self.num_latent();
        if probs.len() != k || a_h >= NUM_ACTIONS {
            return Err(CoreError::data(
                "probs",
                format!(
                    "expected {k} probabilities and an action < 6, got {} and {a_h}",
                    probs.len()
                ),
            ));
        }
        let sh = amm_state(&before.chefs[1 - self.robot]);
        let mut out = vec![0.0; k];
        for use_pi in [true, false] {
            for (x, &p) in probs.iter().enumerate() {
                let w = if use_pi {
                    p * self.human.pi_row(x, sh)[a_h]
                } else {
                    p
                };
                if w > 0.0 {
                    for (x2, q) in self.human.t_x_row(x, sh, a_h).iter().enumerate() {
                        out[x2] += w * q;
                    }
                }
            }
            let z: f64 = out.iter().sum();
            if z > 0.0 && z.is_finite() {
                out.iter_mut().for_each(|v| *v /= z);
                return Ok(out);
            }
            out.iter_mut().for_each(|v| *v = 0.0);
        }
        Err(CoreError::data(
            "probs",
            "no subtask has positive probability",
        ))
    }
}

/// Inverse-CDF draw of an index from a probability row; the rest of `u` rescaled.
fn draw_index(row: &[f64], u: f64) -> (usize, f64) {
    let mut acc = 0.0;
    for (i, &p) in row.iter().enumerate() {
        if p > 0.0 && u < acc + p {
            return (i, ((u - acc) / p).clamp(0.0, 1.0 - f64::EPSILON));
        }
        acc += p;
    }
    (row.iter().rposition(|&p| p > 0.0).unwrap_or(0), 0.5)
}

impl Pomdp for PartnerPomdp {
    fn num_actions(&self) -> usize {
        NUM_ACTIONS
    }
    fn discount(&self) -> f64 {
        self.discount
    }
    fn step(&self, state: State, action: usize, u: f64) -> Step {
        let (g, x) = self.decode(state);
        let (g2, x2, r) = self.advance(&g, x, action, u);
        let obs = self.observe(&g2);
        Step {
            next: obs | (x2 as u64) << X_SHIFT,
            obs,
            reward: r,
            terminal: false,
        }
    }
    fn obs_prob(&self, obs: Obs, next: State, _action: usize) -> f64 {
        ((next & OBS_MASK) == obs) as u8 as f64
    }
    fn initial_particles(&self, n: usize, rng: &mut dyn RngCore) -> Vec<State> {
        let o = self.observe(&self.root);
        let table: Vec<(usize, f64)> = self.root_probs.iter().cloned().enumerate().collect();
        (0..n)
            .map(|_| o | (draw_with_rest(&table, rng.gen::<f64>()).0 as u64) << X_SHIFT)
            .collect()
    }
    fn is_terminal(&self, _state: State) -> bool {
        false
    }
    fn reward_range(&self) -> (f64, f64) {
        (0.0, 2.0 * self.rules.soup_value + self.shaping * 2.0 * 5.0)
    }
    fn mdp_action(&self, state: State) -> Option<usize> {
        let (g, _) = self.decode(state);
        Some(greedy_action(&self.layout, &self.paths, &self.rules, &g, self.robot) as usize)
    }
    fn explicit(&self) -> Option<&dyn Explicit> {
        Some(self)
    }
    fn mixed(&self) -> Option<&dyn MixedObservability> {
        Some(self)
    }
    fn contains_state(&self, state: State) -> bool {
        let (x, o) = ((state >> X_SHIFT) as usize, state & OBS_MASK);
        let g = self.kitchen(o);
        x < self.num_latent()
            && self.observe(&g) == o
            && g.chefs
                .iter()
                .all(|c| (c.cell as usize) < self.layout.num_cells() && c.held < NUM_OBJECTS)
    }
    fn name(&self) -> String {
        format!(
            "OvercookedPartner({}, robot={}, K={})",
            self.layout.name,
            self.robot,
            self.num_latent()
        )
    }
    fn fingerprint(&self) -> u64 {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        self.name().hash(&mut h);
        self.human.content_hash().hash(&mut h);
        self.discount.to_bits().hash(&mut h);
        self.shaping.to_bits().hash(&mut h);
        h.finish()
    }
}

impl Explicit for PartnerPomdp {
    fn num_states(&self) -> usize {
        usize::MAX
    }
    fn transitions(&self, state: State, action: usize, out: &mut Vec<(State, f64)>) {
        out.clear();
        let (g, x) = self.decode(state);
        let h = 1 - self.robot;
        let sh = amm_state(&g.chefs[h]);
        for (a_h, &p) in self.human.pi_row(x, sh).iter().enumerate() {
            if p <= 0.0 {
                continue;
            }
            let mut acts = [0u8; 2];
            acts[self.robot] = action as u8;
            acts[h] = a_h as u8;
            let o = self.observe(&self.joint_step(&g, acts).0);
            for (x2, &q) in self.human.t_x_row(x, sh, a_h).iter().enumerate() {
                if q > 0.0 {
                    out.push((o | (x2 as u64) << X_SHIFT, p * q));
                }
            }
        }
    }
    fn reward(&self, state: State, action: usize) -> f64 {
        let (g, x) = self.decode(state);
        let h = 1 - self.robot;
        let sh = amm_state(&g.chefs[h]);
        let mut r = 0.0;
        for (a_h, &p) in self.human.pi_row(x, sh).iter().enumerate() {
            let mut acts = [0u8; 2];
            acts[self.robot] = action as u8;
            acts[h] = a_h as u8;
            r += p * self.joint_step(&g, acts).1;
        }
        r
    }
}

impl MixedObservability for PartnerPomdp {
    fn num_hidden(&self) -> usize {
        self.num_latent()
    }
    fn split(&self, state: State) -> (u64, usize) {
        (state & OBS_MASK, (state >> X_SHIFT) as usize)
    }
    fn join(&self, observed: u64, hidden: usize) -> State {
        observed | (hidden as u64) << X_SHIFT
    }
    fn initial_hidden(&self, _rng: &mut dyn RngCore) -> (u64, Vec<f64>) {
        (self.observe(&self.root), self.root_probs.clone())
    }
}
