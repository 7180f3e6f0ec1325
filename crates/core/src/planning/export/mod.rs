//! Writing a model out for offline solvers: the Cassandra `.pomdp` text format and POMDPX
//! (the XML format of APPL / SARSOP, Kurniawati, Hsu & Lee 2008), both flat: one state,
//! one action and one observation variable.
//!
//! A model is written from its explicit part (transitions and expected rewards), its
//! observation distributions (`Pomdp::observation_distribution`, else `obs_prob` scanned
//! over `0..num_observations`) and its exact initial belief (`Pomdp::initial_distribution`).
//! Terminal states become absorbing self-loops with zero reward (neither format knows
//! termination), which leaves every value unchanged. The observation row of a pair
//! `(action, next)` that no transition reaches is written as observation 0 for sure.
//!
//! Both writers first count the bytes they would write (formatting into a counter, no file)
//! and refuse a model over the caller's limit, so a model too large to write fails fast
//! instead of filling a disk; a model whose tables alone would already pass the limit at
//! the shortest line per entry is refused before its tables are built.

mod cassandra;
mod pomdpx;

use super::pomdp::{Obs, Pomdp, State};
use crate::error::{CoreError, Result};
use std::io::Write;

pub use cassandra::write_pomdp;
pub use pomdpx::write_pomdpx;

/// A model's flat tables, sparse: what both formats hold.
#[derive(Debug, Clone, PartialEq)]
pub struct Tables {
    pub num_states: usize,
    pub num_actions: usize,
    pub num_obs: usize,
    /// `trans[s * A + a]`: `(s2, T(s2 | s, a))` of positive mass, sorted by `s2`.
    pub trans: Vec<Vec<(State, f64)>>,
    /// `obs[a * S + s2]`: `(o, O(o | s2, a))` of positive mass, sorted by `o`.
    pub obs: Vec<Vec<(Obs, f64)>>,
    /// `reward[s * A + a]`: the expected immediate reward.
    pub reward: Vec<f64>,
    /// The initial belief, shape `(S,)`.
    pub b0: Vec<f64>,
    pub discount: f64,
}

/// The file formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// Cassandra's `.pomdp`.
    Pomdp,
    /// APPL's `.pomdpx`.
    Pomdpx,
}

impl Format {
    /// Shortest bytes one sparse entry takes: `T: a : s : s2 p` / `<Entry>...</Entry>`.
    fn min_entry_bytes(self) -> u64 {
        match self {
            Format::Pomdp => 14,
            Format::Pomdpx => 60,
        }
    }
}

/// The model's tables, refused (naming `max_bytes`) when even the shortest file holding
/// them would pass `max_bytes`. `None` as the limit: no limit.
pub fn tables(model: &dyn Pomdp, format: Format, max_bytes: Option<u64>) -> Result<Tables> {
    let name = model.name();
    let Some(ex) = model.explicit() else {
        return Err(CoreError::model(
            "model",
            format!("{name} has no explicit part (state indexing and transitions), so it cannot be written as a table"),
        ));
    };
    let Some(num_obs) = model.num_observations() else {
        return Err(CoreError::model(
            "model",
            format!("{name} does not bound its observations, so it cannot be written as a table"),
        ));
    };
    let Some(init) = model.initial_distribution() else {
        return Err(CoreError::model(
            "model",
            format!("{name} cannot list its initial belief, so it cannot be written out"),
        ));
    };
    let (ns, na) = (ex.num_states(), model.num_actions());
    // At least one transition, one observation and one reward line per (state, action).
    let floor = 3 * (ns as u64).saturating_mul(na as u64) * format.min_entry_bytes();
    check_size(&name, floor, max_bytes, true)?;
    if num_obs > u32::MAX as u64 {
        return Err(CoreError::model(
            "model",
            format!("{name} has {num_obs} observations, more than a table can index"),
        ));
    }
    let no = num_obs as usize;
    let mut trans = Vec::with_capacity(ns * na);
    let mut reward = Vec::with_capacity(ns * na);
    let mut buf = Vec::new();
    let mut entries = 0u64;
    for s in 0..ns as State {
        let term = model.is_terminal(s);
        for a in 0..na {
            if term {
                trans.push(vec![(s, 1.0)]);
                reward.push(0.0);
            } else {
                ex.transitions(s, a, &mut buf);
                let mut row: Vec<(State, f64)> =
                    buf.iter().copied().filter(|x| x.1 > 0.0).collect();
                row.sort_unstable_by_key(|x| x.0);
                merge_duplicates(&mut row);
                entries += row.len() as u64;
                trans.push(row);
                reward.push(ex.reward(s, a));
            }
        }
        // The tables grow past the limit: refuse before building the rest.
        check_size(&name, entries * format.min_entry_bytes(), max_bytes, true)?;
    }
    let mut obs = Vec::with_capacity(ns * na);
    let mut orow = Vec::new();
    let mut reached = vec![false; ns];
    for a in 0..na {
        reached.iter_mut().for_each(|r| *r = false);
        for s in 0..ns {
            for &(s2, _) in &trans[s * na + a] {
                reached[s2 as usize] = true;
            }
        }
        for s2 in 0..ns as State {
            if !model.observation_distribution(s2, a, &mut orow) {
                orow.clear();
                for o in 0..num_obs {
                    let p = model.obs_prob(o, s2, a);
                    if p > 0.0 {
                        orow.push((o, p));
                    }
                }
            }
            let mut row: Vec<(Obs, f64)> = orow.iter().copied().filter(|x| x.1 > 0.0).collect();
            row.sort_unstable_by_key(|x| x.0);
            merge_duplicates(&mut row);
            if row.is_empty() && !reached[s2 as usize] {
                // `a` never leads to `s2` (Tiger's doors never leave the tiger in place):
                // the row is never used, but both formats want every row to sum to 1.
                row.push((0, 1.0));
            }
            entries += row.len() as u64;
            obs.push(row);
        }
        check_size(&name, entries * format.min_entry_bytes(), max_bytes, true)?;
    }
    let mut b0 = vec![0.0; ns];
    for (s, p) in init {
        if s as usize >= ns {
            return Err(CoreError::Internal(format!(
                "{name}: initial state {s} outside 0..{ns}"
            )));
        }
        b0[s as usize] += p;
    }
    for (r, row) in trans.iter().chain(obs.iter()).enumerate() {
        if row.is_empty() {
            return Err(CoreError::model(
                "model",
                format!("{name}: table row {r} has no positive mass (a state-action pair with no successor, or a reachable state with no observation)"),
            ));
        }
    }
    Ok(Tables {
        num_states: ns,
        num_actions: na,
        num_obs: no,
        trans,
        obs,
        reward,
        b0,
        discount: model.discount(),
    })
}

