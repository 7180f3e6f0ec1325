//! Scaled forward-backward over many traces at once (thesis Eq. 4.8-4.17, 4.22-4.24,
//! with change-points Eq. 4.30-4.33 and clamped labels, Sec. 4.6.1).
//!
//! The forward message of Eq. 4.10 is normalised at every step: `alpha_hat[t] = F[t] / prod c`
//! with `c[t]` its sum, so `ln Z = sum_t ln c[t]` (Eq. 4.14) and nothing under- or overflows
//! on long traces. The backward message of Eq. 4.12 is divided by the same scales, so that
//! `gamma[t] = alpha_hat[t] * beta_hat[t] = F[t] B[t] / Z`. A trace with no possible latent
//! path gets `ln Z = -inf`, an all-zero `gamma` and no counts (never NaN).
//!
//! Where the time went (`perf` and per-process CPU time, on one rayon thread, on a 2-core
//! machine under a load average of about 10; E-step benchmark 1,000 x 200 steps, K = 5,
//! S = 50, A = 100, and one 200-step trace at K = 20):
//!
//! * small calls paid for whole tables: exponentiating and re-laying-out all of `T_x` and
//!   `pi`, a dense count table per lane, the lanes' sum and the re-layout of the counts, and
//!   the page faults and `memset` of those table-sized buffers (one K = 20 trace: 37 ms of
//!   which the recursions were well under 1 ms);
//! * large calls: the recursions, whose steps were chains of dependent arithmetic (the
//!   division by `c[t]` before the product with `T_x`, accumulators round-tripping through
//!   memory), cache misses on the randomly visited blocks of the tables (prefetching the
//!   blocks of the steps 4 ahead is worth about a third of the time with `T_x` on
//!   `(x, s, a)`), per-step index arrays of the call's size (page faults), and six lanes of
//!   dense count tables.
//!
//! So the kernels work on `Gathered` tables: only the `(s, a)` blocks the traces visit are
//! exponentiated and counted in (unless the whole tables are small next to the steps' work),
//! counts are scattered once into the full-size outputs, a call with one lane of work runs on
//! the caller's thread, each thread runs `GROUP` traces in lockstep (their chains overlap),
//! the forward pass divides beside the product with `T_x` (`fwd_step`), the K-vectors of a
//! step live in registers when K is a compile-time constant, and the prefetches run where the
//! tables outgrow the caches. What is left of a call beyond the recursions: validating every
//! table entry (`params.rs`), `exp` of the visited blocks, and zeroing the full-size output
//! tables.
//!
//! Counted with an instruction-level simulator (same benchmark, one call): the step loop
//! cost 740 instructions a step. Row reads without bounds checks (offsets come from
//! validated indices), prefetch loops of constant length, no re-fetch of `T_x` rows the
//! forward pass has just read, and one shift per table where its entries span little (so
//! no step looks two shifts up) bring it to 590; the trace indices are range-checked in the
//! pass that reads them (`Gathered::steps_into`), not in a pass of their own over the two
//! largest inputs; and a trace without labels reads its emission rows from the table instead
//! of a copy made in a loop of its own. Together about 4.5 ms CPU of the call (a fifth,
//! paired runs). With `T_x` on `(x, s, a)` the emission counts are then taken as row sums
//! of the transition counts after the kernel (`sum_j xi[t, i, j] = gamma[t, i]`), which
//! saves a random read-modify-write a step: about 1 ms more (paired, against an A/A
//! difference of 0.2 ms); and on whole tables the index pass computes each step's block
//! offsets rather than looking them up in a table of its own (-0.4 ms). Around the kernel
//! since: the tables are exponentiated by a vectorised `exp` (`vexp.rs`) after being
//! laid out without zeroing, the next group's index arrays are prefetched during a group's
//! forward pass (`NextIndices`; the index pass had waited on those misses), and the row
//! sums are taken in the pass that scatters the transition counts (-1.0 to -1.6 ms together,
//! paired with the build order swapped). A call without labels and change-points runs
//! kernels compiled without their lookups (`PLAIN`: no change-point factor, emission rows
//! always from the table), which cut the step loop from about 515 to 435 instructions
//! a step (paired: -0.5 to -1.5 ms on the full call, -1.2 to -2.9 ms on the stationary
//! one); the slots' per-step buffers are read without bounds checks (to 378 a step;
//! -1.2 ms); and where the CPU has AVX2 the kernels run a build for it, bitwise equal to the
//! baseline one (-0.5 to -0.9 ms on the full call). The calling thread runs lanes itself
//! (`par::map_with_caller`) rather than handing them all to the pool and waiting: the tables it
//! has just built stay in its caches (-0.2 to -0.45 ms). The tables and the lanes' counts
//! live on 2 MiB pages kept in a pool across calls (`bigbuf`): on 4 KiB pages the call's
//! time depended on where a process's pages happened to lie (8.6-14.8 ms against 6.4-10.6
//! on huge pages, twelve pairs of processes, the huge-page one faster in each). What remains is
//! bound by the cache misses on the randomly visited blocks: the tables (2.5 MiB at K = 5,
//! S = 50, A = 100) outgrow the 2 MiB second-level cache. Tried without gain: a vectorised
//! `exp` (a polynomial of the needed degree costs the C library's instruction count), AVX2
//! code (15 % fewer instructions, same time), second-level prefetch hints, longer prefetch
//! distances, 2, 3 or 6 traces in lockstep (then within the noise, or slower), offsets computed
//! in the steps of the recursions instead of read from the index pass, and separate
//! passes for the emission counts or the transition counts (the latter 2.5 ms slower: the
//! counts' extra write and read cost more than the overlapped misses gain).

