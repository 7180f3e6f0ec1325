//! Inputs shared by the AMM inference kernels: the traces (flat arrays + offsets), the
//! log-parameters, their validation, and the tables the kernels precompute once per call.
//!
//! Parameters are given in log space so that variational "tilde" parameters
//! `exp(E[ln theta])` (Eq. 4.8), which are subnormalised, and zero probabilities (`-inf`) are
//! both accepted. `T_s` is never needed: it multiplies every path of a trace by the same
//! constant (Eq. 4.10, 4.12), which the caller adds to the log normaliser itself.

use super::vexp::exp_in_place;
use crate::bigbuf::BigBuf;
use crate::error::{CoreError, Result};

/// A set of traces stored flat: trace `i` is steps `offsets[i]..offsets[i+1]`.
#[derive(Debug, Clone, Copy)]
pub struct Traces<'a> {
    /// Known state of every step, shape `(T,)`, in `[0, S)`.
    pub s: &'a [i64],
    /// Action of every step, shape `(T,)`, in `[0, A)`.
    pub a: &'a [i64],
    /// Trace boundaries, shape `(I + 1,)`, starting at 0, strictly increasing, ending at `T`.
    pub offsets: &'a [i64],
    /// Optional latent labels, shape `(T,)`, `-1` = unknown; a label clamps its step.
    pub x: Option<&'a [i64]>,
    /// Optional change-points aligned with steps, shape `(T,)`: `c[t]` is about `t -> t+1`
    /// (1 = x stays, 0 = x changes, -1 = unknown); the last step of a trace carries -1.
    pub c: Option<&'a [i64]>,
    /// Confidence in the change-points, in `(0.5, 1]` (Eq. 4.30); read only when `c` has one.
    pub p_c: f64,
}

/// Log-parameters of an AMM, row-major, index order outcome last (DESIGN.md).
#[derive(Debug, Clone, Copy)]
pub struct LogParams<'a> {
    /// `ln b_x[x]`, shape `(K,)`.
    pub log_b_x: &'a [f64],
    /// `ln T_x[x, s, a, x2]`, shape `t_x_shape = (K|1, S|1, A|1, K)`; size-1 axes broadcast.
    pub log_t_x: &'a [f64],
    pub t_x_shape: [usize; 4],
    /// `ln pi[x, s, a]` = `ln pi(a | s, x)`, shape `pi_shape = (K, S, A)`.
    pub log_pi: &'a [f64],
    pub pi_shape: [usize; 3],
}

/// Sizes of a validated model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dims {
    pub k: usize,
    pub s: usize,
    pub a: usize,
    /// Sizes of the first three axes of `T_x` (each 1 or full).
    pub kx: usize,
    pub sx: usize,
    pub ax: usize,
}

impl Dims {
    /// Strides of `(x, s, a)` into `T_x` storage; 0 on a broadcast axis.
    pub(crate) fn t_strides(&self) -> (usize, usize, usize) {
        let sk = if self.kx > 1 {
            self.sx * self.ax * self.k
        } else {
            0
        };
        let ss = if self.sx > 1 { self.ax * self.k } else { 0 };
        let sa = if self.ax > 1 { self.k } else { 0 };
        (sk, ss, sa)
    }

    /// Index of the `(s, a)` block of `T_x` (over its own, possibly collapsed, axes).
    #[inline(always)]
    pub(crate) fn t_block(&self, s: usize, a: usize) -> usize {
        // Products, not branches: the index pass runs this once a step.
        s * (self.sx > 1) as usize * self.ax + a * (self.ax > 1) as usize
    }

    pub(crate) fn n_t_blocks(&self) -> usize {
        self.sx * self.ax
    }

    /// Whether `T_x` has a row per `(x, s, a)` (no axis collapsed): then the emission counts
    /// of every step but a trace's last are the row sums of its transition counts (see
    /// [`super::gather::Gathered::scatter_t`]).
    pub(crate) fn t_full(&self) -> bool {
        self.kx == self.k && self.sx == self.s && self.ax == self.a
    }
}

