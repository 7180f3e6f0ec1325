//! Linear-domain tables over the `(s, a)` blocks the traces visit.
//!
//! A call exponentiates, stores and accumulates counts for only the blocks of `T_x` and
//! `pi` that some step uses; the rest of the caller's tables is never read past validation.
//! The gathered blocks are numbered in first-visit order and held in a [`Tables`] of that
//! many blocks (same layouts and values as the whole-table conversion, block by block, except
//! that a table's one shift is taken over the visited blocks); every step carries the
//! offsets of its blocks, and counts summed in the compact layout are scattered once into the
//! callers' full layouts. When the traces visit nearly every block,
//! or the tables are small next to the work of the steps, the whole-table conversion
//! ([`Tables::new`], in storage order) is used instead.

use super::params::{initial_table, Dims, LogParams, Span, Tables, Traces};
use super::vexp::exp_in_place;
use crate::bigbuf::BigBuf;
use crate::error::{CoreError, Result};

/// Marks a block no step has visited yet.
const UNSEEN: u32 = u32::MAX;

/// Above this share of the table entries visited, the whole tables are converted.
const DENSE_SHARE: f64 = 0.9;
// The whole tables are also converted, without looking at which blocks are visited, when
// they have at most K entries per step: converting them then costs little next to the K^2
// of every step. Either way the values, and so the results, are the same.

/// The tables of one call and where each step finds its blocks in them.
pub(crate) struct Gathered {
    /// `e` and `t` hold the visited blocks (block `c` of `e` is emission block `e_src[c]`,
    /// block `c` of `t` is transition block `t_src[c]`); `orig` and `sk` as in [`Tables`].
    pub tab: Tables,
    /// `s * A + a` of each block of `tab.e`.
    e_src: Vec<u32>,
    /// [`Dims::t_block`] of each block of `tab.t`.
    t_src: Vec<u32>,
    /// Where the blocks of each `s * A + a` are (meaningful for the visited ones; empty with
    /// the whole tables, whose offsets [`Whole`] computes).
    at_of: Vec<At>,
    /// Whether `tab` holds the whole tables in storage order (block `c` is block `c`).
    whole: bool,
}

/// Where one step's blocks are: offsets of its emission row in `tab.e` and of its row
/// `T_x[0, s, a, :]` in `tab.t` (add `k * sk` for row `k`), and the index of its transition
/// block in `tab.shift_t`; `es` indexes `tab.shift_e`.
#[derive(Clone, Copy, Default)]
pub(crate) struct At {
    pub e: u32,
    pub es: u32,
    pub t: u32,
    pub ts: u32,
}

/// Where the blocks of `(s, a)` are in the whole tables, in storage order ([`Tables::new`]):
/// the sizes the offsets are computed from, taken once (block offsets fit in 32 bits, see
/// [`Gathered::new`]).
#[derive(Clone, Copy)]
struct Whole {
    a: u32,
    k: u32,
    /// Entries of one transition block.
    t_len: u32,
    /// Multipliers of `s` and `a` in [`Dims::t_block`] (0 on a collapsed axis).
    ts: u32,
    ta: u32,
}

impl Whole {
    fn of(dims: Dims) -> Self {
        Whole {
            a: dims.a as u32,
            k: dims.k as u32,
            t_len: (dims.kx * dims.k) as u32,
            ts: dims.t_block(1, 0) as u32,
            ta: dims.t_block(0, 1) as u32,
        }
    }

    #[inline(always)]
    fn at(&self, s: u32, a: u32) -> At {
        let (eb, tb) = (s * self.a + a, s * self.ts + a * self.ta);
        At {
            e: eb * self.k,
            es: eb,
            t: tb * self.t_len,
            ts: tb,
        }
    }
}

