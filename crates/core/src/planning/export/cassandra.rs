//! Cassandra's `.pomdp` text format (the format of pomdp-solve, also read by SARSOP's
//! `pomdpsol`): a preamble of sizes, `start:` with the whole initial belief, then one line
//! per positive entry, `T: a : s : s2 p`, `O: a : s2 : o p` and `R: a : s : * : * r`
//! (expected rewards, zero ones left out), indices numbered from 0.

use super::{num, Tables};
use std::io::{BufWriter, Write};

/// Write `t` as a `.pomdp` file.
pub fn write_pomdp(t: &Tables, out: &mut dyn Write) -> std::io::Result<()> {
    let mut w = BufWriter::with_capacity(1 << 16, out);
    let (ns, na) = (t.num_states, t.num_actions);
    writeln!(
        w,
        "# written by adacorl: {ns} states, {na} actions, {} observations",
        t.num_obs
    )?;
    writeln!(w, "discount: {}", num(t.discount))?;
    writeln!(w, "values: reward")?;
    writeln!(w, "states: {ns}")?;
    writeln!(w, "actions: {na}")?;
    writeln!(w, "observations: {}", t.num_obs)?;
    write!(w, "start:")?;
    for &p in &t.b0 {
        write!(w, " {}", num(p))?;
    }
    writeln!(w)?;
    writeln!(w)?;
    for s in 0..ns {
        for a in 0..na {
            for &(s2, p) in &t.trans[s * na + a] {
                writeln!(w, "T: {a} : {s} : {s2} {}", num(p))?;
            }
        }
    }
    for a in 0..na {
        for s2 in 0..ns {
            for &(o, p) in &t.obs[a * ns + s2] {
                writeln!(w, "O: {a} : {s2} : {o} {}", num(p))?;
            }
        }
    }
    for s in 0..ns {
        for a in 0..na {
            let r = t.reward[s * na + a];
            if r != 0.0 {
                writeln!(w, "R: {a} : {s} : * : * {}", num(r))?;
            }
        }
    }
    w.flush()
}
