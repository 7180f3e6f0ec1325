"""The Agent Markov Model: model, data, inference kernels, E-step, priors, learners, constraints, CVI."""

from .data import Trace, Trajectories, read_traces
from .model import AgentMarkovModel

# learners
from .learners import AMMLearner, GibbsSampler, StochasticAMMLearner  # noqa: E402
from .learners import write_parquet_stream  # noqa: E402
from .posterior import DirichletPosterior  # noqa: E402

__all__ = ["AgentMarkovModel", "Trajectories", "Trace", "read_traces"]
__all__ += ["AMMLearner", "GibbsSampler", "DirichletPosterior"]

# constraints, partial specifications, CVI
from .constraints import Constraint, ConstraintSet, lower, ratio, upper, value  # noqa: E402
from .cvi import CVIRowSolver  # noqa: E402
from .spec_files import read_spec_file  # noqa: E402
from .specs import PS1, PS2, PS3, PS4, compile_specs, explain  # noqa: E402

__all__ += ["Constraint", "ConstraintSet", "ratio", "value", "upper", "lower", "CVIRowSolver",
            "PS1", "PS2", "PS3", "PS4", "compile_specs", "explain", "read_spec_file"]

# nonparametric iAMM pieces and stochastic VI
from .cvi import SelfTransitionSolver  # noqa: E402

__all__ += ["StochasticAMMLearner", "write_parquet_stream", "SelfTransitionSolver"]
