"""Shared test settings: hypothesis profiles.

``make test`` runs the property suites with a bounded number of examples (profile "ci");
``make fuzz`` runs them with many more (``HYPOTHESIS_PROFILE=fuzz``).
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

settings.register_profile("ci", max_examples=40, deadline=None, derandomize=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("fuzz", max_examples=2000, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
