//! A tiny task and human model for the oracle tests of the task, robot and sim modules.
//!
//! Human: cells 0-1-2 on a line, actions stay / left / right (a move succeeds with 0.9);
//! staying at cell 2 raises the event "working". Robot: home, cup, pouring; actions
//! wait / move / pour; a pour completes with 0.8 and raises "poured"; while the human is
//! at cell 2 (context 1) the robot at the cup is halted. Environment: cup empty -> full
//! (terminal) on "poured". Rewards: -1 a step, -5 while the human is beside the robot at
//! the cup, -0.1 a move, +2 for filling the cup.

use super::factor::{FactorDims, FactorTable, Names};
use super::model::{FactoredTask, Rewards, TaskParts};
use crate::robot::HumanAmm;
use std::sync::Arc;

fn table(
    factor: &str,
    dims: FactorDims,
    events: usize,
    rows: &[Vec<(u32, f64, u32)>],
) -> FactorTable {
    let mut next = Vec::new();
    let mut prob = Vec::new();
    let mut event = Vec::new();
    for row in rows {
        for i in 0..dims.width {
            let (n, p, e) = row.get(i).copied().unwrap_or((0, 0.0, 0));
            next.push(n);
            prob.push(p);
            event.push(e);
        }
    }
    FactorTable::new(Names::new(factor), dims, events, next, prob, event).unwrap()
}

pub(crate) fn tiny_task() -> Arc<FactoredTask> {
    // Human rows (s_H, a_H): stay, left, right.
    let mut hrows = Vec::new();
    for c in 0..3u32 {
        let work = if c == 2 { 1 } else { 0 };
        hrows.push(vec![(c, 1.0, work)]);
        let l = c.saturating_sub(1);
        hrows.push(if l == c {
            vec![(c, 1.0, 0)]
        } else {
            vec![(l, 0.9, 0), (c, 0.1, 0)]
        });
        let r = (c + 1).min(2);
        hrows.push(if r == c {
            vec![(c, 1.0, 0)]
        } else {
            vec![(r, 0.9, 0), (c, 0.1, 0)]
        });
    }
    let human = table(
        "human",
        FactorDims {
            contexts: 1,
            states: 3,
            actions: 3,
            width: 2,
        },
        2,
        &hrows,
    );
    // Robot rows (context, s_R, a_R): wait, move, pour.
    let mut rrows = Vec::new();
    for c in 0..2 {
        // home
        rrows.push(vec![(0, 1.0, 0)]);
        rrows.push(vec![(1, 1.0, 0)]);
        rrows.push(vec![(0, 1.0, 0)]);
        if c == 0 {
            // cup
            rrows.push(vec![(1, 1.0, 0)]);
            rrows.push(vec![(0, 1.0, 0)]);
            rrows.push(vec![(2, 1.0, 0)]);
            // pouring
            rrows.push(vec![(2, 1.0, 0)]);
            rrows.push(vec![(0, 1.0, 0)]);
            rrows.push(vec![(1, 0.8, 1), (2, 0.2, 0)]);
        } else {
            for s in [1u32, 2] {
                for _ in 0..3 {
                    rrows.push(vec![(s, 1.0, 0)]);
                }
            }
        }
    }
    let robot = table(
        "robot",
        FactorDims {
            contexts: 2,
            states: 3,
            actions: 3,
            width: 2,
        },
        2,
        &rrows,
    );
    // Environment rows (s_E, e_H * 2 + e_R).
    let mut erows = Vec::new();
    for e in 0..2u32 {
        for _eh in 0..2 {
            for er in 0..2 {
                erows.push(vec![(if er == 1 { 1 } else { e }, 1.0, 0)]);
            }
        }
    }
    let env = table(
        "environment",
        FactorDims {
            contexts: 1,
            states: 2,
            actions: 4,
            width: 1,
        },
        1,
        &erows,
    );
    let mut proximity = vec![0.0; 3 * 3];
    let mut safety = vec![false; 9];
    for r in [1, 2] {
        proximity[2 * 3 + r] = -5.0;
        safety[2 * 3 + r] = true;
    }
    let mut robot_cost = vec![0.0; 9];
    for r in 0..3 {
        robot_cost[r * 3 + 1] = -0.1;
    }
    let parts = TaskParts {
        name: "tiny".into(),
        human,
        robot,
        env,
        robot_context: vec![0, 0, 1],
        terminal: vec![false, true],
        rewards: Rewards {
            env: vec![-1.0, 0.0],
            proximity,
            human: vec![0.0; 9],
            robot: robot_cost,
            progress: vec![0.0, 2.0, 0.0, 0.0],
        },
        safety,
        initial: [vec![1.0 / 3.0; 3], vec![1.0, 0.0, 0.0], vec![1.0, 0.0]],
        discount: 0.9,
        horizon: Some(50),
        robot_wait: Some(0),
    };
    Arc::new(FactoredTask::new(parts).unwrap())
}

/// Two intents over the three cells: 0 heads left and lingers, 1 heads right and works.
pub(crate) fn tiny_human() -> Arc<HumanAmm> {
    let (k, s, a) = (2, 3, 3);
    let b_x = vec![0.6, 0.4];
    let pi = vec![
        0.8, 0.1, 0.1, 0.1, 0.8, 0.1, 0.1, 0.8, 0.1, // x = 0
        0.1, 0.1, 0.8, 0.1, 0.1, 0.8, 0.8, 0.1, 0.1, // x = 1
    ];
    let mut t_x = vec![0.0; k * s * a * k];
    for x in 0..k {
        for c in 0..s {
            for act in 0..a {
                let lo = ((x * s + c) * a + act) * k;
                let row: [f64; 2] = match (x, c, act) {
                    (0, 0, 0) => [0.7, 0.3],
                    (1, 2, 0) => [0.4, 0.6],
                    (0, _, _) => [0.95, 0.05],
                    _ => [0.02, 0.98],
                };
                t_x[lo..lo + k].copy_from_slice(&row);
            }
        }
    }
    Arc::new(HumanAmm::new((k, s, a), b_x, t_x, pi).unwrap())
}