/// A table whose finite log entries span at most this many nats is shifted by one value, its
/// maximum, instead of one per block, so that no step has to look its shifts up. Every finite
/// entry is then at least `e^-200` (about 1e-87), so the product of a transition, an emission
/// and a forward scale just above the kernels' eager bound (1e-50) stays far from the
/// subnormals.
const FLAT_SPAN: f64 = 200.0;

/// The largest and the smallest finite entry of the part of a log table a call uses.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Span {
    max: f64,
    min: f64,
}

impl Span {
    pub const EMPTY: Span = Span {
        max: f64::NEG_INFINITY,
        min: f64::INFINITY,
    };

    #[inline]
    pub fn add(&mut self, x: f64) {
        // Selects, not `f64::max`: -inf never wins the minimum (inputs are validated).
        self.max = if x > self.max { x } else { self.max };
        let y = if x == f64::NEG_INFINITY {
            f64::INFINITY
        } else {
            x
        };
        self.min = if y < self.min { y } else { self.min };
    }

    /// The span of a whole table, in four lanes the compiler vectorises.
    pub fn of(v: &[f64]) -> Span {
        let mut lanes = [Span::EMPTY; 4];
        let quads = v.chunks_exact(4);
        let tail = quads.remainder();
        for q in quads {
            for (l, &x) in lanes.iter_mut().zip(q) {
                l.add(x);
            }
        }
        for (l, &x) in lanes.iter_mut().zip(tail) {
            l.add(x);
        }
        lanes.iter().fold(Span::EMPTY, |m, l| m.merge(l))
    }

    /// The span of any entries.
    pub fn of_iter(v: impl IntoIterator<Item = f64>) -> Span {
        let mut m = Span::EMPTY;
        v.into_iter().for_each(|x| m.add(x));
        m
    }

    /// The span of the entries of both.
    pub fn merge(&self, o: &Span) -> Span {
        Span {
            max: if o.max > self.max { o.max } else { self.max },
            min: if o.min < self.min { o.min } else { self.min },
        }
    }

    /// The largest entry, or 0 when none is finite (a block's own shift).
    pub fn max_or_zero(&self) -> f64 {
        finite_or_zero(self.max)
    }

    /// The one shift of the table: its largest finite entry (0 without one), or `None` when
    /// its finite entries span more than [`FLAT_SPAN`] (one shift per block then).
    pub fn shift(&self) -> Option<f64> {
        if self.max == f64::NEG_INFINITY {
            Some(0.0)
        } else if self.max - self.min <= FLAT_SPAN {
            Some(self.max)
        } else {
            None
        }
    }
}

fn check_log_table(name: &str, v: &[f64], shape: &[usize]) -> Result<()> {
    let want: usize = shape.iter().product();
    if v.len() != want {
        return Err(CoreError::model(
            name,
            format!(
                "has {} entries but its shape {shape:?} needs {want}",
                v.len()
            ),
        ));
    }
    // Whether any entry is bad, without a branch per entry (so the scan vectorises: it
    // runs over every table on every call); only a failing table is searched again.
    let bad = |x: f64| x.is_nan() | (x == f64::INFINITY);
    let any_bad = v
        .chunks(64)
        .any(|c| c.iter().fold(false, |acc, &x| acc | bad(x)));
    if !any_bad {
        return Ok(());
    }
    if let Some(i) = v.iter().position(|&x| bad(x)) {
        return Err(CoreError::model(
            name,
            format!(
                "entry {} is {} (log-parameters must be finite or -inf)",
                multi_index(i, shape),
                v[i]
            ),
        ));
    }
    Ok(())
}

/// The row-major multi-index of flat entry `i` of an array of `shape`, as Python writes a
/// tuple: `(1, 0, 2)`, `(4,)` for one axis (the Python caller's index, not the flat one).
fn multi_index(mut i: usize, shape: &[usize]) -> String {
    let mut idx = vec![0; shape.len()];
    for (k, &n) in shape.iter().enumerate().rev() {
        idx[k] = i % n.max(1);
        i /= n.max(1);
    }
    let parts: Vec<String> = idx.iter().map(|v| v.to_string()).collect();
    if parts.len() == 1 {
        format!("({},)", parts[0])
    } else {
        format!("({})", parts.join(", "))
    }
}

