"""The recipes of docs/architecture.md ("Where to add"), each followed once with a toy
addition: the toy must work through the public path the recipe names, with nothing else
edited."""

from __future__ import annotations

from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from adacorl.errors import InvalidConfigError


# --- a CLI command ------------------------------------------------------------------------
@pytest.fixture()
def toy_command():
    """The recipe's command, registered on ``cli._app.app`` and taken off afterwards."""
    from adacorl._io import check_output_dir
    from adacorl.cli._app import app

    def toy(n: int = typer.Option(..., "--n", help="how many"),
            out: Path = typer.Option(Path("toy-out"), "--out")) -> None:
        """A toy command: checks its options and its folder, then writes n lines."""
        if n < 1:
            raise InvalidConfigError(f"--n: must be at least 1, got {n}")
        check_output_dir(out, "out")
        out.mkdir(parents=True, exist_ok=True)
        (out / "toy.txt").write_text("x\n" * n)

    before = list(app.registered_commands)
    app.command(name="toy")(toy)
    yield app
    app.registered_commands[:] = before


def test_a_new_cli_command_is_listed_runs_and_reports_errors_in_one_line(toy_command,
                                                                          tmp_path):
    from adacorl.cli import app  # the package's app is the one commands register on

    assert app is toy_command
    runner = CliRunner()
    assert "toy" in runner.invoke(app, ["--help"]).output
    ok = runner.invoke(app, ["toy", "--n", "3", "--out", str(tmp_path / "o")])
    assert ok.exit_code == 0, ok.output
    assert (tmp_path / "o" / "toy.txt").read_text() == "x\nx\nx\n"
    bad = runner.invoke(app, ["toy", "--n", "0", "--out", str(tmp_path / "p")])
    assert bad.exit_code == 2
    assert bad.stderr.strip() == "error: --n: must be at least 1, got 0"
    assert not (tmp_path / "p").exists()
    unparsed = runner.invoke(app, ["toy", "--n", "many"])
    assert unparsed.exit_code == 2 and unparsed.stderr.startswith("error: ")
    assert "Traceback" not in unparsed.output


def test_the_toy_command_is_gone_after_its_test():
    from adacorl.cli import app

    assert "toy" not in CliRunner().invoke(app, ["--help"]).output


# --- a constraint kind ----------------------------------------------------------------------
def test_a_new_constraint_kind_is_one_entry_of_kinds(monkeypatch):
    """The toy kind ``theta_i <= b * theta_j`` (an inequality ratio): registered in
    ``KINDS``, it is read, shown, compiled and imposed by CVI's row solver."""
    import numpy as np

    from adacorl.amm import constraints as C
    from adacorl.amm.cvi.fast import solve_rows

    def linear(i, j, b, n):
        c = np.zeros(n)
        c[j] += b
        c[i] -= 1.0
        return False, c

    toy = C.ConstraintKind("C5", True, lambda i, j, b: f"theta[{i}] <= {b} * theta[{j}]",
                           linear, C.KINDS["ratio"].check_b)
    monkeypatch.setitem(C.KINDS, "at_most_ratio", toy)
    c = C.Constraint.from_dict({"kind": "at_most_ratio", "param": "pi", "i": 0, "j": 1,
                                "b": 0.5, "x": 0, "s": 0})
    assert repr(c) == "C5 pi[x=0, s=0]: theta[0] <= 0.5 * theta[1]"
    with pytest.raises(InvalidConfigError, match=r"j: a ratio"):
        C.Constraint(kind="at_most_ratio", param="pi", i=0, b=0.5)
    (group,) = C.ConstraintSet([c]).compile(2, 1, 3).groups["pi"]
    assert group.A_eq.shape == (0, 3)
    np.testing.assert_array_equal(group.A_in, [[-1.0, 0.5, 0.0]])
    # The evidence favours action 0; the constraint caps it at half of action 1.
    e = np.array([[9.0, 2.0, 1.0]])
    lam, converged, _ = solve_rows(e, group.A_eq, group.A_in, np.array([[1.0, 3.0, 1.0]]))
    theta = lam[0] / lam[0].sum()
    assert converged[0] and theta[0] <= 0.5 * theta[1] + 1e-9
    assert theta[0] == pytest.approx(0.5 * theta[1], rel=1e-6)  # it binds
    with pytest.raises(InvalidConfigError, match=r"needs b > 0"):
        C.ConstraintSet([C.Constraint(kind="at_most_ratio", param="pi", i=0, j=1, b=-1.0)]
                        ).compile(2, 1, 3)
