//! The world on the tiny task: the safety stop, reproducibility, and the intent human's
//! bounded activity times.

use super::*;
use crate::planning::pomdp::Pomdp;
use crate::planning::{Despot, DespotConfig};
use crate::robot::{ObservedMap, RobotPomdp};
use crate::task::testing::{tiny_human, tiny_task};
use std::sync::Arc;

fn planner(model: &Arc<RobotPomdp>, seed: u64) -> Despot {
    let m: Arc<dyn Pomdp> = model.clone();
    let config = DespotConfig {
        k: 50,
        time_budget: None,
        max_trials: Some(50),
        seed,
        ..Default::default()
    };
    Despot::new(m, config, &|| false).unwrap()
}

/// One 40-step interleaved episode of `p` on `model` with `human`, world seed `seed`.
fn run_episode(
    model: &Arc<RobotPomdp>,
    p: &mut Despot,
    human: Box<dyn SimHuman>,
    g: &ObservedMap,
    seed: u64,
) -> EpisodeRecord {
    let world = TaskWorld::new(
        model.clone(),
        Box::new(Simulated(human)),
        g.clone(),
        true,
        seed,
    )
    .unwrap();
    let mut state = DespotState::new(true, false, None);
    let mut policy = DespotPolicy {
        planner: p,
        state: &mut state,
    };
    run(Box::new(world), &mut policy, 40, &|| false).unwrap()
}

#[test]
fn a_talking_human_is_heard_through_the_observation() {
    use super::human::Talk;
    use crate::robot::Responses;
    // Every robot action asks; the human always answers truthfully.
    let resp = Responses {
        asks: vec![true; 3],
        p_r: 1.0,
        p_t: 1.0,
        p_a: 0.0,
    };
    let model = Arc::new(
        RobotPomdp::new(tiny_task(), tiny_human(), None)
            .unwrap()
            .with_responses(resp)
            .unwrap(),
    );
    let g = ObservedMap::identity(3);
    let talk = Talk {
        p_r: 1.0,
        p_t: 1.0,
        p_a: 0.0,
    };
    let human = Box::new(AmmHuman::new(tiny_human()).with_talk(talk).unwrap());
    let mut p = planner(&model, 1);
    let rec = run_episode(&model, &mut p, human, &g, 2);
    // After every step the human named its intent, and the exact belief knows it.
    for t in 0..rec.reward.len() {
        assert_eq!(rec.said[t], rec.latent[t + 1], "step {t}");
        let b = &rec.belief[(t + 1) * 2..(t + 2) * 2];
        assert!(
            (b[rec.latent[t + 1] as usize] - 1.0).abs() < 1e-12,
            "step {t}: {b:?}"
        );
    }
}

/// A human that always steps left: it never reaches the cup's side (cell 2) once it left.
struct Still;
impl SimHuman for Still {
    fn reset(&mut self, _: &mut dyn rand::RngCore) -> usize {
        0
    }
    fn act(&mut self, _: usize, _: &mut dyn rand::RngCore) -> usize {
        1
    }
    fn advance(&mut self, _: usize, _: usize, _: &mut dyn rand::RngCore) {}
    fn latent(&self) -> usize {
        0
    }
    fn num_states(&self) -> usize {
        3
    }
    fn num_actions(&self) -> usize {
        3
    }
    fn num_latent(&self) -> usize {
        2
    }
}

