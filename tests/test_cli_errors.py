"""Issue 12 (hardening), the command line: options and the output folder are checked before
any work; an error is one line on stderr naming the option and the value, exit status 2, no
traceback, nothing written; `adacorl --version`."""

from __future__ import annotations

import subprocess
import sys

import pytest
from typer.testing import CliRunner

from adacorl import __version__
from adacorl.cli import app
from adacorl.errors import InvalidDataError

COMMANDS = ["table-4.4", "table-4.2", "table-4.3", "table-5.1", "table-5.2", "table-6.1"]


def _run(args):
    return CliRunner().invoke(app, [str(a) for a in args])


def _one_line_error(res, *needles: str, code: int = 2) -> str:
    assert res.exit_code == code, (res.exit_code, res.output)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    line = lines[0]
    assert line.startswith("error: "), line
    assert "Traceback" not in res.output
    for n in needles:
        assert n in line, (n, line)
    return line


@pytest.fixture
def no_work(monkeypatch):
    """Any experiment that starts working fails the test."""
    from adacorl.experiments import closed_loop, nonparametric, table_4_4, table_6_1

    def boom(*a, **k):
        raise AssertionError("work started")

    monkeypatch.setattr(table_4_4, "run_trials", boom)
    monkeypatch.setattr(nonparametric, "run_trials", boom)
    monkeypatch.setattr(closed_loop, "learn_models", boom)
    monkeypatch.setattr(table_6_1, "schedule", boom)


def test_version():
    res = _run(["--version"])
    assert res.exit_code == 0 and res.stdout.strip() == f"adacorl {__version__}"


@pytest.mark.parametrize("command", COMMANDS)
def test_out_pointing_at_a_file_is_refused_before_any_work(tmp_path, no_work, command):
    target = tmp_path / "results.txt"
    target.write_text("keep me")
    res = _run(["reproduce", command, "--out", target, "--quiet"])
    _one_line_error(res, "out:", "results.txt", "is a file, not a folder")
    assert target.read_text() == "keep me"


@pytest.mark.parametrize("command", COMMANDS)
def test_out_under_a_file_is_refused_and_nothing_is_created(tmp_path, no_work, command):
    (tmp_path / "plain").write_text("x")
    res = _run(["reproduce", command, "--out", tmp_path / "plain" / "run", "--quiet"])
    _one_line_error(res, "out:", "cannot be created", "plain")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plain"]


BAD_VALUES = [
    ("table-4.4", ["--n-trials", "0"], "n_trials", "0"),
    ("table-4.4", ["--n-labelled", "40"], "n_labelled", "40"),
    ("table-4.4", ["--columns", "Oracle"], "columns", "Oracle"),
    ("table-4.4", ["--init", "magic"], "init", "magic"),
    ("table-4.4", ["--tol", "-1"], "tol", "-1"),
    ("table-4.2", ["--truncation", "0"], "truncation", "0"),
    ("table-4.2", ["--columns", "Sup"], "columns", "Sup"),
    ("table-4.3", ["--alpha", "-2"], "alpha", "-2"),
    ("table-5.1", ["--size", "huge"], "size", "huge"),
    ("table-5.1", ["--approaches", "Oracle"], "approaches", "Oracle"),
    ("table-5.2", ["--episodes", "0"], "episodes", "0"),
    ("table-5.2", ["--budget", "0"], "budget", "max_trials"),
    ("table-6.1", ["--participants", "0"], "participants", "0"),
    ("table-6.1", ["--workers", "-1"], "workers", "-1"),
]


@pytest.mark.parametrize("command,args,name,value", BAD_VALUES)
def test_bad_values_name_the_option_and_write_nothing(tmp_path, no_work, command, args, name,
                                                      value):
    out = tmp_path / "out"
    res = _run(["reproduce", command, *args, "--out", out, "--quiet"])
    typed = "--" + name.replace("_", "-")  # an option is named as the user typed it
    _one_line_error(res, f"{typed}: " if typed in args else name, value)
    assert not out.exists()