impl Gathered {
    /// Gather the blocks that validated `traces` visit from validated `params`.
    pub fn new(p: &LogParams<'_>, dims: Dims, tr: &Traces<'_>) -> Result<Self> {
        let Dims { k, s, a, kx, .. } = dims;
        let n_blk = dims.n_t_blocks();
        let full_len = (s * a + n_blk * kx) * k;
        // Block offsets are 32-bit: tables of 2^32 entries (32 GiB) are refused.
        if full_len >= UNSEEN as usize {
            return Err(CoreError::model(
                "log_T_x",
                format!(
                    "log_T_x and log_pi have {full_len} entries together; one call takes \
                     fewer than {UNSEEN}"
                ),
            ));
        }
        if full_len <= tr.n_steps() * k {
            return Ok(Self::whole(p, dims));
        }
        // Emission blocks in first-visit order; each brings its transition block. This reads
        // every index, so they are checked first (the whole-table path above leaves that to
        // the kernel, see `steps_into`).
        tr.check_indices(&dims)?;
        let mut e_map = vec![UNSEEN; s * a];
        let mut t_map = vec![UNSEEN; n_blk];
        let mut e_src = Vec::new();
        let mut t_src = Vec::new();
        let mut e_to_t = Vec::new();
        for (&si, &ai) in tr.s.iter().zip(tr.a) {
            let eb = si as usize * a + ai as usize;
            if e_map[eb] == UNSEEN {
                e_map[eb] = e_src.len() as u32;
                e_src.push(eb as u32);
                let tb = dims.t_block(si as usize, ai as usize);
                if t_map[tb] == UNSEEN {
                    t_map[tb] = t_src.len() as u32;
                    t_src.push(tb as u32);
                }
                e_to_t.push(t_map[tb]);
            }
        }
        let visited = (e_src.len() + t_src.len() * kx) * k;
        if visited as f64 >= DENSE_SHARE * full_len as f64 {
            return Ok(Self::whole(p, dims));
        }
        let mut at_of = vec![At::default(); s * a];
        for (c, (&eb, &ct)) in e_src.iter().zip(&e_to_t).enumerate() {
            at_of[eb as usize] = At {
                e: (c * k) as u32,
                es: c as u32,
                t: ct * (kx * k) as u32,
                ts: ct,
            };
        }
        Ok(Gathered {
            tab: compact_tables(p, dims, &e_src, &t_src),
            e_src,
            t_src,
            at_of,
            whole: false,
        })
    }

    /// The whole tables, in storage order.
    fn whole(p: &LogParams<'_>, dims: Dims) -> Self {
        Gathered {
            tab: Tables::new(p, dims),
            e_src: (0..(dims.s * dims.a) as u32).collect(),
            t_src: (0..dims.n_t_blocks() as u32).collect(),
            at_of: Vec::new(),
            whole: true,
        }
    }

    /// Whether the whole tables were converted (else the visited blocks only).
    #[cfg(test)]
    pub fn is_whole(&self) -> bool {
        self.whole
    }

    /// The blocks of every step of a slice of traces, appended to `out`; false when some
    /// `s` or `a` is out of range (its step then gets block 0, and the caller reports
    /// the error with [`Traces::check_indices`]). The check is branch-free, so it costs the
    /// kernels almost nothing, and saves the separate pass over the indices.
    pub fn steps_into(&self, s: &[i64], a: &[i64], out: &mut Vec<At>) -> bool {
        let dims = self.tab.dims;
        let (ns, na) = (dims.s as u64, dims.a as u64);
        let mut ok = true;
        if self.whole {
            // Storage order: the offsets are arithmetic. Looking them up (16 bytes for each
            // of the S A blocks) missed the caches the tables fill. The range check first,
            // as a pass of its own, so that the offsets of a trace in range need no clamp.
            let w = Whole::of(dims);
            let good = |v: &[i64], n: u64| v.iter().fold(true, |ok, &x| ok & ((x as u64) < n));
            if good(s, ns) & good(a, na) {
                out.extend(s.iter().zip(a).map(|(&si, &ai)| w.at(si as u32, ai as u32)));
                return true;
            }
            // Some entry is out of range (negative ones wrap to huge unsigned values): its
            // step gets block 0.
            out.extend(s.iter().zip(a).map(|(&si, &ai)| {
                let ok = ((si as u64) < ns) & ((ai as u64) < na);
                let (si, ai) = if ok { (si as u32, ai as u32) } else { (0, 0) };
                w.at(si, ai)
            }));
            return false;
        }
        out.extend(s.iter().zip(a).map(|(&si, &ai)| {
            let good = ((si as u64) < ns) & ((ai as u64) < na);
            ok &= good;
            let eb = if good { si as u64 * na + ai as u64 } else { 0 };
            self.at_of[eb as usize]
        }));
        ok
    }

