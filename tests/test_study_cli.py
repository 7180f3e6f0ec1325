"""`adacorl study ...` on bad input: one line naming the option and the value, exit 2."""

from __future__ import annotations

import subprocess
import sys

import pytest

from _study_helpers import tiny_toml


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "adacorl.cli", "study", *args],
                          capture_output=True, text=True, timeout=120)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    return tiny_toml(tmp_path_factory.mktemp("cli") / "s.toml")


def test_missing_study_file(tmp_path):
    r = _run("export", str(tmp_path / "nope.toml"))
    assert r.returncode == 2 and r.stderr.startswith("error: STUDY: no study file")
    assert "Traceback" not in r.stderr


def test_bad_study_field(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('[study]\ntask = "garden"\n[[conditions]]\nname = "A"\n')
    r = _run("analyze", str(p))
    assert r.returncode == 2 and "study.task" in r.stderr and "'garden'" in r.stderr


def test_bad_port(study):
    r = _run("serve", study, "--port", "0")
    assert r.returncode == 2 and "--port" in r.stderr and "0" in r.stderr


def test_bad_capacity(study):
    r = _run("serve", study, "--capacity", "0")
    assert r.returncode == 2 and "--capacity" in r.stderr


def test_unreachable_postgres(study):
    r = _run("export", study, "--db", "postgresql://nobody@127.0.0.1:1/none")
    assert r.returncode == 2 and r.stderr.startswith("error: --db: cannot open")


def test_export_and_analyze_of_an_empty_study(study, tmp_path):
    db = str(tmp_path / "db.sqlite")
    r = _run("export", study, "--db", db, "-o", str(tmp_path / "exp"))
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "exp" / "responses.csv").read_text().startswith("participant,")
    r = _run("analyze", study, "--db", db, "-o", str(tmp_path / "an"))
    assert r.returncode == 0, r.stderr
    assert "0 participants" in r.stdout and (tmp_path / "an" / "analysis.html").is_file()
