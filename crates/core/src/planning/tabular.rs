//! A small explicit POMDP built from arrays: `T[s, a, s2]`, `O[a, s2, o]`, `R[s, a]`, `b0[s]`.
//!
//! Transitions and observations are kept sparse (only positive entries), so models with
//! mostly-deterministic dynamics stay cheap to step and to value-iterate; they can also be
//! given sparse ([`TabularPomdp::from_sparse`]) when the dense `(S, A, S)` table would not
//! fit in memory.

use super::pomdp::{draw_with_rest, Explicit, MixedObservability, Obs, Pomdp, State, Step};
use crate::error::{CoreError, Result};
use crate::prob::{self, Kind};
use rand::{Rng, RngCore};

/// An explicit POMDP over `num_states` states, `num_actions` actions, `num_obs` observations.
#[derive(Debug, Clone)]
pub struct TabularPomdp {
    num_states: usize,
    num_actions: usize,
    num_obs: usize,
    /// `trans[s * A + a]`: positive `(s2, p)` of `T[s, a, :]`.
    trans: Vec<Vec<(State, f64)>>,
    /// `obs[a * S + s2]`: positive `(o, p)` of `O[a, s2, :]`, sorted by `o`.
    obs: Vec<Vec<(Obs, f64)>>,
    reward: Vec<f64>,
    b0: Vec<(State, f64)>,
    discount: f64,
    terminal: Vec<bool>,
    num_hidden: Option<usize>,
    reward_range: (f64, f64),
    /// [`Pomdp::fingerprint`]: the signature and every table, hashed once.
    fingerprint: u64,
}

fn check_table(name: &str, values: &[f64], row: usize, dims: &[usize]) -> Result<()> {
    let want: usize = dims.iter().product();
    if values.len() != want {
        return Err(CoreError::model(
            name,
            format!(
                "expected {want} entries (shape {dims:?}), got {}",
                values.len()
            ),
        ));
    }
    prob::check_rows(Kind::Model, name, values, row, |r| format!("row {r}"))
}

/// Check sparse rows: `want` rows, indices below `width` and strictly increasing,
/// probabilities finite and >= 0, each row summing to 1.
fn check_rows(name: &str, rows: &[Vec<(u64, f64)>], want: usize, width: usize) -> Result<()> {
    if rows.len() != want {
        return Err(CoreError::model(
            name,
            format!("expected {want} rows, got {}", rows.len()),
        ));
    }
    for (r, row) in rows.iter().enumerate() {
        let mut last: Option<u64> = None;
        for &(i, p) in row {
            if i as usize >= width {
                return Err(CoreError::model(
                    name,
                    format!("row {r} has column {i}, outside 0..{width}"),
                ));
            }
            if last.is_some_and(|l| i <= l) {
                return Err(CoreError::model(
                    name,
                    format!("row {r}: columns must be strictly increasing (column {i})"),
                ));
            }
            if !prob::is_probability(p) {
                return Err(prob::bad_entry(
                    Kind::Model,
                    name,
                    &format!("row {r}, column {i}"),
                    p,
                ));
            }
            last = Some(i);
        }
        let sum: f64 = row.iter().map(|x| x.1).sum();
        if !prob::sums_to_one(sum) {
            return Err(prob::bad_sum(Kind::Model, name, &format!("row {r}"), sum));
        }
    }
    Ok(())
}

fn sparse(row: &[f64]) -> Vec<(u64, f64)> {
    row.iter()
        .enumerate()
        .filter(|(_, &p)| p > 0.0)
        .map(|(i, &p)| (i as u64, p))
        .collect()
}

