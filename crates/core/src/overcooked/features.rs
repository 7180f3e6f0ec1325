//! The features a behaviour-cloning chef sees (our own hand-made set in the spirit of
//! Carroll et al.'s: where things are and what the pots hold, from one chef's view).
//!
//! For chef `i`, in order ([`num_features`] in all):
//! * its orientation (4, one-hot) and held object (4: nothing, onion, dish, soup);
//! * for each of 8 kinds of target: the moves to the nearest such tile (/ 10) and whether
//!   none is reachable; kinds: onion source (dispenser or counter onion), dish source, pot
//!   with room, cooking pot, ready pot, full idle pot, serving window, empty counter;
//! * each pot slot (2): onions / 3, cooking, ready, cook progress, dx / 5 and dy / 5;
//! * the tile it faces (7, one-hot: floor, empty counter, loaded counter, pot, onions,
//!   dishes, window);
//! * the other chef: dx / 5, dy / 5, orientation (4), held (4);
//! * its own cell (one-hot over the kitchen's floor cells).

use super::chef::Paths;
use super::game::{is_soup, GameState, Rules, DISH, NOTHING, ONION};
use super::layout::{Layout, Tile};

const KINDS: usize = 8;
const POT_SLOTS: usize = 2;

pub fn num_features(layout: &Layout) -> usize {
    8 + 2 * KINDS + 6 * POT_SLOTS + 7 + 10 + layout.num_cells()
}

fn held_cat(h: u8) -> usize {
    if is_soup(h) {
        3
    } else {
        h as usize
    }
}

/// Write chef `i`'s features of `s` into `out` (length [`num_features`]).
pub fn features(
    layout: &Layout,
    paths: &Paths,
    rules: &Rules,
    s: &GameState,
    i: usize,
    out: &mut [f32],
) {
    out.iter_mut().for_each(|v| *v = 0.0);
    let me = s.chefs[i];
    let other = s.chefs[1 - i];
    let mut k = 0;
    out[k + me.ori as usize] = 1.0;
    k += 4;
    out[k + held_cat(me.held)] = 1.0;
    k += 4;
    let pot = |t: Tile| match t {
        Tile::Pot(p) => Some(s.pots[p as usize]),
        _ => None,
    };
    let counter = |t: Tile| match t {
        Tile::Counter(c) => s.counters[c as usize],
        _ => u8::MAX,
    };
    let ct = rules.cook_time;
    let kinds: [&dyn Fn(Tile) -> bool; KINDS] = [
        &|t| t == Tile::Onions || counter(t) == ONION,
        &|t| t == Tile::Dishes || counter(t) == DISH,
        &|t| pot(t).is_some_and(|p| p.tick < 0 && p.onions < 3),
        &|t| pot(t).is_some_and(|p| p.tick >= 0 && p.tick < ct),
        &|t| pot(t).is_some_and(|p| p.tick >= ct),
        &|t| pot(t).is_some_and(|p| p.tick < 0 && p.onions == 3),
        &|t| t == Tile::Serve,
        &|t| counter(t) == NOTHING,
    ];
    for want in kinds.iter() {
        match paths.nearest(layout, me.cell, other.cell, |_, t| want(t)) {
            Some(t) => out[k] = paths.d(t, me.cell) as f32 / 10.0,
            None => out[k + 1] = 1.0,
        }
        k += 2;
    }
    let (mx, my) = layout.cells[me.cell as usize];
    for slot in 0..POT_SLOTS {
        if let (Some(&(px, py)), Some(p)) = (layout.pots.get(slot), s.pots.get(slot)) {
            out[k] = p.onions as f32 / 3.0;
            out[k + 1] = (p.tick >= 0 && p.tick < ct) as u8 as f32;
            out[k + 2] = (p.tick >= ct) as u8 as f32;
            out[k + 3] = p.tick.max(0) as f32 / ct.max(1) as f32;
            out[k + 4] = (px as f32 - mx as f32) / 5.0;
            out[k + 5] = (py as f32 - my as f32) / 5.0;
        }
        k += 6;
    }
    let face = match layout.facing(me.cell, me.ori).0 {
        Tile::Floor => 0,
        Tile::Counter(c) if s.counters[c as usize] == NOTHING => 1,
        Tile::Counter(_) => 2,
        Tile::Pot(_) => 3,
        Tile::Onions => 4,
        Tile::Dishes => 5,
        Tile::Serve => 6,
    };
    out[k + face] = 1.0;
    k += 7;
    let (ox, oy) = layout.cells[other.cell as usize];
    out[k] = (ox as f32 - mx as f32) / 5.0;
    out[k + 1] = (oy as f32 - my as f32) / 5.0;
    out[k + 2 + other.ori as usize] = 1.0;
    out[k + 6 + held_cat(other.held)] = 1.0;
    k += 10;
    out[k + me.cell as usize] = 1.0;
}