impl LogParams<'_> {
    /// Check shapes and values; returns the model sizes.
    pub fn check(&self) -> Result<Dims> {
        let [k, s, a] = self.pi_shape;
        if k == 0 || s == 0 || a == 0 {
            return Err(CoreError::model(
                "log_pi",
                format!("shape {:?} has an empty axis", self.pi_shape),
            ));
        }
        check_log_table("log_pi", self.log_pi, &self.pi_shape)?;
        if self.log_b_x.len() != k {
            return Err(CoreError::model(
                "log_b_x",
                format!("has {} entries, expected K = {k}", self.log_b_x.len()),
            ));
        }
        check_log_table("log_b_x", self.log_b_x, &[k])?;
        let [kx, sx, ax, k2] = self.t_x_shape;
        for (axis, (got, full)) in [(kx, k), (sx, s), (ax, a)].into_iter().enumerate() {
            if got != 1 && got != full {
                return Err(CoreError::model(
                    "log_T_x",
                    format!(
                        "axis {axis} has size {got}; expected 1 or {full} (shape {:?}, model K, S, A = {k}, {s}, {a})",
                        self.t_x_shape
                    ),
                ));
            }
        }
        if k2 != k {
            return Err(CoreError::model(
                "log_T_x",
                format!("last axis has size {k2}, expected K = {k}"),
            ));
        }
        check_log_table("log_T_x", self.log_t_x, &self.t_x_shape)?;
        Ok(Dims {
            k,
            s,
            a,
            kx,
            sx,
            ax,
        })
    }
}

fn check_index(name: &str, v: &[i64], low: i64, high: usize) -> Result<()> {
    // The range of the entries first, branch-free (it vectorises; the traces are checked on
    // every call); only an index array out of range is searched for its first bad entry.
    let (lo, hi) = v
        .iter()
        .fold((i64::MAX, i64::MIN), |(lo, hi), &x| (lo.min(x), hi.max(x)));
    if v.is_empty() || (lo >= low && hi < high as i64) {
        return Ok(());
    }
    if let Some(i) = v.iter().position(|&x| x < low || x >= high as i64) {
        let unk = if low < 0 { " or -1 (unknown)" } else { "" };
        return Err(CoreError::data(
            name,
            format!("entry {i} is {}, outside [0, {high}){unk}", v[i]),
        ));
    }
    Ok(())
}

