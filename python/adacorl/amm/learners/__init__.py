"""The AMM learners: one base (:mod:`.base`, the ``fit`` template) and its variants.

* :class:`AMMLearner` (:mod:`.variational`) -- mean-field VI (Alg. 4.1) for the Bayesian AMM
  and, with ``truncation=K``, the iAMM (HDP prior, merge moves in :mod:`.merge`);
* :class:`StochasticAMMLearner` (:mod:`.stochastic`) -- stochastic VI over minibatches;
* :class:`GibbsSampler` (:mod:`.gibbs`) -- blocked Gibbs with FFBS (Alg. 4.2).
"""

from .base import ELBO_RTOL, BaseLearner, FitSetup
from .gibbs import GibbsSampler, run_chain, sample_dirichlet_rows
from .stochastic import MinibatchSource, StochasticAMMLearner, step_sizes, write_parquet_stream
from .variational import AMMLearner

__all__ = ["ELBO_RTOL", "BaseLearner", "FitSetup", "GibbsSampler", "run_chain",
           "sample_dirichlet_rows", "MinibatchSource", "StochasticAMMLearner", "step_sizes",
           "write_parquet_stream", "AMMLearner"]
