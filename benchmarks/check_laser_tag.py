"""Our LaserTag against the reference C++ DESPOT's example model, fact by fact.

Builds ``benchmarks/reference/laser_tag_probe.cpp`` against the reference's source (the
tree with ``include/`` and ``examples/``, its library built in ``build/``), then compares:
the map the reference draws with root seed 0 with ``LASER_TAG_MAP``; the transition
distributions and rewards of random (state, action) pairs; and ``Pr(obs | state, action)``
of observations our model draws (and of the same observations with one beam's reading
moved by one, so that zero probabilities are compared too).

    .venv/bin/python benchmarks/check_laser_tag.py --reference PATH/TO/despot --n 4000
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from adacorl.planning import LASER_TAG_MAP, laser_tag

BITS = 7


def build_probe(root: Path, out: Path) -> Path:
    src = Path(__file__).resolve().parent / "reference" / "laser_tag_probe.cpp"
    tag = root / "examples" / "cpp_models" / "tag" / "src"
    lib = root / "build"
    if not (lib / "libdespot.so").exists() and not (lib / "libdespot.a").exists():
        raise SystemExit(f"--reference: no libdespot in {lib} (build the reference first)")
    cmd = ["g++", "-O2", "-std=c++11", f"-I{root / 'include'}", f"-I{tag}", str(src),
           str(tag / "laser_tag" / "laser_tag.cpp"), str(tag / "base" / "base_tag.cpp"),
           f"-L{lib}", "-ldespot", f"-Wl,-rpath,{lib}", "-o", str(out)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit("building the probe failed:\n" + r.stderr[-3000:])
    return out


def ask(probe: Path, queries: list[str]) -> list[str]:
    r = subprocess.run([str(probe)], input="\n".join(queries) + "\n", capture_output=True,
                       text=True, check=True, timeout=600)
    return r.stdout.splitlines()


def with_reading(obs: int, beam: int, reading: int) -> int:
    mask = ((1 << BITS) - 1) << (beam * BITS)
    return (obs & ~mask) | (reading << (beam * BITS))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--reference", type=Path, default=os.environ.get("DESPOT_SRC"),
                   help="the reference's source tree (default: $DESPOT_SRC)")
    p.add_argument("--n", type=int, default=4000, help="random (state, action) pairs")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    if args.reference is None:
        print("check_laser_tag: skipped, no reference DESPOT (give --reference or set "
              "DESPOT_SRC)")
        return 0
    args.reference = Path(args.reference)
    m = laser_tag()
    N = int(round((m.num_states - 1) ** 0.5))
    tmp = Path(tempfile.mkdtemp(prefix="lasertag-"))
    probe = build_probe(args.reference.resolve(), tmp / "probe")
    mapfile = tmp / "map.txt"
    mapfile.write_text(f"mapSize = 7 11\n" + "\n".join(LASER_TAG_MAP) + "\n")

    out = ask(probe, ["map 0"])
    drawn = out[1:8]
    same_map = drawn == list(LASER_TAG_MAP)
    rng = np.random.default_rng(args.seed)
    pairs = [(int(rng.integers(N * N)), int(rng.integers(5))) for _ in range(args.n)]
    draws = []
    for s, a in pairs:
        nxt, obs, _, term = m.step(s, a, float(rng.random()))
        if not term:
            beam = int(rng.integers(8))
            moved = with_reading(obs, beam, max(0, ((obs >> (beam * BITS)) & 127)
                                            + int(rng.choice([-1, 1]))))
            draws.append((obs, int(nxt), a))
            draws.append((moved, int(nxt), a))
    queries = [f"file {mapfile}"] + [f"T {s} {a}" for s, a in pairs] + \
        [f"R {s} {a}" for s, a in pairs] + [f"Z {o} {s} {a}" for o, s, a in draws]
    lines = [x for x in ask(probe, queries) if x[:2] in ("T ", "R ", "Z ")]
    t_bad = r_bad = 0
    t_err = 0.0
    terminal = 0
    for line in lines:
        w = line.split()
        if w[0] == "T":
            s, a, n = int(w[1]), int(w[2]), int(w[3])
            ref = {int(w[4 + 2 * i]): float(w[5 + 2 * i]) for i in range(n)}
            nxt, prob = m.transitions(s, a)
            ours = dict(zip(map(int, nxt), map(float, prob)))
            if n == 0:  # the reference's tag on the opponent's cell: no transition, the end
                terminal += 1
                t_bad += not (len(ours) == 1 and m.is_terminal(next(iter(ours))))
                continue
            if set(ref) != set(ours):
                t_bad += 1
                continue
            t_err = max(t_err, max(abs(ref[k] - ours[k]) for k in ref))
        elif w[0] == "R":
            r_bad += float(w[3]) != m.reward(int(w[1]), int(w[2]))
    z = [(int(w[1]), int(w[2]), int(w[3]), float(w[4])) for w in map(str.split, lines)
         if w[0] == "Z"]
    z_err, z_zero_bad, z_pos = 0.0, 0, 0
    for o, s, a, pref in z:
        po = m.obs_prob(o, s, a)
        if pref == 0.0 or po == 0.0:
            z_zero_bad += (pref == 0.0) != (po == 0.0)
        else:
            z_pos += 1
            z_err = max(z_err, abs(po - pref) / pref)
    print(f"map drawn by the reference with root seed 0 equals LASER_TAG_MAP: {same_map}")
    print(f"transitions: {len(pairs)} (state, action) pairs, {terminal} of them tagging on "
          f"the opponent's cell; {t_bad} with other successors; largest probability "
          f"difference {t_err:.1e}")
    print(f"rewards: {r_bad} of {len(pairs)} differ")
    print(f"observation probabilities: {len(z)} compared ({z_pos} positive in both); "
          f"{z_zero_bad} zero in one only; largest relative difference {z_err:.1e}")
    ok = same_map and t_bad == 0 and r_bad == 0 and z_zero_bad == 0 and z_err < 1e-9 \
        and t_err < 1e-12
    print("MATCH" if ok else "MISMATCH")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
