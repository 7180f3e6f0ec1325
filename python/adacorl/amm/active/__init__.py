"""Active hybrid learning: which traces or segments to label next, and which high-level
specifications (PS1, PS3) to confirm (thesis Sec. 4.10, "Future Directions").

* :mod:`.marginals` -- ``gamma`` and ``xi`` of the fitted ``q(x)``, and per-step entropies;
* :mod:`.units` -- traces or segments as the units a person labels;
* :mod:`.acquisitions` -- posterior entropy, expected information gain on ``T_x``,
  information density (pure functions over arrays);
* :mod:`.batch` -- greedy batch selection that discounts redundant picks;
* :mod:`.suggest` -- :func:`suggest`, behind ``AMMLearner.suggest``;
* :mod:`.spec_suggest` -- candidate PS1 / PS3 statements the posterior supports or
  contradicts, ranked by how much confirming each would change the fit;
* :mod:`.spec_io` -- accepted statements written into a spec file.

docs/active_learning.md describes the acquisitions and the labelling curves.
"""

from .acquisitions import ACQUISITIONS
from .suggest import Suggestion, suggest
from .units import UNITS

__all__ = ["ACQUISITIONS", "UNITS", "Suggestion", "suggest"]
