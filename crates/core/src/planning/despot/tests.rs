//! The planner's tests.

use super::expand::*;
use super::rollout::*;
use super::*;
use crate::planning::belief::{Belief, MAX_PARTICLES};
use crate::planning::belief::{ExactBelief, ParticleBelief};
use crate::planning::bounds::{DefaultPolicySpec, UpperBoundSpec};
use crate::planning::pomdp::{Obs, Pomdp, State};
use crate::planning::problems::Tiger;
use crate::planning::tree::{Particle, VNodeId};
use rand::{Rng, RngCore, SeedableRng};
use rand_pcg::Pcg64;
use std::sync::Arc;

fn cfg(trials: u64, seed: u64) -> DespotConfig {
    DespotConfig {
        k: 200,
        time_budget: None,
        max_trials: Some(trials),
        seed,
        ..Default::default()
    }
}

#[test]
fn tiger_listens_first_and_opens_when_confident() {
    let model: Arc<dyn Pomdp> = Arc::new(Tiger::default());
    for threads in [1, 2] {
        let config = DespotConfig {
            threads,
            ..cfg(300, 1)
        };
        let mut p = Despot::new(model.clone(), config, &|| false).unwrap();
        let mut rng = Pcg64::seed_from_u64(3);
        let mut b = ExactBelief::initial(model.as_ref(), &mut rng).unwrap();
        assert_eq!(p.plan(&b, &|| false).unwrap(), 0);
        for _ in 0..3 {
            b.update(model.as_ref(), 0, 1, &mut rng).unwrap();
        }
        // After three "hear right" the tiger is right with prob ~0.995: open left.
        assert_eq!(p.plan(&b, &|| false).unwrap(), 1);
        let st = p.last_stats().unwrap();
        assert!(st.trials > 0 && st.root_upper >= st.root_lower);
    }
}

#[test]
fn same_seed_same_actions() {
    let model: Arc<dyn Pomdp> = Arc::new(Tiger::default());
    let run = |seed| {
        let mut p = Despot::new(model.clone(), cfg(50, seed), &|| false).unwrap();
        let mut rng = Pcg64::seed_from_u64(9);
        let b = ParticleBelief::initial(model.as_ref(), 100, &mut rng).unwrap();
        (0..5)
            .map(|_| p.plan(&b, &|| false).unwrap())
            .collect::<Vec<_>>()
    };
    assert_eq!(run(4), run(4));
}

#[test]
fn bad_config_names_the_option() {
    let model: Arc<dyn Pomdp> = Arc::new(Tiger::default());
    let bad = DespotConfig {
        k: 0,
        ..Default::default()
    };
    let err = Despot::new(model.clone(), bad, &|| false).err().unwrap();
    assert!(matches!(err, CoreError::InvalidConfig { ref name, .. } if name == "K"));
    let bad = DespotConfig {
        time_budget: Some(-1.0),
        ..Default::default()
    };
    let err = Despot::new(model.clone(), bad, &|| false).err().unwrap();
    assert!(matches!(err, CoreError::InvalidConfig { ref name, .. } if name == "time_budget"));
    let bad = DespotConfig {
        threads: MAX_THREADS + 1,
        ..Default::default()
    };
    let err = Despot::new(model.clone(), bad, &|| false).err().unwrap();
    assert!(matches!(err, CoreError::InvalidConfig { ref name, .. } if name == "threads"));
    for r in [0.0, -0.5, 1.5, f64::NAN] {
        let bad = DespotConfig {
            reuse_min: Some(r),
            ..Default::default()
        };
        let err = Despot::new(model.clone(), bad, &|| false).err().unwrap();
        assert!(
            matches!(err, CoreError::InvalidConfig { ref name, .. } if name == "reuse_min"),
            "{r}"
        );
    }
}

