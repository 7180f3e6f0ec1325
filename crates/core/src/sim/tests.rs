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

fn opts(seed: u64) -> WorldOptions {
    WorldOptions {
        max_steps: 40,
        interleaved: true,
        safety_stop: true,
        seed,
    }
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
    let rec = run_episode(&model, &mut p, human, &g, &opts(2), &|| false).unwrap();
    // After every step the human named its intent, and the exact belief knows it.
    for t in 0..rec.reward.len() {
        assert_eq!(rec.said[t], rec.latent[t + 1] as i32, "step {t}");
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
        run_episode(&model, &mut p, human, &g, &opts(seed), &|| false).unwrap()
    };
    let (a, mut b) = (run(5), run(5));
    b.decision_s.clone_from(&a.decision_s); // wall time is the one thing a seed does not fix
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
        let rec = run_episode(&model, &mut p, Box::new(Still), &g, &opts(seed), &|| false).unwrap();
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
