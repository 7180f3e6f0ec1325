//! POMDPX (APPL's XML format, read by SARSOP's `pomdpsol`), flat: one partially observed
//! state variable `state` (values `s0..`), one action variable `action` (`a0..`), one
//! observation variable `obs` (`o0..`) and one reward. Tables are listed entry by entry
//! (`<Instance>a s s2</Instance><ProbTable>p</ProbTable>`), positive entries only; the
//! initial belief is one dense row.

use super::{num, Tables};
use std::io::{BufWriter, Write};

/// Write `t` as a `.pomdpx` file.
pub fn write_pomdpx(t: &Tables, out: &mut dyn Write) -> std::io::Result<()> {
    let mut w = BufWriter::with_capacity(1 << 16, out);
    let (ns, na, no) = (t.num_states, t.num_actions, t.num_obs);
    writeln!(w, "<?xml version=\"1.0\" encoding=\"ISO-8859-1\"?>")?;
    writeln!(
        w,
        "<pomdpx version=\"0.1\" id=\"adacorl\" xmlns:xsi=\"http://www.w3.org/2001/XMLSchema-instance\" xsi:noNamespaceSchemaLocation=\"pomdpx.xsd\">"
    )?;
    writeln!(w, "<Description>written by adacorl: {ns} states, {na} actions, {no} observations</Description>")?;
    writeln!(w, "<Discount>{}</Discount>", num(t.discount))?;
    writeln!(w, "<Variable>")?;
    writeln!(w, "<StateVar vnamePrev=\"state_0\" vnameCurr=\"state_1\" fullyObs=\"false\"><NumValues>{ns}</NumValues></StateVar>")?;
    writeln!(
        w,
        "<ObsVar vname=\"obs\"><NumValues>{no}</NumValues></ObsVar>"
    )?;
    writeln!(
        w,
        "<ActionVar vname=\"action\"><NumValues>{na}</NumValues></ActionVar>"
    )?;
    writeln!(w, "<RewardVar vname=\"reward\"/>")?;
    writeln!(w, "</Variable>")?;
    writeln!(w, "<InitialStateBelief><CondProb><Var>state_0</Var><Parent>null</Parent><Parameter type=\"TBL\"><Entry><Instance>-</Instance><ProbTable>")?;
    for (i, &p) in t.b0.iter().enumerate() {
        write!(w, "{}{}", if i == 0 { "" } else { " " }, num(p))?;
    }
    writeln!(w)?;
    writeln!(
        w,
        "</ProbTable></Entry></Parameter></CondProb></InitialStateBelief>"
    )?;
    writeln!(w, "<StateTransitionFunction><CondProb><Var>state_1</Var><Parent>action state_0</Parent><Parameter type=\"TBL\">")?;
    for s in 0..ns {
        for a in 0..na {
            for &(s2, p) in &t.trans[s * na + a] {
                writeln!(
                    w,
                    "<Entry><Instance>a{a} s{s} s{s2}</Instance><ProbTable>{}</ProbTable></Entry>",
                    num(p)
                )?;
            }
        }
    }
    writeln!(w, "</Parameter></CondProb></StateTransitionFunction>")?;
    writeln!(w, "<ObsFunction><CondProb><Var>obs</Var><Parent>action state_1</Parent><Parameter type=\"TBL\">")?;
    for a in 0..na {
        for s2 in 0..ns {
            for &(o, p) in &t.obs[a * ns + s2] {
                writeln!(
                    w,
                    "<Entry><Instance>a{a} s{s2} o{o}</Instance><ProbTable>{}</ProbTable></Entry>",
                    num(p)
                )?;
            }
        }
    }
    writeln!(w, "</Parameter></CondProb></ObsFunction>")?;
    writeln!(w, "<RewardFunction><Func><Var>reward</Var><Parent>action state_0</Parent><Parameter type=\"TBL\">")?;
    for s in 0..ns {
        for a in 0..na {
            let r = t.reward[s * na + a];
            if r != 0.0 {
                writeln!(
                    w,
                    "<Entry><Instance>a{a} s{s}</Instance><ValueTable>{}</ValueTable></Entry>",
                    num(r)
                )?;
            }
        }
    }
    writeln!(w, "</Parameter></Func></RewardFunction>")?;
    writeln!(w, "</pomdpx>")?;
    w.flush()
}
