"""Our bounds and returns against SARSOP (APPL, AdaCompNUS/sarsop; Kurniawati, Hsu & Lee
2008) on exported models: Tiger, RockSample(7, 8), Tag, a small kitchen robot POMDP and a
small communication POMDP.

For each model: export it (``Pomdp.to_pomdpx``), solve it with ``pomdpsol`` (time-capped),
read SARSOP's lower and upper bounds at the initial belief, and check

    our MDP upper bound >= SARSOP's upper >= SARSOP's lower >= our lower bound

(ours: ``b0 . V_MDP`` with value iteration's error bound; the blind-policy bound
``max_a b0 . alpha_a``, exact; beside it the R-DESPOT root's lower bound, an estimate from
K scenarios); then simulate SARSOP's alpha-vector policy on our model and run our R-DESPOT
on the same model, and compare the mean discounted returns (within 2 s.e. of their
difference).

SARSOP's source comes from the user (``--sarsop DIR``, the tree with ``src/Makefile``); it
is built here when ``DIR/src/pomdpsol`` is missing. On current g++ it links only with
``-fcommon`` (passed through the Makefile's ``CYGWIN_CFLAGS``), else with the linker's
``--allow-multiple-definition``. The build is checked on the classic (resetting) Tiger,
written here, whose value SARSOP gives as 19.37 at discount 0.95.

    .venv/bin/python benchmarks/bench_sarsop.py --sarsop PATH/TO/sarsop --out sarsop.md
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from sarsop_policy import read_bounds, read_policy, simulate  # noqa: E402

from adacorl._io import atomic_write_text  # noqa: E402
from adacorl.planning import DespotConfig, bounds, rock_sample, solve, tag, tiger  # noqa: E402
from adacorl.sim import run_pomdp_episode as run_episode  # noqa: E402
from adacorl.planning.pomdp_io import model_tables  # noqa: E402


def small_kitchen():
    from adacorl.domains.kitchen import SharedWorkspace
    from adacorl.robot.compile import compile as compile_robot

    k = SharedWorkspace.small(joints=(4, 3, 1), n_cups=1, pour_steps=1, refill_steps=1)
    return compile_robot(k.task, k.hand_crafted())


def small_comm():
    from adacorl.comm import CostModel
    from adacorl.domains.kitchen import SharedWorkspace

    k = SharedWorkspace.small(joints=(4, 3, 1), n_cups=1, pour_steps=1, refill_steps=1)
    return k.compile_comm(k.hand_crafted(), k.comm_spec(p_command=0.7, p_inform=0.6,
                                                        cost=CostModel(h=1))).pomdp


MODELS = {
    "tiger": ("Tiger (ends on opening)", tiger),
    "rs78": ("RockSample(7, 8)", lambda: rock_sample(7, 8)),
    "tag": ("Tag", tag),
    "kitchen": ("small kitchen (robot POMDP)", small_kitchen),
    "comm": ("small communication POMDP", small_comm),
}

# The classic Tiger of Kaelbling, Littman & Cassandra (1998): opening a door resets the
# problem; listening is right with probability 0.85.
CLASSIC_TIGER = """discount: 0.95
values: reward
states: tiger-left tiger-right
actions: listen open-left open-right
observations: tiger-left tiger-right
start: 0.5 0.5
T: 0 : 0 : 0 1
T: 0 : 1 : 1 1
T: 1 : 0 : 0 0.5
T: 1 : 0 : 1 0.5
T: 1 : 1 : 0 0.5
T: 1 : 1 : 1 0.5
T: 2 : 0 : 0 0.5
T: 2 : 0 : 1 0.5
T: 2 : 1 : 0 0.5
T: 2 : 1 : 1 0.5
O: 0 : 0 : 0 0.85
O: 0 : 0 : 1 0.15
O: 0 : 1 : 0 0.15
O: 0 : 1 : 1 0.85
O: 1 : 0 : 0 0.5
O: 1 : 0 : 1 0.5
O: 1 : 1 : 0 0.5
O: 1 : 1 : 1 0.5
O: 2 : 0 : 0 0.5
O: 2 : 0 : 1 0.5
O: 2 : 1 : 0 0.5
O: 2 : 1 : 1 0.5
R: 0 : 0 : * : * -1
R: 0 : 1 : * : * -1
R: 1 : 0 : * : * -100
R: 1 : 1 : * : * 10
R: 2 : 0 : * : * 10
R: 2 : 1 : * : * -100
"""


def build_sarsop(root: Path) -> Path:
    """``pomdpsol`` of the source tree ``root``, built if missing (module docs)."""
    src = root / "src"
    binary = src / "pomdpsol"
    if binary.exists():
        return binary
    if not (src / "Makefile").exists():
        raise SystemExit(f"--sarsop: no src/Makefile below {root}")
    jobs = str(os.cpu_count() or 1)
    print(f"building SARSOP in {src} (-fcommon) ...", file=sys.stderr, flush=True)
    r = subprocess.run(["make", "-C", str(src), "-j", jobs, "CYGWIN_CFLAGS=-fcommon"],
                       capture_output=True, text=True)
    if r.returncode != 0 or not binary.exists():
        r = subprocess.run(["make", "-C", str(src), "-j", jobs,
                            "LDFLAGS=-L. -Wl,--allow-multiple-definition"],
                           capture_output=True, text=True)
    if r.returncode != 0 or not binary.exists():
        raise SystemExit("building SARSOP failed:\n" + (r.stdout + r.stderr)[-3000:])
    return binary


def run_sarsop(binary: Path, model_file: Path, policy: Path, timeout: float,
               precision: float, wall_cap: float = 900.0) -> dict | None:
    """SARSOP's bounds and times; None when it did not finish within ``wall_cap`` seconds
    of wall time (its own ``--timeout`` is checked only between its iterations, not while
    it loads the model and computes its initial bounds)."""
    cmd = [str(binary), "--timeout", str(timeout), "--precision", str(precision),
           "--output", str(policy), str(model_file)]
    c0 = os.times()
    w0 = time.perf_counter()
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=wall_cap)
    except subprocess.TimeoutExpired:
        return None
    c1 = os.times()
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{(r.stdout + r.stderr)[-3000:]}")
    out = read_bounds(r.stdout)
    out.update(wall_s=time.perf_counter() - w0,
               cpu_s=(c1.children_user - c0.children_user) + (c1.children_system
                                                               - c0.children_system))
    return out


def blind_lower(tables, tol: float = 1e-9) -> float:
    """``max_a b0 . alpha_a``, ``alpha_a`` the value of repeating action ``a`` forever: a
    lower bound on the optimal value at ``b0`` (Hauskrecht 2000), solved to ``tol``."""
    S, A, _ = tables.sizes
    g = tables.discount
    best = -np.inf
    for a in range(A):
        Ta = tables.T[a::A].tocsr()
        alpha = np.full(S, tables.R[:, a].min() / (1 - g) if g < 1 else 0.0)
        for _ in range(100_000):
            new = tables.R[:, a] + g * (Ta @ alpha)
            done = np.abs(new - alpha).max() < tol * (1 - g)
            alpha = new
            if done:
                break
        # alpha is within tol of the blind value; take the pessimistic side.
        best = max(best, float(tables.b0 @ alpha) - tol)
    return best


def std_error(x) -> float:
    x = np.asarray(x, dtype=float)
    return float(x.std(ddof=1) / np.sqrt(len(x))) if len(x) > 1 else float("nan")


def one_model(key: str, binary: Path, work: Path, args) -> dict:
    name, make = MODELS[key]
    m = make()
    t0 = time.perf_counter()
    fmt = "pomdpx" if m.num_states <= args.pomdpx_states else "pomdp"
    write = m.to_pomdpx if fmt == "pomdpx" else m.to_pomdp
    path = Path(write(work / f"{key}.{fmt}", max_bytes=args.max_bytes))
    export_s = time.perf_counter() - t0
    tables = model_tables(m, max_bytes=args.max_bytes)
    b = bounds(m, tolerance=1e-6, verbose=0)
    upper = float(tables.b0 @ np.asarray(b.upper_bound))
    lower = blind_lower(tables)
    print(f"{name}: {m.num_states} states exported in {export_s:.1f} s; solving with "
          "SARSOP ...", file=sys.stderr, flush=True)
    sol = run_sarsop(binary, path, work / f"{key}.policy", args.timeout, args.precision,
                     args.wall_cap)
    if sol is None:
        print(f"{name}: SARSOP did not finish in {args.wall_cap} s of wall time",
              file=sys.stderr, flush=True)
        sims = np.array([np.nan])
    else:
        alphas, actions = read_policy(work / f"{key}.policy", tables.sizes[0])
        sims = simulate(m, tables, alphas, actions, episodes=args.sarsop_episodes,
                        max_steps=args.max_steps, seed=args.seed)
    planner = solve(DespotConfig(K=args.K, D=90, time_budget=None, max_trials=args.trials,
                                 random_state=args.seed), m, bounds=b)
    ours, root_lower = [], []
    c0 = time.process_time()
    for ep in range(args.episodes):
        e = run_episode(planner, max_steps=args.max_steps, belief="exact",
                        random_state=args.seed * 100003 + ep)
        ours.append(float(e.discounted_return))
        root_lower.append(e.search[0].root_lower)
        print(f"  {name} episode {ep + 1}/{args.episodes}: {ours[-1]:.2f}", file=sys.stderr,
              flush=True)
    ours_cpu = time.process_time() - c0
    diff = np.mean(ours) - np.mean(sims)
    se = float(np.hypot(std_error(ours), std_error(sims)))
    if sol is None:
        sol = dict(upper=np.nan, lower=np.nan, time_s=np.nan, cpu_s=np.nan)
    return dict(key=key, name=name, states=m.num_states, actions=m.num_actions, fmt=fmt,
                observations=m.num_observations, bytes=path.stat().st_size, upper=upper,
                lower=lower, root_lower=float(np.mean(root_lower)), sarsop=sol,
                order=upper >= sol["upper"] - 1e-5 * abs(sol["upper"])
                and sol["upper"] >= sol["lower"] and sol["lower"] >= lower - 1e-5 * abs(lower),
                sims=(float(np.mean(sims)), std_error(sims), len(sims)),
                ours=(float(np.mean(ours)), std_error(ours), len(ours)), ours_cpu=ours_cpu,
                diff=diff, diff_se=se, agree=abs(diff) <= 2 * se)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sarsop", type=Path, default=os.environ.get("SARSOP_SRC"),
                   help="SARSOP's source tree (default: $SARSOP_SRC)")
    p.add_argument("--models", default=",".join(MODELS), help="comma-separated subset of "
                   + ",".join(MODELS))
    p.add_argument("--timeout", type=float, default=60.0, help="pomdpsol's time cap, s")
    p.add_argument("--precision", type=float, default=1e-3, help="pomdpsol's target gap")
    p.add_argument("--episodes", type=int, default=30, help="our R-DESPOT episodes")
    p.add_argument("--sarsop-episodes", type=int, default=300,
                   help="episodes of SARSOP's policy")
    p.add_argument("--trials", type=int, default=200, help="our trials a step (no clock)")
    p.add_argument("--K", type=int, default=500)
    p.add_argument("--max-steps", type=int, default=90)
    p.add_argument("--max-bytes", type=int, default=256_000_000)
    p.add_argument("--pomdpx-states", type=int, default=2000,
                   help="models with more states are given to SARSOP as .pomdp (smaller "
                        "files, faster to load) instead of .pomdpx")
    p.add_argument("--wall-cap", type=float, default=900.0,
                   help="give up on a SARSOP run after this many wall seconds")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--work", type=Path, default=None, help="folder for the exported files "
                   "and policies (default: a temporary one)")
    p.add_argument("--out", default=None, help="also write the markdown section here")
    p.add_argument("--log", default=None, help="append one JSON line a model to this file")
    p.add_argument("--from-logs", nargs="+", default=None, help="tabulate logs, run nothing")
    args = p.parse_args(argv)
    if args.sarsop is None and not args.from_logs:
        print("bench_sarsop: skipped, no SARSOP source (give --sarsop or set SARSOP_SRC)")
        return 0
    args.sarsop = Path(args.sarsop) if args.sarsop else None
    keys = [k for k in args.models.split(",") if k]
    bad = [k for k in keys if k not in MODELS]
    if bad:
        p.error(f"--models: unknown {','.join(bad)}; expected some of {','.join(MODELS)}")
    if args.from_logs:
        recs = [json.loads(x) for path in args.from_logs for x in open(path) if x.strip()]
        classic = next((r["classic"] for r in recs if "classic" in r), None)
        rows = [r for r in recs if "classic" not in r]
    else:
        binary = build_sarsop(args.sarsop.resolve())
        with tempfile.TemporaryDirectory() as tmp:
            work = args.work or Path(tmp)
            work.mkdir(parents=True, exist_ok=True)
            (work / "classic_tiger.pomdp").write_text(CLASSIC_TIGER)
            classic = run_sarsop(binary, work / "classic_tiger.pomdp",
                                 work / "classic.policy", 30.0, 1e-3)
            if args.log:
                with open(args.log, "a") as f:
                    f.write(json.dumps({"classic": classic}) + "\n")
            rows = []
            for k in keys:
                rows.append(one_model(k, binary, work, args))
                if args.log:  # one line a model: an interrupted run keeps what it finished
                    with open(args.log, "a") as f:
                        f.write(json.dumps(rows[-1], default=float) + "\n")
    lines = ["## planning: bounds and returns against SARSOP", "",
             f"Machine: {os.cpu_count()} CPUs, Python {platform.python_version()}; the host "
             "was shared with other jobs (load average "
             f"{os.getloadavg()[0]:.1f} at the end).",
             "Command: `.venv/bin/python benchmarks/bench_sarsop.py "
             + " ".join(sys.argv[1:] if argv is None else argv) + "`", "",
             (f"Build check: SARSOP on the classic resetting Tiger (written here) gives "
              f"[{classic['lower']:.2f}, {classic['upper']:.2f}] at discount 0.95 (its own "
              "figure: 19.37)." if classic else "Build check: not in these logs."), "",
             f"SARSOP: `pomdpsol --timeout {args.timeout} --precision {args.precision}` on our "
             f"exported files (POMDPX up to {args.pomdpx_states} states, else .pomdp). Ours: R-DESPOT, K = {args.K}, {args.trials} trials a step (no "
             f"clock), exact belief, {args.episodes} episodes; SARSOP's policy: "
             f"{args.sarsop_episodes} episodes on our model; at most {args.max_steps} steps.",
             "",
             "| model | states / actions / obs | file | our MDP upper | SARSOP upper | SARSOP "
             "lower | our blind lower | R-DESPOT root lower (est.) | order holds | SARSOP s "
             "(CPU) | SARSOP policy return | ours | difference (2 s.e.) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        s = r["sarsop"]
        lines.append(
            f"| {r['name']} | {r['states']} / {r['actions']} / {r['observations']} | "
            f"{r['bytes'] / 1e6:.1f} MB .{r['fmt']} | {r['upper']:.3f} | {s['upper']:.3f} | "
            f"{s['lower']:.3f} | {r['lower']:.3f} | {r['root_lower']:.3f} | "
            f"{'yes' if r['order'] else ('-' if np.isnan(s['upper']) else 'NO')} | {s['time_s']:.1f} ({s['cpu_s']:.1f}) | "
            f"{r['sims'][0]:.2f} ± {r['sims'][1]:.2f} | {r['ours'][0]:.2f} ± "
            f"{r['ours'][1]:.2f} | {r['diff']:+.2f} ({2 * r['diff_se']:.2f}) "
            f"{'within' if r['agree'] else 'OUTSIDE'} |")
    lines += ["", "Our CPU seconds for the R-DESPOT episodes: " + ", ".join(
        f"{r['name']} {r['ours_cpu']:.0f}" for r in rows) + ".", ""]
    text = "\n".join(lines)
    print(text)
    if args.out:
        atomic_write_text(args.out, text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