#[test]
fn adaptive_margin_learns_the_overrun_and_bad_margin_is_refused() {
    use crate::planning::problems::RockSample;
    let model: Arc<dyn Pomdp> = Arc::new(RockSample::new(7, 8).unwrap());
    let budget = 0.02;
    let config = DespotConfig {
        k: 100,
        time_budget: Some(budget),
        ..Default::default()
    };
    let mut p = Despot::new(model.clone(), config.clone(), &|| false).unwrap();
    let mut rng = Pcg64::seed_from_u64(1);
    let b = ParticleBelief::initial(model.as_ref(), 100, &mut rng).unwrap();
    p.plan(&b, &|| false).unwrap();
    assert_eq!(
        p.last_stats().unwrap().margin_s,
        MARGIN_PRIOR * budget,
        "no history, the prior margin"
    );
    for _ in 0..4 {
        p.plan(&b, &|| false).unwrap();
    }
    // The margin of a decision comes from the overruns recorded before it.
    let before: Vec<f64> = p.overruns.iter().copied().collect();
    p.plan(&b, &|| false).unwrap();
    let st = p.last_stats().unwrap();
    // With fewer than 511 decisions the margin is MARGIN_FACTOR times the largest
    // recorded overrun, never more than half the budget.
    let worst = before.iter().copied().fold(0.0, f64::max);
    assert!(!before.is_empty());
    assert!(
        st.margin_s == (MARGIN_FACTOR * worst).min(0.5 * budget),
        "{st:?} {:?}",
        p.overruns
    );
    // A fixed margin is used as given.
    let fixed = DespotConfig {
        time_margin: Some(0.005),
        ..config.clone()
    };
    let mut p = Despot::new(model.clone(), fixed, &|| false).unwrap();
    p.plan(&b, &|| false).unwrap();
    assert_eq!(p.last_stats().unwrap().margin_s, 0.005);
    for m in [-0.001, budget, f64::NAN] {
        let bad = DespotConfig {
            time_margin: Some(m),
            ..config.clone()
        };
        let err = Despot::new(model.clone(), bad, &|| false).err().unwrap();
        assert!(
            matches!(err, CoreError::InvalidConfig { ref name, .. } if name == "time_margin"),
            "{m}"
        );
    }
}

#[test]
fn sizes_and_budgets_are_capped_before_allocating() {
    let model: Arc<dyn Pomdp> = Arc::new(Tiger::default());
    let bad = |c: DespotConfig| match Despot::new(model.clone(), c, &|| false) {
        Err(CoreError::InvalidConfig { name, .. }) => name,
        Err(e) => panic!("wrong error {e}"),
        Ok(_) => panic!("accepted"),
    };
    let base = DespotConfig::default();
    assert_eq!(
        bad(DespotConfig {
            depth: 1 << 40,
            ..base.clone()
        }),
        "D"
    );
    assert_eq!(
        bad(DespotConfig {
            depth: usize::MAX,
            ..base.clone()
        }),
        "D"
    );
    assert_eq!(
        bad(DespotConfig {
            k: MAX_PARTICLES + 1,
            ..base.clone()
        }),
        "K"
    );
    assert_eq!(
        bad(DespotConfig {
            k: 1 << 20,
            depth: 1 << 10,
            ..base.clone()
        }),
        "D"
    );
    for t in [1e300, f64::INFINITY, f64::NAN, MAX_SECONDS * 2.0] {
        let c = DespotConfig {
            time_budget: Some(t),
            ..base.clone()
        };
        assert_eq!(bad(c), "time_budget", "{t}");
    }
    let c = DespotConfig {
        time_budget: None,
        max_trials: Some(1),
        time_margin: Some(1e300),
        ..base.clone()
    };
    assert_eq!(bad(c), "time_margin");
    // The largest budget converts to a deadline without a panic.
    let c = DespotConfig {
        k: 10,
        depth: 3,
        time_budget: Some(MAX_SECONDS),
        max_trials: Some(3),
        ..base
    };
    let mut p = Despot::new(model.clone(), c, &|| false).unwrap();
    let mut rng = Pcg64::seed_from_u64(1);
    let b = ParticleBelief::initial(model.as_ref(), 10, &mut rng).unwrap();
    p.plan(&b, &|| false).unwrap();
}

