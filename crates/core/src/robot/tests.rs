//! Oracle tests of the robot POMDP on the tiny task: brute-force marginalisation of Eq.
//! 5.1-5.7, Bayes' rule by enumerating latent paths, and the structured MDP solver against
//! value iteration over the flattened table.

use super::*;
use crate::planning::belief::{Belief, ExactBelief};
use crate::planning::pomdp::{Explicit, MixedObservability, Pomdp};
use crate::planning::value_iteration::{value_iteration, value_iteration_table, MdpOptions};
use crate::planning::{Despot, DespotConfig};
use crate::task::testing::{tiny_human, tiny_task};
use rand::SeedableRng;
use rand_pcg::Pcg64;
use std::collections::HashMap;
use std::sync::Arc;

fn model() -> RobotPomdp {
    RobotPomdp::new(tiny_task(), tiny_human(), None).unwrap()
}

/// Dense `Pr(next, event | context, state, action)` of a factor, `[c][s][a][(next, event)]`.
fn dense(f: &crate::task::FactorTable) -> HashMap<(usize, usize, usize, u32, u32), f64> {
    let mut out = HashMap::new();
    let d = f.dims;
    for c in 0..d.contexts {
        for s in 0..d.states {
            for a in 0..d.actions {
                let (n, p, e) = f.row(c, s, a);
                for i in 0..p.len() {
                    if p[i] > 0.0 {
                        *out.entry((c, s, a, n[i], e[i])).or_insert(0.0) += p[i];
                    }
                }
            }
        }
    }
    out
}

/// `T_c(s', x' | s, x, a_R)` and `R_c(s, x, a_R)` by brute force over every `a_H`, human
/// and robot outcome and event (Eq. 5.3-5.7), written from the tables alone.
fn brute(m: &RobotPomdp, state: u64, ar: usize) -> (HashMap<u64, f64>, f64) {
    let t = m.task();
    let (sh, sr, se) = t.sizes();
    let k = m.num_latent();
    let (o, x) = (state / k as u64, (state % k as u64) as usize);
    let (h, r, e) = (
        o as usize % sh,
        (o as usize / sh) % sr,
        o as usize / (sh * sr),
    );
    let mut out = HashMap::new();
    if t.env_terminal(e) {
        out.insert(state, 1.0);
        return (out, 0.0);
    }
    let (th, tr, te) = (dense(t.human()), dense(t.robot()), dense(t.env()));
    let er_n = t.robot().num_events;
    let rw = &t.parts().rewards;
    let c = t.parts().robot_context[h] as usize;
    let mut reward = 0.0;
    for ah in 0..t.human_actions() {
        let pa = m.human().pi_row(x, h)[ah];
        let mut r_sa =
            rw.env[e] + rw.proximity[h * sr + r] + rw.human[h * 3 + ah] + rw.robot[r * 3 + ar];
        for h2 in 0..sh as u32 {
            for eh in 0..t.human().num_events as u32 {
                let ph = th.get(&(0, h, ah, h2, eh)).copied().unwrap_or(0.0);
                if ph == 0.0 {
                    continue;
                }
                for r2 in 0..sr as u32 {
                    for er in 0..er_n as u32 {
                        let pr = tr.get(&(c, r, ar, r2, er)).copied().unwrap_or(0.0);
                        if pr == 0.0 {
                            continue;
                        }
                        let col = eh as usize * er_n + er as usize;
                        for e2 in 0..se as u32 {
                            let pe = te.get(&(0, e, col, e2, 0)).copied().unwrap_or(0.0);
                            if pe == 0.0 {
                                continue;
                            }
                            r_sa += ph * pr * pe * rw.progress[e * se + e2 as usize];
                            for x2 in 0..k {
                                let q = m.human().t_x_row(x, h, ah)[x2];
                                let s2 = ((h2 as usize + sh * (r2 as usize + sr * e2 as usize)) * k
                                    + x2) as u64;
                                *out.entry(s2).or_insert(0.0) += pa * ph * pr * pe * q;
                            }
                        }
                    }
                }
            }
        }
        reward += pa * r_sa;
    }
    out.retain(|_, p| *p > 0.0);
    (out, reward)
}

#[test]
fn compiled_rows_sum_to_one_and_equal_brute_force() {
    let m = model();
    let mut row = Vec::new();
    for s in 0..m.num_states() as u64 {
        for a in 0..m.num_actions() {
            m.transitions(s, a, &mut row);
            let total: f64 = row.iter().map(|x| x.1).sum();
            assert!((total - 1.0).abs() < 1e-12, "state {s} action {a}: {total}");
            let (want, want_r) = brute(&m, s, a);
            assert_eq!(row.len(), want.len(), "state {s} action {a}");
            for &(s2, p) in &row {
                assert!(
                    (p - want[&s2]).abs() < 1e-12,
                    "state {s} action {a} -> {s2}"
                );
            }
            assert!((m.reward(s, a) - want_r).abs() < 1e-12, "reward {s} {a}");
        }
    }
}

