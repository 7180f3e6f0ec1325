"""Self-contained HTML reports: tables, plots (inline SVG) and episode replays in one file.

:class:`Report` assembles a page section by section; :func:`report_run` builds one from a
run folder (what ``adacorl reproduce ...``, ``adacorl learn`` and ``adacorl simulate``
write): its configuration, result tables, fits' ELBO curves, learned against true
parameters, reward distributions per approach, and for one episode per approach the
belief over the human's intent and a replay of the kitchen. The page needs no network:
styles, script and data are inlined.
"""

from __future__ import annotations

import html
import json
import re
from importlib import resources
from pathlib import Path
from typing import Any, Iterable, Sequence

from .._io import atomic_write_text
from ..errors import InvalidConfigError, InvalidDataError

__all__ = ["Report", "report_run"]


_NUMBERISH = re.compile(r"^[-+]?(\d|\.\d|inf|nan|$)")


def _asset(name: str) -> str:
    return resources.files(__package__).joinpath(name).read_text(encoding="utf-8")


def _json_script(obj: Any) -> str:
    # "</" would end the <script> element early; JSON allows the escaped form.
    return json.dumps(obj, allow_nan=False, separators=(",", ":")).replace("</", "<\\/")


class Report:
    """An HTML page built from sections (module docs); :meth:`write` saves it atomically."""

    def __init__(self, title: str):
        self.title = str(title)
        self._parts: list[str] = []
        self._replays = 0

    def heading(self, text: str) -> "Report":
        self._parts.append(f"<h2>{html.escape(text)}</h2>")
        return self

    def text(self, text: str, *, note: bool = False) -> "Report":
        cls = ' class="note"' if note else ""
        self._parts.append(f"<p{cls}>{html.escape(text)}</p>")
        return self

    def table(self, rows: Sequence[dict[str, Any]], *, columns: Sequence[str] | None = None,
              caption: str | None = None) -> "Report":
        """A table of ``rows`` (dicts); floats are shown with 4 significant digits."""
        if not rows:
            return self
        cols = list(columns) if columns is not None else list(dict.fromkeys(
            k for r in rows for k in r))

        def cell(v: Any) -> str:
            if isinstance(v, float):
                return f"{v:.4g}"
            if isinstance(v, (list, tuple)):
                return ", ".join(cell(x) for x in v)
            return "" if v is None else str(v)

        head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
        def td(v: Any) -> str:
            text = cell(v)
            cls = "" if _NUMBERISH.match(text) else ' class="text"'  # words read left-aligned
            return f"<td{cls}>{html.escape(text)}</td>"

        body = "".join("<tr>" + "".join(td(r.get(c)) for c in cols) + "</tr>" for r in rows)
        cap = f"<caption>{html.escape(caption)}</caption>" if caption else ""
        self._parts.append(f'<div class="table-wrap"><table class="results">{cap}<tr>{head}</tr>'
                           f'{body}</table></div>')
        return self

    def figure(self, fig_or_svg, *, caption: str | None = None) -> "Report":
        """A matplotlib figure (rendered to SVG) or an SVG string."""
        from .plots import to_svg

        svg = fig_or_svg if isinstance(fig_or_svg, str) else to_svg(fig_or_svg)
        if "<svg" not in svg:
            raise InvalidDataError("fig_or_svg: expected a matplotlib Figure or an SVG document")
        cap = f"<figcaption>{html.escape(caption)}</figcaption>" if caption else ""
        self._parts.append(f'<figure class="figure">{svg}{cap}</figure>')
        return self

    def replay(self, frames: dict) -> "Report":
        """An episode replay (data of :func:`adacorl.viz.replay.episode_frames`)."""
        if not isinstance(frames, dict) or "frames" not in frames or "layout" not in frames:
            raise InvalidDataError("frames: expected the output of episode_frames()")
        i = self._replays
        self._replays += 1
        self._parts.append(
            f'<div class="replay" id="replay-{i}">'
            f'<div class="replay-title">{html.escape(str(frames.get("title", "")))}</div>'
            '<div class="replay-controls"><button class="step-back" title="step back">◀</button>'
            '<button class="play" title="play / pause">▶ play</button>'
            '<button class="step-forward" title="step forward">▶</button>'
            '<input class="replay-slider" type="range" min="0" value="0">'
            '<label> speed (\u00d7 task time) <select class="replay-speed"><option selected>1'
            '</option><option>2</option><option>4</option><option>10</option></select></label>'
            '</div>'
            '<div class="replay-info"></div><div class="replay-stage"></div>'
            '<div class="replay-belief"></div>'
            f'<script type="application/json" class="replay-data">{_json_script(frames)}'
            '</script></div>')
        return self

    def html(self) -> str:
        script = f"<script>{_asset('replay.js')}</script>" if self._replays else ""
        return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
                f"<title>{html.escape(self.title)}</title><style>{_asset('report.css')}</style>"
                f"</head><body><h1>{html.escape(self.title)}</h1>{''.join(self._parts)}"
                f"{script}</body></html>\n")

    def write(self, path: str | Path) -> Path:
        return atomic_write_text(path, self.html())