use super::chunks::{partition, split_steps, split_traces, Chunk};
use super::gather::{At, Gathered};
use super::params::{LogParams, Traces};
use crate::bigbuf::BigBuf;
use crate::error::{CoreError, Result};
use crate::par::map_with_caller;

/// Expected sufficient statistics, summed over all traces.
#[derive(Debug, Clone, PartialEq)]
pub struct ExpectedCounts {
    /// `u_b[j] = sum_i F[0,j] B[0,j] / Z` (Eq. 4.22 with the erratum of DESIGN.md), `(K,)`.
    pub b_x: Vec<f64>,
    /// `u_T[j, s, a, k]` (Eq. 4.16-4.17 with the change-point factor of Sec. 4.6.2), in the
    /// layout of the given `T_x` (collapsed axes pooled), shape `t_x_shape`.
    pub t_x: Vec<f64>,
    /// `u_pi[j, s, a] = sum_t gamma[t, j] 1[s_t = s, a_t = a]` (Eq. 4.23-4.24), `(K, S, A)`.
    pub pi: Vec<f64>,
}

/// Result of [`forward_backward`].
#[derive(Debug, Clone, PartialEq)]
pub struct Smoothed {
    /// `ln Z` per trace (without the `T_s` terms), shape `(I,)`.
    pub log_normalizer: Vec<f64>,
    /// Posterior marginals `gamma[t, j] = q(x_t = j)`, shape `(T, K)` row-major, if asked.
    pub gamma: Option<Vec<f64>>,
    pub counts: ExpectedCounts,
}

/// Counts of one lane (a fixed subset of the chunks) over the visited blocks, in the layouts
/// of [`Gathered::t`] and [`Gathered::e`].
struct Lane {
    u_b: Vec<f64>,
    u_t: BigBuf,
    u_pi: BigBuf,
    /// Whether a trace of the lane held an `s` or `a` out of range (the call then fails).
    bad_index: bool,
}

/// At most this many lanes; each holds a copy of the (gathered) count tables.
const MAX_LANES: usize = 16;

/// Lanes for a call: enough for parallel work, few enough that the count tables (and their
/// final sum) stay cheap next to the per-step work. Depends on sizes only, never on threads.
fn n_lanes(n_chunks: usize, n_steps: usize, k: usize, table_len: usize) -> usize {
    // A step costs about 3 K^2 flops; a lane's tables cost a few passes (zeroing, page
    // faults, the final sum) at several times a flop per entry.
    let by_work = (n_steps * k * k) / (16 * table_len.max(1));
    by_work.clamp(1, MAX_LANES).min(n_chunks)
}

/// Traces one thread runs in lockstep. Each trace's recursion is a chain of dependent
/// arithmetic a few dozen cycles long per step; interleaving independent traces lets the core
/// overlap one trace's waits with the others' work. Four had been best; once a step took
/// about 290 instructions (AVX2, no bounds checks, `PLAIN`), three were better (paired:
/// -0.55 to -0.9 ms on the E-step benchmark's full call against four, -0.8 ms against
/// two; eight were 4.9 ms slower).
const GROUP: usize = 3;

/// One trace's buffers and forward state, reused across traces (their contents never affect
/// results).
#[derive(Default)]
pub(crate) struct Slot {
    /// First flat step and length of the trace.
    pub lo: usize,
    pub n: usize,
    /// `alpha_hat[t]` rows once the forward pass is done, `gamma[t]` after the backward pass.
    pub alpha: Vec<f64>,
    /// Emissions of the trace with its labels clamped, when it has labels (`copied`); a
    /// trace without labels reads its emission rows from the table itself.
    pub emis: Vec<f64>,
    copied: bool,
    /// `1 / c[t]` of every step once the forward pass has passed it.
    scale: Vec<f64>,
    /// Where each step's blocks are.
    pub at: Vec<At>,
    beta_next: Vec<f64>,
    /// K-vectors of one step when K is not a compile-time constant (see [`kvec`]).
    u: Vec<f64>,
    v: Vec<f64>,
    w: Vec<f64>,
    beta: Vec<f64>,
    /// The table shifts of the trace (added to `ln Z`).
    shift: f64,
    /// Forward state: the last scale `c`, its inverse, the product of scales kept in range,
    /// and the part of `ln Z` already taken out of it.
    c: f64,
    inv: f64,
    prod: f64,
    logz: f64,
    /// False once the trace has turned out impossible (or holds an index out of range).
    pub ok: bool,
    /// Whether every `s` and `a` of the trace lies in range (see [`Gathered::steps_into`]).
    pub in_range: bool,
}

/// Per-thread buffers: one [`Slot`] per trace of a group.
#[derive(Default)]
struct Scratch {
    slots: Vec<Slot>,
}