    /// The transition counts of the lanes (each in the layout of `tab.t`) summed in lane
    /// order and scattered into the caller's `T_x` layout, a block at a time (one pass over
    /// the lanes). With `row_sums` (a `T_x` with a row per `(x, s, a)`, [`Dims::t_full`]),
    /// each row's sum is also added to the emission counts of its `(s, a)` (layout of
    /// `tab.e`): step `t` adds `xi[t, i, j]` to row `i` of the block of `(s_t, a_t)`, and
    /// `sum_j xi[t, i, j] = gamma[t, i]` (Eq. 4.17 against Eq. 4.24), so the emission counts
    /// of all steps but the traces' last ones need no accumulation of their own in the
    /// kernel.
    pub fn scatter_t(&self, lanes: &[&[f64]], mut row_sums: Option<&mut [f64]>) -> Vec<f64> {
        let Dims { k, kx, sx, ax, .. } = self.tab.dims;
        debug_assert!(row_sums.is_none() || self.tab.dims.t_full());
        let (osk, oss, osa) = self.tab.orig;
        let mut out = vec![0.0; kx * sx * ax * k];
        let mut blk = vec![0.0; kx * k];
        // With a row per (x, s, a), transition block c belongs to emission block c: both
        // are numbered in first-visit order of (s, a), or are in storage order.
        for (c, &tb) in self.t_src.iter().enumerate() {
            let src = c * kx * k..(c + 1) * kx * k;
            blk.copy_from_slice(&lanes[0][src.clone()]);
            for lane in &lanes[1..] {
                for (b, v) in blk.iter_mut().zip(&lane[src.clone()]) {
                    *b += v;
                }
            }
            let (s2, a2) = (tb as usize / ax, tb as usize % ax);
            for (kk, row) in blk.chunks_exact(k).enumerate() {
                if let Some(u) = row_sums.as_deref_mut() {
                    u[c * k + kk] += row.iter().sum::<f64>();
                }
                let base = kk * osk + s2 * oss + a2 * osa;
                out[base..base + k].copy_from_slice(row);
            }
        }
        out
    }

    /// Scatter counts in the layout of `tab.e` into `(K, S, A)`.
    pub fn scatter_e(&self, compact: &[f64]) -> Vec<f64> {
        let Dims { k, s, a, .. } = self.tab.dims;
        let mut out = vec![0.0; k * s * a];
        for (c, &eb) in self.e_src.iter().enumerate() {
            for j in 0..k {
                out[j * s * a + eb as usize] = compact[c * k + j];
            }
        }
        out
    }
}

/// [`Tables`] of the listed blocks only, in the listed order (values as [`Tables::new`],
/// except that a table's one shift, when it has one, is the largest entry of the listed
/// blocks rather than of the whole table). Each block's logs are copied once, in order, with
/// their maximum and the table's span, and shifted and exponentiated in place afterwards
/// (the rows of one block are far apart in the caller's layout).
fn compact_tables(p: &LogParams<'_>, dims: Dims, e_src: &[u32], t_src: &[u32]) -> Tables {
    let Dims { k, s, a, kx, .. } = dims;
    let (b, shift_b) = initial_table(p.log_b_x);
    let mut e = BigBuf::with_capacity(e_src.len() * k);
    let mut shift_e = Vec::with_capacity(e_src.len());
    let mut span_e = Span::EMPTY;
    for &eb in e_src {
        let mut m = Span::EMPTY;
        for j in 0..k {
            let v = p.log_pi[j * s * a + eb as usize];
            m.add(v);
            e.push(v);
        }
        shift_e.push(m.max_or_zero());
        span_e = span_e.merge(&m);
    }
    let (osk, oss, osa) = dims.t_strides();
    let mut t = BigBuf::with_capacity(t_src.len() * kx * k);
    let mut shift_t = Vec::with_capacity(t_src.len());
    let mut span_t = Span::EMPTY;
    for &tb in t_src {
        let (s2, a2) = (tb as usize / dims.ax, tb as usize % dims.ax);
        let mut m = Span::EMPTY;
        for kk in 0..kx {
            for &v in &p.log_t_x[kk * osk + s2 * oss + a2 * osa..][..k] {
                m.add(v);
                t.push(v);
            }
        }
        shift_t.push(m.max_or_zero());
        span_t = span_t.merge(&m);
    }
    let (flat_e, flat_t) = (span_e.shift(), span_t.shift());
    for (blk, sh) in e.chunks_exact_mut(k).zip(&mut shift_e) {
        *sh = flat_e.unwrap_or(*sh);
        blk.iter_mut().for_each(|v| *v -= *sh);
    }
    for (blk, sh) in t.chunks_exact_mut(kx * k).zip(&mut shift_t) {
        *sh = flat_t.unwrap_or(*sh);
        blk.iter_mut().for_each(|v| *v -= *sh);
    }
    exp_in_place(&mut e);
    exp_in_place(&mut t);
    Tables {
        dims,
        b,
        shift_b,
        e,
        shift_e,
        t,
        shift_t,
        flat: flat_e.zip(flat_t),
        sk: if kx > 1 { k } else { 0 },
        orig: dims.t_strides(),
    }
}