#[test]
fn the_planner_refuses_a_belief_of_another_model() {
    use crate::planning::problems::{RockSample, Tag};
    let cfg = DespotConfig {
        k: 20,
        depth: 5,
        time_budget: None,
        max_trials: Some(5),
        ..Default::default()
    };
    let mut rng = Pcg64::seed_from_u64(2);
    let tag: Arc<dyn Pomdp> = Arc::new(Tag::default());
    let rs: Arc<dyn Pomdp> = Arc::new(RockSample::new(11, 11).unwrap());
    let rs_belief = ParticleBelief::initial(rs.as_ref(), 20, &mut rng).unwrap();
    let tag_belief = ParticleBelief::initial(tag.as_ref(), 20, &mut rng).unwrap();
    let mut on_tag = Despot::new(tag.clone(), cfg.clone(), &|| false).unwrap();
    let e = on_tag.plan(&rs_belief, &|| false).unwrap_err();
    assert!(
        matches!(&e, CoreError::InvalidData { name, .. } if name == "belief"),
        "{e}"
    );
    let mut on_rs = Despot::new(rs, cfg, &|| false).unwrap();
    let e = on_rs.plan(&tag_belief, &|| false).unwrap_err();
    assert!(e.to_string().contains("built for Tag"), "{e}");
    assert!(on_tag.plan(&tag_belief, &|| false).is_ok());
    let e = on_tag.action_after(58, &tag_belief, &|| false).unwrap_err();
    assert!(
        matches!(&e, CoreError::InvalidData { name, .. } if name == "obs"),
        "{e}"
    );
}

#[test]
fn margin_rank_keeps_the_exceedance_rate_below_one_percent() {
    assert_eq!(margin_rank(1), 1);
    assert_eq!(margin_rank(400), 1);
    assert_eq!(margin_rank(MARGIN_WINDOW), 2);
    for n in 99..=MARGIN_WINDOW {
        let k = margin_rank(n) as f64;
        assert!(k / (n as f64 + 1.0) <= 0.01, "{n}");
        assert!(n < 255 || k / (n as f64 + 1.0) <= 1.0 / 256.0, "{n}");
    }
}

/// A model without its [`Pomdp::group_rollout`]: the planner simulates every rollout.
struct Simulated(Arc<dyn Pomdp>);

impl Pomdp for Simulated {
    fn num_actions(&self) -> usize {
        self.0.num_actions()
    }
    fn discount(&self) -> f64 {
        self.0.discount()
    }
    fn step(&self, s: State, a: usize, u: f64) -> crate::planning::Step {
        self.0.step(s, a, u)
    }
    fn obs_prob(&self, o: Obs, s: State, a: usize) -> f64 {
        self.0.obs_prob(o, s, a)
    }
    fn initial_particles(&self, n: usize, rng: &mut dyn RngCore) -> Vec<State> {
        self.0.initial_particles(n, rng)
    }
    fn is_terminal(&self, s: State) -> bool {
        self.0.is_terminal(s)
    }
    fn reward_range(&self) -> (f64, f64) {
        self.0.reward_range()
    }
    fn mode_state_with(&self, p: &[State], scratch: &mut Vec<State>) -> State {
        self.0.mode_state_with(p, scratch)
    }
    fn explicit(&self) -> Option<&dyn crate::planning::Explicit> {
        self.0.explicit()
    }
    fn mixed(&self) -> Option<&dyn crate::planning::MixedObservability> {
        self.0.mixed()
    }
    fn mdp_upper_bound(&self, s: State) -> Option<f64> {
        self.0.mdp_upper_bound(s)
    }
    fn mdp_action(&self, s: State) -> Option<usize> {
        self.0.mdp_action(s)
    }
    fn name(&self) -> String {
        self.0.name()
    }
    fn num_observations(&self) -> Option<u64> {
        self.0.num_observations()
    }
    fn fingerprint(&self) -> u64 {
        self.0.fingerprint()
    }
}