/// `(S, A, O)` from the shapes of dense `T (S, A, S)` and `O (A, S, O)`, refused when `O`
/// does not fit `T`.
pub fn dense_dims(t_shape: &[usize], o_shape: &[usize]) -> Result<(usize, usize, usize)> {
    let (ts, os) = (t_shape, o_shape);
    if ts.len() != 3 || os.len() != 3 || ts[2] != ts[0] || os[0] != ts[1] || os[1] != ts[0] {
        return Err(CoreError::model(
            "O",
            format!("shape {os:?} does not fit T of shape {ts:?} (want (A, S, O))"),
        ));
    }
    Ok((ts[0], ts[1], os[2]))
}

fn check_dims((ns, na, no): (usize, usize, usize)) -> Result<()> {
    if na == 0 {
        return Err(CoreError::model("num_actions", "the action set is empty"));
    }
    if ns == 0 {
        return Err(CoreError::model("num_states", "the state set is empty"));
    }
    if no == 0 {
        return Err(CoreError::model("num_obs", "the observation set is empty"));
    }
    Ok(())
}

impl TabularPomdp {
    /// Build and validate a model. Arrays are row-major flat slices:
    /// `t` shape `(S, A, S)`, `o` shape `(A, S, O)`, `r` shape `(S, A)`, `b0` shape `(S,)`,
    /// `terminal` shape `(S,)` (absorbing, zero-reward states). With `num_hidden = Some(H)`
    /// state `s` factors as `(s / H observed, s % H hidden)` (mixed observability).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        dims: (usize, usize, usize),
        t: &[f64],
        o: &[f64],
        r: &[f64],
        b0: &[f64],
        discount: f64,
        terminal: Option<&[bool]>,
        num_hidden: Option<usize>,
    ) -> Result<Self> {
        let (ns, na, no) = dims;
        check_dims(dims)?;
        check_table("T", t, ns, &[ns, na, ns])?;
        check_table("O", o, no, &[na, ns, no])?;
        let trans = t.chunks(ns).map(sparse).collect();
        let obs = o.chunks(no).map(sparse).collect();
        // Checked again as sparse rows there: O(nnz), and one constructor to maintain.
        Self::from_sparse(dims, trans, obs, r, b0, discount, terminal, num_hidden)
    }

    /// [`TabularPomdp::new`] with `T` and `O` given by their positive entries:
    /// `trans[s * A + a]` the `(s2, p)` of `T[s, a, :]` and `obs[a * S + s2]` the `(o, p)` of
    /// `O[a, s2, :]`, columns strictly increasing in each row.
    #[allow(clippy::too_many_arguments)]
    pub fn from_sparse(
        dims: (usize, usize, usize),
        trans: Vec<Vec<(State, f64)>>,
        obs: Vec<Vec<(Obs, f64)>>,
        r: &[f64],
        b0: &[f64],
        discount: f64,
        terminal: Option<&[bool]>,
        num_hidden: Option<usize>,
    ) -> Result<Self> {
        let (ns, na, no) = dims;
        check_dims(dims)?;
        check_rows("T", &trans, ns * na, ns)?;
        check_rows("O", &obs, na * ns, no)?;
        let drop_zeros = |rows: Vec<Vec<(u64, f64)>>| -> Vec<Vec<(u64, f64)>> {
            rows.into_iter()
                .map(|row| row.into_iter().filter(|x| x.1 > 0.0).collect())
                .collect()
        };
        let (trans, obs) = (drop_zeros(trans), drop_zeros(obs));
        check_table("b0", b0, ns, &[ns])?;
        if r.len() != ns * na {
            return Err(CoreError::model(
                "R",
                format!(
                    "expected {} entries (shape [{ns}, {na}]), got {}",
                    ns * na,
                    r.len()
                ),
            ));
        }
        if let Some((i, v)) = r.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(CoreError::model(
                "R",
                format!("entry {i} is {v}, not finite"),
            ));
        }
        if !(discount > 0.0 && discount <= 1.0) {
            return Err(CoreError::model(
                "discount",
                format!("must lie in (0, 1], got {discount}"),
            ));
        }
        let terminal = match terminal {
            Some(m) if m.len() != ns => {
                return Err(CoreError::model(
                    "terminal",
                    format!("expected {ns} entries, got {}", m.len()),
                ))
            }
            Some(m) => m.to_vec(),
            None => vec![false; ns],
        };
        if let Some(h) = num_hidden {
            if h == 0 || ns % h != 0 {
                return Err(CoreError::model(
                    "num_hidden",
                    format!("must divide the number of states {ns}, got {h}"),
                ));
            }
        }
        let lo = r.iter().cloned().fold(f64::INFINITY, f64::min).min(0.0);
        let hi = r.iter().cloned().fold(f64::NEG_INFINITY, f64::max).max(0.0);
        let fingerprint = {
            use std::hash::{Hash, Hasher};
            let mut h = std::collections::hash_map::DefaultHasher::new();
            let rows = |h: &mut std::collections::hash_map::DefaultHasher,
                        rows: &[Vec<(u64, f64)>]| {
                for row in rows {
                    row.len().hash(h);
                    for &(i, p) in row {
                        (i, p.to_bits()).hash(h);
                    }
                }
            };
            (ns, na, no, discount.to_bits(), num_hidden).hash(&mut h);
            rows(&mut h, &trans);
            rows(&mut h, &obs);
            r.iter().for_each(|v| v.to_bits().hash(&mut h));
            b0.iter().for_each(|v| v.to_bits().hash(&mut h));
            terminal.hash(&mut h);
            h.finish()
        };
        Ok(TabularPomdp {
            num_states: ns,
            num_actions: na,
            num_obs: no,
            trans,
            obs,
            reward: r.to_vec(),
            b0: sparse(b0),
            discount,
            terminal,
            num_hidden,
            reward_range: (lo, hi),
            fingerprint,
        })
    }

    pub fn num_obs(&self) -> usize {
        self.num_obs
    }
}

