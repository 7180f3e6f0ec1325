use super::chef::{greedy_action, Paths};
use super::game::*;
use super::layout::*;
use super::partner::PartnerPomdp;
use crate::planning::{Explicit, MixedObservability, Pomdp};
use crate::robot::HumanAmm;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

fn cramped() -> Layout {
    Layout::named("cramped_room").unwrap()
}

#[test]
fn layouts_parse_with_the_datasets_cell_counts() {
    // |S| = 4 n_cells: 24, 56 (asymmetric), ... as docs/real_data.md states for two of them.
    let n: Vec<usize> = LAYOUTS
        .iter()
        .map(|(n, _)| Layout::named(n).unwrap().num_cells())
        .collect();
    assert_eq!(n[0], 6);
    assert_eq!(n[1], 14);
    assert!(Layout::named("kitchen").is_err());
    assert!(Layout::from_grid("x", &["XXX", "X1X", "XXX"]).is_err()); // one start cell
    assert!(Layout::from_grid("x", &["XPXX", "1 2X", "XXXX"]).is_err()); // floor on border
}

#[test]
fn moves_turn_collide_and_swap_like_the_package() {
    let l = cramped();
    let s = GameState::start(&l);
    // chef 0 at (1, 2), chef 1 at (3, 1). West of chef 0 is a counter: it only turns.
    let (s2, _) = step(&l, &Rules::default(), &s, [3, STAY]);
    assert_eq!(s2.chefs[0].cell, s.chefs[0].cell);
    assert_eq!(s2.chefs[0].ori, 3);
    // Both into (2, 1)? chef 0 moves north to (1, 1), chef 1 west to (2, 1): no collision.
    let (s3, _) = step(&l, &Rules::default(), &s, [NORTH, 3]);
    assert_eq!(l.cells[s3.chefs[0].cell as usize], (1, 1));
    assert_eq!(l.cells[s3.chefs[1].cell as usize], (2, 1));
    // Now both aim at (2, 2)?  chef 0 from (1, 1) can't; put them face to face and swap.
    let mut a = s;
    a.chefs[0].cell = l.cell_at(1, 1).unwrap();
    a.chefs[1].cell = l.cell_at(2, 1).unwrap();
    let (b, _) = step(&l, &Rules::default(), &a, [2, 3]); // swap: both stay, both turn
    assert_eq!(
        (b.chefs[0].cell, b.chefs[1].cell),
        (a.chefs[0].cell, a.chefs[1].cell)
    );
    assert_eq!((b.chefs[0].ori, b.chefs[1].ori), (2, 3));
    let mut c = a;
    c.chefs[1].cell = l.cell_at(3, 1).unwrap();
    let (d, _) = step(&l, &Rules::default(), &c, [2, 3]); // same target (2, 1): both stay
    assert_eq!(
        (d.chefs[0].cell, d.chefs[1].cell),
        (c.chefs[0].cell, c.chefs[1].cell)
    );
}

/// The greedy chef beside a chef acting at random (which breaks deadlocks in narrow
/// kitchens) cooks and serves soups, in either position, under both rules: the whole cycle
/// of the rules runs.
#[test]
fn a_greedy_chef_serves_soups_under_both_rules() {
    for l in LAYOUTS.iter().map(|(n, _)| Layout::named(n).unwrap()) {
        let p = Paths::new(&l);
        for auto in [false, true] {
            let rules = Rules {
                auto_cook: auto,
                ..Rules::default()
            };
            for me in 0..2 {
                let mut rng = Pcg64::seed_from_u64(7);
                let mut s = GameState::start(&l);
                let mut total = 0.0;
                for _ in 0..400 {
                    let mut acts = [0u8; 2];
                    acts[me] = greedy_action(&l, &p, &rules, &s, me);
                    acts[1 - me] = rng.gen_range(0..6);
                    let (s2, ev) = step(&l, &rules, &s, acts);
                    total += ev.reward;
                    s = s2;
                }
                let solo = l.name != "forced_coordination"; // there one chef cannot cook alone
                assert!(
                    !solo || total >= 20.0,
                    "{} auto={auto} me={me}: {total}",
                    l.name
                );
            }
        }
    }
}

