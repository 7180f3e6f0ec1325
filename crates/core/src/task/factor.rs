//! One factor of a factored task: a transition table kept as padded successor lists.
//!
//! Row `(c, s, a)` (context, state, action) holds `width` entries `(next, prob, event)`;
//! unused entries have probability 0. A context lets a factor's dynamics depend on another
//! factor through a small index (the robot halts when the human is near: its rows are
//! conditioned on the human's cell); the event labels an outcome for the environment
//! factor to react to (a pour completed). Padded lists keep rows contiguous and make the
//! table a handful of flat arrays, so tasks with millions of joint states never enumerate
//! `|S| x |A| x |S|` (thesis Sec. 5.2.1).

use crate::error::{CoreError, Result};
use crate::prob::{self, Kind};

/// Names used in error messages: the factor and, when known, its states and actions.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Names {
    pub factor: String,
    pub states: Vec<String>,
    pub actions: Vec<String>,
    pub contexts: Vec<String>,
}

impl Names {
    pub fn new(factor: &str) -> Self {
        Names {
            factor: factor.to_string(),
            ..Names::default()
        }
    }
    fn pick(list: &[String], i: usize) -> String {
        match list.get(i) {
            Some(n) => format!("{i} ({n:?})"),
            None => i.to_string(),
        }
    }
    pub fn state(&self, s: usize) -> String {
        Self::pick(&self.states, s)
    }
    pub fn action(&self, a: usize) -> String {
        Self::pick(&self.actions, a)
    }
    /// `state S, action A[, context C]` for an error message.
    pub fn row(&self, c: usize, s: usize, a: usize, num_contexts: usize) -> String {
        let base = format!("state {}, action {}", self.state(s), self.action(a));
        if num_contexts > 1 {
            format!("{base}, context {}", Self::pick(&self.contexts, c))
        } else {
            base
        }
    }
}

/// Sizes of a factor table: `(contexts, states, actions, width)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FactorDims {
    pub contexts: usize,
    pub states: usize,
    pub actions: usize,
    /// Entries per row (the largest number of successors).
    pub width: usize,
}

impl FactorDims {
    pub fn rows(&self) -> usize {
        self.contexts * self.states * self.actions
    }
    /// Entries in the flat arrays; `None` on overflow.
    pub fn entries(&self) -> Option<usize> {
        self.contexts
            .checked_mul(self.states)?
            .checked_mul(self.actions)?
            .checked_mul(self.width)
    }
}

/// A validated factor table (see the module docs).
#[derive(Debug, Clone)]
pub struct FactorTable {
    pub names: Names,
    pub dims: FactorDims,
    pub num_events: usize,
    next: Vec<u32>,
    prob: Vec<f64>,
    event: Vec<u32>,
}

impl FactorTable {
    /// Validate and build. `next`, `prob`, `event` are flat, row-major over
    /// `(context, state, action, entry)`; every row's probabilities sum to 1 within
    /// [`prob::ROW_SUM_TOL`], successors lie in `0..states` and events in `0..num_events`. Errors name
    /// the factor, the state, the action (and context) at fault.
    pub fn new(
        names: Names,
        dims: FactorDims,
        num_events: usize,
        next: Vec<u32>,
        prob: Vec<f64>,
        event: Vec<u32>,
    ) -> Result<Self> {
        let f = names.factor.clone();
        for (what, n) in [
            ("states", dims.states),
            ("actions", dims.actions),
            ("contexts", dims.contexts),
            ("successors per row", dims.width),
            ("events", num_events),
        ] {
            if n == 0 {
                return Err(CoreError::model(&f, format!("the number of {what} is 0")));
            }
        }
        if dims.states > u32::MAX as usize || num_events > u32::MAX as usize {
            return Err(CoreError::model(
                &f,
                format!("{} states is more than 2^32", dims.states),
            ));
        }
        let want = dims
            .entries()
            .ok_or_else(|| CoreError::model(&f, format!("table of shape {dims:?} overflows")))?;
        for (what, got) in [
            ("next", next.len()),
            ("prob", prob.len()),
            ("event", event.len()),
        ] {
            if got != want {
                return Err(CoreError::model(
                    &f,
                    format!(
                        "{what} has {got} entries; shape (contexts {}, states {}, actions {}, \
                         width {}) needs {want}",
                        dims.contexts, dims.states, dims.actions, dims.width
                    ),
                ));
            }
        }
        let table = FactorTable {
            names,
            dims,
            num_events,
            next,
            prob,
            event,
        };
        table.check_rows()?;
        Ok(table)
    }

    fn check_rows(&self) -> Result<()> {
        let d = self.dims;
        let f = &self.names.factor;
        for row in 0..d.rows() {
            let (c, s, a) = (
                row / (d.states * d.actions),
                (row / d.actions) % d.states,
                row % d.actions,
            );
            let at = || self.names.row(c, s, a, d.contexts);
            let lo = row * d.width;
            let mut sum = 0.0;
            for i in lo..lo + d.width {
                let p = self.prob[i];
                if !prob::is_probability(p) {
                    return Err(prob::bad_entry(
                        Kind::Model,
                        f,
                        &format!("{}: probability", at()),
                        p,
                    ));
                }
                if p > 0.0 {
                    if self.next[i] as usize >= d.states {
                        return Err(CoreError::model(
                            f,
                            format!(
                                "{}: next state {} is outside 0..{}",
                                at(),
                                self.next[i],
                                d.states
                            ),
                        ));
                    }
                    if self.event[i] as usize >= self.num_events {
                        return Err(CoreError::model(
                            f,
                            format!(
                                "{}: event {} is outside 0..{}",
                                at(),
                                self.event[i],
                                self.num_events
                            ),
                        ));
                    }
                }
                sum += p;
            }
            if !prob::sums_to_one(sum) {
                return Err(prob::bad_sum(
                    Kind::Model,
                    f,
                    &format!("{}: the successors' row", at()),
                    sum,
                ));
            }
        }
        Ok(())
    }

