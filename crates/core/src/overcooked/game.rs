//! The cooking rules of Overcooked-AI 1.1.0 (the package's `OvercookedGridworld`): onion soup,
//! three onions a pot, 20 ticks to cook, 20 points a soup; and the study's older rules (a
//! full pot starts cooking by itself) as an option.
//!
//! One step, as the package orders it: the chefs' interactions first, chef 0 then chef 1, on
//! the positions before moving; then the moves, where two chefs that would land on one cell
//! or swap cells both stay (their turns still happen); then every cooking pot ticks.

use super::layout::{Layout, Tile, MAX_COUNTERS, MAX_POTS};

/// Object codes (held, or on a counter): nothing, an onion, a dish, a ready soup of 1-3 onions.
pub const NOTHING: u8 = 0;
pub const ONION: u8 = 1;
pub const DISH: u8 = 2;
/// `SOUP + n` is a ready soup of `n` onions (1..=3).
pub const SOUP: u8 = 2;
pub const NUM_OBJECTS: u8 = 6;

/// The actions of one chef, in the package's order.
pub const NORTH: u8 = 0;
pub const STAY: u8 = 4;
pub const INTERACT: u8 = 5;
pub const NUM_ACTIONS: usize = 6;

#[inline]
pub fn is_soup(obj: u8) -> bool {
    obj > SOUP
}

/// One chef.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Chef {
    pub cell: u8,
    pub ori: u8,
    pub held: u8,
}

/// One pot: onions in it and the cooking tick (`-1` idle; ready at `cook_time`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Pot {
    pub onions: u8,
    pub tick: i8,
}

impl Default for Pot {
    fn default() -> Self {
        Pot {
            onions: 0,
            tick: -1,
        }
    }
}

/// The whole kitchen at one time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct GameState {
    pub chefs: [Chef; 2],
    pub pots: [Pot; MAX_POTS],
    /// Object on each counter, by counter index.
    pub counters: [u8; MAX_COUNTERS],
}

impl GameState {
    /// Both chefs at their start cells facing north, empty-handed; nothing anywhere.
    pub fn start(layout: &Layout) -> Self {
        let chef = |c: u8| Chef {
            cell: c,
            ori: 0,
            held: NOTHING,
        };
        GameState {
            chefs: [chef(layout.start[0]), chef(layout.start[1])],
            pots: [Pot::default(); MAX_POTS],
            counters: [NOTHING; MAX_COUNTERS],
        }
    }
}

/// Which rules cook the soup.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rules {
    /// Ticks a soup cooks (20 in the package and the study).
    pub cook_time: i8,
    /// The study's rules (2019): a pot starts cooking when its third onion goes in. The
    /// package's (1.1.0): a chef with empty hands starts it by interacting, at any count.
    pub auto_cook: bool,
    /// Points for a served three-onion soup (the package's only order); other soups score 0.
    pub soup_value: f64,
}

impl Default for Rules {
    fn default() -> Self {
        Rules {
            cook_time: 20,
            auto_cook: false,
            soup_value: 20.0,
        }
    }
}

/// What happened in one step, per chef (for shaped rewards and the logs).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Events {
    /// Points scored by served soups (both chefs).
    pub reward: f64,
    pub potted: [bool; 2],
    pub dish_pickup: [bool; 2],
    pub soup_pickup: [bool; 2],
    pub delivered: [bool; 2],
    pub started_cooking: [bool; 2],
}

/// One step of the game under `rules` with `actions[i]` (0..6) of chef `i`.
pub fn step(
    layout: &Layout,
    rules: &Rules,
    state: &GameState,
    actions: [u8; 2],
) -> (GameState, Events) {
    let mut s = *state;
    let mut ev = Events::default();
    for (i, &a) in actions.iter().enumerate() {
        if a == INTERACT {
            interact(layout, rules, &mut s, i, &mut ev);
        }
    }
    // Moves: a move into a non-floor tile only turns the chef.
    let old = [s.chefs[0].cell, s.chefs[1].cell];
    let mut new = old;
    for (i, &a) in actions.iter().enumerate() {
        if a < 4 {
            s.chefs[i].ori = a;
            let n = layout.neighbour[old[i] as usize * 4 + a as usize];
            if n != u8::MAX {
                new[i] = n;
            }
        }
    }
    if new[0] == new[1] || (new[0] == old[1] && new[1] == old[0]) {
        new = old;
    }
    s.chefs[0].cell = new[0];
    s.chefs[1].cell = new[1];
    for pot in s.pots.iter_mut().take(layout.pots.len()) {
        if pot.tick >= 0 && pot.tick < rules.cook_time {
            pot.tick += 1;
        }
    }
    (s, ev)
}