#[test]
fn model_rollouts_equal_the_simulated_ones() {
    use crate::planning::problems::{RockSample, Tag};
    let models: Vec<(Arc<dyn Pomdp>, DefaultPolicySpec)> = vec![
        (
            Arc::new(RockSample::new(7, 8).unwrap()),
            DefaultPolicySpec::ModeMdp,
        ),
        (
            Arc::new(RockSample::new(7, 8).unwrap()),
            DefaultPolicySpec::FixedAction(1),
        ),
        (
            Arc::new(RockSample::new(5, 3).unwrap()),
            DefaultPolicySpec::FixedAction(4),
        ),
        (
            Arc::new(RockSample::new(5, 3).unwrap()),
            DefaultPolicySpec::FixedAction(0),
        ),
        (
            Arc::new(RockSample::new(11, 11).unwrap()),
            DefaultPolicySpec::ModeMdp,
        ),
        (Arc::new(Tag::default()), DefaultPolicySpec::ModeMdp),
        (Arc::new(Tag::default()), DefaultPolicySpec::FixedAction(4)),
    ];
    for (model, dp) in models {
        let config = DespotConfig {
            k: 100,
            depth: 40,
            time_budget: None,
            max_trials: Some(30),
            default_policy: dp.clone(),
            seed: 5,
            ..Default::default()
        };
        let sim: Arc<dyn Pomdp> = Arc::new(Simulated(model.clone()));
        let mut fast = Despot::new(model.clone(), config.clone(), &|| false).unwrap();
        let mut slow = Despot::new(sim, config, &|| false).unwrap();
        let mut rng = Pcg64::seed_from_u64(8);
        for _ in 0..3 {
            let b = ParticleBelief::initial(model.as_ref(), 100, &mut rng).unwrap();
            let (a, b2) = (
                fast.plan(&b, &|| false).unwrap(),
                slow.plan(&b, &|| false).unwrap(),
            );
            let (f, s) = (fast.last_stats().unwrap(), slow.last_stats().unwrap());
            let what = format!("{} {dp:?}: {f:?} {s:?}", model.name());
            // Rounding can break a tie between two children differently, so the trees
            // may differ by a few nodes; the decision and the root's bounds do not.
            assert_eq!(a, b2, "{what}");
            assert!((f.root_lower - s.root_lower).abs() < 1e-9, "{what}");
            assert!((f.root_upper - s.root_upper).abs() < 1e-9, "{what}");
            assert!(f.root_lower <= f.root_upper + 1e-9, "{what}");
        }
    }
}

/// The default-policy value of `group` from `depth`, weighted, with streams from `seed`.
fn rollout_value(
    model: &dyn Pomdp,
    dp: &DefaultPolicySpec,
    group: &[Particle],
    depth: usize,
    seed: u64,
) -> f64 {
    let cfg = DespotConfig {
        k: 64,
        depth: 30,
        default_policy: dp.clone(),
        ..Default::default()
    };
    let (upper, default) = resolve(model, &UpperBoundSpec::Constant(0.0), dp, &|| false).unwrap();
    let mut rng = Pcg64::seed_from_u64(seed);
    let s = Ctx {
        model,
        cfg: &cfg,
        upper: &upper,
        default: &default,
        streams: (0..64 * 31).map(|_| rng.gen::<f64>()).collect(),
        discount_pow: (0..=32).map(|d| model.discount().powi(d)).collect(),
        inv_k: 1.0 / 64.0,
    };
    s.rollout(group, depth, &mut Scratch::default(), None)
        .unwrap()
}

#[test]
fn model_rollout_values_equal_the_simulated_ones_node_by_node() {
    use crate::planning::problems::{RockSample, Tag};
    let mut rng = Pcg64::seed_from_u64(21);
    let rs: Arc<dyn Pomdp> = Arc::new(RockSample::new(7, 8).unwrap());
    let tag: Arc<dyn Pomdp> = Arc::new(Tag::default());
    for trial in 0..60u64 {
        let n = rng.gen_range(1..64usize);
        let depth = rng.gen_range(0..32usize);
        let scenarios = |rng: &mut Pcg64| -> Vec<u32> {
            let mut all: Vec<u32> = (0..64).collect();
            for i in 0..n {
                let j = rng.gen_range(i..64);
                all.swap(i, j);
            }
            all.truncate(n);
            all
        };
        let cell = rng.gen_range(0..49u64);
        // Skewed rock masks, so that some rocks are good in most scenarios.
        let rs_group: Vec<Particle> = scenarios(&mut rng)
            .into_iter()
            .map(|scenario| Particle {
                scenario,
                state: (cell << 8) | (rng.gen::<u64>() & rng.gen::<u64>() | 0b1001) & 0xff,
            })
            .collect();
        let robot = rng.gen_range(0..29u64);
        let tag_group: Vec<Particle> = scenarios(&mut rng)
            .into_iter()
            .map(|scenario| Particle {
                scenario,
                state: robot * 30 + rng.gen_range(0..29u64).min(rng.gen_range(0..29u64)),
            })
            .collect();
        for (model, group, dp) in [
            (&rs, &rs_group, DefaultPolicySpec::ModeMdp),
            (&rs, &rs_group, DefaultPolicySpec::FixedAction(1)),
            (&rs, &rs_group, DefaultPolicySpec::FixedAction(4)),
            (&rs, &rs_group, DefaultPolicySpec::FixedAction(2)),
            (&tag, &tag_group, DefaultPolicySpec::ModeMdp),
            (&tag, &tag_group, DefaultPolicySpec::FixedAction(4)),
            (
                &tag,
                &tag_group,
                DefaultPolicySpec::FixedAction(trial as usize % 4),
            ),
        ] {
            let sim = Simulated(model.clone());
            let fast = rollout_value(model.as_ref(), &dp, group, depth, trial);
            let slow = rollout_value(&sim, &dp, group, depth, trial);
            assert!(
                (fast - slow).abs() <= 1e-9 * (1.0 + slow.abs()),
                "{} {dp:?} depth {depth} n {n}: {fast} vs {slow}",
                model.name()
            );
        }
    }
}