impl Pomdp for TabularPomdp {
    fn initial_distribution(&self) -> Option<Vec<(State, f64)>> {
        Some(self.b0.iter().copied().filter(|&(_, p)| p > 0.0).collect())
    }
    /// The stored row `O[action, next, :]`.
    fn observation_distribution(
        &self,
        next: State,
        action: usize,
        out: &mut Vec<(Obs, f64)>,
    ) -> bool {
        out.clear();
        out.extend_from_slice(&self.obs[action * self.num_states + next as usize]);
        true
    }
    fn num_actions(&self) -> usize {
        self.num_actions
    }
    fn discount(&self) -> f64 {
        self.discount
    }
    fn step(&self, state: State, action: usize, u: f64) -> Step {
        let s = state as usize;
        if self.terminal[s] {
            return Step {
                next: state,
                obs: 0,
                reward: 0.0,
                terminal: true,
            };
        }
        let (next, rest) = draw_with_rest(&self.trans[s * self.num_actions + action], u);
        let (obs, _) = draw_with_rest(&self.obs[action * self.num_states + next as usize], rest);
        Step {
            next,
            obs,
            reward: self.reward[s * self.num_actions + action],
            terminal: self.terminal[next as usize],
        }
    }
    fn obs_prob(&self, obs: Obs, next: State, action: usize) -> f64 {
        if obs as usize >= self.num_obs || next as usize >= self.num_states {
            return 0.0;
        }
        let row = &self.obs[action * self.num_states + next as usize];
        row.binary_search_by_key(&obs, |x| x.0)
            .map_or(0.0, |i| row[i].1)
    }
    fn initial_particles(&self, n: usize, rng: &mut dyn RngCore) -> Vec<State> {
        (0..n)
            .map(|_| draw_with_rest(&self.b0, rng.gen::<f64>()).0)
            .collect()
    }
    fn is_terminal(&self, state: State) -> bool {
        self.terminal.get(state as usize).copied().unwrap_or(true)
    }
    fn reward_range(&self) -> (f64, f64) {
        self.reward_range
    }
    fn explicit(&self) -> Option<&dyn Explicit> {
        Some(self)
    }
    fn mixed(&self) -> Option<&dyn MixedObservability> {
        self.num_hidden.map(|_| self as &dyn MixedObservability)
    }
    fn name(&self) -> String {
        format!(
            "Tabular(S={}, A={}, O={})",
            self.num_states, self.num_actions, self.num_obs
        )
    }
    fn num_observations(&self) -> Option<u64> {
        Some(self.num_obs as u64)
    }
    fn fingerprint(&self) -> u64 {
        self.fingerprint
    }
}

