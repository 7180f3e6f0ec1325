//! The human teammate as the robot sees it: an Agent Markov Model over the human's
//! observable decision factor `s_A = g(s, a_R)` (thesis Sec. 5.3).
//!
//! * [`HumanAmm`]: `b_x[x]`, `T_x[x, s_A, a_H, x']`, `pi[x, s_A, a_H]` (full shapes; the
//!   Python layer broadcasts PS4's size-1 axes before handing them over).
//! * [`ObservedMap`]: `g` as a table over `(s_E, s_H, a_R)` whose first and last axes may have
//!   size 1 (broadcast), the default being `s_A = s_H`.

use crate::error::{CoreError, Result};
use crate::prob::{self, Kind};

/// A validated AMM with full-shape tables, row-major.
#[derive(Debug, Clone)]
pub struct HumanAmm {
    k: usize,
    s: usize,
    a: usize,
    b_x: Vec<f64>,
    t_x: Vec<f64>,
    pi: Vec<f64>,
}

/// Check a probability table of `shape` (rows along the last axis sum to 1); errors name
/// the row by its multi-index.
pub(crate) fn check_rows(name: &str, v: &[f64], shape: &[usize]) -> Result<()> {
    let want: usize = shape.iter().product();
    if v.len() != want {
        return Err(CoreError::model(
            name,
            format!("expected shape {shape:?} ({want} entries), got {}", v.len()),
        ));
    }
    // Rows named by their multi-index, not their flat position.
    prob::check_rows(Kind::Model, name, v, shape[shape.len() - 1], |r| {
        format!("row {}", prob::row_index(r, shape))
    })
}

impl HumanAmm {
    /// `(K, S_A, A_H)` sizes with `b_x (K,)`, `t_x (K, S_A, A_H, K)`, `pi (K, S_A, A_H)`.
    pub fn new(
        (k, s, a): (usize, usize, usize),
        b_x: Vec<f64>,
        t_x: Vec<f64>,
        pi: Vec<f64>,
    ) -> Result<Self> {
        if k == 0 || s == 0 || a == 0 {
            return Err(CoreError::model(
                "human",
                format!("AMM sizes (K, S, A) = ({k}, {s}, {a}) must all be >= 1"),
            ));
        }
        if k > u32::MAX as usize || s > u32::MAX as usize {
            return Err(CoreError::model("human", "AMM sizes must be below 2^32"));
        }
        check_rows("b_x", &b_x, &[k])?;
        check_rows("T_x", &t_x, &[k, s, a, k])?;
        check_rows("pi", &pi, &[k, s, a])?;
        Ok(HumanAmm {
            k,
            s,
            a,
            b_x,
            t_x,
            pi,
        })
    }
    pub fn num_latent(&self) -> usize {
        self.k
    }
    pub fn num_states(&self) -> usize {
        self.s
    }
    pub fn num_actions(&self) -> usize {
        self.a
    }
    pub fn b_x(&self) -> &[f64] {
        &self.b_x
    }
    /// A hash of the sizes and every table (the robot POMDP's fingerprint includes it).
    pub fn content_hash(&self) -> u64 {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        (self.k, self.s, self.a).hash(&mut h);
        for v in self.b_x.iter().chain(&self.t_x).chain(&self.pi) {
            v.to_bits().hash(&mut h);
        }
        h.finish()
    }
    /// `pi(. | s_A, x)`, length `A_H`.
    #[inline]
    pub fn pi_row(&self, x: usize, s: usize) -> &[f64] {
        let lo = (x * self.s + s) * self.a;
        &self.pi[lo..lo + self.a]
    }
    /// `T_x(. | x, s_A, a_H)`, length `K`.
    #[inline]
    pub fn t_x_row(&self, x: usize, s: usize, a: usize) -> &[f64] {
        let lo = ((x * self.s + s) * self.a + a) * self.k;
        &self.t_x[lo..lo + self.k]
    }
}

/// `s_A = g(s_E, s_H, a_R)` as a table with broadcastable first and last axes.
#[derive(Debug, Clone)]
pub struct ObservedMap {
    table: Vec<u32>,
    /// Sizes of the table's axes `(S_E | 1, S_H, A_R | 1)`.
    shape: [usize; 3],
}

impl ObservedMap {
    /// The default `s_A = s_H`.
    pub fn identity(num_human_states: usize) -> Self {
        ObservedMap {
            table: (0..num_human_states as u32).collect(),
            shape: [1, num_human_states, 1],
        }
    }

