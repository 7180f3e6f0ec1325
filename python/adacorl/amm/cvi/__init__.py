"""Constrained variational inference (CVI, thesis Sec. 4.7.2, Eq. 4.34).

* :mod:`.problem` -- the row problem, once: objective, gradient, violation, LP start, KKT check;
* :mod:`.fast` -- the fast solver (vectorised active-set Newton over many rows);
* :mod:`.slsqp` -- scipy SLSQP on one row, the reference and checked fallback;
* :mod:`.solver` -- :class:`CVIRowSolver`, the global step's row solver built from a
  :class:`~adacorl.amm.constraints.ConstraintSet`;
* :mod:`.self_transition` -- :class:`SelfTransitionSolver`, the "no latent switch here"
  input of Tables 4.2/4.3.
"""

from .problem import (FEAS_TOL, SUM_MAX, check_feasible, kkt_residual,
                      kkt_residual_rows, lp_center, row_gradient, row_objective,
                      trigamma_tetragamma, violation)
from .self_transition import SelfTransitionSolver, self_transition_constraints
from .slsqp import RowSolution, solve_row
from .solver import CallStats, CVIRowSolver

__all__ = [
    "FEAS_TOL", "SUM_MAX", "check_feasible", "kkt_residual", "kkt_residual_rows",
    "lp_center", "row_gradient", "row_objective", "trigamma_tetragamma", "violation",
    "SelfTransitionSolver", "self_transition_constraints", "RowSolution", "solve_row",
    "CallStats", "CVIRowSolver",
]