/// Steps ahead that the kernels prefetch the table blocks of: the blocks of a step are at
/// random places in tables of up to a few MiB, and a step's work is shorter than a miss.
pub(crate) const AHEAD: usize = 4;

/// Steps ahead that the emission copy of a labelled trace prefetches: a step of that loop is
/// a few cycles.
const FILL_AHEAD: usize = 16;

/// Tables of more entries than this (256 KiB) are prefetched from; smaller ones stay cached.
const FAR_ENTRIES: usize = 1 << 15;

/// What holds for every step of a call, taken once per chunk so that the steps test
/// registers rather than loading it again.
#[derive(Clone, Copy)]
struct Call {
    /// Whether the blocks are worth prefetching (the tables outgrow the caches).
    far: bool,
    /// Whether the lanes' `u_pi` take only the traces' last steps, the rest coming from the
    /// row sums of `u_t` ([`Gathered::scatter_t`]): one random read-modify-write a step fewer.
    pi_from_t: bool,
}

impl Call {
    fn of(gt: &Gathered) -> Self {
        Call {
            far: gt.tab.t.len() + gt.tab.e.len() > FAR_ENTRIES,
            pi_from_t: gt.tab.dims.t_full(),
        }
    }
}

/// Ask for `len` values of `v` from `at` on to be brought into the cache (a hint only).
#[inline(always)]
pub(crate) fn prefetch<T>(v: &[T], at: usize, len: usize) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        let p = v.as_ptr().wrapping_add(at) as *const i8;
        let mut off = 0;
        while off < len * std::mem::size_of::<T>() {
            // SAFETY: a prefetch never faults and reads nothing architecturally; the address
            // is only a hint (and lies inside `v` for every caller).
            unsafe { _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(off)) };
            off += 64;
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (v, at, len);
}

/// Prefetch the transition block at `at` of `v` (`T_x` or its counts): `K` entries when
/// `T_x` ignores `x`, else `K x K`; both lengths are constants when `K` is, so the line loop
/// of [`prefetch`] unrolls.
#[inline(always)]
fn prefetch_t<const KC: usize>(gt: &Gathered, v: &[f64], at: usize) {
    let k = k_of::<KC>(gt);
    if gt.tab.sk == 0 {
        prefetch(v, at, k);
    } else {
        prefetch(v, at, k * k);
    }
}

/// `v[at..at + k]` (`k = KC` when `KC > 0`) without a bounds check. Every offset the kernels
/// pass comes from [`Gathered`], built from validated indices, so it lies inside its table;
/// debug builds (and so `cargo test`) check it.
#[inline(always)]
fn row<const KC: usize>(v: &[f64], at: usize, k: usize) -> &[f64] {
    let k = if KC > 0 { KC } else { k };
    debug_assert!(at + k <= v.len());
    // SAFETY: `at + k <= v.len()` for every caller (see above).
    unsafe { v.get_unchecked(at..at + k) }
}

/// The mutable form of [`row`].
#[inline(always)]
fn row_mut<const KC: usize>(v: &mut [f64], at: usize, k: usize) -> &mut [f64] {
    let k = if KC > 0 { KC } else { k };
    debug_assert!(at + k <= v.len());
    // SAFETY: as in [`row`].
    unsafe { v.get_unchecked_mut(at..at + k) }
}

/// `v[i]` without a bounds check, for a slot's per-step buffers: every step index the
/// kernels pass lies below the trace's length, which each of those buffers has at least
/// (debug builds, and so `cargo test`, check it). The checks were a tenth of a step's
/// instructions.
#[inline(always)]
fn get<T: Copy>(v: &[T], i: usize) -> T {
    debug_assert!(i < v.len());
    // SAFETY: `i < v.len()` for every caller (see above).
    unsafe { *v.get_unchecked(i) }
}

/// `v[i] = x` without a bounds check (see [`get`]).
#[inline(always)]
fn set<T>(v: &mut [T], i: usize, x: T) {
    debug_assert!(i < v.len());
    // SAFETY: as in [`get`].
    unsafe { *v.get_unchecked_mut(i) = x }
}

/// Make `buf` at least `len` long; its contents are left as they are (the kernels write every
/// value they read), so reusing a buffer costs no zeroing.
fn grow(buf: &mut Vec<f64>, len: usize) {
    if buf.len() < len {
        buf.resize(len, 0.0);
    }
}

/// The number of latent states, as a compile-time constant when `KC > 0`: the kernels are
/// instantiated for small K so that their K-loops unroll and lose their bounds checks.
#[inline(always)]
pub(crate) fn k_of<const KC: usize>(gt: &Gathered) -> usize {
    if KC > 0 {
        KC
    } else {
        gt.tab.dims.k
    }
}