/// K = 100, D = 40, a trial cap and no clock: searches independent of the machine.
fn capped(trials: u64, threads: usize, seed: u64) -> DespotConfig {
    DespotConfig {
        k: 100,
        depth: 40,
        time_budget: None,
        max_trials: Some(trials),
        threads,
        seed,
        ..Default::default()
    }
}

#[test]
fn parallel_search_is_reproducible_and_keeps_the_bounds_ordered() {
    use crate::planning::problems::{RockSample, Tag};
    let models: Vec<Arc<dyn Pomdp>> = vec![
        Arc::new(Tiger::default()),
        Arc::new(RockSample::new(7, 8).unwrap()),
        Arc::new(Tag::default()),
    ];
    for model in models {
        for threads in [2, 3] {
            let config = capped(60, threads, 3);
            let run = || {
                let mut p = Despot::new(model.clone(), config.clone(), &|| false).unwrap();
                let mut rng = Pcg64::seed_from_u64(4);
                (0..3)
                    .map(|_| {
                        let b = ParticleBelief::initial(model.as_ref(), 100, &mut rng).unwrap();
                        let a = p.plan(&b, &|| false).unwrap();
                        let st = p.last_stats().unwrap().clone();
                        assert!(st.root_lower <= st.root_upper + 1e-9, "{st:?}");
                        assert!(st.trials <= 60 && st.trials > 0, "{st:?}");
                        (
                            a,
                            st.num_vnodes,
                            st.root_lower.to_bits(),
                            st.root_upper.to_bits(),
                        )
                    })
                    .collect::<Vec<_>>()
            };
            assert_eq!(run(), run(), "{} threads {threads}", model.name());
        }
    }
}

fn rock_sample_and_tag() -> Vec<Arc<dyn Pomdp>> {
    use crate::planning::problems::{RockSample, Tag};
    vec![
        Arc::new(RockSample::new(7, 8).unwrap()),
        Arc::new(Tag::default()),
    ]
}

#[test]
fn the_flat_tree_keeps_counts_scenarios_and_bounds_consistent() {
    for model in rock_sample_and_tag() {
        for threads in [1, 2] {
            let mut p = Despot::new(model.clone(), capped(80, threads, 5), &|| false).unwrap();
            let mut rng = Pcg64::seed_from_u64(6);
            // Two decisions: the second grows its tree in the first one's memory.
            for _ in 0..2 {
                let b = ParticleBelief::initial(model.as_ref(), 100, &mut rng).unwrap();
                p.plan(&b, &|| false).unwrap();
                assert_tree_consistent(&p, model.as_ref());
            }
        }
    }
}