    /// Validate `table` of `shape` against the task sizes `(S_E, S_H, A_R)` and the AMM's
    /// `S_A`.
    pub fn new(
        table: Vec<u32>,
        shape: [usize; 3],
        task: (usize, usize, usize),
        num_observed: usize,
    ) -> Result<Self> {
        let (se, sh, ar) = task;
        let ok = |got: usize, full: usize| got == full || got == 1;
        if !ok(shape[0], se) || shape[1] != sh || !ok(shape[2], ar) {
            return Err(CoreError::model(
                "g",
                format!(
                    "shape {shape:?} does not fit (S_E | 1, S_H, A_R | 1) = ({se} | 1, {sh}, \
                     {ar} | 1)"
                ),
            ));
        }
        if table.len() != shape.iter().product::<usize>() {
            return Err(CoreError::model(
                "g",
                format!("has {} entries, shape {shape:?}", table.len()),
            ));
        }
        if let Some(i) = table.iter().position(|&v| v as usize >= num_observed) {
            return Err(CoreError::model(
                "g",
                format!(
                    "entry {i} maps to observed state {}, outside the AMM's 0..{num_observed}",
                    table[i]
                ),
            ));
        }
        Ok(ObservedMap { table, shape })
    }

    #[inline]
    pub fn get(&self, e: usize, h: usize, ar: usize) -> usize {
        let e = if self.shape[0] == 1 { 0 } else { e };
        let ar = if self.shape[2] == 1 { 0 } else { ar };
        self.table[(e * self.shape[1] + h) * self.shape[2] + ar] as usize
    }

    /// Whether `s_A` depends on the robot's action.
    pub fn depends_on_action(&self) -> bool {
        self.shape[2] > 1
    }
    pub fn shape(&self) -> [usize; 3] {
        self.shape
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_tables_are_named() {
        let err = HumanAmm::new(
            (2, 1, 1),
            vec![0.5, 0.5],
            vec![1.0, 0.0, 0.3, 0.3],
            vec![1.0, 1.0],
        )
        .unwrap_err();
        assert!(
            err.to_string().contains("T_x: row [1, 0, 0] sums to 0.6"),
            "{err}"
        );
        let err = ObservedMap::new(vec![0, 3], [1, 2, 1], (4, 2, 3), 3).unwrap_err();
        assert!(err.to_string().contains("observed state 3"), "{err}");
        let err = ObservedMap::new(vec![0, 1], [1, 2, 2], (4, 2, 3), 3).unwrap_err();
        assert!(err.to_string().contains("does not fit"), "{err}");
    }

    #[test]
    fn broadcast_axes_are_read() {
        let g = ObservedMap::new(vec![0, 1, 2, 0, 1, 2], [1, 2, 3], (5, 2, 3), 3).unwrap();
        assert_eq!(g.get(4, 1, 2), 2);
        assert!(g.depends_on_action());
        assert_eq!(ObservedMap::identity(4).get(3, 2, 7), 2);
    }
}

/// The human's communication as the robot observes it (thesis Sec. 6.8): after a step, the
/// human says "I am going to `<intent>`" or nothing. Asked (the robot's action was an ask), it
/// answers with probability `p_r` (responsivity); unasked, it tells with probability `p_a`;
/// what it says is its new intent with probability `p_t` (truthfulness), else one of the
/// other intents uniformly.
#[derive(Debug, Clone, PartialEq)]
pub struct Responses {
    /// Which robot actions ask, shape `(A_R,)`.
    pub asks: Vec<bool>,
    pub p_r: f64,
    pub p_t: f64,
    pub p_a: f64,
}

impl Responses {
    pub fn validate(&self, num_actions: usize, k: usize) -> Result<()> {
        if self.asks.len() != num_actions {
            return Err(CoreError::model(
                "responses.asks",
                format!(
                    "has {} entries, the robot has {num_actions} actions",
                    self.asks.len()
                ),
            ));
        }
        for (name, p) in [("p_r", self.p_r), ("p_t", self.p_t), ("p_a", self.p_a)] {
            if !(0.0..=1.0).contains(&p) {
                return Err(CoreError::model(
                    format!("responses.{name}"),
                    format!("must lie in [0, 1], got {p}"),
                ));
            }
        }
        if k < 2 && self.p_t < 1.0 {
            return Err(CoreError::model(
                "responses.p_t",
                "an untruthful answer needs at least two intents",
            ));
        }
        Ok(())
    }

    /// `Pr(said | x', action)`; `said` is `0` (nothing) or `1 + intent`.
    #[inline]
    pub fn prob(&self, said: usize, x2: usize, action: usize, k: usize) -> f64 {
        let speak = if self.asks[action] {
            self.p_r
        } else {
            self.p_a
        };
        if said == 0 {
            return 1.0 - speak;
        }
        if said - 1 == x2 {
            speak * self.p_t
        } else {
            speak * (1.0 - self.p_t) / (k - 1).max(1) as f64
        }
    }

    /// Draw what the human says with the uniform `u`.
    #[inline]
    pub fn draw(&self, x2: usize, action: usize, k: usize, u: f64) -> usize {
        let mut acc = 0.0;
        for said in 0..=k {
            acc += self.prob(said, x2, action, k);
            if u < acc {
                return said;
            }
        }
        1 + x2
    }
}