#[test]
fn pots_cook_for_cook_time_then_give_soup_to_a_dish() {
    let l = cramped();
    let rules = Rules::default();
    let mut s = GameState::start(&l);
    // chef 0 below the pot (2, 0): stand at (2, 1) facing north, holding an onion.
    s.chefs[0] = Chef {
        cell: l.cell_at(2, 1).unwrap(),
        ori: NORTH,
        held: ONION,
    };
    s.chefs[1].cell = l.cell_at(3, 2).unwrap();
    for k in 1..=3 {
        let (s2, ev) = step(&l, &rules, &s, [INTERACT, STAY]);
        assert!(ev.potted[0]);
        assert_eq!(s2.pots[0].onions, k);
        s = s2;
        s.chefs[0].held = ONION;
    }
    let (s2, ev) = step(&l, &rules, &s, [INTERACT, STAY]); // full: the onion stays in hand
    assert!(!ev.potted[0] && s2.chefs[0].held == ONION);
    s.chefs[0].held = NOTHING;
    let (mut s, _) = step(&l, &rules, &s, [INTERACT, STAY]); // start: tick 0 then 1
    assert_eq!(s.pots[0].tick, 1);
    for _ in 0..18 {
        s = step(&l, &rules, &s, [STAY, STAY]).0;
    }
    assert_eq!(s.pots[0].tick, 19);
    s.chefs[0].held = DISH;
    let (s2, ev) = step(&l, &rules, &s, [INTERACT, STAY]); // not ready yet
    assert!(!ev.soup_pickup[0] && s2.pots[0].tick == 20);
    let (s3, ev) = step(&l, &rules, &s2, [INTERACT, STAY]);
    assert!(ev.soup_pickup[0] && s3.chefs[0].held == SOUP + 3 && s3.pots[0] == Pot::default());
}

fn random_amm(l: &Layout, k: usize, rng: &mut Pcg64) -> HumanAmm {
    let s = 16 * l.num_cells();
    let norm = |v: Vec<f64>, n: usize| -> Vec<f64> {
        v.chunks(n)
            .flat_map(|c| {
                let z: f64 = c.iter().sum();
                c.iter().map(move |x| x / z).collect::<Vec<_>>()
            })
            .collect()
    };
    let b = norm((0..k).map(|_| rng.gen::<f64>() + 0.1).collect(), k);
    let t = norm(
        (0..k * s * 6 * k).map(|_| rng.gen::<f64>() + 0.1).collect(),
        k,
    );
    let pi = norm((0..k * s * 6).map(|_| rng.gen::<f64>() + 0.1).collect(), 6);
    HumanAmm::new((k, s, 6), b, t, pi).unwrap()
}

#[test]
fn the_partner_packs_states_and_its_transitions_sum_to_one() {
    let mut rng = Pcg64::seed_from_u64(3);
    for (name, _) in LAYOUTS.iter() {
        let l = Layout::named(name).unwrap();
        let m = PartnerPomdp::new(
            l.clone(),
            Rules::default(),
            random_amm(&l, 5, &mut rng),
            1,
            0.95,
            1.0,
        )
        .unwrap();
        let mut s = m.initial_particles(1, &mut rng)[0];
        let mut row = Vec::new();
        for _ in 0..300 {
            assert!(m.contains_state(s));
            let a = rng.gen_range(0..6);
            m.transitions(s, a, &mut row);
            let z: f64 = row.iter().map(|e| e.1).sum();
            assert!((z - 1.0).abs() < 1e-9);
            let st = m.step(s, a, rng.gen());
            // the generative step lands on a state the explicit rows give mass
            assert!(row.iter().any(|e| e.0 == st.next && e.1 > 0.0));
            assert_eq!(m.split(st.next).0, st.obs);
            // the packing is lossless while at most three counters are loaded
            let g = m.kitchen(st.obs);
            assert_eq!(m.observe(&g), st.obs);
            s = st.next;
        }
    }
}

#[test]
fn the_filter_is_bayes_on_a_two_subtask_brute_force() {
    let l = cramped();
    let mut rng = Pcg64::seed_from_u64(9);
    let amm = random_amm(&l, 2, &mut rng);
    let m = PartnerPomdp::new(l.clone(), Rules::default(), amm.clone(), 0, 0.95, 0.0).unwrap();
    let g = GameState::start(&l);
    let sh = amm_state(&g.chefs[1]);
    let b = [0.3, 0.7];
    let got = m.filter(&b, &g, 2).unwrap();
    let mut want = [0.0; 2];
    for (x, bx) in b.iter().enumerate() {
        for (x2, w) in want.iter_mut().enumerate() {
            *w += bx * amm.pi_row(x, sh)[2] * amm.t_x_row(x, sh, 2)[x2];
        }
    }
    let z = want[0] + want[1];
    assert!((got[0] - want[0] / z).abs() < 1e-12 && (got[1] - want[1] / z).abs() < 1e-12);
    assert!(m.filter(&[1.0], &g, 2).is_err());
}
