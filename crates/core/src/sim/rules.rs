//! The hand-crafted communication rules of thesis Sec. 6.11.1, as data: which message, if
//! any, the robot says before its planned action. Checked in the order the thesis gives
//! them, silent within `gap` steps of its last message and while the safety stop holds:
//!
//! 1. command: the human is where a command can be followed, the human's likely next
//!    station blocks the robot's next cup, and the command's station does not;
//! 2. inform: the arm is at an unfilled cup that it has not announced yet;
//! 3. ask: no intent's belief reaches `threshold`.
//!
//! Messages are robot action indices, recognised by the kind they are listed under, never by
//! their names.

use crate::error::{CoreError, Result};
use std::collections::BTreeSet;

/// A command the rules may give.
#[derive(Debug, Clone, PartialEq)]
pub struct RuleCommand {
    /// The robot action that says it.
    pub action: usize,
    /// Human states where it can be followed, shape `(S_H,)`.
    pub where_: Vec<bool>,
    /// The cups its target station blocks.
    pub blocks: Vec<u32>,
}

/// The rules' tables (module docs). Cups are numbered as the task numbers them.
#[derive(Debug, Clone, PartialEq)]
pub struct CommRules {
    pub threshold: f64,
    /// Silent while fewer than `gap` steps have passed since the last message.
    pub gap: usize,
    /// The world's progress state `e` is the base task's `e / env_stride`.
    pub env_stride: usize,
    /// The cup the arm at robot state `r` is about to pour, or -1; shape `(S_R,)`.
    pub near_cup: Vec<i32>,
    /// The unfilled cups of each base progress state, in order.
    pub unfilled: Vec<Vec<u32>>,
    pub commands: Vec<RuleCommand>,
    /// `(action, cup)` of each inform.
    pub informs: Vec<(usize, u32)>,
    /// The ask actions (the first is used).
    pub asks: Vec<usize>,
    /// The cups each intent's station blocks, shape `(K,)`.
    pub blocks: Vec<Vec<u32>>,
    /// The intents that can follow each intent, shape `(K,)`.
    pub next_of: Vec<Vec<u32>>,
}

/// What the rules remember within an episode.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RulesMemory {
    pub last_message: Option<usize>,
    /// Informs already said.
    pub informed: BTreeSet<usize>,
}

impl CommRules {
    /// Check the tables against the world: `(S_H, S_R, S_E)` of its task, `K` intents and
    /// `A_R` robot actions.
    pub fn validate(&self, sizes: (usize, usize, usize), k: usize, actions: usize) -> Result<()> {
        let (sh, sr, se) = sizes;
        let bad = |name: &str, why: String| Err(CoreError::config(format!("rules.{name}"), why));
        if !(0.0..=1.0).contains(&self.threshold) {
            return bad(
                "threshold",
                format!("must lie in [0, 1], got {}", self.threshold),
            );
        }
        if self.env_stride == 0 || se % self.env_stride != 0 {
            return bad(
                "env_stride",
                format!(
                    "{} does not divide the task's {se} progress states",
                    self.env_stride
                ),
            );
        }
        if self.near_cup.len() != sr {
            return bad(
                "near_cup",
                format!("has {} entries, want S_R = {sr}", self.near_cup.len()),
            );
        }
        if self.unfilled.len() != se / self.env_stride {
            return bad(
                "unfilled",
                format!(
                    "has {} entries, want {}",
                    self.unfilled.len(),
                    se / self.env_stride
                ),
            );
        }
        if self.blocks.len() != k || self.next_of.len() != k {
            return bad(
                "blocks",
                format!("blocks and next_of need one entry per intent ({k})"),
            );
        }
        if let Some(y) = self.next_of.iter().flatten().find(|&&y| y as usize >= k) {
            return bad("next_of", format!("intent {y} is outside 0..{k}"));
        }
        let acts = self
            .commands
            .iter()
            .map(|c| c.action)
            .chain(self.informs.iter().map(|i| i.0))
            .chain(self.asks.iter().copied());
        for a in acts {
            if a >= actions {
                return bad(
                    "actions",
                    format!("message action {a} is outside 0..{actions}"),
                );
            }
        }
        if let Some(c) = self.commands.iter().find(|c| c.where_.len() != sh) {
            return bad(
                "commands",
                format!(
                    "action {}: where has {} entries, want S_H = {sh}",
                    c.action,
                    c.where_.len()
                ),
            );
        }
        Ok(())
    }

    /// The message for step `t` at task state `(h, r, e)` with belief `probs` over `x_H`, or
    /// `None` (module docs).
    pub fn choose(
        &self,
        (h, r, e): (usize, usize, usize),
        probs: &[f64],
        t: usize,
        mem: &RulesMemory,
        stopped: bool,
    ) -> Option<usize> {
        if stopped || mem.last_message.is_some_and(|m| t - m < self.gap) {
            return None;
        }
        // The first most likely intent, as argmax takes it.
        let likely = probs
            .iter()
            .enumerate()
            .fold(
                (0, f64::NEG_INFINITY),
                |b, (i, &p)| if p > b.1 { (i, p) } else { b },
            )
            .0;
        let cup = u32::try_from(self.near_cup[r]).ok();
        let unfilled = &self.unfilled[e / self.env_stride];
        let nearest = cup.or_else(|| unfilled.first().copied());
        if let Some(n) = nearest {
            let next = &self.next_of[likely];
            let blocked = next.iter().any(|&y| self.blocks[y as usize].contains(&n));
            for c in &self.commands {
                if c.where_[h] && blocked && !c.blocks.contains(&n) {
                    return Some(c.action);
                }
            }
        }
        if let Some(c) = cup.filter(|c| unfilled.contains(c)) {
            if let Some(&(a, _)) = self
                .informs
                .iter()
                .find(|&&(a, k)| k == c && !mem.informed.contains(&a))
            {
                return Some(a);
            }
        }
        let top = probs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if top < self.threshold {
            return self.asks.first().copied();
        }
        None
    }

    /// After step `t` executed `executed`: remember a message (robot actions from
    /// `messages_from` on are messages) and an inform.
    pub fn heard(&self, t: usize, executed: usize, messages_from: usize, mem: &mut RulesMemory) {
        if executed >= messages_from {
            mem.last_message = Some(t);
            if self.informs.iter().any(|&(a, _)| a == executed) {
                mem.informed.insert(executed);
            }
        }
    }
}