/// The blocks of every step and, for a trace with labels, its emissions `pi(a_t | s_t, j)`
/// (shifted, see [`Gathered`]) with the labels clamped to zero elsewhere; returns the sum of
/// the emission and transition shifts of the trace. A trace without labels reads its
/// emission rows from the table (see [`em_row!`]): copying them here cost a random read and
/// a store a step in a loop of its own.
fn fill_emissions<const KC: usize>(
    gt: &Gathered,
    tr: &Traces<'_>,
    lo: usize,
    hi: usize,
    sl: &mut Slot,
) -> f64 {
    let k = k_of::<KC>(gt);
    let n = hi - lo;
    sl.at.clear();
    sl.in_range = gt.steps_into(&tr.s[lo..hi], &tr.a[lo..hi], &mut sl.at);
    grow(&mut sl.scale, n);
    let shift = match gt.tab.flat {
        Some((se, st)) => n as f64 * se + (n - 1) as f64 * st,
        None => {
            let mut sh = 0.0;
            for (t, at) in sl.at.iter().enumerate() {
                sh += gt.tab.shift_e[at.es as usize];
                if t + 1 < n {
                    sh += gt.tab.shift_t[at.ts as usize];
                }
            }
            sh
        }
    };
    sl.copied = tr.x.is_some();
    if !sl.copied {
        return shift;
    }
    grow(&mut sl.emis, n * k);
    let far = Call::of(gt).far;
    for t in 0..n {
        let g = lo + t;
        if far && t + FILL_AHEAD < n {
            prefetch(&gt.tab.e, sl.at[t + FILL_AHEAD].e as usize, k);
        }
        let at = sl.at[t];
        let src = row::<KC>(&gt.tab.e, at.e as usize, k);
        let dst = row_mut::<KC>(&mut sl.emis, t * k, k);
        let x = tr.label(g);
        if x >= 0 {
            dst.fill(0.0);
            dst[x as usize] = src[x as usize];
        } else {
            dst.copy_from_slice(src);
        }
    }
    shift
}

/// The emission row of step `t` of the slot's trace: the clamped copy of a trace with labels,
/// else the table's row (always when `$plain`: the call has no labels). A macro, not a
/// method, so that it borrows the slot's fields `emis` and `at` only, beside a step's
/// mutable borrows of its other buffers.
macro_rules! em_row {
    ($gt:expr, $sl:expr, $t:expr, $k:expr, $plain:expr) => {
        if !$plain && $sl.copied {
            row::<KC>(&$sl.emis, $t * $k, $k)
        } else {
            row::<KC>(&$gt.tab.e, get(&$sl.at, $t).e as usize, $k)
        }
    };
}

/// A K-vector local to one step: a fixed-size array (kept in registers) when `KC > 0`, else
/// the slot's buffer `$heap`, zeroed.
macro_rules! kvec {
    ($arr:ident, $heap:expr, $k:expr) => {
        if KC > 0 {
            &mut $arr[..]
        } else {
            let h = &mut $heap[..$k];
            h.fill(0.0);
            h
        }
    };
}

/// `cur = prev T` for the block at `base` (rows `sk` apart), in two interleaved sums so that
/// the dependent additions of one step are half as many. The first rows are assigned rather
/// than added to zeros: the same values, since no product here is `-0` (every factor is at
/// least 0), and an addition fewer an entry.
#[inline(always)]
fn vec_mat<const KC: usize>(gt: &Gathered, base: usize, k: usize, prev: &[f64], cur: &mut [f64]) {
    let row = |kk: usize| row::<KC>(&gt.tab.t, base + kk * gt.tab.sk, k);
    let mut kk = if k >= 2 {
        let (a0, a1) = (prev[0], prev[1]);
        let (r0, r1) = (row(0), row(1));
        for j in 0..k {
            cur[j] = a0 * r0[j] + a1 * r1[j];
        }
        2
    } else {
        let a0 = prev[0];
        for (c, &r) in cur.iter_mut().zip(row(0)) {
            *c = a0 * r;
        }
        1
    };
    while kk + 1 < k {
        let (a0, a1) = (prev[kk], prev[kk + 1]);
        let (r0, r1) = (row(kk), row(kk + 1));
        for j in 0..k {
            cur[j] += a0 * r0[j] + a1 * r1[j];
        }
        kk += 2;
    }
    if kk < k {
        let a0 = prev[kk];
        for (c, &r) in cur.iter_mut().zip(row(kk)) {
            *c += a0 * r;
        }
    }
}

/// `sum_j v[j]` (`k` entries) as two interleaved sums, of the even and the odd entries, added
/// at the end: half the dependent additions. The first pair starts the sums instead of being
/// added to zeros (the same value: no entry is `-0`).
#[inline(always)]
fn sum2<const KC: usize>(v: &[f64], k: usize) -> f64 {
    let k = if KC > 0 { KC } else { k };
    if k < 2 {
        return if k == 1 { v[0] } else { 0.0 };
    }
    let (mut d0, mut d1) = (v[0], v[1]);
    let mut j = 2;
    while j + 1 < k {
        d0 += v[j];
        d1 += v[j + 1];
        j += 2;
    }
    if j < k {
        d0 += v[j];
    }
    d0 + d1
}

/// Below this scale the forward pass normalises a step before using it (see [`fwd_step`]),
/// so that a tiny step never pushes the next one into subnormals.
const EAGER_BELOW: f64 = 1e-50;

