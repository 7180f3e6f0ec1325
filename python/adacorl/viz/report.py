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
from importlib import resources
from pathlib import Path
from typing import Any, Iterable, Sequence

from .._io import atomic_write_text
from ..errors import InvalidConfigError, InvalidDataError

__all__ = ["Report", "report_run"]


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
        body = "".join("<tr>" + "".join(f"<td>{html.escape(cell(r.get(c)))}</td>" for c in cols)
                       + "</tr>" for r in rows)
        cap = f"<caption>{html.escape(caption)}</caption>" if caption else ""
        self._parts.append(f'<table class="results">{cap}<tr>{head}</tr>{body}</table>')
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
            '<label> speed <select class="replay-speed"><option>1</option><option>2</option>'
            '<option selected>4</option><option>10</option></select></label></div>'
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
        keep["approaches"] = tuple(keep.get("approaches", ()))
        dom = Config(**keep).domain_object()
        return dom.task, dom
    return None, None


def _latent_names(task, k: int) -> list[str]:
    if task is not None:
        names = list(task.spec.get("human", {}).get("grid", {}).get("landmarks", {}))
        if len(names) == k:
            return names
    return [f"x{i}" for i in range(k)]


def _episode_groups(run: Path) -> dict[str, list[Path]]:
    ep = run / "episodes"
    if not ep.is_dir():
        return {}
    groups = {d.name: sorted(d.glob("*.json")) for d in sorted(ep.iterdir()) if d.is_dir()}
    flat = sorted(ep.glob("*.json"))
    if flat:
        groups[""] = flat
    return {k: v for k, v in groups.items() if v}


def _summary_tables(report: Report, run: Path, skip: Iterable[str]) -> None:
    for path in sorted(run.glob("*.json")):
        if path.name in skip:
            continue
        data = _read_json(path)
        rows = data.get("rows") if isinstance(data, dict) else None
        if isinstance(rows, dict) and rows:
            report.heading(f"Results ({path.stem})")
            thesis = data.get("thesis", {})
            table = []
            for name, r in rows.items():
                row = {"approach": name}
                row.update({k: v for k, v in r.items() if not isinstance(v, (dict, list))})
                for k, v in (thesis.get(name) or {}).items():
                    if not isinstance(v, (dict, list)):
                        row[f"thesis {k}"] = v
                table.append(row)
            report.table(table)
            if "seconds" in data:
                report.text(f"wall time {data['seconds']:.0f} s", note=True)


def report_run(run_dir: str | Path, out: str | Path | None = None, *,
               replays: int = 1) -> Path:
    """Write ``<run_dir>/report.html`` (or ``out``) for the run folder ``run_dir``.

    ``replays``: episodes replayed per approach (the first ones). Raises
    ``InvalidConfigError`` when ``run_dir`` is not a run folder (no ``config.json``).
    """
    from ..amm.model import AgentMarkovModel
    from . import plots
    from .replay import episode_frames

    run = Path(run_dir)
    if not run.is_dir() or not (run / "config.json").is_file():
        raise InvalidConfigError(f"run_dir: {str(run)!r} is not a run folder (no config.json)")
    if isinstance(replays, bool) or not isinstance(replays, int) or replays < 0:
        raise InvalidConfigError(f"replays: expected an int >= 0, got {replays!r}")
    config = _read_json(run / "config.json")
    if not isinstance(config, dict):
        raise InvalidDataError(f"{run / 'config.json'}: expected a JSON object")
    title = config.get("experiment") or config.get("command") or run.name
    report = Report(f"adacorl run: {title}")
    report.heading("Configuration").table(
        [{"option": k, "value": v} for k, v in sorted(config.items())])
    _summary_tables(report, run, skip={"config.json", "fit.json"})
    if config.get("experiment") == "active-learning":
        from .active_curves import add_to_report

        add_to_report(report, run)
    task, _ = _task_of(run, config)

    fits = {p.stem: _read_json(p) for p in [run / "fit.json", *sorted((run / "models").glob(
        "*.json"))] if p.is_file()}
    curves = {k: v["elbo"] for k, v in fits.items() if isinstance(v, dict) and v.get("elbo")}
    if curves:
        report.heading("Learning").figure(plots.elbo_figure(curves))
    models = {p.stem: AgentMarkovModel.load(p) for p in sorted((run / "models").glob("*.npz"))}
    if (run / "model.npz").is_file():
        models["model"] = AgentMarkovModel.load(run / "model.npz")
    truth = models.get("hand_crafted") or models.get("true")
    for name, m in models.items():
        if m is truth:
            continue
        same = truth is not None and (truth.n_latent, truth.n_states, truth.n_actions) == (
            m.n_latent, m.n_states, m.n_actions)
        names = _latent_names(task, m.n_latent)
        acts = list(task.human.actions) if task is not None and len(
            task.human.actions) == m.n_actions else None
        report.heading(f"Model: {name}" + (" against the ground truth's Markovian version"
                                           if same else ""))
        report.figure(plots.parameter_figure(m, truth if same else None, latent_names=names,
                                             action_names=acts))

    groups = _episode_groups(run)
    if groups:
        rewards = {}
        for g, paths in groups.items():
            vals = [e.get("reward") for e in map(_read_json, paths) if isinstance(e, dict)]
            vals = [float(v) for v in vals if isinstance(v, (int, float))]
            if vals:
                rewards[g or "episodes"] = vals
        if rewards:
            report.heading("Rewards").figure(plots.reward_figure(rewards),
                                             caption="episode rewards per approach")
        if task is not None and replays:
            from ..sim import load_records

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
                    report.figure(plots.belief_figure(rec.belief, rec.latent, names=names,
                                                      dt=float(config.get("budget") or 0.3)))
                    report.replay(episode_frames(task, rec, latent_names=names,
                                                 title=f"{g} episode {p.stem}",
                                                 dt=float(config.get("budget") or 0.3)))
    return report.write(out if out is not None else run / "report.html")
