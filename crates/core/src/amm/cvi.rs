//! CVI's batched row solver and its KKT check (thesis Sec. 4.7.2, Eq. 4.34), over many
//! Dirichlet rows at once, rayon over rows.
//!
//! Each row `b` solves `max L(lambda; e_b) = (e - lambda) . grad lnB(lambda) + lnB(lambda)`
//! subject to `A_eq theta = 0`, `A_in theta >= 0`, `theta = lambda / sum lambda` (the
//! constraints are homogeneous, so they are imposed on `lambda` directly). This is the
//! primal active-set Newton method of `python/adacorl/amm/cvi/fast.py`, which documents it
//! (working set, low-rank Newton KKT system, the safe Hessian where the full one gives no
//! ascent direction of negative curvature, ratio test, trust region on `lambda > 0`,
//! Armijo backtracking, polish steps at the rounding floor), step for step per row. The
//! numpy version it replaced (issue 14) ran every row in lockstep over masks, so the rows
//! were always independent; here each runs alone with no per-iteration array passes. The caller
//! checks every answer ([`kkt_residual_rows`], feasibility, `L` not below the warm start)
//! and hands the rows that fail to SLSQP.

use rayon::prelude::*;

use super::special::{digamma, ln_gamma, trigamma, trigamma_tetragamma};
use crate::error::{CoreError, Result};

const ARMIJO: f64 = 1e-4;
/// Largest factor an entry of `lambda` may move by in one step.
const STEP: f64 = 4.0;
/// Regularisation of the multiplier block: keeps dependent active rows solvable.
const DELTA: f64 = 1e-13;
/// Halvings of the Armijo backtracking.
const BACKTRACK: usize = 40;
/// Rows per rayon task (a row takes a few microseconds).
const ROWS_PER_TASK: usize = 64;

/// Rows of one batch and their constraints, row-major: `e (B, n)`, `A_eq (B, m_eq, n)`,
/// `A_in (B, m_in, n)` (each row its own constraints; all-zero rows pad groups with fewer
/// constraints: they never bind).
#[derive(Debug, Clone, Copy)]
pub struct Rows<'a> {
    pub n: usize,
    pub e: &'a [f64],
    pub a_eq: &'a [f64],
    pub m_eq: usize,
    pub a_in: &'a [f64],
    pub m_in: usize,
}

