"""What the long commands print: the table once, the command's wall time, no number cut
to an ellipsis, flags without a ``<bool>`` placeholder."""

from __future__ import annotations

import re

from rich.table import Table
from typer.testing import CliRunner

from adacorl.cli import app
from adacorl.experiments._common import print_table

RUN = CliRunner()


def test_a_wide_table_is_printed_whole(capsys):
    t = Table(title="wide")
    for i in range(9):
        t.add_column(f"column {i}", no_wrap=True)
    t.add_row(*[f"{i}.123±0.456 (0.789)" for i in range(9)])
    print_table(t)
    out = capsys.readouterr().out
    assert "…" not in out and "8.123±0.456 (0.789)" in out


def test_a_table_command_prints_once_with_its_wall_time(tmp_path):
    res = RUN.invoke(app, ["reproduce", "table-4.4", "--n-trials", "1", "--n-train", "4",
                           "--n-test", "2", "--n-labelled", "1", "--max-iter", "2",
                           "--columns", "Unsup", "--out", str(tmp_path / "o"), "--quiet"])
    assert res.exit_code == 0, res.output
    assert res.output.count("Table 4.4 (sandwich") == 1
    assert re.search(r"\d+\.\d s wall time \(\d+\.\d s CPU in this process\)", res.output)
    assert "task: sandwich task" in res.output  # what it ran with, under the table


def test_flags_show_no_bool_placeholder():
    for cmd in (["learn", "--help"], ["simulate", "--help"], ["evaluate", "overcooked",
                                                               "--help"]):
        out = RUN.invoke(app, cmd, terminal_width=200).output
        assert "<bool>" not in out and "BOOLEAN" not in out, cmd


def test_every_long_command_takes_workers_and_scheduler():
    for cmd in (["reproduce", "table-4.2"], ["reproduce", "table-4.3"],
                ["reproduce", "table-4.4"], ["reproduce", "table-5.1"],
                ["reproduce", "table-5.2"], ["reproduce", "table-6.1"], ["reproduce", "all"],
                ["simulate"]):
        out = RUN.invoke(app, cmd + ["--help"], terminal_width=200).output
        assert "--workers" in out and "--scheduler" in out, cmd


def test_table_trials_on_two_processes_equal_the_serial_ones(tmp_path):
    from adacorl.experiments import table_4_4

    kw = dict(columns=["Unsup"], max_iter=2)
    serial = table_4_4.run(2, 4, 2, 0, **kw)
    pooled = table_4_4.run(2, 4, 2, 0, workers=2, **kw)
    strip = [{k: v for k, v in r.items() if k != "fit_seconds"} for r in serial.records]
    assert [{k: v for k, v in r.items() if k != "fit_seconds"} for r in pooled.records] == strip