    #[inline]
    fn base(&self, c: usize, s: usize, a: usize) -> usize {
        ((c * self.dims.states + s) * self.dims.actions + a) * self.dims.width
    }

    /// The entries of row `(c, s, a)`: `(next, prob, event)` slices of length `width`
    /// (entries with probability 0 are padding).
    #[inline]
    pub fn row(&self, c: usize, s: usize, a: usize) -> (&[u32], &[f64], &[u32]) {
        let lo = self.base(c, s, a);
        let hi = lo + self.dims.width;
        (&self.next[lo..hi], &self.prob[lo..hi], &self.event[lo..hi])
    }

    /// Draw one entry of row `(c, s, a)` with the uniform `u`; returns `(next, event, rest)`
    /// where `rest` is `u` rescaled within the chosen entry (for the next draw).
    #[inline]
    pub fn draw(&self, c: usize, s: usize, a: usize, u: f64) -> (u32, u32, f64) {
        let (next, prob, event) = self.row(c, s, a);
        let mut acc = 0.0;
        let mut last = 0;
        for i in 0..prob.len() {
            let p = prob[i];
            if p > 0.0 {
                if u < acc + p {
                    let rest = if p >= 1.0 {
                        u
                    } else {
                        ((u - acc) / p).clamp(0.0, 1.0 - f64::EPSILON)
                    };
                    return (next[i], event[i], rest);
                }
                acc += p;
                last = i;
            }
        }
        // Rounding: u above the accumulated mass picks the last entry with positive mass.
        (next[last], event[last], 0.5)
    }

    /// Whether any row's entry leads from `s` to `t` (for the environment's progress order).
    pub fn successors_of(&self, s: usize, out: &mut Vec<u32>) {
        out.clear();
        for c in 0..self.dims.contexts {
            for a in 0..self.dims.actions {
                let (next, prob, _) = self.row(c, s, a);
                for i in 0..prob.len() {
                    if prob[i] > 0.0 && !out.contains(&next[i]) {
                        out.push(next[i]);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dims(contexts: usize, states: usize, actions: usize, width: usize) -> FactorDims {
        FactorDims {
            contexts,
            states,
            actions,
            width,
        }
    }

    fn names() -> Names {
        Names {
            factor: "human".into(),
            states: vec!["left".into(), "right".into()],
            actions: vec!["stay".into(), "move".into()],
            contexts: vec![],
        }
    }

    #[test]
    fn rows_are_read_and_drawn() {
        // left: stay -> left; move -> right 0.75 / left 0.25. right: both -> right.
        let t = FactorTable::new(
            names(),
            dims(1, 2, 2, 2),
            2,
            vec![0, 0, 1, 0, 1, 0, 1, 0],
            vec![1.0, 0.0, 0.75, 0.25, 1.0, 0.0, 1.0, 0.0],
            vec![0, 0, 1, 0, 0, 0, 0, 0],
        )
        .unwrap();
        assert_eq!(t.draw(0, 0, 1, 0.5).0, 1);
        assert_eq!(t.draw(0, 0, 1, 0.5).1, 1);
        assert_eq!(t.draw(0, 0, 1, 0.8).0, 0);
        let rest = t.draw(0, 0, 1, 0.375).2;
        assert!((rest - 0.5).abs() < 1e-12);
        let mut out = Vec::new();
        t.successors_of(0, &mut out);
        out.sort();
        assert_eq!(out, vec![0, 1]);
    }

    #[test]
    fn bad_rows_name_factor_state_and_action() {
        let err = FactorTable::new(
            names(),
            dims(1, 2, 2, 1),
            1,
            vec![0, 1, 1, 1],
            vec![1.0, 0.9, 1.0, 1.0],
            vec![0; 4],
        )
        .unwrap_err();
        let msg = err.to_string();
        assert!(msg.starts_with("human:"), "{msg}");
        assert!(msg.contains("state 0 (\"left\")"), "{msg}");
        assert!(msg.contains("action 1 (\"move\")"), "{msg}");
        assert!(msg.contains("the successors' row sums to 0.9"), "{msg}");
        let err = FactorTable::new(
            names(),
            dims(1, 2, 2, 1),
            1,
            vec![0, 5, 1, 1],
            vec![1.0; 4],
            vec![0; 4],
        )
        .unwrap_err();
        assert!(err.to_string().contains("next state 5"), "{err}");
        let err = FactorTable::new(
            names(),
            dims(1, 2, 2, 1),
            1,
            vec![0; 4],
            vec![1.0, f64::NAN, 1.0, 1.0],
            vec![0; 4],
        )
        .unwrap_err();
        assert!(err.to_string().contains("NaN"), "{err}");
        let err = FactorTable::new(
            names(),
            dims(1, 2, 2, 1),
            1,
            vec![0; 3],
            vec![1.0; 4],
            vec![0; 4],
        )
        .unwrap_err();
        assert!(err.to_string().contains("next has 3 entries"), "{err}");
    }
}