/// Start the forward pass (Eq. 4.10/4.13, 4.32) of trace `lo..hi`: emissions and step 0.
fn fwd_start<const KC: usize>(gt: &Gathered, tr: &Traces<'_>, sl: &mut Slot, lo: usize, hi: usize) {
    let k = k_of::<KC>(gt);
    let n = hi - lo;
    sl.lo = lo;
    sl.n = n;
    for buf in [&mut sl.u, &mut sl.v, &mut sl.w, &mut sl.beta] {
        buf.resize(k, 0.0);
    }
    sl.shift = fill_emissions::<KC>(gt, tr, lo, hi, sl);
    grow(&mut sl.alpha, n * k);
    let mut c = 0.0;
    let em = em_row!(gt, sl, 0, k, false);
    for ((al, &b), &e) in sl.alpha[..k].iter_mut().zip(&gt.tab.b).zip(em) {
        *al = b * e;
        c += *al;
    }
    sl.ok = sl.in_range && !(c.is_nan() || c <= 0.0);
    sl.c = c;
    sl.inv = 1.0 / c;
    sl.prod = c;
    sl.logz = gt.tab.shift_b;
}

/// Forward step `t >= 1` of a started trace. The row of step `t-1` is still unnormalised,
/// `u[t-1] = c[t-1] alpha_hat[t-1]`: it is propagated through `T_x` as it is and the result
/// multiplied by `e[t] / c[t-1]`, so the division by `c[t-1]` runs beside the product with
/// `T_x` instead of before it, which halves the dependent chain of a step. A step whose scale
/// is below [`EAGER_BELOW`] is normalised first instead, as in the textbook order. Then the
/// row of step `t-1` is finished (divided by `c[t-1]`) and `1 / c[t-1]` kept for the backward
/// pass, which divides the emissions of step `t-1` by it.
// Index loops mirror the equations' subscripts (rows of T_x by k, entries by j).
#[allow(clippy::needless_range_loop)]
#[inline(always)]
fn fwd_step<const KC: usize, const PLAIN: bool>(
    gt: &Gathered,
    tr: &Traces<'_>,
    sl: &mut Slot,
    t: usize,
    call: Call,
) {
    let k = k_of::<KC>(gt);
    let g = sl.lo + t - 1;
    let base = get(&sl.at, t - 1).t as usize;
    if call.far && t + AHEAD < sl.n {
        let ahead = get(&sl.at, t - 1 + AHEAD);
        prefetch_t::<KC>(gt, &gt.tab.t, ahead.t as usize);
        if PLAIN || !sl.copied {
            prefetch(&gt.tab.e, get(&sl.at, t + AHEAD).e as usize, k);
        }
    }
    let inv = sl.inv;
    let mut u_arr = [0.0f64; KC];
    let cur: &mut [f64] = kvec!(u_arr, sl.u, k);
    let eager = sl.c < EAGER_BELOW;
    if eager {
        let prev = row_mut::<KC>(&mut sl.alpha, (t - 1) * k, k);
        prev.iter_mut().for_each(|v| *v *= inv);
    }
    let prev = row::<KC>(&sl.alpha, (t - 1) * k, k);
    match if PLAIN { None } else { tr.psi(g) } {
        None => vec_mat::<KC>(gt, base, k, prev, cur),
        Some((same, diff)) => {
            for (kk, &ak) in prev.iter().enumerate() {
                if ak == 0.0 {
                    continue;
                }
                let row = row::<KC>(&gt.tab.t, base + kk * gt.tab.sk, k);
                let ad = ak * diff;
                for j in (0..kk).chain(kk + 1..k) {
                    cur[j] += ad * row[j];
                }
                cur[kk] += ak * same * row[kk];
            }
        }
    }
    let f = if eager { 1.0 } else { inv };
    let em = em_row!(gt, sl, t, k, PLAIN);
    for j in 0..k {
        cur[j] *= em[j] * f;
    }
    let c = sum2::<KC>(cur, k);
    row_mut::<KC>(&mut sl.alpha, t * k, k).copy_from_slice(cur);
    if !eager {
        let prev = row_mut::<KC>(&mut sl.alpha, (t - 1) * k, k);
        prev.iter_mut().for_each(|v| *v *= inv);
    }
    set(&mut sl.scale, t - 1, inv);
    if c.is_nan() || c <= 0.0 {
        sl.ok = false;
        return;
    }
    sl.c = c;
    sl.inv = 1.0 / c;
    // The product of the scales is kept while in range: one `ln` per few hundred steps.
    let next = sl.prod * c;
    if next > 1e-280 && next < 1e280 {
        sl.prod = next;
    } else {
        sl.logz += sl.prod.ln() + c.ln();
        sl.prod = 1.0;
    }
}

/// Finish the forward pass of a trace: normalise its last row; returns `ln Z` (with the
/// table shifts), or `-inf` when the trace is impossible (its buffers then mean nothing).
fn fwd_finish<const KC: usize>(gt: &Gathered, sl: &mut Slot) -> f64 {
    if !sl.ok {
        return f64::NEG_INFINITY;
    }
    let k = k_of::<KC>(gt);
    let last = (sl.n - 1) * k;
    let inv = sl.inv;
    sl.alpha[last..last + k].iter_mut().for_each(|v| *v *= inv);
    sl.scale[sl.n - 1] = inv;
    sl.logz + sl.prod.ln() + sl.shift
}