# ---------------------------------------------------------------------- run folders
# The step of the kitchen tasks' MMDP in seconds (thesis Sec. 5.5: "The timestep of the
# MMDP and, consequently, the planning time is 0.3 second"): the replay's clock is task
# time, whatever planning budget a run used.
TASK_STEP_SECONDS = 0.3


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InvalidDataError(f"{path}: cannot be read as JSON ({exc})") from None


def _task_of(run: Path, config: dict):
    """The run's task: a task file in the folder, or the closed-loop domain it names."""
    for name in ("task.toml", "task.yaml", "task.yml"):
        if (run / name).exists():
            from ..task import load_task

            return load_task(run / name), None
    if config.get("domain") in ("shared_workspace", "handover") and "size" in config:
        from ..experiments.closed_loop import Config

        keep = {k: v for k, v in config.items() if k in Config.__dataclass_fields__}
        if "approaches" in keep:
            keep["approaches"] = tuple(keep["approaches"])
        dom = Config(**keep).domain_object()
        return dom.task, dom
    return None, None


def _latent_names(task, k: int, given: Sequence[str] | None = None) -> list[str]:
    if given is not None and len(given) == k:
        return [str(n) for n in given]
    if task is not None:
        names = list(task.spec.get("human", {}).get("grid", {}).get("landmarks", {}))
        if len(names) == k:
            return names
    return [f"x{i}" for i in range(k)]


def _episode_groups(run: Path) -> dict[str, list[Path]]:
    """Episode summaries per approach: one sub-folder per approach, or flat files grouped by
    the ``condition`` / ``approach`` they name (Table 6.1's conditions)."""
    ep = run / "episodes"
    if not ep.is_dir():
        return {}
    groups = {d.name: sorted(d.glob("*.json")) for d in sorted(ep.iterdir()) if d.is_dir()}
    for p in sorted(ep.glob("*.json")):
        try:
            doc = _read_json(p)
        except InvalidDataError:
            doc = None
        key = ""
        if isinstance(doc, dict):
            key = str(doc.get("condition") or doc.get("approach") or "")
        groups.setdefault(key, []).append(p)
    return {k: v for k, v in groups.items() if v}


# --- result tables: any nesting of {row: {column: value}} found in a results JSON
def _is_stat(v: Any) -> bool:
    return isinstance(v, dict) and "mean" in v


def _is_pair(v: Any) -> bool:
    return (isinstance(v, (list, tuple)) and len(v) == 2
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v))


def _is_cell(v: Any) -> bool:
    return v is None or isinstance(v, (str, int, float, bool)) or _is_stat(v) or _is_pair(v)


def _show(v: Any) -> Any:
    """A cell: a stat ``{mean, sd|se, thesis}`` as ``m ± s (thesis t)``, a pair as ``m ± s``."""
    def num(x):
        return "-" if x is None else f"{x:.4g}"

    if _is_stat(v):
        spread = v.get("sd", v.get("se"))
        text = num(v["mean"]) + ("" if spread is None else f" ± {num(spread)}")
        if v.get("thesis") is not None:
            text += f" (thesis {num(v['thesis'])})"
        return text
    if _is_pair(v):
        return f"{num(v[0])} ± {num(v[1])}"
    return v


def _leaf_rows(d: Any, path: tuple[str, ...] = ()) -> list[tuple[tuple[str, ...], dict]]:
    """``[(path, {column: cell})]``: the deepest dicts whose values are all cells."""
    if not isinstance(d, dict) or not d:
        return []
    if all(_is_cell(v) for v in d.values()):
        return [(path, d)] if path else []
    out = []
    for k, v in d.items():
        if isinstance(v, dict):
            out += _leaf_rows(v, path + (str(k),))
    return out