@pytest.mark.parametrize("command", COMMANDS)
def test_options_typer_cannot_parse_are_one_line(tmp_path, command):
    res = _run(["reproduce", command, "--seed", "abc", "--out", tmp_path / "o"])
    _one_line_error(res, "--seed", "abc")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("args,needles", [
    (["bogus"], ("No such command", "bogus")),
    (["reproduce", "table-9.9"], ("No such command", "table-9.9")),
    (["reproduce", "table-4.4", "--frobnicate"], ("No such option", "--frobnicate")),
    (["reproduce", "table-4.4", "--n-trials"], ("--n-trials", "requires an argument")),
    (["--nope"], ("No such option", "--nope")),
])
def test_unknown_commands_and_options_are_one_line(args, needles):
    _one_line_error(_run(args), *needles)


def test_demo_errors_are_one_line(monkeypatch):
    import adacorl.demo

    def bad(*a):
        raise InvalidDataError("traces.parquet: column 's' is missing\n(columns: ['q'])")

    monkeypatch.setattr(adacorl.demo, "run_demo", bad)
    line = _one_line_error(_run(["demo"]), "traces.parquet", "column 's'")
    assert line.endswith("(columns: ['q'])")


def test_demo_os_error_is_one_line_exit_1(monkeypatch):
    import adacorl.demo

    def full(*a):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(adacorl.demo, "run_demo", full)
    _one_line_error(_run(["demo"]), "No space left", code=1)


def test_ctrl_c_exits_130_without_a_traceback(monkeypatch):
    import adacorl.demo

    def interrupted(*a):
        raise KeyboardInterrupt

    monkeypatch.setattr(adacorl.demo, "run_demo", interrupted)
    res = _run(["demo"])
    assert res.exit_code == 130 and "Traceback" not in res.output


def test_a_real_process_prints_one_line_and_exits_2(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "adacorl.cli", "reproduce", "table-4.4", "--n-trials", "-3",
         "--out", str(tmp_path / "o"), "--quiet"],
        capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip().splitlines() == ["error: --n-trials: must be >= 1, got -3"]
    assert proc.stdout == "" and not (tmp_path / "o").exists()
    version = subprocess.run([sys.executable, "-m", "adacorl.cli", "--version"],
                             capture_output=True, text=True, timeout=120)
    assert version.returncode == 0 and version.stdout.strip() == f"adacorl {__version__}"


def test_a_good_run_still_writes_its_results(tmp_path):
    out = tmp_path / "res"
    res = _run(["reproduce", "table-4.4", "--n-trials", "1", "--n-train", "4", "--n-test", "2",
                "--n-labelled", "1", "--max-iter", "2", "--out", out, "--quiet"])
    assert res.exit_code == 0, res.output
    assert res.stderr == ""
    assert sorted(p.name for p in out.iterdir()) == ["table-4.4.csv", "table-4.4.json",
                                                     "trials.csv"]


def test_ctrl_c_says_a_rerun_resumes(monkeypatch, tmp_path):
    import importlib

    wl = importlib.import_module("adacorl.workflows.learn")

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(wl, "learn", interrupted)
    res = _run(["learn", str(tmp_path / "t.csv"), "-K", "2", "-o", str(tmp_path / "r")])
    assert res.exit_code == 130 and "Traceback" not in res.output
    assert "run the same command again to resume" in res.output


def test_errors_name_the_option_as_typed_on_every_command(tmp_path):
    """One rule in the CLI group: a Python argument's name at the head of an error becomes
    the option the user typed (``n_trials:`` -> ``--n-trials:``), whichever command ran;
    an argument that is no option of that command keeps its name."""
    from typer.testing import CliRunner

    from adacorl.cli import app

    run = CliRunner()
    cases = [
        (["reproduce", "table-4.2", "--n-trials", "0", "--out", str(tmp_path / "a")],
         "error: --n-trials: "),
        (["simulate", "--task", "shared_workspace_small", "--episodes", "0",
          "-o", str(tmp_path / "b")], "error: --episodes: "),
        (["reproduce", "table-6.1", "--participants", "0", "--out", str(tmp_path / "c")],
         "error: --participants: "),
    ]
    for words, head in cases:
        res = run.invoke(app, words)
        assert res.exit_code == 2, (words, res.output)
        assert res.output.startswith(head) and res.output.count("\n") == 1, res.output
    res = run.invoke(app, ["export-pomdp", "no_such_model", "--out", str(tmp_path / "m.pomdp")])
    assert res.exit_code == 2 and res.output.startswith("error: model: "), res.output