#[test]
fn same_seed_same_episode_and_records_fit() {
    let model = Arc::new(RobotPomdp::new(tiny_task(), tiny_human(), None).unwrap());
    let g = ObservedMap::identity(3);
    let run = |seed| {
        let mut p = planner(&model, 3);
        let human = Box::new(AmmHuman::new(tiny_human()));
        run_episode(&model, &mut p, human, &g, seed)
    };
    let (a, mut b) = (run(5), run(5));
    // Wall time is the one thing a seed does not fix.
    for (x, y) in b.search.iter_mut().zip(&a.search) {
        x.time_s = y.time_s;
        x.margin_s = y.margin_s;
    }
    assert_eq!(a, b);
    let n = a.reward.len();
    assert_eq!(a.human.len(), n + 1);
    assert_eq!(a.belief.len(), 2 * (n + 1));
    for b in a.belief.chunks(2) {
        assert!((b[0] + b[1] - 1.0).abs() < 1e-9);
    }
    assert!((a.reward.iter().sum::<f64>() - a.total_reward).abs() < 1e-9);
    // The stop holds the robot with its no-op exactly where the human is beside it.
    for t in 0..n {
        let near = a.human[t] == 2 && a.robot[t] >= 1;
        assert_eq!(a.safety_stop[t], near, "step {t}");
        if near {
            assert_eq!(a.robot_executed[t], 0);
            assert_eq!(a.robot[t + 1], a.robot[t]);
        }
    }
}

#[test]
fn a_human_outside_the_safety_radius_causes_no_stop() {
    let model = Arc::new(RobotPomdp::new(tiny_task(), tiny_human(), None).unwrap());
    let g = ObservedMap::identity(3);
    for seed in 0..10 {
        let mut p = planner(&model, seed);
        let rec = run_episode(&model, &mut p, Box::new(Still), &g, seed);
        let first_away = rec.human.iter().position(|&h| h != 2).unwrap();
        assert!(
            rec.safety_stop[first_away..].iter().all(|&s| !s),
            "seed {seed}"
        );
        assert!(rec.done, "seed {seed}: the robot fills the cup unhindered");
    }
}

#[test]
fn intent_human_works_within_its_interval() {
    // Two intents on the 3-cell line: 0 works at cell 0 for 2..4 steps, 1 at cell 2 for 3..3.
    let mut pi = Vec::new();
    for x in 0..2 {
        for c in 0..3 {
            let target = if x == 0 { 0 } else { 2 };
            let a = if c == target {
                0
            } else if c > target {
                1
            } else {
                2
            };
            let mut row = [0.0; 3];
            row[a] = 1.0;
            pi.extend_from_slice(&row);
        }
    }
    let spec = IntentSpec {
        sizes: (2, 3, 3),
        pi,
        b_x: vec![1.0, 0.0],
        landmark: vec![0, 2],
        duration: vec![(2, 4), (3, 3)],
        next: vec![0.0, 1.0, 1.0, 0.0],
        counts: vec![false, true],
        contexts: 1,
        effects: vec![Effect::None],
        talk: None,
    };
    let mut human = IntentHuman::new(spec).unwrap();
    let g = ObservedMap::identity(3);
    let tr = human_traces(&tiny_task(), &mut human, &g, 20, 400, Some(5), 1).unwrap();
    let (s, x, off) = (tr.s, tr.x, tr.offsets);
    for i in 0..20 {
        let (lo, hi) = (off[i] as usize, off[i + 1] as usize);
        // Runs of an intent at its landmark last within the interval (the last run may be cut).
        let mut t = lo;
        let mut runs = 0;
        while t < hi {
            let xi = x[t];
            let mut at = 0;
            let mut u = t;
            while u < hi && x[u] == xi {
                if s[u] == if xi == 0 { 0 } else { 2 } {
                    at += 1;
                }
                u += 1;
            }
            if u < hi {
                let (a, b) = if xi == 0 { (2, 4) } else { (3, 3) };
                assert!(at >= a && at <= b, "trace {i}: {at} steps at the landmark");
                runs += 1;
            }
            t = u;
        }
        assert!(runs >= 8);
    }
    let bad = IntentSpec {
        sizes: (1, 3, 3),
        pi: vec![1.0 / 3.0; 9],
        b_x: vec![1.0],
        landmark: vec![7],
        duration: vec![(1, 1)],
        next: vec![1.0],
        counts: vec![true],
        contexts: 1,
        effects: vec![Effect::None],
        talk: None,
    };
    assert!(IntentHuman::new(bad)
        .unwrap_err()
        .to_string()
        .contains("landmark"));
}

