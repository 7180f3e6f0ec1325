use super::*;
use rand::SeedableRng;

fn open_map() -> LaserTag {
    LaserTag::from_map(&["....", "....", "...."]).unwrap()
}

#[test]
fn rows_sum_to_one_and_moves_follow_the_map() {
    let m = LaserTag::default();
    let n = m.num_cells();
    assert_eq!(
        n,
        77 - DEFAULT_MAP
            .iter()
            .map(|r| r.matches('#').count())
            .sum::<usize>()
    );
    let mut row = Vec::new();
    for s in 0..(n * n) as State {
        for a in 0..5 {
            m.transitions(s, a, &mut row);
            let total: f64 = row.iter().map(|x| x.1).sum();
            assert!((total - 1.0).abs() < 1e-12, "{s} {a}");
        }
        for d in 0..BEAMS {
            // 2 Phi(0) = 1 + 1e-9 with the reference's erf (A&S 7.1.26 at 0).
            let c = &m.cum[s as usize * BEAMS + d];
            assert!((c[c.len() - 1] - 1.0).abs() < 2e-9, "{s} {d}: {c:?}");
        }
    }
    // On an open 4 x 3 map the robot in the corner (0, 0) moving north reaches (0, 1).
    let o = open_map();
    assert_eq!(o.robot_move(0, 0), 4);
    assert_eq!(o.robot_move(0, 2), 0); // south into the edge stays
    assert_eq!(o.robot_move(0, 1), 1);
}

#[test]
fn laser_ranges_stop_at_edges_and_the_opponent() {
    let o = open_map(); // cells: y * 4 + x
                        // Robot at (0, 0), opponent at (3, 2): north 3 steps to the edge, east 4, diagonal NE
                        // 3 steps (the edge at y = 3), each sqrt(2) long.
    assert_eq!(o.laser_range(0, 11, 0), 3.0);
    assert_eq!(o.laser_range(0, 11, 1), 4.0);
    assert!((o.laser_range(0, 11, 4) - 3.0 * 2f64.sqrt()).abs() < 1e-12);
    // The opponent at (2, 0) stops the east beam at 2.
    assert_eq!(o.laser_range(0, 2, 1), 2.0);
    assert_eq!(o.laser_range(0, 2, 2), 1.0); // south: the edge right away
}

#[test]
fn reading_probabilities_are_the_folded_gaussian() {
    let o = open_map();
    // Robot (0, 0), opponent (3, 2): the east beam measures 4; Pr(reading 3) =
    // 2 (Phi(0) - Phi(-1)) for sigma 2.5.
    let s = 11;
    let c = &o.cum[s * BEAMS + 1];
    assert_eq!(c.len(), 4);
    let phi = |x: f64| 0.5 * (1.0 + erf_7_1_26(x / (2f64.sqrt() * 2.5)));
    // The approximation is within 1.5e-7 of the exact error function.
    for x in [-3.0, -0.5, 0.0, 0.2, 1.0, 2.5] {
        assert!((erf_7_1_26(x) - libm::erf(x)).abs() < 1.5e-7, "{x}");
    }
    assert!((c[3] - c[2] - 2.0 * (phi(0.0) - phi(-1.0))).abs() < 1e-15);
    assert!((c[0] - 2.0 * phi(-3.0)).abs() < 1e-15);
    // The probabilities themselves, not differences of the sums (tiny ones stay exact).
    let p = &o.prob[s * BEAMS + 1];
    assert_eq!(p[3], 2.0 * (phi(0.0) - phi(-1.0)));
    let far = o.laser_range(0, 11, 4); // NE: 3 sqrt(2)
    let q = &o.prob[s * BEAMS + 4];
    let want0 = 2.0 * phi(1.0 - far);
    assert!((q[0] - want0).abs() <= 1e-15 * want0);
}

#[test]
fn steps_draw_what_obs_prob_says() {
    let m = LaserTag::default();
    let n = m.num_cells();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
    let s = (5 * n + 40) as State;
    let mut counts = std::collections::HashMap::new();
    let draws = 20_000;
    for _ in 0..draws {
        let st = m.step(s, 0, rng.gen::<f64>());
        assert!(m.obs_prob(st.obs, st.next, 0) > 0.0);
        assert_eq!(st.reward, -1.0);
        *counts.entry(st.next).or_insert(0usize) += 1;
    }
    let mut row = Vec::new();
    m.transitions(s, 0, &mut row);
    for (next, p) in row {
        let f = counts.get(&next).copied().unwrap_or(0) as f64 / draws as f64;
        assert!((f - p).abs() < 0.02, "{next}: {f} vs {p}");
    }
    // Beam 0's reading frequencies at one next state match its probabilities.
    let next = *counts.iter().max_by_key(|x| x.1).unwrap().0;
    let (mut hits, mut zeros) = (0, 0);
    for _ in 0..draws {
        let st = m.step(s, 0, rng.gen::<f64>());
        if st.next == next {
            hits += 1;
            zeros += (LaserTag::reading(st.obs, 0) == 0) as usize;
        }
    }
    let p0 = m.cum[next as usize * BEAMS][0];
    assert!(hits > 1000);
    assert!(
        (zeros as f64 / hits as f64 - p0).abs() < 0.04,
        "{zeros}/{hits} vs {p0}"
    );
}

#[test]
fn tagging_ends_and_the_same_cell_is_seen() {
    let m = LaserTag::default();
    let n = m.num_cells();
    let s = (7 * n + 7) as State;
    let st = m.step(s, TAG_ACTION, 0.3);
    assert!(st.terminal && st.reward == 10.0 && m.is_terminal(st.next));
    assert_eq!(st.obs, LaserTag::same_cell_obs());
    assert_eq!(LaserTag::reading(st.obs, 5), 101);
    let st = m.step((7 * n + 8) as State, TAG_ACTION, 0.3);
    assert!(!st.terminal && st.reward == -10.0);
    assert_eq!(m.obs_prob(LaserTag::same_cell_obs(), s, 0), 1.0);
    // The proposal finds a state explaining an observation none of the particles does.
    let mut rng = rand_pcg::Pcg64::seed_from_u64(1);
    let obs = m.step((3 * n + 50) as State, 1, 0.77).obs;
    let rep = m
        .proposal((60 * n + 50) as State, 1, obs, &mut rng)
        .unwrap();
    assert!(m.obs_prob(obs, rep, 1) > 0.0);
}

#[test]
fn bad_maps_are_refused() {
    assert!(matches!(
        LaserTag::from_map(&[]),
        Err(CoreError::InvalidModel { .. })
    ));
    assert!(LaserTag::from_map(&["..", "."]).is_err());
    assert!(LaserTag::from_map(&["#.", "##"]).is_err());
}