#[test]
fn sampled_steps_follow_the_transitions() {
    let m = model();
    let mut rng = Pcg64::seed_from_u64(7);
    let (s, a) = (m.join(m.task().join(1, 1, 0), 1), 2);
    let mut row = Vec::new();
    m.transitions(s, a, &mut row);
    let n = 200_000;
    let mut counts: HashMap<u64, usize> = HashMap::new();
    let mut reward = 0.0;
    for _ in 0..n {
        let st = m.step(s, a, rand::Rng::gen::<f64>(&mut rng));
        *counts.entry(st.next).or_insert(0) += 1;
        assert_eq!(st.obs, st.next / 2);
        reward += st.reward;
    }
    for &(s2, p) in &row {
        let f = counts.get(&s2).copied().unwrap_or(0) as f64 / n as f64;
        assert!(
            (f - p).abs() < 4.0 * (p * (1.0 - p) / n as f64).sqrt() + 1e-4,
            "{s2}: {f} vs {p}"
        );
    }
    assert_eq!(counts.len(), row.len());
    assert!((reward / n as f64 - m.reward(s, a)).abs() < 0.02);
}

/// `Pr(x_t | observations)` by summing over every latent path `x_0..x_t`.
fn posterior_by_paths(m: &RobotPomdp, obs: &[u64], actions: &[usize]) -> Vec<f64> {
    let k = m.num_latent();
    let mut row = Vec::new();
    // paths: (x_t, weight)
    let mut paths: Vec<(Vec<usize>, f64)> = (0..k).map(|x| (vec![x], m.human().b_x()[x])).collect();
    for t in 0..actions.len() {
        let mut next = Vec::new();
        for (path, w) in &paths {
            let s = m.join(obs[t], *path.last().unwrap());
            m.transitions(s, actions[t], &mut row);
            for &(s2, p) in &row {
                if s2 / k as u64 == obs[t + 1] {
                    let mut p2 = path.clone();
                    p2.push((s2 % k as u64) as usize);
                    next.push((p2, w * p));
                }
            }
        }
        paths = next;
    }
    let mut post = vec![0.0; k];
    for (path, w) in &paths {
        post[*path.last().unwrap()] += w;
    }
    let z: f64 = post.iter().sum();
    post.iter().map(|p| p / z).collect()
}

#[test]
fn exact_belief_is_bayes_rule_over_latent_paths() {
    let m = model();
    let mut rng = Pcg64::seed_from_u64(3);
    let mut b = ExactBelief::new(&m, m.task().join(0, 0, 0), m.human().b_x().to_vec()).unwrap();
    let mut state = m.join(m.task().join(0, 0, 0), 1);
    let (mut obs, mut acts) = (vec![state / 2], Vec::new());
    for t in 0..6 {
        let a = [1, 2, 0, 2, 2, 0][t];
        let st = m.step(state, a, rand::Rng::gen::<f64>(&mut rng));
        b.update(&m, a, st.obs, &mut rng).unwrap();
        acts.push(a);
        obs.push(st.obs);
        let want = posterior_by_paths(&m, &obs, &acts);
        for x in 0..2 {
            assert!(
                (b.probs()[x] - want[x]).abs() < 1e-12,
                "step {t}: {:?} vs {want:?}",
                b.probs()
            );
        }
        assert_eq!(b.observed(), st.obs);
        if st.terminal {
            break;
        }
        state = st.next;
    }
}

#[test]
fn structured_mdp_equals_table_value_iteration_and_bounds_from_above() {
    let m = model();
    let tight = MdpOptions {
        tolerance: 1e-12,
        max_iterations: 100_000,
        ..Default::default()
    };
    let table = value_iteration_table(&m, &tight, &|| false).unwrap();
    let ours = value_iteration(&m, &tight, &|| false).unwrap();
    assert!(ours.one_sided);
    for s in 0..m.num_states() {
        assert!(ours.values[s] >= table.values[s] - 1e-9, "state {s}");
        assert!((ours.values[s] - table.values[s]).abs() < 1e-8, "state {s}");
    }
    // An early stop still bounds V* from above.
    let loose = MdpOptions {
        tolerance: 10.0,
        max_iterations: 1,
        ..Default::default()
    };
    let early = solve_mdp(&m, &loose, &|| false, &mut |_| {}).unwrap();
    for s in 0..m.num_states() {
        assert!(early.values[s] >= table.values[s] - 1e-9, "state {s}");
        assert!(
            early.values[s] - early.error_bound <= table.values[s] + 1e-9,
            "state {s}"
        );
    }
    // Greedy actions agree where the table's choice is strict.
    let mut row = Vec::new();
    for s in 0..m.num_states() {
        if m.is_terminal(s as u64) {
            continue;
        }
        let q = |a: usize, row: &mut Vec<(u64, f64)>| {
            m.transitions(s as u64, a, row);
            m.reward(s as u64, a)
                + 0.9
                    * row
                        .iter()
                        .map(|&(s2, p)| p * table.values[s2 as usize])
                        .sum::<f64>()
        };
        let qs: Vec<f64> = (0..3).map(|a| q(a, &mut row)).collect();
        let best = qs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if qs.iter().filter(|&&v| v > best - 1e-6).count() == 1 {
            assert_eq!(
                ours.policy[s] as usize, table.policy[s] as usize,
                "state {s}"
            );
        }
    }
}