/// The whole forward pass of one trace (see [`fwd_step`]).
pub(crate) fn forward_one<const KC: usize>(
    gt: &Gathered,
    tr: &Traces<'_>,
    sl: &mut Slot,
    lo: usize,
    hi: usize,
) -> f64 {
    fwd_start::<KC>(gt, tr, sl, lo, hi);
    let call = Call::of(gt);
    for t in 1..sl.n {
        if !sl.ok {
            break;
        }
        fwd_step::<KC, false>(gt, tr, sl, t, call);
    }
    fwd_finish::<KC>(gt, sl)
}

/// Start the backward pass of a trace whose forward pass is finished.
fn bwd_start<const KC: usize>(gt: &Gathered, sl: &mut Slot, lane: &mut Lane) {
    let k = k_of::<KC>(gt);
    sl.beta_next.clear();
    sl.beta_next.resize(k, 1.0);

    // gamma at the last step is alpha_hat (its beta_hat is 1).
    let n = sl.n;
    let acc = row_mut::<KC>(&mut lane.u_pi, sl.at[n - 1].e as usize, k);
    for (u, &gm) in acc.iter_mut().zip(row::<KC>(&sl.alpha, (n - 1) * k, k)) {
        *u += gm;
    }
}

/// Backward step `t < n - 1` (Eq. 4.12/4.33) fused with the transition counts (Eq. 4.17) and
/// the in-place conversion of `alpha_hat[t]` into `gamma[t]`.
// Index loops mirror the equations' subscripts (rows of T_x by k, entries by j).
#[allow(clippy::needless_range_loop)]
#[inline(always)]
fn bwd_step<const KC: usize, const PLAIN: bool>(
    gt: &Gathered,
    tr: &Traces<'_>,
    sl: &mut Slot,
    t: usize,
    lane: &mut Lane,
    call: Call,
) {
    let k = k_of::<KC>(gt);
    let g = sl.lo + t;
    let here = get(&sl.at, t);
    let base = here.t as usize;
    if call.far && t >= AHEAD {
        let ahead = get(&sl.at, t - AHEAD);
        // The rows of T_x were read by the forward pass moments ago: only the counts are
        // fetched.
        prefetch_t::<KC>(gt, &lane.u_t, ahead.t as usize);
        if !call.pi_from_t {
            prefetch(&lane.u_pi, ahead.e as usize, k);
        }
    }
    let mut w_arr = [0.0f64; KC];
    let w: &mut [f64] = kvec!(w_arr, sl.w, k);
    // e[t+1] / c[t+1], times beta_hat[t+1].
    let em = em_row!(gt, sl, t + 1, k, PLAIN);
    let sc = get(&sl.scale, t + 1);
    let next = row::<KC>(&sl.beta_next, 0, k);
    for j in 0..k {
        w[j] = (em[j] * sc) * next[j];
    }
    let mut b_arr = [0.0f64; KC];
    let beta: &mut [f64] = kvec!(b_arr, sl.beta, k);
    let at = row_mut::<KC>(&mut sl.alpha, t * k, k);
    // xi[t, kk, j] = alpha_hat[t, kk] T(j | kk) psi(kk, j) e[t+1, j] beta_hat[t+1, j] / c[t+1]
    let psi = if PLAIN { None } else { tr.psi(g) };
    for kk in 0..k {
        let r0 = base + kk * gt.tab.sk;
        let row = row::<KC>(&gt.tab.t, r0, k);
        let mut v_arr = [0.0f64; KC];
        let v: &mut [f64] = kvec!(v_arr, sl.v, k);
        match psi {
            None => {
                for j in 0..k {
                    v[j] = row[j] * w[j];
                }
            }
            Some((same, diff)) => {
                for j in 0..k {
                    let f = if j == kk { same } else { diff };
                    v[j] = row[j] * w[j] * f;
                }
            }
        }
        beta[kk] = sum2::<KC>(v, k);
        let ak = at[kk];
        for (a, &vj) in row_mut::<KC>(&mut lane.u_t, r0, k).iter_mut().zip(v.iter()) {
            *a += ak * vj;
        }
    }
    if call.pi_from_t {
        for (av, &b) in at.iter_mut().zip(beta.iter()) {
            *av *= b;
        }
    } else {
        let acc = row_mut::<KC>(&mut lane.u_pi, here.e as usize, k);
        for ((av, &b), u) in at.iter_mut().zip(beta.iter()).zip(acc) {
            *av *= b;
            *u += *av;
        }
    }
    row_mut::<KC>(&mut sl.beta_next, 0, k).copy_from_slice(beta);
}

/// The index arrays of the next group of traces, fetched a few lines a step during this
/// group's forward pass: they are read once a call, when the tables have long evicted them,
/// and reading them (`Gathered::steps_into`) had waited on those misses.
struct NextIndices {
    at: usize,
    end: usize,
    /// Entries fetched a step (a whole number of cache lines).
    per: usize,
}