fn interact(layout: &Layout, rules: &Rules, s: &mut GameState, i: usize, ev: &mut Events) {
    let chef = s.chefs[i];
    let held = chef.held;
    match layout.facing(chef.cell, chef.ori).0 {
        Tile::Counter(k) => {
            let k = k as usize;
            if held != NOTHING && s.counters[k] == NOTHING {
                s.counters[k] = held;
                s.chefs[i].held = NOTHING;
            } else if held == NOTHING && s.counters[k] != NOTHING {
                s.chefs[i].held = s.counters[k];
                s.counters[k] = NOTHING;
            }
        }
        Tile::Onions if held == NOTHING => s.chefs[i].held = ONION,
        Tile::Dishes if held == NOTHING => {
            s.chefs[i].held = DISH;
            ev.dish_pickup[i] = true;
        }
        Tile::Pot(p) => {
            let pot = &mut s.pots[p as usize];
            if held == NOTHING {
                if !rules.auto_cook && pot.tick < 0 && pot.onions > 0 {
                    pot.tick = 0;
                    ev.started_cooking[i] = true;
                }
            } else if held == DISH {
                if pot.tick >= rules.cook_time {
                    s.chefs[i].held = SOUP + pot.onions;
                    *pot = Pot::default();
                    ev.soup_pickup[i] = true;
                }
            } else if held == ONION && pot.tick < 0 && pot.onions < 3 {
                pot.onions += 1;
                s.chefs[i].held = NOTHING;
                ev.potted[i] = true;
                if rules.auto_cook && pot.onions == 3 {
                    pot.tick = 0;
                }
            }
        }
        Tile::Serve if is_soup(held) => {
            s.chefs[i].held = NOTHING;
            ev.delivered[i] = true;
            if held == SOUP + 3 {
                ev.reward += rules.soup_value;
            }
        }
        _ => {}
    }
}

/// Is the pot's soup ready?
#[inline]
pub fn ready(rules: &Rules, pot: &Pot) -> bool {
    pot.tick >= rules.cook_time
}

/// A chef's state as the AMM of `adacorl.datasets.overcooked` encodes it with the held
/// object: `s = (cell * 4 + orientation) * 4 + held`, held in nothing, onion, dish, soup.
#[inline]
pub fn amm_state(chef: &Chef) -> usize {
    let held = if is_soup(chef.held) {
        3
    } else {
        chef.held as usize
    };
    (chef.cell as usize * 4 + chef.ori as usize) * 4 + held
}

impl GameState {
    /// Length of [`GameState::to_flat`] for `layout`: 3 a chef, 2 a pot, 1 a counter.
    pub fn flat_len(layout: &Layout) -> usize {
        6 + 2 * layout.pots.len() + layout.counters.len()
    }

    /// `[cell, orientation, held] x 2, [onions, tick] per pot, object per counter`.
    pub fn to_flat(&self, layout: &Layout) -> Vec<i64> {
        let mut v = Vec::with_capacity(Self::flat_len(layout));
        for c in &self.chefs {
            v.extend([c.cell as i64, c.ori as i64, c.held as i64]);
        }
        for p in self.pots.iter().take(layout.pots.len()) {
            v.extend([p.onions as i64, p.tick as i64]);
        }
        v.extend(
            self.counters
                .iter()
                .take(layout.counters.len())
                .map(|&o| o as i64),
        );
        v
    }

    /// The inverse of [`GameState::to_flat`], each entry checked (`name` for the error).
    pub fn from_flat(layout: &Layout, rules: &Rules, v: &[i64], name: &str) -> crate::Result<Self> {
        use crate::error::CoreError;
        let bad = |m: String| Err(CoreError::data(name, m));
        if v.len() != Self::flat_len(layout) {
            return bad(format!(
                "expected {} entries for '{}', got {}",
                Self::flat_len(layout),
                layout.name,
                v.len()
            ));
        }
        let mut s = GameState::start(layout);
        for (i, c) in s.chefs.iter_mut().enumerate() {
            let (cell, ori, held) = (v[3 * i], v[3 * i + 1], v[3 * i + 2]);
            if !(0..layout.num_cells() as i64).contains(&cell)
                || !(0..4).contains(&ori)
                || !(0..NUM_OBJECTS as i64).contains(&held)
            {
                return bad(format!(
                    "chef {i}: cell {cell}, orientation {ori}, held {held} out of range"
                ));
            }
            *c = Chef {
                cell: cell as u8,
                ori: ori as u8,
                held: held as u8,
            };
        }
        if s.chefs[0].cell == s.chefs[1].cell {
            return bad(format!("both chefs on cell {}", s.chefs[0].cell));
        }
        for (k, p) in s.pots.iter_mut().take(layout.pots.len()).enumerate() {
            let (n, t) = (v[6 + 2 * k], v[7 + 2 * k]);
            let ok = (0..=3).contains(&n)
                && (-1..=rules.cook_time as i64).contains(&t)
                && (t < 0 || n > 0);
            if !ok {
                return bad(format!(
                    "pot {k}: {n} onions, tick {t} is not a pot's state"
                ));
            }
            *p = Pot {
                onions: n as u8,
                tick: t as i8,
            };
        }
        let base = 6 + 2 * layout.pots.len();
        for k in 0..layout.counters.len() {
            let o = v[base + k];
            if !(0..NUM_OBJECTS as i64).contains(&o) {
                return bad(format!(
                    "counter {k}: object {o} out of range 0..{NUM_OBJECTS}"
                ));
            }
            s.counters[k] = o as u8;
        }
        Ok(s)
    }
}