/// The last tree's invariants: bounds ordered; expanded nodes (and the root) store
/// their scenarios, which are the parent's stepped with the parent action (with the
/// search's random numbers), of the node's observation, in the parent's order; an
/// action's children hold no more scenarios than their parent.
fn assert_tree_consistent(p: &Despot, model: &dyn Pomdp) {
    let tree = p.released.as_ref().unwrap();
    let mut stored = 0;
    for (i, v) in tree.vnodes.iter().enumerate() {
        let id = VNodeId(i as u32);
        assert!(v.lower <= v.upper + 1e-9, "{}: node {i}", model.name());
        if !v.children.is_empty() || v.parent.is_none() {
            assert_eq!(v.particles.len, v.count);
        }
        if let (false, Some(q)) = (v.particles.is_empty(), v.parent) {
            stored += 1;
            let q = tree.q(q);
            let parent = tree.v(q.parent);
            let want: Vec<Particle> = tree
                .particles_of(q.parent)
                .iter()
                .filter_map(|x| {
                    let u = p_stream(p, x.scenario, parent.depth);
                    let st = model.step(x.state, q.action, u);
                    (!st.terminal && st.obs == v.obs).then_some(Particle {
                        scenario: x.scenario,
                        state: st.next,
                    })
                })
                .collect();
            assert_eq!(tree.particles_of(id), &want[..]);
        }
        for q in tree.actions_of(id) {
            let n: u32 = tree.beliefs_of(q).map(|c| tree.v(c).count).sum();
            assert!(n <= v.count);
        }
    }
    assert!(stored > 0, "{}", model.name());
}

#[test]
fn a_kept_subtree_carries_its_scenarios_and_bounds_into_the_next_decision() {
    for model in rock_sample_and_tag() {
        for threads in [1, 2] {
            let cfg = DespotConfig {
                reuse_min: Some(0.05),
                ..capped(300, threads, 5)
            };
            let (k, g) = (cfg.k, model.discount());
            let mut p = Despot::new(model.clone(), cfg.clone(), &|| false).unwrap();
            let mut rng = Pcg64::seed_from_u64(8);
            let b = ParticleBelief::initial(model.as_ref(), 100, &mut rng).unwrap();
            let a = p.plan(&b, &|| false).unwrap();
            let old = p.released.clone().unwrap();
            let q = old
                .actions_of(VNodeId(0))
                .find(|&q| old.q(q).action == a)
                .unwrap();
            let c = old
                .beliefs_of(q)
                .filter(|&c| !old.v(c).children.is_empty())
                .max_by_key(|&c| old.v(c).count)
                .expect("an expanded child of the chosen action");
            let (obs, count) = (old.v(c).obs, old.v(c).count);
            assert_eq!(p.kept_child(a, obs), Some(c));
            // Oracle for the rescaling and the shifted streams: the kept root's default
            // value equals a fresh rollout of its scenarios at depth 0, one scenario
            // weighing 1 / count, with the random numbers moved up one depth, to the
            // old tree's horizon (D - 1 from the new root).
            let scale = (1.0 / count as f64) / (g / k as f64);
            let mut shifted = p.streams.clone();
            shifted.copy_within(k.., 0);
            let horizon = DespotConfig {
                depth: cfg.depth - 1,
                ..cfg.clone()
            };
            let ctx = Ctx {
                model: model.as_ref(),
                cfg: &horizon,
                upper: &p.upper,
                default: &p.default,
                streams: shifted,
                discount_pow: (0..=cfg.depth + 1).map(|d| g.powi(d as i32)).collect(),
                inv_k: 1.0 / count as f64,
            };
            let (l0, _) = ctx
                .evaluate(old.particles_of(c), 0, &mut Scratch::default(), None)
                .unwrap();
            let want = old.v(c).default_value * scale;
            assert!(
                (l0 - want).abs() <= 1e-9 * (1.0 + want.abs()),
                "{l0} vs {want}"
            );
            // The next decision grows the kept subtree: its root holds c's scenarios,
            // its lower bound only rose, and the tree stays consistent.
            let b2 = ParticleBelief::initial(model.as_ref(), 100, &mut rng).unwrap();
            let a2 = p
                .plan_after(Instant::now(), a, obs, &b2, &|| false)
                .unwrap();
            let stats = p.last_stats().unwrap().clone();
            assert!(stats.reused_tree, "{}", model.name());
            let new = p.released.as_ref().unwrap();
            assert_eq!(new.v(VNodeId(0)).count, count);
            assert_eq!(new.particles_of(VNodeId(0)), old.particles_of(c));
            assert!(new.v(VNodeId(0)).lower >= old.v(c).lower * scale - 1e-9);
            assert_tree_consistent(&p, model.as_ref());
            // The same seed gives the same two decisions.
            let mut p2 = Despot::new(model.clone(), cfg.clone(), &|| false).unwrap();
            assert_eq!(p2.plan(&b, &|| false).unwrap(), a);
            assert_eq!(
                p2.plan_after(Instant::now(), a, obs, &b2, &|| false)
                    .unwrap(),
                a2
            );
            assert_eq!(p2.last_stats().unwrap().root_lower, stats.root_lower);
            // Without reuse_min the next decision searches afresh.
            let mut p3 = Despot::new(
                model.clone(),
                DespotConfig {
                    reuse_min: None,
                    ..cfg.clone()
                },
                &|| false,
            )
            .unwrap();
            p3.plan(&b, &|| false).unwrap();
            p3.plan_after(Instant::now(), a, obs, &b2, &|| false)
                .unwrap();
            assert!(!p3.last_stats().unwrap().reused_tree);
            // A share above the child's refuses to keep it.
            let mut p4 = Despot::new(
                model.clone(),
                DespotConfig {
                    reuse_min: Some((count as f64 + 0.5) / k as f64),
                    ..cfg.clone()
                },
                &|| false,
            )
            .unwrap();
            p4.plan(&b, &|| false).unwrap();
            assert_eq!(p4.kept_child(a, obs), None);
        }
    }
}

