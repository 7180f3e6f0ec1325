//! Shortest paths in a kitchen and a greedy chef: the default policy of the partner's
//! search (its rollouts) and a scripted baseline.
//!
//! `dist[t][cell]` is the number of moves from `cell` to a cell next to tile `t` (counter,
//! pot, dispenser or window), ignoring the other chef; `u8::MAX` where unreachable.

use super::game::{is_soup, GameState, Rules, DISH, INTERACT, NOTHING, ONION, STAY};
use super::layout::{Layout, Tile, DIRS};
use std::collections::VecDeque;

/// The interactive tiles of a kitchen and the distances to them.
#[derive(Debug, Clone)]
pub struct Paths {
    /// `(x, y)` and kind of each interactive tile (one that touches a floor cell).
    pub spots: Vec<((u8, u8), Tile)>,
    /// `dist[t * n_cells + cell]`.
    pub dist: Vec<u8>,
    /// `side[t * n_cells + cell]`: the orientation facing tile `t` from `cell` (next to it).
    face: Vec<u8>,
    /// The connected part of the floor each cell is in.
    pub part: Vec<u8>,
    n_cells: usize,
}

impl Paths {
    pub fn new(layout: &Layout) -> Self {
        let n = layout.num_cells();
        let mut spots = Vec::new();
        for y in 0..layout.height as u8 {
            for x in 0..layout.width as u8 {
                let t = layout.tile(x, y);
                if t != Tile::Floor && Self::touching(layout, x, y).next().is_some() {
                    spots.push(((x, y), t));
                }
            }
        }
        let mut dist = vec![u8::MAX; spots.len() * n];
        let mut face = vec![u8::MAX; spots.len() * n];
        for (t, &((x, y), _)) in spots.iter().enumerate() {
            let row = &mut dist[t * n..(t + 1) * n];
            let mut queue = VecDeque::new();
            for (c, o) in Self::touching(layout, x, y) {
                row[c as usize] = 0;
                face[t * n + c as usize] = o;
                queue.push_back(c);
            }
            while let Some(c) = queue.pop_front() {
                for o in 0..4 {
                    let m = layout.neighbour[c as usize * 4 + o];
                    if m != u8::MAX && row[m as usize] == u8::MAX {
                        row[m as usize] = row[c as usize] + 1;
                        queue.push_back(m);
                    }
                }
            }
        }
        let mut part = vec![u8::MAX; n];
        let mut next = 0u8;
        for c0 in 0..n {
            if part[c0] != u8::MAX {
                continue;
            }
            let mut stack = vec![c0 as u8];
            part[c0] = next;
            while let Some(c) = stack.pop() {
                for o in 0..4 {
                    let m = layout.neighbour[c as usize * 4 + o];
                    if m != u8::MAX && part[m as usize] == u8::MAX {
                        part[m as usize] = next;
                        stack.push(m);
                    }
                }
            }
            next += 1;
        }
        Paths {
            spots,
            dist,
            face,
            part,
            n_cells: n,
        }
    }

    /// The floor cells next to tile `(x, y)` and the orientation that faces it from each.
    fn touching(layout: &Layout, x: u8, y: u8) -> impl Iterator<Item = (u8, u8)> + '_ {
        DIRS.iter().enumerate().filter_map(move |(o, (dx, dy))| {
            // standing at (x - dx, y - dy) and facing o looks at (x, y)
            let c = layout.cell_at(x as i64 - *dx as i64, y as i64 - *dy as i64)?;
            Some((c, o as u8))
        })
    }

    #[inline]
    pub fn d(&self, t: usize, cell: u8) -> u8 {
        self.dist[t * self.n_cells + cell as usize]
    }

    /// The action that brings a chef on `cell` facing `ori` one step closer to using tile
    /// `t` (interact once next to it and facing it), avoiding the cell `block`; STAY when
    /// every shorter way is blocked.
    pub fn toward(&self, layout: &Layout, t: usize, cell: u8, ori: u8, block: u8) -> u8 {
        let here = self.d(t, cell);
        if here == 0 {
            let f = self.face[t * self.n_cells + cell as usize];
            return if f == ori { INTERACT } else { f };
        }
        if here == u8::MAX {
            return STAY;
        }
        for o in 0..4u8 {
            let m = layout.neighbour[cell as usize * 4 + o as usize];
            if m != u8::MAX && m != block && self.d(t, m) < here {
                return o;
            }
        }
        // Blocked by the other chef: step aside to any free cell.
        for k in 0..4u8 {
            let o = (cell + k) % 4;
            let m = layout.neighbour[cell as usize * 4 + o as usize];
            if m != u8::MAX && m != block {
                return o;
            }
        }
        STAY
    }

    /// The reachable tile satisfying `want` nearest to `cell`; a tile whose every shortest
    /// way (or whose only spot) the other chef on `block` holds counts 4 moves further.
    pub fn nearest(
        &self,
        layout: &Layout,
        cell: u8,
        block: u8,
        want: impl Fn(usize, Tile) -> bool,
    ) -> Option<usize> {
        let cost = |t: usize| {
            let here = self.d(t, cell) as u32;
            let free = if here == 0 {
                true
            } else {
                (0..4).any(|o| {
                    let m = layout.neighbour[cell as usize * 4 + o];
                    m != u8::MAX && m != block && (self.d(t, m) as u32) < here
                })
            };
            here + if free { 0 } else { 4 }
        };
        (0..self.spots.len())
            .filter(|&t| self.d(t, cell) != u8::MAX && want(t, self.spots[t].1))
            .min_by_key(|&t| cost(t))
    }

    /// Whether tile `t` touches the floor part `p`.
    fn touches_part(&self, t: usize, p: u8) -> bool {
        (0..self.n_cells).any(|c| self.part[c] == p && self.d(t, c as u8) == 0)
    }
}