impl Explicit for TabularPomdp {
    fn num_states(&self) -> usize {
        self.num_states
    }
    fn transitions(&self, state: State, action: usize, out: &mut Vec<(State, f64)>) {
        out.clear();
        if self.terminal[state as usize] {
            out.push((state, 1.0));
        } else {
            out.extend_from_slice(&self.trans[state as usize * self.num_actions + action]);
        }
    }
    fn reward(&self, state: State, action: usize) -> f64 {
        if self.terminal[state as usize] {
            0.0
        } else {
            self.reward[state as usize * self.num_actions + action]
        }
    }
}

impl MixedObservability for TabularPomdp {
    fn num_hidden(&self) -> usize {
        self.num_hidden.unwrap_or(1)
    }
    fn split(&self, state: State) -> (u64, usize) {
        let h = self.num_hidden() as u64;
        (state / h, (state % h) as usize)
    }
    fn join(&self, observed: u64, hidden: usize) -> State {
        observed * self.num_hidden() as u64 + hidden as u64
    }
    fn num_observed(&self) -> Option<u64> {
        Some((self.num_states / self.num_hidden()) as u64)
    }
    fn initial_hidden(&self, rng: &mut dyn RngCore) -> (u64, Vec<f64>) {
        let h = self.num_hidden();
        let s0 = draw_with_rest(&self.b0, rng.gen::<f64>()).0;
        let observed = s0 / h as u64;
        let mut probs = vec![0.0; h];
        for &(s, p) in &self.b0 {
            if s / h as u64 == observed {
                probs[(s % h as u64) as usize] += p;
            }
        }
        let z: f64 = probs.iter().sum();
        probs.iter_mut().for_each(|p| *p /= z);
        (observed, probs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_state(t: &[f64]) -> Result<TabularPomdp> {
        TabularPomdp::new(
            (2, 1, 1),
            t,
            &[1.0, 1.0],
            &[0.0, 1.0],
            &[0.5, 0.5],
            0.9,
            None,
            None,
        )
    }

    #[test]
    fn rejects_unnormalised_rows_naming_t() {
        let err = two_state(&[0.5, 0.4, 0.0, 1.0]).unwrap_err();
        assert!(matches!(&err, CoreError::InvalidModel { name, .. } if name == "T"));
        assert!(err.to_string().contains("row 0 sums to 0.9"));
    }

    #[test]
    fn rejects_negative_and_empty_actions() {
        assert!(two_state(&[1.5, -0.5, 0.0, 1.0]).is_err());
        let err =
            TabularPomdp::new((2, 0, 1), &[], &[], &[], &[0.5, 0.5], 0.9, None, None).unwrap_err();
        assert!(matches!(err, CoreError::InvalidModel { name, .. } if name == "num_actions"));
    }

    #[test]
    fn dense_dims_reads_the_shapes_and_names_a_misfit_o() {
        assert_eq!(dense_dims(&[3, 2, 3], &[2, 3, 4]).unwrap(), (3, 2, 4));
        let e = dense_dims(&[3, 2, 3], &[3, 2, 4]).unwrap_err().to_string();
        assert_eq!(
            e,
            "O: shape [3, 2, 4] does not fit T of shape [3, 2, 3] (want (A, S, O))"
        );
    }

    #[test]
    fn sparse_and_dense_give_the_same_model() {
        // S = 3, A = 2, O = 2 with some zero entries.
        let t = [
            0.5, 0.5, 0.0, 0.0, 0.0, 1.0, // s = 0
            0.0, 1.0, 0.0, 0.2, 0.0, 0.8, // s = 1
            0.0, 0.0, 1.0, 1.0, 0.0, 0.0, // s = 2
        ];
        let o = [0.9, 0.1, 0.1, 0.9, 1.0, 0.0, 0.5, 0.5, 0.0, 1.0, 0.3, 0.7];
        let r = [0.0, 1.0, -1.0, 2.0, 0.5, 0.0];
        let b0 = [0.2, 0.3, 0.5];
        let dense = TabularPomdp::new((3, 2, 2), &t, &o, &r, &b0, 0.9, None, None).unwrap();
        let trans = t.chunks(3).map(sparse).collect();
        let obs: Vec<Vec<(Obs, f64)>> = o.chunks(2).map(sparse).collect();
        let sp =
            TabularPomdp::from_sparse((3, 2, 2), trans, obs, &r, &b0, 0.9, None, None).unwrap();
        for s in 0..3 {
            for a in 0..2 {
                for k in 0..20 {
                    let u = k as f64 / 20.0;
                    let (x, y) = (dense.step(s, a, u), sp.step(s, a, u));
                    assert_eq!((x.next, x.obs, x.reward), (y.next, y.obs, y.reward));
                }
                for ob in 0..3 {
                    assert_eq!(dense.obs_prob(ob, s, a), sp.obs_prob(ob, s, a));
                }
            }
        }
        assert_eq!(sp.obs_prob(0, 1, 0), 0.1);
        assert_eq!(sp.obs_prob(0, 2, 0), 1.0);
    }

    #[test]
    fn sparse_rows_are_checked() {
        let ok_o = || vec![vec![(0, 1.0)], vec![(0, 1.0)]];
        let build = |trans: Vec<Vec<(State, f64)>>| {
            TabularPomdp::from_sparse(
                (2, 1, 1),
                trans,
                ok_o(),
                &[0.0, 0.0],
                &[1.0, 0.0],
                0.9,
                None,
                None,
            )
            .unwrap_err()
            .to_string()
        };
        assert!(build(vec![vec![(0, 1.0)]]).contains("expected 2 rows"));
        assert!(build(vec![vec![(2, 1.0)], vec![(0, 1.0)]]).contains("column 2, outside 0..2"));
        assert!(
            build(vec![vec![(1, 0.5), (0, 0.5)], vec![(0, 1.0)]]).contains("strictly increasing")
        );
        assert!(build(vec![vec![(0, 0.7)], vec![(0, 1.0)]]).contains("row 0 sums to 0.7"));
        assert!(build(vec![vec![(0, f64::NAN)], vec![(0, 1.0)]]).contains("finite"));
    }

    #[test]
    fn fingerprint_and_ranges_follow_the_tables() {
        let a = two_state(&[0.3, 0.7, 0.0, 1.0]).unwrap();
        let b = two_state(&[0.4, 0.6, 0.0, 1.0]).unwrap();
        assert_eq!(a.name(), b.name());
        assert_ne!(a.fingerprint(), b.fingerprint());
        assert_eq!(
            a.fingerprint(),
            two_state(&[0.3, 0.7, 0.0, 1.0]).unwrap().fingerprint()
        );
        assert_eq!(a.num_observations(), Some(1));
        assert!(a.contains_state(1) && !a.contains_state(2));
    }

    #[test]
    fn step_follows_inverse_cdf() {
        let m = two_state(&[0.3, 0.7, 0.0, 1.0]).unwrap();
        assert_eq!(m.step(0, 0, 0.2).next, 0);
        assert_eq!(m.step(0, 0, 0.4).next, 1);
        assert_eq!(m.step(1, 0, 0.0).reward, 1.0);
    }
}