/// The random number of `scenario` at `depth` in the planner's last search.
fn p_stream(p: &Despot, scenario: u32, depth: u32) -> f64 {
    p.streams[depth as usize * p.config.k + scenario as usize]
}

#[test]
fn interleaved_reuses_the_tree() {
    let model: Arc<dyn Pomdp> = Arc::new(Tiger::default());
    let mut p = Despot::new(model.clone(), cfg(300, 2), &|| false).unwrap();
    let mut rng = Pcg64::seed_from_u64(5);
    let mut b = ExactBelief::initial(model.as_ref(), &mut rng).unwrap();
    p.plan_during(&b, 0, &|| false).unwrap();
    b.update(model.as_ref(), 0, 0, &mut rng).unwrap();
    let a = p.action_after(0, &b, &|| false).unwrap();
    assert!(p.last_stats().unwrap().reused_tree);
    assert_eq!(a, 0); // one "hear left" is not enough to open a door
}

#[test]
fn children_keep_their_order_inline_and_past_the_inline_capacity() {
    for n in [0, 1, INLINE_CHILDREN, INLINE_CHILDREN + 1, 3 * MAX_BUCKETS] {
        let mut c = Children::new();
        let want: Vec<Child> = (0..n as u64)
            .map(|o| (o, o as u32 + 1, -(o as f64), o as f64))
            .collect();
        for &x in &want {
            c.push(x);
        }
        assert_eq!(c.as_slice(), &want[..], "{n} children");
    }
}

#[test]
fn root_action_values_bound_the_root_and_name_its_best_action() {
    let model: Arc<dyn Pomdp> = Arc::new(Tiger::default());
    let mut p = Despot::new(model.clone(), cfg(300, 1), &|| false).unwrap();
    assert!(p.root_action_values().is_none());
    let mut rng = Pcg64::seed_from_u64(3);
    let b = ExactBelief::initial(model.as_ref(), &mut rng).unwrap();
    let a = p.plan(&b, &|| false).unwrap();
    let vals = p.root_action_values().unwrap();
    let st = p.last_stats().unwrap();
    // Every action of the root, each with l <= u; the root's bounds are their maxima.
    assert_eq!(vals.len(), model.num_actions());
    for &(_, l, u) in &vals {
        assert!(l <= u + 1e-9);
    }
    let best_l = vals.iter().map(|v| v.1).fold(f64::NEG_INFINITY, f64::max);
    let best_u = vals.iter().map(|v| v.2).fold(f64::NEG_INFINITY, f64::max);
    assert!((best_l - st.root_lower).abs() < 1e-9 && (best_u - st.root_upper).abs() < 1e-9);
    // Listening first: the chosen action holds the largest lower bound.
    let chosen = vals.iter().find(|v| v.0 == a).unwrap();
    assert!((chosen.1 - best_l).abs() < 1e-9);
}