impl Rows<'_> {
    /// Number of rows `B`.
    pub fn n_rows(&self) -> usize {
        self.e.len() / self.n.max(1)
    }

    /// Check the shapes and values; `lam` (named `lam_name`) is `(B, n)`, finite and > 0.
    fn check(&self, lam: &[f64], lam_name: &str) -> Result<usize> {
        if self.n == 0 {
            return Err(CoreError::data("e", "rows have no entries (n = 0)"));
        }
        if self.n_rows() * self.n != self.e.len() {
            return Err(CoreError::data(
                "e",
                format!(
                    "has {} values, not a multiple of n = {}",
                    self.e.len(),
                    self.n
                ),
            ));
        }
        let b = self.n_rows();
        for (name, v, m) in [
            ("A_eq", self.a_eq, self.m_eq),
            ("A_in", self.a_in, self.m_in),
        ] {
            if v.len() != b * m * self.n {
                return Err(CoreError::data(
                    name,
                    format!(
                        "has {} values; {b} rows x {m} constraints x {} entries need {}",
                        v.len(),
                        self.n,
                        b * m * self.n
                    ),
                ));
            }
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(CoreError::data(
                    name,
                    format!("entry {i} (flat) is {}; constraints must be finite", v[i]),
                ));
            }
        }
        if lam.len() != self.e.len() {
            return Err(CoreError::data(
                lam_name,
                format!(
                    "has {} values but e has {} ({b} rows x {})",
                    lam.len(),
                    self.e.len(),
                    self.n
                ),
            ));
        }
        for (name, v) in [("e", self.e), (lam_name, lam)] {
            if let Some(i) = v.iter().position(|&x| !(x.is_finite() && x > 0.0)) {
                return Err(CoreError::data(
                    name,
                    format!(
                        "entry ({}, {}) is {}; Dirichlet parameters must be finite and > 0",
                        i / self.n,
                        i % self.n,
                        v[i]
                    ),
                ));
            }
        }
        Ok(b)
    }

    /// Row `b`'s `e` and its constraints `A (m_eq + m_in, n)`, equalities first.
    fn row(&self, b: usize) -> (&[f64], Vec<f64>) {
        let n = self.n;
        let mut a = Vec::with_capacity((self.m_eq + self.m_in) * n);
        a.extend_from_slice(&self.a_eq[b * self.m_eq * n..(b + 1) * self.m_eq * n]);
        a.extend_from_slice(&self.a_in[b * self.m_in * n..(b + 1) * self.m_in * n]);
        (&self.e[b * n..(b + 1) * n], a)
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

/// `L(lambda; e)` of Eq. 4.34 (without its constant), `lambda > 0`.
pub fn row_objective(lam: &[f64], e: &[f64]) -> f64 {
    let s: f64 = lam.iter().sum();
    let ds = digamma(s);
    let mut acc = 0.0;
    let mut lg = 0.0;
    for (&l, &ev) in lam.iter().zip(e) {
        acc += (ev - l) * (digamma(l) - ds);
        lg += ln_gamma(l);
    }
    acc + lg - ln_gamma(s)
}

/// `grad L = H (e - lambda)`, `H = diag(psi'(lambda)) - psi'(sum lambda) 11^T` (DESIGN.md).
fn row_gradient(lam: &[f64], e: &[f64], g: &mut [f64]) {
    let s: f64 = lam.iter().sum();
    let dsum: f64 = e.iter().zip(lam).map(|(e, l)| e - l).sum();
    let ts = trigamma(s) * dsum;
    for ((gk, &l), &ev) in g.iter_mut().zip(lam).zip(e) {
        *gk = trigamma(l) * (ev - l) - ts;
    }
}

/// Solve the small dense system `S x = r` (`m x m`, row-major) by Gaussian elimination with
/// partial pivoting; `false` when a pivot is exactly zero (singular, as LAPACK reports it).
fn solve_dense(s: &mut [f64], r: &mut [f64], m: usize) -> bool {
    for col in 0..m {
        let p = (col..m)
            .max_by(|&i, &j| s[i * m + col].abs().total_cmp(&s[j * m + col].abs()))
            .unwrap_or(col);
        if s[p * m + col] == 0.0 {
            return false;
        }
        if p != col {
            for k in 0..m {
                s.swap(col * m + k, p * m + k);
            }
            r.swap(col, p);
        }
        let piv = s[col * m + col];
        for i in col + 1..m {
            let f = s[i * m + col] / piv;
            if f != 0.0 {
                for k in col..m {
                    s[i * m + k] -= f * s[col * m + k];
                }
                r[i] -= f * r[col];
            }
        }
    }
    for col in (0..m).rev() {
        let mut v = r[col];
        for k in col + 1..m {
            v -= s[col * m + k] * r[k];
        }
        r[col] = v / s[col * m + col];
    }
    true
}

/// One row's Newton pieces and answers (buffers reused across iterations).
struct Newton {
    g: Vec<f64>,
    d: Vec<f64>,
    nu: Vec<f64>,
    qd: Vec<f64>,
    diag: Vec<f64>,
    t1: Vec<f64>,
    dq: Vec<f64>,
    di: Vec<f64>,
    qimt: Vec<f64>,
    qig: Vec<f64>,
    s: Vec<f64>,
}

impl Newton {
    fn new(n: usize, m: usize) -> Self {
        let z = |len| vec![0.0; len];
        Newton {
            g: z(n),
            d: z(n),
            nu: z(m),
            qd: z(n),
            diag: z(n),
            t1: z(n),
            dq: z(n),
            di: z(n),
            qimt: z(m * n),
            qig: z(n),
            s: z(m * m),
        }
    }

    /// `d`, `nu`, `Q d` for `Q = diag(Dq) + c 11^T` (Dq in `self.dq`) on the working set
    /// `act`: `[[Q, M^T], [M, delta I]] [d; nu] = [-g; -M lambda]` by Sherman-Morrison and
    /// the `m x m` Schur complement, `O(n m^2)` instead of `O((n + m)^3)`; `delta` (relative
    /// to the scale of `Q`) keeps dependent active rows solvable. Inactive rows of
    /// `M` count as zero and get `nu = 0`. A singular system leaves non-finite values.
    fn direction(&mut self, c: f64, a: &[f64], act: &[bool], lam: &[f64]) {
        let n = lam.len();
        let m = act.len();
        let scale = self.dq.iter().fold(0.0f64, |acc, v| acc.max(v.abs())) + c.abs();
        for (di, &q) in self.di.iter_mut().zip(&self.dq) {
            *di = 1.0 / q;
        }
        let w = c / (1.0 + c * self.di.iter().sum::<f64>());
        // Q^-1 x = Di x - w Di (Di . x)
        let di = &self.di;
        let qinv = |x: &mut dyn FnMut(usize) -> f64, out: &mut [f64]| {
            let mut dx = 0.0;
            for k in 0..n {
                let v = x(k);
                out[k] = di[k] * v;
                dx += out[k];
            }
            for k in 0..n {
                out[k] -= w * di[k] * dx;
            }
        };
        for i in 0..m {
            let out = &mut self.qimt[i * n..(i + 1) * n];
            if act[i] {
                qinv(&mut |k| a[i * n + k], out);
            } else {
                out.fill(0.0);
            }
        }
        let g = &self.g;
        qinv(&mut |k| -g[k], &mut self.qig);
        for i in 0..m {
            for j in 0..m {
                self.s[i * m + j] = if act[i] {
                    dot(&a[i * n..(i + 1) * n], &self.qimt[j * n..(j + 1) * n])
                } else {
                    0.0
                };
            }
            self.s[i * m + i] -= if act[i] { DELTA * scale } else { 1.0 };
            self.nu[i] = if act[i] {
                let ai = &a[i * n..(i + 1) * n];
                dot(ai, &self.qig) + dot(ai, lam)
            } else {
                0.0
            };
        }
        if !solve_dense(&mut self.s, &mut self.nu, m) {
            self.nu.fill(f64::NAN);
        }
        for (v, &on) in self.nu.iter_mut().zip(act) {
            if !on {
                *v = 0.0;
            }
        }
        let mut dsum = 0.0;
        for k in 0..n {
            let mut v = self.qig[k];
            for i in 0..m {
                v -= self.qimt[i * n + k] * self.nu[i];
            }
            self.d[k] = v;
            dsum += v;
        }
        for k in 0..n {
            self.qd[k] = self.dq[k] * self.d[k] + c * dsum;
        }
    }

    /// The working-set Newton direction: the full Hessian
    /// `Q = diag(psi''(lambda) (e - lambda) + (g + M^T nu0) / lambda - psi'(lambda))
    /// + (psi'(s) - psi''(s) (E - s)) 11^T` where it gives an ascent direction of negative
    /// curvature, else the safe one (the positive parts of the `psi''` and `1 / lambda` terms
    /// dropped: `-H` plus negative semi-definite terms). Returns `||Q d||`, the stationarity
    /// residual on the working set (`g + M^T nu = -Q d`).
    fn step(&mut self, lam: &[f64], e: &[f64], a: &[f64], act: &[bool], nu0: &[f64]) -> f64 {
        let n = lam.len();
        let s: f64 = lam.iter().sum();
        let big_d = e.iter().sum::<f64>() - s;
        let (t1s, t2s) = trigamma_tetragamma(s);
        for k in 0..n {
            let mut shift = 0.0;
            for (i, &on) in act.iter().enumerate() {
                if on {
                    shift += nu0[i] * a[i * n + k];
                }
            }
            let (t1, t2) = trigamma_tetragamma(lam[k]);
            let dk = e[k] - lam[k];
            let gk = t1 * dk - t1s * big_d;
            self.g[k] = gk;
            self.t1[k] = t1;
            self.diag[k] = t2 * dk + (gk + shift) / lam[k];
        }
        let rank1 = -t2s * big_d;
        for k in 0..n {
            self.dq[k] = self.diag[k] - self.t1[k];
        }
        self.direction(t1s + rank1, a, act, lam);
        let curv = dot(&self.d, &self.qd);
        let ok = curv < 0.0 && dot(&self.g, &self.d) >= 0.0 && self.d.iter().all(|v| v.is_finite());
        if !ok {
            for k in 0..n {
                self.dq[k] = self.diag[k].min(0.0) - self.t1[k];
            }
            self.direction(t1s + rank1.min(0.0), a, act, lam);
        }
        norm(&self.qd)
    }
}

/// `np.min` over `v`: NaN if any entry is NaN.
fn min_nan(v: impl Iterator<Item = f64>) -> f64 {
    let mut out = f64::INFINITY;
    for x in v {
        if x.is_nan() {
            return f64::NAN;
        }
        out = out.min(x);
    }
    out
}

/// Index of the first smallest value (`np.argmin`; NaN counts as smallest, first NaN wins).
fn argmin(v: &[f64]) -> usize {
    let mut best = 0;
    for (i, &x) in v.iter().enumerate() {
        if x.is_nan() {
            return i;
        }
        if x < v[best] {
            best = i;
        }
    }
    best
}

/// One row's solve from `lam` (updated in place); returns `(converged, iterations)`.
fn solve_row(
    e: &[f64],
    a: &[f64],
    m_eq: usize,
    lam: &mut [f64],
    max_iter: usize,
    rtol: f64,
) -> (bool, usize) {
    let n = lam.len();
    let m = a.len() / n;
    let m_in = m - m_eq;
    let a_in = &a[m_eq * n..];
    let s0: f64 = lam.iter().sum();
    let mut act = vec![true; m];
    for i in 0..m_in {
        let ai = &a_in[i * n..(i + 1) * n];
        let a_scale = ai.iter().map(|v| v.abs()).sum::<f64>().max(1e-300);
        act[m_eq + i] = dot(lam, ai) <= 1e-12 * s0 * a_scale;
    }
    let mut lval = row_objective(lam, e);
    let mut nu_prev = vec![0.0; m];
    let mut pol = 0usize;
    let mut nw = Newton::new(n, m);
    let mut trial = vec![0.0; n];
    let mut mu_n = vec![0.0; m_in];
    for it in 1..=max_iter {
        let res = nw.step(lam, e, a, &act, &nu_prev);
        nu_prev.copy_from_slice(&nw.nu);
        let dec = dot(&nw.g, &nw.d);
        let gn = 1.0 + norm(&nw.g);
        let stat = res <= rtol * gn || pol >= 3;
        for (mu, &v) in mu_n.iter_mut().zip(&nw.nu[m_eq..]) {
            *mu = v / gn;
        }
        // stationary on W: release the most negative multiplier, or finish
        let mut drop = false;
        if m_in > 0 {
            let masked: Vec<f64> = (0..m_in)
                .map(|i| {
                    if act[m_eq + i] {
                        mu_n[i]
                    } else {
                        f64::INFINITY
                    }
                })
                .collect();
            let worst = argmin(&masked);
            let any_w = act[m_eq..].iter().any(|&v| v);
            if stat && any_w && mu_n[worst] < -1e-10 {
                act[m_eq + worst] = false;
                pol = 0;
                drop = true;
            }
        }
        if stat {
            if !drop {
                return (true, it);
            }
            continue;
        }
        // ratio test: inactive inequalities and lambda > 0
        let d = &nw.d;
        let mut amax = 1.0;
        let mut block: Option<usize> = None;
        if m_in > 0 {
            let ratio: Vec<f64> = (0..m_in)
                .map(|i| {
                    let ai = &a_in[i * n..(i + 1) * n];
                    let (cv, cd) = (dot(lam, ai), dot(d, ai));
                    let r = if !act[m_eq + i] && cd < 0.0 {
                        -cv / cd
                    } else {
                        f64::INFINITY
                    };
                    // np.maximum(r, 0) keeps NaN
                    if r.is_nan() {
                        r
                    } else {
                        r.max(0.0)
                    }
                })
                .collect();
            let k = argmin(&ratio);
            if ratio[k] < amax {
                amax = ratio[k];
                block = Some(k);
            }
        }
        // trust region in log lambda: no entry shrinks or grows by more than STEP
        let pos = min_nan(lam.iter().zip(d).map(|(&l, &dk)| {
            if dk < 0.0 {
                -(1.0 - 1.0 / STEP) * l / dk
            } else {
                (STEP - 1.0) * l / dk
            }
        }));
        if pos < amax {
            amax = pos;
            block = None;
        }
        let mut alpha = amax;
        let slope = dec.max(0.0);
        let mut accepted = false;
        let mut new_l = lval;
        // decrement below the rounding of L: Armijo cannot tell, take the Newton step
        if dec <= 1e-13 * (1.0 + lval.abs()) {
            for k in 0..n {
                trial[k] = lam[k] + alpha * d[k];
            }
            if trial.iter().all(|&v| v > 0.0) {
                accepted = true;
                new_l = row_objective(&trial, e);
                pol += 1;
            }
        }
        if !accepted {
            for _ in 0..BACKTRACK {
                for k in 0..n {
                    trial[k] = lam[k] + alpha * d[k];
                }
                if trial.iter().all(|&v| v > 0.0) {
                    let lt = row_objective(&trial, e);
                    if lt.is_finite() && lt >= lval + ARMIJO * alpha * slope {
                        accepted = true;
                        new_l = lt;
                        break;
                    }
                }
                alpha *= 0.5;
            }
        }
        if accepted {
            for k in 0..n {
                lam[k] += alpha * d[k];
            }
            if alpha == amax {
                if let Some(k) = block {
                    act[m_eq + k] = true;
                }
            }
            lval = new_l;
        } else {
            // no progress possible (rounding): a KKT point if the decrement is negligible
            // and no active multiplier is negative; the caller's KKT check has the last word
            let neg = (0..m_in).any(|i| act[m_eq + i] && mu_n[i] < -1e-10);
            return (dec <= 1e-9 * (1.0 + lval.abs()) && !neg, it);
        }
    }
    (false, max_iter)
}

/// Result of [`solve_rows`].
#[derive(Debug, Clone, PartialEq)]
pub struct Solved {
    /// The answers, `(B, n)`.
    pub lam: Vec<f64>,
    /// Whether each row reached a KKT point of its working set, `(B,)`.
    pub converged: Vec<bool>,
    /// Iterations of the slowest row plus one, at most `max_iter` (what the numpy solver's
    /// lockstep loop counts).
    pub n_iter: usize,
}

/// Maximise `L(lambda; e_b)` for every row from the feasible start `lam0 (B, n)`.
pub fn solve_rows(rows: &Rows<'_>, lam0: &[f64], max_iter: usize, rtol: f64) -> Result<Solved> {
    if max_iter == 0 {
        return Err(CoreError::config("max_iter", "must be >= 1, got 0"));
    }
    if !(rtol.is_finite() && rtol > 0.0) {
        return Err(CoreError::config(
            "rtol",
            format!("must be a finite number > 0, got {rtol}"),
        ));
    }
    let b = rows.check(lam0, "lam0")?;
    let n = rows.n;
    let mut lam = lam0.to_vec();
    let mut converged = vec![false; b];
    let mut iters = vec![0usize; b];
    lam.par_chunks_mut(ROWS_PER_TASK * n)
        .zip(converged.par_chunks_mut(ROWS_PER_TASK))
        .zip(iters.par_chunks_mut(ROWS_PER_TASK))
        .enumerate()
        .for_each(|(task, ((lam, conv), its))| {
            for (j, (l, (c, it))) in lam
                .chunks_exact_mut(n)
                .zip(conv.iter_mut().zip(its.iter_mut()))
                .enumerate()
            {
                let (e, a) = rows.row(task * ROWS_PER_TASK + j);
                (*c, *it) = solve_row(e, &a, rows.m_eq, l, max_iter, rtol);
            }
        });
    let slowest = iters.iter().copied().max().unwrap_or(0);
    Ok(Solved {
        lam,
        converged,
        n_iter: (slowest + 1).min(max_iter),
    })
}

/// Result of [`kkt_residual_rows`].
#[derive(Debug, Clone, PartialEq)]
pub struct Kkt {
    /// `||grad L + M^T mult|| / (1 + ||grad L||)` per row, `(B,)`.
    pub stationarity: Vec<f64>,
    /// The most negative active inequality multiplier over `1 + ||grad L||` (0 if none).
    pub min_mu: Vec<f64>,
}

/// `x = pinv(Mt) y` for `Mt (n, m)` given column by column (`cols[i]` is column `i`, length
/// `n`), by one-sided Jacobi SVD: singular values below `max(n, m) eps` times the largest are
/// dropped, as numpy's `pinv` does.
fn pinv_apply(cols: &mut [f64], n: usize, m: usize, y: &[f64], x: &mut [f64]) {
    let mut v = vec![0.0; m * m];
    for i in 0..m {
        v[i * m + i] = 1.0;
    }
    for _sweep in 0..60 {
        let mut rotated = false;
        for p in 0..m {
            for q in p + 1..m {
                let (cp, cq) = (&cols[p * n..(p + 1) * n], &cols[q * n..(q + 1) * n]);
                let (al, be, ga) = (dot(cp, cp), dot(cq, cq), dot(cp, cq));
                if ga == 0.0 || ga.abs() <= f64::EPSILON * (al * be).sqrt() {
                    continue;
                }
                rotated = true;
                let zeta = (be - al) / (2.0 * ga);
                let t = zeta.signum() / (zeta.abs() + (1.0 + zeta * zeta).sqrt());
                let c = 1.0 / (1.0 + t * t).sqrt();
                let s = c * t;
                for k in 0..n {
                    let (xp, xq) = (cols[p * n + k], cols[q * n + k]);
                    cols[p * n + k] = c * xp - s * xq;
                    cols[q * n + k] = s * xp + c * xq;
                }
                for k in 0..m {
                    let (vp, vq) = (v[k * m + p], v[k * m + q]);
                    v[k * m + p] = c * vp - s * vq;
                    v[k * m + q] = s * vp + c * vq;
                }
            }
        }
        if !rotated {
            break;
        }
    }
    // Mt = U S V^T with U S = cols: pinv(Mt) y = V S^-1 U^T y = V diag(1/s^2) cols^T y
    let sv: Vec<f64> = (0..m).map(|i| norm(&cols[i * n..(i + 1) * n])).collect();
    let cut = n.max(m) as f64 * f64::EPSILON * sv.iter().fold(0.0f64, |a, &b| a.max(b));
    x.fill(0.0);
    for i in 0..m {
        if sv[i] > cut {
            let coef = dot(&cols[i * n..(i + 1) * n], y) / (sv[i] * sv[i]);
            for k in 0..m {
                x[k] += v[k * m + i] * coef;
            }
        }
    }
}

/// The KKT check of every row's solution `lam (B, n)`:
/// stationarity `grad L + A_eq^T nu + A_act^T mu = 0` with the inequalities active where
/// `|a . theta| <= active_tol`, multipliers by least squares (minimum norm).
pub fn kkt_residual_rows(rows: &Rows<'_>, lam: &[f64], active_tol: f64) -> Result<Kkt> {
    if !(active_tol.is_finite() && active_tol >= 0.0) {
        return Err(CoreError::config(
            "active_tol",
            format!("must be a finite number >= 0, got {active_tol}"),
        ));
    }
    let b = rows.check(lam, "lam")?;
    let (n, m_eq, m_in) = (rows.n, rows.m_eq, rows.m_in);
    let m = m_eq + m_in;
    let mut stationarity = vec![0.0; b];
    let mut min_mu = vec![0.0; b];
    stationarity
        .par_chunks_mut(ROWS_PER_TASK)
        .zip(min_mu.par_chunks_mut(ROWS_PER_TASK))
        .enumerate()
        .for_each(|(task, (st, mm))| {
            let mut g = vec![0.0; n];
            let mut mult = vec![0.0; m];
            for (j, (st, mm)) in st.iter_mut().zip(mm.iter_mut()).enumerate() {
                let r = task * ROWS_PER_TASK + j;
                let (e, mut a) = rows.row(r);
                let l = &lam[r * n..(r + 1) * n];
                row_gradient(l, e, &mut g);
                let s: f64 = l.iter().sum();
                let mut act = vec![true; m];
                for i in m_eq..m {
                    let th: f64 = dot(&a[i * n..(i + 1) * n], l) / s;
                    act[i] = th.abs() <= active_tol;
                    if !act[i] {
                        a[i * n..(i + 1) * n].fill(0.0);
                    }
                }
                let gnorm = 1.0 + norm(&g);
                if m == 0 {
                    *st = norm(&g) / gnorm;
                    *mm = 0.0;
                    continue;
                }
                let mut cols = a.clone();
                pinv_apply(&mut cols, n, m, &g, &mut mult);
                let mut resid = g.clone();
                for i in 0..m {
                    for k in 0..n {
                        resid[k] -= a[i * n + k] * mult[i];
                    }
                }
                *st = norm(&resid) / gnorm;
                let mut worst = 0.0f64;
                let mut first = true;
                for i in m_eq..m {
                    let mu = if act[i] { -mult[i] } else { 0.0 };
                    worst = if first { mu } else { worst.min(mu) };
                    first = false;
                }
                *mm = worst / gnorm;
            }
        });
    Ok(Kkt {
        stationarity,
        min_mu,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One row of `n = 4` with `theta_3 <= 0.01` (`0.01 * sum(lambda) - lambda_3 >= 0`).
    fn upper_row(e: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let mut a_in = vec![0.01; 4];
        a_in[3] -= 1.0;
        (e.to_vec(), a_in)
    }

    fn one_row<'a>(e: &'a [f64], a_in: &'a [f64]) -> Rows<'a> {
        Rows {
            n: e.len(),
            e,
            a_eq: &[],
            m_eq: 0,
            a_in,
            m_in: 1,
        }
    }

    #[test]
    fn solves_to_a_kkt_point_that_beats_every_feasible_perturbation() {
        let (e, a_in) = upper_row(&[3.0, 5.0, 2.0, 9.0]);
        let rows = one_row(&e, &a_in);
        // a feasible start: theta_3 = 0.005
        let s: f64 = e.iter().sum();
        let lam0 = [s * 0.3, s * 0.4, s * 0.295, s * 0.005];
        let out = solve_rows(&rows, &lam0, 100, 1e-11).unwrap();
        assert!(out.converged[0]);
        let lam = &out.lam;
        let th3 = lam[3] / lam.iter().sum::<f64>();
        assert!(th3 <= 0.01 + 1e-12, "theta_3 = {th3}");
        assert!((th3 - 0.01).abs() < 1e-9, "the bound binds: {th3}");
        let kkt = kkt_residual_rows(&rows, lam, 1e-7).unwrap();
        assert!(
            kkt.stationarity[0] < 1e-8 && kkt.min_mu[0] > -1e-9,
            "{kkt:?}"
        );
        let best = row_objective(lam, &e);
        assert!(best >= row_objective(&lam0, &e));
        // feasible neighbours (scaled entries 0..2, bound kept) are no better
        for k in 0..3 {
            for f in [0.99, 1.01] {
                let mut p = lam.clone();
                p[k] *= f;
                let sp: f64 = p.iter().sum();
                p[3] = p[3].min(0.01 * (sp - p[3]) / 0.99);
                assert!(row_objective(&p, &e) <= best + 1e-10 * best.abs());
            }
        }
    }

    #[test]
    fn a_feasible_closed_form_is_kept() {
        // theta = e / sum(e) already meets the bound: the optimum is lambda = e
        let (e, a_in) = upper_row(&[3.0, 5.0, 2.0, 0.05]);
        let rows = one_row(&e, &a_in);
        let lam0 = [2.0, 2.0, 2.0, 0.02];
        let out = solve_rows(&rows, &lam0, 100, 1e-11).unwrap();
        assert!(out.converged[0]);
        for (l, v) in out.lam.iter().zip(&e) {
            assert!((l - v).abs() < 1e-8 * v, "{:?}", out.lam);
        }
    }

    #[test]
    fn bad_inputs_name_the_argument() {
        let (e, a_in) = upper_row(&[3.0, 5.0, 2.0, 9.0]);
        let rows = one_row(&e, &a_in);
        let msg = |r: Result<Solved>| r.unwrap_err().to_string();
        assert!(msg(solve_rows(&rows, &[1.0; 4], 0, 1e-11)).starts_with("max_iter:"));
        assert!(msg(solve_rows(&rows, &[1.0; 4], 10, f64::NAN)).starts_with("rtol:"));
        assert!(msg(solve_rows(&rows, &[1.0; 3], 10, 1e-11)).starts_with("lam0:"));
        let m = msg(solve_rows(&rows, &[1.0, 0.0, 1.0, 1.0], 10, 1e-11));
        assert!(m.starts_with("lam0: entry (0, 1) is 0"), "{m}");
        let bad_e = [3.0, f64::INFINITY, 2.0, 9.0];
        let r = Rows { e: &bad_e, ..rows };
        assert!(msg(solve_rows(&r, &[1.0; 4], 10, 1e-11)).starts_with("e:"));
        let r = Rows {
            a_in: &a_in[..3],
            ..rows
        };
        assert!(msg(solve_rows(&r, &[1.0; 4], 10, 1e-11)).starts_with("A_in:"));
        let nan_a = [0.01, f64::NAN, 0.01, -0.99];
        let r = Rows {
            a_in: &nan_a,
            ..rows
        };
        assert!(msg(solve_rows(&r, &[1.0; 4], 10, 1e-11)).starts_with("A_in:"));
        let k = kkt_residual_rows(&rows, &[1.0; 4], -1.0)
            .unwrap_err()
            .to_string();
        assert!(k.starts_with("active_tol:"), "{k}");
    }

    #[test]
    fn pinv_drops_dependent_columns_like_numpy() {
        // two equal columns: the minimum-norm solution splits the coefficient evenly
        let mut cols = vec![1.0, 0.0, 0.0, 1.0, 0.0, 0.0];
        let mut x = vec![0.0; 2];
        pinv_apply(&mut cols, 3, 2, &[2.0, 5.0, 0.0], &mut x);
        assert!(
            (x[0] - 1.0).abs() < 1e-14 && (x[1] - 1.0).abs() < 1e-14,
            "{x:?}"
        );
        // a zero column gets a zero coefficient
        let mut cols = vec![0.0, 0.0, 0.0, 0.0, 2.0, 0.0];
        pinv_apply(&mut cols, 3, 2, &[1.0, 4.0, 3.0], &mut x);
        assert!(x[0] == 0.0 && (x[1] - 2.0).abs() < 1e-14, "{x:?}");
    }
}