def _result_table(data: dict, key: str) -> list[dict]:
    thesis = data.get("thesis") if isinstance(data.get("thesis"), dict) else {}
    rows = []
    for path, cells in _leaf_rows(data[key]):
        row: dict[str, Any] = {}
        labels = ["row"] if len(path) == 1 else [f"level {i + 1}" for i in range(len(path))]
        if len(path) == 2:
            labels = ["group", "row"]
        row.update(zip(labels, path))
        row.update({k: _show(v) for k, v in cells.items()})
        th = thesis.get(path[-1]) if len(path) == 1 else None
        for k, v in (th or {}).items():
            if _is_cell(v) and not _is_stat(v):
                row[f"thesis {k}"] = _show(v)
        rows.append(row)
    return rows


def _notes(data: dict):
    from ..experiments._notes import TableNotes

    return TableNotes.from_dict(data.get("notes"))


def _summary_tables(report: Report, run: Path, skip: Iterable[str]) -> None:
    for path in sorted(run.glob("*.json")):
        if path.name in skip:
            continue
        data = _read_json(path)
        if not isinstance(data, dict):
            continue
        for key in ("rows", "summary"):
            if isinstance(data.get(key), dict) and data[key]:
                table = _result_table(data, key)
                if not table:
                    continue
                report.heading(f"Results ({path.stem})")
                notes = _notes(data)
                if notes is not None:  # what ran, above the numbers
                    for line in notes.lines()[: 3 if notes.thesis else 2]:
                        report.text(line, note=True)
                report.table(table)
                if notes is not None and notes.columns:  # what each column holds
                    report.table([{"column": k, "holds": v} for k, v in notes.columns.items()],
                                 caption="what the columns hold")
                tests = data.get("tests")
                if isinstance(tests, dict):
                    flat = [{"test": f"{t} {k}" if k else t, "value": v}
                            for t, d in tests.items()
                            for k, v in (d.items() if isinstance(d, dict) else [("", d)])]
                    report.table(flat, caption="tests")
                if isinstance(data.get("seconds"), (int, float)):
                    report.text(f"wall time {data['seconds']:.0f} s", note=True)
                break
    for svg in sorted(run.glob("*.svg")):
        report.heading(f"Figure ({svg.stem})")
        report.figure(svg.read_text(encoding="utf-8"))


def _section(report: Report, what: str, fn) -> None:
    """Run one section; a part that cannot be drawn becomes a note, so the page renders."""
    from ..errors import AdacorlError

    try:
        fn()
    except AdacorlError as exc:
        report.text(f"{what}: not shown ({' '.join(str(exc).split())})", note=True)


def _run_config(run: Path) -> dict:
    """``config.json``, or (a table folder written without one, e.g. Table 4.4's) the
    ``config`` its results JSON holds."""
    if (run / "config.json").is_file():
        config = _read_json(run / "config.json")
        if not isinstance(config, dict):
            raise InvalidDataError(f"{run / 'config.json'}: expected a JSON object")
        return config
    for path in sorted(run.glob("*.json")):
        try:
            data = _read_json(path)
        except InvalidDataError:
            continue
        if isinstance(data, dict) and isinstance(data.get("config"), dict) and (
                "rows" in data or "summary" in data):
            return {"experiment": data.get("experiment") or path.stem, **data["config"]}
    raise InvalidConfigError(f"run_dir: {str(run)!r} is not a run folder (no config.json and "
                             "no results JSON)")