impl NextIndices {
    fn new(tr: &Traces<'_>, ch: Chunk, first: usize, m: usize, max_n: usize) -> Self {
        if first >= ch.traces.1 || max_n < 2 {
            return NextIndices {
                at: 0,
                end: 0,
                per: 0,
            };
        }
        let at = tr.offsets[first] as usize;
        let end = tr.offsets[(first + m).min(ch.traces.1)] as usize;
        let per = (end - at).div_ceil(max_n - 1).next_multiple_of(8);
        NextIndices { at, end, per }
    }

    #[inline(always)]
    fn fetch(&mut self, tr: &Traces<'_>) {
        if self.at >= self.end {
            return;
        }
        let n = self.per.min(self.end - self.at);
        prefetch(tr.s, self.at, n);
        prefetch(tr.a, self.at, n);
        if let Some(x) = tr.x {
            prefetch(x, self.at, n);
        }
        if let Some(c) = tr.c {
            prefetch(c, self.at, n);
        }
        self.at += n;
    }
}

/// One chunk of traces; `PLAIN` when the call has neither labels nor change-points (the
/// steps then skip both lookups).
#[inline(always)]
fn run_chunk<const KC: usize, const PLAIN: bool>(
    gt: &Gathered,
    tr: &Traces<'_>,
    (ch, log_z, mut gamma): Item<'_>,
    scr: &mut Scratch,
    lane: &mut Lane,
) {
    let k = k_of::<KC>(gt);
    let call = Call::of(gt);
    scr.slots.resize_with(GROUP, Slot::default);
    let mut first = ch.traces.0;
    while first < ch.traces.1 {
        let m = GROUP.min(ch.traces.1 - first);
        let slots = &mut scr.slots[..m];
        for (w, sl) in slots.iter_mut().enumerate() {
            let i = first + w;
            fwd_start::<KC>(
                gt,
                tr,
                sl,
                tr.offsets[i] as usize,
                tr.offsets[i + 1] as usize,
            );
        }
        let max_n = slots.iter().map(|sl| sl.n).max().unwrap_or(0);
        let mut next = NextIndices::new(tr, ch, first + m, m, max_n);
        for t in 1..max_n {
            next.fetch(tr);
            for sl in slots.iter_mut() {
                if sl.ok && t < sl.n {
                    fwd_step::<KC, PLAIN>(gt, tr, sl, t, call);
                }
            }
        }
        for (w, sl) in slots.iter_mut().enumerate() {
            log_z[first - ch.traces.0 + w] = fwd_finish::<KC>(gt, sl);
            lane.bad_index |= !sl.in_range;
            if sl.ok {
                bwd_start::<KC>(gt, sl, lane);
            }
        }
        // Backward steps aligned on the traces' ends.
        for r in 1..max_n {
            for sl in slots.iter_mut() {
                if sl.ok && r < sl.n {
                    let t = sl.n - 1 - r;
                    bwd_step::<KC, PLAIN>(gt, tr, sl, t, lane, call);
                }
            }
        }
        for sl in slots.iter() {
            if !sl.ok {
                continue;
            }
            // alpha now holds gamma.
            for j in 0..k {
                lane.u_b[j] += sl.alpha[j];
            }
            if let Some(gm) = gamma.as_deref_mut() {
                let rel = sl.lo - ch.steps.0;
                gm[rel * k..(rel + sl.n) * k].copy_from_slice(&sl.alpha[..sl.n * k]);
            }
        }
        first += m;
    }
}

/// One chunk's work: the chunk, its slice of `log_z` and its slice of `gamma` if asked.
type Item<'a> = (Chunk, &'a mut [f64], Option<&'a mut [f64]>);

type ChunkFn = fn(&Gathered, &Traces<'_>, Item<'_>, &mut Scratch, &mut Lane);

/// The instance of a kernel family (`$f!(KC, PLAIN)`) for `K = $k`: a compile-time K for the
/// small ones (their K-loops unroll), the general code for the rest.
macro_rules! pick {
    ($k:expr, $plain:expr, $f:ident) => {
        if $plain {
            pick!(@k $k, true, $f)
        } else {
            pick!(@k $k, false, $f)
        }
    };
    (@k $k:expr, $p:literal, $f:ident) => {
        match $k {
            2 => $f!(2, $p),
            3 => $f!(3, $p),
            4 => $f!(4, $p),
            5 => $f!(5, $p),
            6 => $f!(6, $p),
            8 => $f!(8, $p),
            _ => $f!(0, $p),
        }
    };
}

/// [`run_chunk`] compiled for AVX2: the K-vectors of a step (K = 5 is four lanes and one)
/// take half the instructions of the two-lane baseline. The same operations in the same
/// order (Rust never fuses a product and a sum), so the results are bitwise those of the
/// baseline code.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn run_chunk_avx2<const KC: usize, const PLAIN: bool>(
    gt: &Gathered,
    tr: &Traces<'_>,
    item: Item<'_>,
    scr: &mut Scratch,
    lane: &mut Lane,
) {
    run_chunk::<KC, PLAIN>(gt, tr, item, scr, lane)
}