#[test]
fn planner_runs_on_the_robot_pomdp() {
    let m: Arc<dyn Pomdp> = Arc::new(model());
    let config = DespotConfig {
        k: 100,
        time_budget: None,
        max_trials: Some(200),
        seed: 1,
        ..Default::default()
    };
    let mut p = Despot::new(m.clone(), config, &|| false).unwrap();
    let mut rng = Pcg64::seed_from_u64(2);
    let b = ExactBelief::initial(m.as_ref(), &mut rng).unwrap();
    let a = p.plan(&b, &|| false).unwrap();
    // From home with an empty cup the robot moves towards the cup.
    assert_eq!(a, 1);
    let st = p.last_stats().unwrap();
    assert!(st.root_upper >= st.root_lower - 1e-9);
    assert!(!st.bounds_crossed);
}

#[test]
fn sizes_that_do_not_fit_are_refused() {
    let human = HumanAmm::new(
        (2, 4, 3),
        vec![0.5, 0.5],
        vec![0.5; 2 * 4 * 3 * 2],
        vec![1.0 / 3.0; 2 * 4 * 3],
    )
    .unwrap();
    let err = RobotPomdp::new(tiny_task(), Arc::new(human), None).unwrap_err();
    assert!(err.to_string().contains("4 observable states"), "{err}");
    let human = HumanAmm::new((1, 3, 2), vec![1.0], vec![1.0; 6], vec![0.5; 6]).unwrap();
    let err = RobotPomdp::new(tiny_task(), Arc::new(human), None).unwrap_err();
    assert!(err.to_string().contains("2 actions"), "{err}");
    let m = model();
    let err = ExactBelief::new(&m, 1_000, vec![0.5, 0.5]).unwrap_err();
    assert!(err.to_string().contains("observed"), "{err}");
}

/// The value of a fixed policy by iterating its Bellman equation over the flattened model.
fn policy_value(m: &RobotPomdp, policy: &[u32]) -> Vec<f64> {
    let n = m.num_states();
    let mut v = vec![0.0; n];
    let mut row = Vec::new();
    for _ in 0..5000 {
        let mut next = vec![0.0; n];
        for s in 0..n {
            if m.is_terminal(s as u64) {
                continue;
            }
            let a = policy[s] as usize;
            m.transitions(s as u64, a, &mut row);
            next[s] = m.reward(s as u64, a)
                + 0.9 * row.iter().map(|&(s2, p)| p * v[s2 as usize]).sum::<f64>();
        }
        v = next;
    }
    v
}

#[test]
fn observation_policy_bounds_the_optimum_from_below_and_ignores_the_intent() {
    let m = model();
    let opts = MdpOptions {
        tolerance: 1e-12,
        max_iterations: 100_000,
        observation_policy: true,
    };
    let sol = solve_mdp(&m, &opts, &|| false, &mut |_| {}).unwrap();
    let low = sol.lower.as_ref().expect("asked for");
    let vstar = value_iteration_table(&m, &opts, &|| false).unwrap().values;
    let exact = policy_value(&m, &low.policy);
    let k = m.num_latent();
    for s in 0..m.num_states() {
        assert!(low.values[s] <= vstar[s] + 1e-9, "state {s}");
        assert!(
            low.values[s] <= exact[s] + 1e-9,
            "state {s}: not below the policy's value"
        );
        assert!(
            (low.values[s] - exact[s]).abs() < 1e-6,
            "state {s}: tight at 1e-12"
        );
        assert_eq!(
            low.policy[s],
            low.policy[s - s % k],
            "state {s}: acts on the intent"
        );
    }
    // A loose evaluation is still below the policy's value (the error bound is subtracted).
    let loose = MdpOptions {
        tolerance: 1.0,
        max_iterations: 2,
        observation_policy: true,
    };
    let early = solve_mdp(&m, &loose, &|| false, &mut |_| {}).unwrap();
    let el = early.lower.unwrap();
    let exact = policy_value(&m, &el.policy);
    for (s, (v, x)) in el.values.iter().zip(&exact).enumerate() {
        assert!(*v <= x + 1e-9, "state {s}");
    }
}