def report_run(run_dir: str | Path, out: str | Path | None = None, *,
               replays: int = 1) -> Path:
    """Write ``<run_dir>/report.html`` (or ``out``) for the run folder ``run_dir``.

    ``replays``: episodes replayed per approach (the first ones). Raises
    ``InvalidConfigError`` when ``run_dir`` is not a run folder (neither a ``config.json``
    nor a results JSON with its configuration). A part that cannot be drawn (a damaged
    file, a task without a kitchen layout to animate) is a note on the page, not an error:
    the report always renders; a non-kitchen task is replayed state by state.
    """
    run = Path(run_dir)
    if not run.is_dir():
        raise InvalidConfigError(f"run_dir: {str(run)!r} is not a folder")
    if isinstance(replays, bool) or not isinstance(replays, int) or replays < 0:
        raise InvalidConfigError(f"replays: expected an int >= 0, got {replays!r}")
    config = _run_config(run)
    title = config.get("experiment") or config.get("command") or run.name
    report = Report(f"adacorl run: {title}")
    report.heading("Configuration").table(
        [{"option": k, "value": v} for k, v in sorted(config.items())])
    _section(report, "results", lambda: _summary_tables(report, run,
                                                          skip={"config.json", "fit.json"}))
    if config.get("experiment") == "active-learning":
        from .active_curves import add_to_report

        _section(report, "labelling curves", lambda: add_to_report(report, run))
    holder: dict[str, Any] = {"task": None}

    def task():
        holder["task"] = _task_of(run, config)[0]

    _section(report, "task", task)
    fit = {}
    if (run / "fit.json").is_file():
        _section(report, "fit", lambda: fit.update(_read_json(run / "fit.json")))
    _section(report, "models", lambda: _models(report, run, holder["task"], fit))
    _section(report, "episodes", lambda: _episodes(report, run, holder["task"], config,
                                                   replays))
    return report.write(out if out is not None else run / "report.html")


def _models(report: Report, run: Path, task, fit: dict) -> None:
    from ..amm.model import AgentMarkovModel
    from . import plots

    fits = {p.stem: _read_json(p) for p in [run / "fit.json", *sorted((run / "models").glob(
        "*.json"))] if p.is_file()}
    curves = {k: v["elbo"] for k, v in fits.items() if isinstance(v, dict) and v.get("elbo")}
    if curves:
        report.heading("Learning").figure(plots.elbo_figure(curves))
    if fit.get("warnings"):
        for line in fit["warnings"]:
            report.text(f"warning: {line}", note=True)
    models = {p.stem: AgentMarkovModel.load(p) for p in sorted((run / "models").glob("*.npz"))}
    if (run / "model.npz").is_file():
        models["model"] = AgentMarkovModel.load(run / "model.npz")
    truth = models.get("hand_crafted") or models.get("true")
    for name, m in models.items():
        if m is truth:
            continue
        same = truth is not None and (truth.n_latent, truth.n_states, truth.n_actions) == (
            m.n_latent, m.n_states, m.n_actions)
        names = _latent_names(task, m.n_latent, fit.get("latent_names"))
        acts = fit.get("action_names")
        if not (isinstance(acts, list) and len(acts) == m.n_actions):
            acts = list(task.human.actions) if task is not None and len(
                task.human.actions) == m.n_actions else None
        report.heading(f"Model: {name}" + (" against the ground truth's Markovian version"
                                           if same else ""))
        report.figure(plots.parameter_figure(m, truth if same else None, latent_names=names,
                                             action_names=acts))


def _episodes(report: Report, run: Path, task, config: dict, replays: int) -> None:
    from . import plots
    from .replay import episode_frames

    groups = _episode_groups(run)
    if not groups:
        return
    rewards = {}
    for g, paths in groups.items():
        vals = [e.get("reward") for e in map(_read_json, paths) if isinstance(e, dict)]
        vals = [float(v) for v in vals if isinstance(v, (int, float))]
        if vals:
            rewards[g or "episodes"] = vals
    if rewards:
        report.heading("Rewards").figure(plots.reward_figure(rewards),
                                         caption="episode rewards per approach (the task's "
                                                 "own reward, as the planner optimised it)")
    if task is None or not replays:
        return
    from ..sim import load_records

    dt = float(config.get("step_seconds") or TASK_STEP_SECONDS)
    for g, paths in groups.items():
        for p in [q.with_suffix(".parquet") for q in paths][:replays]:
            if not p.is_file():
                continue
            try:
                rec = load_records(p)[0]
            except InvalidDataError as exc:
                report.text(f"episode {p.stem} ({g}): not replayed: {exc}", note=True)
                continue
            names = _latent_names(task, rec.belief.shape[1])
            report.heading(f"Episode {p.stem} ({g or 'episodes'})")

            def one(rec=rec, names=names, g=g, p=p):
                report.figure(plots.belief_figure(rec.belief, rec.latent, names=names, dt=dt))
                report.replay(episode_frames(task, rec, latent_names=names,
                                             title=f"{g} episode {p.stem}", dt=dt))

            _section(report, f"episode {p.stem}", one)