/// The "A new teammate" recipe of docs/architecture.md on the Rust side: a toy teammate
/// (always steps left, never talks) implements [`Teammate`] and runs in the loop unchanged.
struct Leftist;
impl Teammate for Leftist {
    fn reset(&mut self, _: &mut dyn rand::RngCore) {}
    fn act(&mut self, _t: usize, _s_a: usize, _: &mut dyn rand::RngCore) -> crate::Result<usize> {
        Ok(1)
    }
    fn num_actions(&self) -> Option<usize> {
        Some(3)
    }
    fn kind(&self) -> &'static str {
        "leftist"
    }
}

#[test]
fn a_new_teammate_and_a_script_run_in_the_loop() {
    let model = Arc::new(RobotPomdp::new(tiny_task(), tiny_human(), None).unwrap());
    let g = ObservedMap::identity(3);
    let world = TaskWorld::new(model.clone(), Box::new(Leftist), g.clone(), true, 4).unwrap();
    let mut script = ScriptedPolicy {
        actions: vec![0, 1, 1],
        then: Some(0),
    };
    let rec = run(Box::new(world), &mut script, 12, &|| false).unwrap();
    assert!(rec.human_action.iter().all(|&a| a == 1));
    assert_eq!(&rec.robot_action[..3], &[0, 1, 1]);
    assert!(rec.latent.iter().all(|&x| x == -1));
    assert_eq!(rec.state.len(), rec.reward.len() + 1);
    // An external teammate's step needs its action; a simulated one refuses one.
    let world = TaskWorld::new(
        model.clone(),
        Box::new(External::default()),
        g.clone(),
        true,
        4,
    )
    .unwrap();
    let mut lp = Loop::new(Box::new(world), 3).unwrap();
    let e = lp.step(&mut script, None, &|| false).unwrap_err();
    assert!(e.to_string().starts_with("human_action:"), "{e}");
    assert_eq!(lp.t(), 0);
    lp.step(&mut script, Some((2, None)), &|| false).unwrap();
    assert_eq!(lp.record().human_action, vec![2]);
    let world = TaskWorld::new(model, Box::new(Leftist), g, true, 4).unwrap();
    let mut lp = Loop::new(Box::new(world), 3).unwrap();
    let e = lp
        .step(&mut script, Some((0, None)), &|| false)
        .unwrap_err();
    assert!(e.to_string().contains("chooses its own actions"), "{e}");
}

#[test]
fn the_listening_update_is_bayes_and_sums_like_numpy() {
    let r = crate::robot::Responses {
        asks: vec![true],
        p_r: 0.9,
        p_t: 0.8,
        p_a: 0.1,
    };
    let b = [0.5, 0.25, 0.25];
    let post = super::policy::listened_for_tests(&b, 1, true, &r).unwrap();
    let like = [0.9 * 0.2 / 2.0, 0.9 * 0.8, 0.9 * 0.2 / 2.0];
    let z: f64 = b.iter().zip(&like).map(|(p, l)| p * l).sum();
    for x in 0..3 {
        assert!((post[x] - b[x] * like[x] / z).abs() < 1e-15);
    }
    // numpy's pairwise order for 8..=128 entries: eight partial sums.
    let v: Vec<f64> = (0..19)
        .map(|i| 0.1 * i as f64 + 1e-9 * (i * i) as f64)
        .collect();
    let mut r8 = [0.0; 8];
    r8.copy_from_slice(&v[..8]);
    for i in (8..16).step_by(8) {
        for j in 0..8 {
            r8[j] += v[i + j];
        }
    }
    let want = ((r8[0] + r8[1]) + (r8[2] + r8[3]))
        + ((r8[4] + r8[5]) + (r8[6] + r8[7]))
        + v[16]
        + v[17]
        + v[18];
    assert_eq!(super::policy::pairwise_sum_for_tests(&v), want);
}