/// Whether this CPU runs the AVX2 kernels.
pub(crate) fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::arch::is_x86_feature_detected!("avx2");
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// The kernel for `K` latent states, with or without labels and change-points; the AVX2
/// build when `avx2` (which the CPU must have).
fn chunk_fn(k: usize, plain: bool, avx2: bool) -> ChunkFn {
    #[cfg(target_arch = "x86_64")]
    if avx2 {
        macro_rules! avx2 {
            ($kc:literal, $p:literal) => {
                |gt, tr, item, scr, lane| {
                    // SAFETY: the caller checked that the CPU has AVX2 (`has_avx2`).
                    unsafe { run_chunk_avx2::<$kc, $p>(gt, tr, item, scr, lane) }
                }
            };
        }
        return pick!(k, plain, avx2);
    }
    macro_rules! base {
        ($kc:literal, $p:literal) => {
            run_chunk::<$kc, $p>
        };
    }
    pick!(k, plain, base)
}

/// Forward-backward over every trace in one call (rayon over chunks of traces).
///
/// `params` may be subnormalised tilde parameters and may contain `-inf`. Labels clamp their
/// steps; known change-points multiply the transition `t -> t+1` by `psi(c_t | x_t, x_{t+1})`
/// (Eq. 4.30). Results are bitwise identical for any thread count, and with or without the
/// AVX2 kernels.
pub fn forward_backward(
    traces: &Traces<'_>,
    params: &LogParams<'_>,
    return_gamma: bool,
) -> Result<Smoothed> {
    forward_backward_on(traces, params, return_gamma, has_avx2())
}

/// [`forward_backward`] with the kernels chosen: the AVX2 ones when `avx2` (only where the
/// CPU has it) or the baseline ones.
pub(crate) fn forward_backward_on(
    traces: &Traces<'_>,
    params: &LogParams<'_>,
    return_gamma: bool,
    avx2: bool,
) -> Result<Smoothed> {
    debug_assert!(!avx2 || has_avx2());
    let dims = params.check()?;
    // The ranges of `s` and `a` are checked as the kernel reads them (`steps_into`).
    traces.check_layout(&dims)?;
    let gt = Gathered::new(params, dims, traces)?;
    let k = dims.k;
    let chunks = partition(traces.offsets);
    let mut log_z = vec![0.0; traces.n_traces()];
    let mut gamma = if return_gamma {
        Some(vec![0.0; traces.n_steps() * k])
    } else {
        None
    };
    let lz_parts = split_traces(&mut log_z, &chunks);
    let g_parts: Vec<Option<&mut [f64]>> = match gamma.as_deref_mut() {
        Some(g) => split_steps(g, &chunks, k).into_iter().map(Some).collect(),
        None => (0..chunks.len()).map(|_| None).collect(),
    };
    // Chunk c goes to lane c % L; a lane runs its chunks in order, lanes run in parallel.
    let table_len = gt.tab.t.len() + gt.tab.e.len();
    let n_lanes = n_lanes(chunks.len(), traces.n_steps(), k, table_len);
    let mut work: Vec<Vec<Item<'_>>> = (0..n_lanes).map(|_| Vec::new()).collect();
    for (c, ((ch, lz), gm)) in chunks.iter().zip(lz_parts).zip(g_parts).enumerate() {
        work[c % n_lanes].push((*ch, lz, gm));
    }
    let run = chunk_fn(k, traces.x.is_none() && traces.c.is_none(), avx2);
    let run_lane = |items: Vec<Item<'_>>| {
        let mut lane = Lane {
            u_b: vec![0.0; k],
            u_t: BigBuf::zeroed(gt.tab.t.len()),
            u_pi: BigBuf::zeroed(gt.tab.e.len()),
            bad_index: false,
        };
        let mut scr = Scratch::default();
        for item in items {
            run(&gt, traces, item, &mut scr, &mut lane);
        }
        lane
    };
    // The caller runs lanes too (all of them on one thread): the tables are in its caches.
    let lanes: Vec<Lane> = map_with_caller(work, run_lane);
    if lanes.iter().any(|l| l.bad_index) {
        traces.check_indices(&dims)?;
        return Err(CoreError::Internal(
            "a trace index was out of range but no entry is".into(),
        ));
    }
    Ok(Smoothed {
        log_normalizer: log_z,
        gamma,
        counts: reduce(&gt, lanes)?,
    })
}

/// Sum the lanes in lane order and scatter the counts into the callers' layouts.
fn reduce(gt: &Gathered, lanes: Vec<Lane>) -> Result<ExpectedCounts> {
    let (first, rest) = lanes
        .split_first()
        .ok_or_else(|| CoreError::Internal("forward-backward ran no lane".into()))?;
    let (mut u_b, mut u_pi) = (first.u_b.clone(), first.u_pi.to_vec());
    for lane in rest {
        for (o, v) in u_b.iter_mut().zip(&lane.u_b) {
            *o += v;
        }
        for (o, v) in u_pi.iter_mut().zip(&lane.u_pi) {
            *o += v;
        }
    }
    let u_t: Vec<&[f64]> = lanes.iter().map(|l| &l.u_t[..]).collect();
    let t_x = gt.scatter_t(&u_t, Call::of(gt).pi_from_t.then_some(&mut u_pi[..]));
    Ok(ExpectedCounts {
        b_x: u_b,
        t_x,
        pi: gt.scatter_e(&u_pi),
    })
}