/// The greedy chef's action for chef `i`: finish what its hands hold (onion to a pot with
/// room, dish to a cooking or ready pot, soup to the window), else start a full idle pot,
/// else take a soup or a needed dish, else fetch an onion; what it cannot bring where it is
/// needed it leaves on a counter the other chef can reach.
pub fn greedy_action(layout: &Layout, paths: &Paths, rules: &Rules, s: &GameState, i: usize) -> u8 {
    let me = s.chefs[i];
    let other = s.chefs[1 - i];
    let pot = |t: Tile| match t {
        Tile::Pot(p) => Some(s.pots[p as usize]),
        _ => None,
    };
    // u8::MAX off counters: never an object code
    let counter = |t: Tile| match t {
        Tile::Counter(k) => s.counters[k as usize],
        _ => u8::MAX,
    };
    let soup_at = |t: Tile| matches!(t, Tile::Counter(k) if is_soup(s.counters[k as usize]));
    let handover = |_: usize, t: Tile| counter(t) == NOTHING;
    let shared = |t: usize, tile: Tile| {
        counter(tile) == NOTHING && paths.touches_part(t, paths.part[other.cell as usize])
    };
    let drop_off = || {
        paths
            .nearest(layout, me.cell, other.cell, shared)
            .or_else(|| paths.nearest(layout, me.cell, other.cell, handover))
    };
    let goal = match me.held {
        // an onion no pot has room for goes on a counter, freeing the hands for a dish
        ONION => paths
            .nearest(layout, me.cell, other.cell, |_, t| {
                pot(t).is_some_and(|p| p.tick < 0 && p.onions < 3)
            })
            .or_else(drop_off),
        DISH => paths
            .nearest(layout, me.cell, other.cell, |_, t| {
                pot(t).is_some_and(|p| p.tick >= 0)
            })
            .or_else(|| {
                paths.nearest(layout, me.cell, other.cell, |_, t| {
                    pot(t).is_some_and(|p| p.onions > 0)
                })
            })
            .or_else(|| {
                let any_pot = paths.nearest(layout, me.cell, other.cell, |_, t| pot(t).is_some());
                if any_pot.is_none() {
                    drop_off()
                } else {
                    None
                }
            }),
        h if is_soup(h) => paths
            .nearest(layout, me.cell, other.cell, |_, t| t == Tile::Serve)
            .or_else(drop_off),
        _ => {
            let dish_out = other.held == DISH || s.counters.contains(&DISH) || is_soup(other.held);
            let start = paths.nearest(layout, me.cell, other.cell, |_, t| {
                pot(t).is_some_and(|p| !rules.auto_cook && p.tick < 0 && p.onions == 3)
            });
            let soup = paths.nearest(layout, me.cell, other.cell, |_, t| soup_at(t));
            let cooking = s.pots.iter().take(layout.pots.len()).any(|p| p.tick >= 0);
            let dish = if cooking && !dish_out {
                paths.nearest(layout, me.cell, other.cell, |_, t| {
                    t == Tile::Dishes || counter(t) == DISH
                })
            } else {
                None
            };
            let room = s
                .pots
                .iter()
                .take(layout.pots.len())
                .any(|p| p.tick < 0 && p.onions < 3);
            let onion = if room {
                paths.nearest(layout, me.cell, other.cell, |_, t| {
                    t == Tile::Onions || counter(t) == ONION
                })
            } else {
                None
            };
            start.or(soup).or(dish).or(onion).or_else(|| {
                // nothing useful: fetch a dish for the next soup
                if dish_out || s.pots.iter().all(|p| p.onions == 0 && p.tick < 0) {
                    None
                } else {
                    paths.nearest(layout, me.cell, other.cell, |_, t| t == Tile::Dishes)
                }
            })
        }
    };
    match goal {
        Some(t) => paths.toward(layout, t, me.cell, me.ori, other.cell),
        None => STAY,
    }
}