impl Traces<'_> {
    /// Number of traces `I`.
    pub fn n_traces(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// Total number of steps `T`.
    pub fn n_steps(&self) -> usize {
        self.s.len()
    }

    /// Check the traces against a model of sizes `dims`.
    pub fn check(&self, dims: &Dims) -> Result<()> {
        self.check_layout(dims)?;
        self.check_indices(dims)
    }

    /// Whether every `s` and `a` lies in range, with an error naming the first that does
    /// not.
    pub(crate) fn check_indices(&self, dims: &Dims) -> Result<()> {
        check_index("s", self.s, 0, dims.s)?;
        check_index("a", self.a, 0, dims.a)
    }

    /// Everything [`Traces::check`] checks but the ranges of `s` and `a`: for a kernel that
    /// checks those itself as it reads them (forward-backward: one pass over the two largest
    /// inputs instead of two), and calls [`Traces::check_indices`] for the error.
    pub(crate) fn check_layout(&self, dims: &Dims) -> Result<()> {
        let t = self.s.len();
        if self.offsets.len() < 2 {
            return Err(CoreError::data(
                "offsets",
                format!(
                    "needs at least 2 entries (one trace), got {}",
                    self.offsets.len()
                ),
            ));
        }
        if self.offsets[0] != 0 {
            return Err(CoreError::data(
                "offsets",
                format!("must start at 0, got {}", self.offsets[0]),
            ));
        }
        if let Some(i) = self.offsets.windows(2).position(|w| w[1] <= w[0]) {
            return Err(CoreError::data(
                "offsets",
                format!(
                    "trace {i} is empty or negative: offsets[{i}] = {}, offsets[{}] = {}",
                    self.offsets[i],
                    i + 1,
                    self.offsets[i + 1]
                ),
            ));
        }
        let last = *self.offsets.last().unwrap_or(&0);
        if last != t as i64 {
            return Err(CoreError::data(
                "offsets",
                format!("ends at {last} but s has {t} steps"),
            ));
        }
        if self.a.len() != t {
            return Err(CoreError::data(
                "a",
                format!("has {} steps but s has {t}", self.a.len()),
            ));
        }
        if let Some(x) = self.x {
            if x.len() != t {
                return Err(CoreError::data(
                    "x",
                    format!("has {} steps but s has {t}", x.len()),
                ));
            }
            check_index("x", x, -1, dims.k)?;
        }
        if let Some(c) = self.c {
            if c.len() != t {
                return Err(CoreError::data(
                    "c",
                    format!("has {} steps but s has {t}", c.len()),
                ));
            }
            check_index("c", c, -1, 2)?;
            for w in self.offsets.windows(2) {
                let end = w[1] as usize - 1;
                if c[end] != -1 {
                    return Err(CoreError::data(
                        "c",
                        format!(
                            "entry {end} is {} but it is the last step of a trace and must be -1",
                            c[end]
                        ),
                    ));
                }
            }
            if c.iter().any(|&v| v >= 0) && !(self.p_c > 0.5 && self.p_c <= 1.0) {
                return Err(CoreError::config(
                    "p_c",
                    format!(
                        "change-point confidence must lie in (0.5, 1], got {}",
                        self.p_c
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Label at step `t` (`-1` when unknown or when no labels are given).
    #[inline]
    pub(crate) fn label(&self, t: usize) -> i64 {
        self.x.map_or(-1, |x| x[t])
    }

    /// Change-point factor `psi(c_t | x_t, x_{t+1})` of Eq. 4.30 as `(same, different)`,
    /// or `None` when `c_t` is unknown (factor 1).
    #[inline]
    pub(crate) fn psi(&self, t: usize) -> Option<(f64, f64)> {
        match self.c.map_or(-1, |c| c[t]) {
            1 => Some((self.p_c, 1.0 - self.p_c)),
            0 => Some((1.0 - self.p_c, self.p_c)),
            _ => None,
        }
    }
}

/// Linear-domain tables, exponentiated once per call. Each block is shifted by a log value
/// that is added back to the log normaliser, so tables stay in `[0, 1]` and very negative
/// tilde parameters do not underflow: the table's maximum when its finite entries span
/// little (see `FLAT_SPAN`), else the block's own maximum.
pub(crate) struct Tables {
    pub dims: Dims,
    /// `b_x[j] / max b_x`.
    pub b: Vec<f64>,
    pub shift_b: f64,
    /// Emissions transposed: `e[(s * A + a) * K + j] = pi[j, s, a] / max_j pi[j, s, a]`.
    pub e: BigBuf,
    pub shift_e: Vec<f64>,
    /// `T_x` block-major, `t[(blk * Kx + k) * K + j]` with `blk` = [`Dims::t_block`], each
    /// block divided by its maximum: the `Kx x K` rows of one step share a few cache lines.
    pub t: BigBuf,
    pub shift_t: Vec<f64>,
    /// The one shift of every emission block and of every transition block, when both
    /// tables have one: the kernels then sum a trace's shifts without looking them up.
    pub flat: Option<(f64, f64)>,
    /// Stride between the rows of one block (`K`, or 0 when `T_x` ignores `x`).
    pub sk: usize,
    /// Strides `(x, s, a)` of the caller's `T_x` layout, for writing counts back.
    pub orig: (usize, usize, usize),
}

fn finite_or_zero(m: f64) -> f64 {
    if m.is_finite() {
        m
    } else {
        0.0
    }
}

/// `b_x` divided by its largest entry, and the log of that entry (0 when none is finite).
pub(crate) fn initial_table(log_b_x: &[f64]) -> (Vec<f64>, f64) {
    let shift = Span::of(log_b_x).max_or_zero();
    let mut b: Vec<f64> = log_b_x.iter().map(|v| v - shift).collect();
    exp_in_place(&mut b);
    (b, shift)
}

impl Tables {
    pub fn new(p: &LogParams<'_>, dims: Dims) -> Self {
        let Dims { k, s, a, kx, .. } = dims;
        let flat_e = Span::of(p.log_pi).shift();
        let flat_t = Span::of(p.log_t_x).shift();
        let (b, mb) = initial_table(p.log_b_x);
        // Both tables are written in order (no zeroing first).
        let mut e = BigBuf::with_capacity(s * a * k);
        let mut shift_e = Vec::with_capacity(s * a);
        for si in 0..s {
            for ai in 0..a {
                let at = |j: usize| p.log_pi[(j * s + si) * a + ai];
                let m = flat_e.unwrap_or_else(|| Span::of_iter((0..k).map(at)).max_or_zero());
                shift_e.push(m);
                e.extend((0..k).map(|j| at(j) - m));
            }
        }
        let orig = dims.t_strides();
        let (sk, ss, sa) = orig;
        let nblk = dims.n_t_blocks();
        let mut shift_t = Vec::with_capacity(nblk);
        let mut t = BigBuf::with_capacity(p.log_t_x.len());
        for blk in 0..nblk {
            let (s2, a2) = (blk / dims.ax, blk % dims.ax);
            let src = |kk: usize| {
                let base = kk * sk + s2 * ss + a2 * sa;
                &p.log_t_x[base..base + k]
            };
            let sh = flat_t
                .unwrap_or_else(|| Span::of_iter((0..kx).flat_map(src).cloned()).max_or_zero());
            shift_t.push(sh);
            for kk in 0..kx {
                t.extend(src(kk).iter().map(|v| v - sh));
            }
        }
        // The shifted logs are laid out first, then exponentiated in one vectorised pass.
        exp_in_place(&mut e);
        exp_in_place(&mut t);
        Tables {
            dims,
            b,
            shift_b: mb,
            e,
            shift_e,
            t,
            shift_t,
            flat: flat_e.zip(flat_t),
            sk: if kx > 1 { k } else { 0 },
            orig,
        }
    }
}

/// Log-domain tables for max-product decoding: emissions transposed as in [`Tables`].
pub(crate) struct LogTables<'a> {
    pub dims: Dims,
    pub b: &'a [f64],
    pub e: Vec<f64>,
    pub t: &'a [f64],
    pub sk: usize,
    pub ss: usize,
    pub sa: usize,
}

impl<'a> LogTables<'a> {
    pub fn new(p: &LogParams<'a>, dims: Dims) -> Self {
        let Dims { k, s, a, .. } = dims;
        let mut e = vec![0.0; s * a * k];
        for j in 0..k {
            for si in 0..s {
                for ai in 0..a {
                    e[(si * a + ai) * k + j] = p.log_pi[(j * s + si) * a + ai];
                }
            }
        }
        let (sk, ss, sa) = dims.t_strides();
        LogTables {
            dims,
            b: p.log_b_x,
            e,
            t: p.log_t_x,
            sk,
            ss,
            sa,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_entries_are_named_by_their_multi_index() {
        assert_eq!(multi_index(0, &[3]), "(0,)");
        assert_eq!(multi_index(8, &[3, 2, 2, 3]), "(0, 1, 0, 2)");
        let mut t = vec![0.0; 36];
        t[8] = f64::NAN;
        let b = vec![0.0; 3];
        let pi = vec![0.0; 12];
        let p = LogParams {
            log_b_x: &b,
            log_t_x: &t,
            t_x_shape: [3, 2, 2, 3],
            log_pi: &pi,
            pi_shape: [3, 2, 2],
        };
        let msg = p.check().unwrap_err().to_string();
        assert!(
            msg.contains("log_T_x") && msg.contains("entry (0, 1, 0, 2) is NaN"),
            "{msg}"
        );
    }
}