fn merge_duplicates<T: PartialEq + Copy>(row: &mut Vec<(T, f64)>) {
    let mut w = 0;
    for i in 0..row.len() {
        if w > 0 && row[w - 1].0 == row[i].0 {
            row[w - 1].1 += row[i].1;
        } else {
            row[w] = row[i];
            w += 1;
        }
    }
    row.truncate(w);
}

/// Refuse `bytes` over `max_bytes`; `lower` says the figure is a lower bound.
fn check_size(name: &str, bytes: u64, max_bytes: Option<u64>, lower: bool) -> Result<()> {
    match max_bytes {
        Some(limit) if bytes > limit => Err(CoreError::config(
            "max_bytes",
            format!(
                "{name} would take {}{} ({bytes} bytes) as a file, over the limit of {} ({limit} bytes); nothing was written",
                if lower { "at least " } else { "" },
                human_bytes(bytes),
                human_bytes(limit),
            ),
        )),
        _ => Ok(()),
    }
}

fn human_bytes(b: u64) -> String {
    const UNITS: [&str; 5] = ["B", "kB", "MB", "GB", "TB"];
    let (mut v, mut i) = (b as f64, 0);
    while v >= 1000.0 && i + 1 < UNITS.len() {
        v /= 1000.0;
        i += 1;
    }
    if i == 0 {
        format!("{b} B")
    } else {
        format!("{v:.1} {}", UNITS[i])
    }
}

/// A sink that only counts bytes.
struct Counter(u64);

impl Write for Counter {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0 += buf.len() as u64;
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// Write `tables` in `format` to `out`.
pub fn write(tables: &Tables, format: Format, out: &mut dyn Write) -> std::io::Result<()> {
    match format {
        Format::Pomdp => write_pomdp(tables, out),
        Format::Pomdpx => write_pomdpx(tables, out),
    }
}

/// The exact size in bytes of `tables` written in `format`.
pub fn file_size(tables: &Tables, format: Format) -> u64 {
    let mut c = Counter(0);
    write(tables, format, &mut c).expect("counting never fails");
    c.0
}

/// The model as the text of a `format` file, refused (naming `max_bytes`, before anything
/// is formatted into memory) when it would take more than `max_bytes` bytes.
pub fn export(model: &dyn Pomdp, format: Format, max_bytes: Option<u64>) -> Result<Vec<u8>> {
    let t = tables(model, format, max_bytes)?;
    let size = file_size(&t, format);
    check_size(&model.name(), size, max_bytes, false)?;
    let mut out = Vec::with_capacity(size as usize);
    write(&t, format, &mut out).map_err(|e| CoreError::Internal(e.to_string()))?;
    Ok(out)
}

/// A probability or reward as the shortest text that reads back to the same `f64`, with no
/// exponent for ordinary magnitudes (both formats' readers take either).
pub(crate) fn num(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 {
        "0".to_string()
    } else if (1e-4..1e15).contains(&a) {
        format!("{x}")
    } else {
        let s = format!("{x:e}");
        // A mantissa with a point ("1.0e-20"): Cassandra's lexer reads that as a float.
        match s.split_once('e') {
            Some((m, e)) if !m.contains('.') => format!("{m}.0e{e}"),
            _ => s,
        }
    }
}

#[cfg(test)]
mod tests;
