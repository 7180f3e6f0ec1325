"""The study server under N concurrent scripted participants (issue: a study with people).

A study server (``adacorl study serve``, the small shared-workspace kitchen of the thesis's
study, 40,320 task states, the robot at 0.3 s a decision) runs as a child process on
127.0.0.1; N scripted participants join at once over websockets, answer consent and
demographics, and play the training trial and their first trial, each move sent one
step duration after the state arrived (a person's pace). Every loop is bounded: at most
``--steps`` steps a trial and ``--timeout`` seconds a participant.

Measured per N: the robot's decision time per step (the planner's wall time, from the
database: p50/p99), the page's wait (a move sent until the next state arrives: p50/p99),
trials per decision, lost steps (moves acknowledged but not committed, or committed steps
with a gap or a double), refused joins ("come back later") and the server's CPU seconds.
Goal (issue): >= 3 live participants a core with p99 decision <= 0.31 s and 0 lost steps.

    .venv/bin/python benchmarks/bench_study.py --n 1,2,4,6 --write
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import commit, machine, write_section  # noqa: E402

STUDY = """
[study]
name = "bench"
task = "shared_workspace"
size = "small"
step_seconds = {step}
budget = 0.3
max_steps = {steps}
repetitions = 1
[training]
max_steps = 3
[[conditions]]
name = "Silent"
[[conditions]]
name = "Hand-crafted"
robot = "hand-crafted"
[capacity]
per_core = {per_core}
"""


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


async def participant(url: str, step_s: float, timeout: float) -> dict:
    import websockets

    def join():
        req = urllib.request.Request(url + "/join")
        try:
            with urllib.request.urlopen(req, timeout=10) as r:
                return r.geturl().rsplit("/", 1)[1]
        except urllib.error.HTTPError as e:
            if e.code == 503:
                return None
            raise
    token = await asyncio.get_running_loop().run_in_executor(None, join)
    if token is None:
        return {"refused": True}
    waits, acked, sent = [], 0, 0
    ws_url = url.replace("http://", "ws://") + f"/ws/{token}"
    out = {"refused": False, "token": token}

    async def run():
        nonlocal acked, sent
        async with websockets.connect(ws_url, max_size=2 ** 20) as ws:
            await ws.send(json.dumps({"type": "hello", "stage": 0}))
            t_sent = None
            while True:
                msg = json.loads(await ws.recv())
                if t_sent is not None and msg["type"] in ("state", "stage"):
                    waits.append(time.perf_counter() - t_sent)
                    acked += 1
                    t_sent = None
                if msg["type"] == "stage":
                    k, s = msg["kind"], msg["stage"]
                    if k == "consent":
                        await ws.send(json.dumps({"type": "consent", "stage": s, "agree": True}))
                    elif k == "demographics":
                        await ws.send(json.dumps({"type": "demographics", "stage": s, "answers": {
                            "age": 30, "gender": "x", "robot_experience": "no"}}))
                    elif k == "likert":  # the first trial is over: stop here
                        return
                elif msg["type"] == "state":
                    await asyncio.sleep(step_s)
                    await ws.send(json.dumps({"type": "move", "stage": msg["stage"],
                                              "t": msg["t"], "action": "interact",
                                              "said": None}))
                    sent += 1
                    t_sent = time.perf_counter()
                elif msg["type"] == "refused":
                    out["refusals"] = out.get("refusals", 0) + 1
    try:
        await asyncio.wait_for(run(), timeout)
        out["finished"] = True
    except asyncio.TimeoutError:
        out["finished"] = False
    out.update(waits=waits, acked=acked, sent=sent)
    return out


async def crowd(url: str, n: int, step_s: float, timeout: float) -> list[dict]:
    return await asyncio.gather(*[participant(url, step_s, timeout) for _ in range(n)])


def _server(study: Path, db: Path, port: int, log: Path):
    args = [sys.executable, "-m", "adacorl.cli", "study", "serve", str(study), "--db", str(db),
            "--port", str(port), "--admin-secret", "bench"]
    proc = subprocess.Popen(args, stdout=open(log, "ab"), stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    end = time.time() + 300
    while time.time() < end:
        if proc.poll() is not None:
            raise RuntimeError(log.read_text()[-2000:])
        try:
            urllib.request.urlopen(url + "/", timeout=1).read()
            return proc, url
        except OSError:
            time.sleep(0.3)
    proc.kill()
    raise RuntimeError("server did not start")


def _cpu(pid: int) -> float:
    import psutil

    t = psutil.Process(pid).cpu_times()
    return t.user + t.system


def measure(n: int, args, tmp: Path) -> dict:
    from adacorl.study.db import open_database

    study = tmp / f"bench{n}.toml"
    study.write_text(STUDY.format(step=args.step, steps=args.steps, per_core=args.per_core))
    db = tmp / f"bench{n}.sqlite"
    proc, url = _server(study, db, _free_port(), tmp / "server.log")
    try:
        c0, t0 = _cpu(proc.pid), time.perf_counter()
        res = asyncio.run(crowd(url, n, args.step, args.timeout))
        wall, cpu = time.perf_counter() - t0, _cpu(proc.pid) - c0
    finally:
        proc.terminate()
        proc.wait(30)
    d = open_database(str(db))
    by_ep: dict = {}
    for s in d.table("steps"):
        by_ep.setdefault(s.episode_id, []).append(s)
    committed = sum(len(v) for v in by_ep.values())
    gaps = sum(len(v) - len({s.step for s in v}) + (max(s.step for s in v) + 1 - len(
        {s.step for s in v})) for v in by_ep.values())
    live = [r for r in res if not r["refused"]]
    acked = sum(r["acked"] for r in live)
    sent = sum(r["sent"] for r in live)
    dec = np.array([s.decision_s for v in by_ep.values() for s in v])
    search = np.array([s.search_s for v in by_ep.values() for s in v])
    trials = np.array([s.trials for v in by_ep.values() for s in v])
    waits = np.array([w for r in live for w in r["waits"]])
    # Acknowledged moves are states or stage pages after a step: each is a committed step.
    lost = max(0, sent - committed) + gaps + abs(acked - committed)
    return {"n": n, "live": len(live), "refused": len(res) - len(live),
            "finished": sum(bool(r.get("finished")) for r in live), "steps": committed,
            "dec_p50": float(np.percentile(dec, 50)), "dec_p99": float(np.percentile(dec, 99)),
            "search_p99": float(np.percentile(search, 99)),
            "wait_p50": float(np.percentile(waits, 50)),
            "wait_p99": float(np.percentile(waits, 99)),
            "trials_p50": float(np.median(trials)), "lost": int(lost), "wall": wall,
            "cpu": cpu}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", default="1,2,4,6", help="participants at once, comma-separated")
    ap.add_argument("--steps", type=int, default=25, help="steps of the trial (bounded)")
    ap.add_argument("--step", type=float, default=0.6, help="the step duration (s)")
    ap.add_argument("--per-core", type=float, default=3.0)
    ap.add_argument("--timeout", type=float, default=120.0, help="seconds a participant")
    ap.add_argument("--write", action="store_true", help="record in benchmarks/RESULTS.md")
    args = ap.parse_args()
    ns = [int(v) for v in args.n.split(",")]
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-study-") as tmp:
        for n in ns:
            r = measure(n, args, Path(tmp))
            rows.append(r)
            print(json.dumps(r), flush=True)
    cores = len(os.sched_getaffinity(0))
    lines = ["## Study server under concurrent participants (`bench_study.py`)", "",
             f"Machine: {machine()}; {cores} cores for the server and its planners (shared "
             "with other work: the figures move with the load). Command: "
             f"`.venv/bin/python benchmarks/bench_study.py --n {args.n} --steps {args.steps} "
             f"--step {args.step} --write`; commit {commit()}. Small shared-workspace kitchen "
             "(40,320 task states), Silent then Hand-crafted robot at 0.3 s a decision, each "
             f"participant: consent, demographics, a 3-step training trial and a {args.steps}"
             f"-step trial, one move every {args.step} s, over websockets to 127.0.0.1; SQLite "
             f"(WAL); capacity {args.per_core:g} live a core = {int(cores * args.per_core)}.",
             "",
             "| N at once | live | refused (come back later) | steps committed | decision p50 s "
             "| decision p99 s | planner's own p99 s | page wait p50 s | page wait p99 s | trials/decision p50 | "
             "lost steps | wall s | server CPU s |",
             "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in rows:
        lines.append(f"| {r['n']} | {r['live']} | {r['refused']} | {r['steps']} | "
                     f"{r['dec_p50']:.3f} | {r['dec_p99']:.3f} | {r['search_p99']:.3f} | "
                     f"{r['wait_p50']:.3f} | "
                     f"{r['wait_p99']:.3f} | {r['trials_p50']:.0f} | {r['lost']} | "
                     f"{r['wall']:.1f} | {r['cpu']:.1f} |")
    lines += ["", "Decision: the wall time of the robot's decision call for a step in its worker "
              "thread (the budget 0.3 s is wall-clock, so more participants a core mean fewer "
              "trials a decision, not slower decisions); planner's own: the search's time as "
              "R-DESPOT reports it (without taking the GIL back). Page wait: a move sent until the next state came back (the step "
              "executed and committed); the planner ran during the participant's step."]
    if args.write:
        write_section("bench_study", lines)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
