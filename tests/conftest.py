"""Shared test configuration.

Hypothesis profiles: "dev" (the default), "ci" (derandomized, so a CI run is
reproducible) and "thorough" (at least 10^4 examples per property). Select
one with HYPOTHESIS_PROFILE=ci|thorough; a CI environment (CI set) selects
"ci".

A test that needs a particular number of examples writes
``@settings(max_examples=examples(n))``: ``n`` under "dev" and "ci", at least
``THOROUGH_EXAMPLES`` under "thorough". (A literal ``max_examples=n`` would
override the profile, so "thorough" would change nothing.)
"""

import os
import pathlib
import sys

from hypothesis import HealthCheck, settings

ROOT = pathlib.Path(__file__).resolve().parent.parent
# The repository is the project: import derivations/ and interception/ from it
# whether or not the package is installed.
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

#: The least number of examples per property under the "thorough" profile.
THOROUGH_EXAMPLES = 10_000
PROFILE = os.environ.get("HYPOTHESIS_PROFILE", "ci" if os.environ.get("CI") else "dev")

# No deadline: the first call of a sympy-backed reference is slow (caches),
# and timing belongs in bench/, not in tests.
settings.register_profile("dev", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("ci", parent=settings.get_profile("dev"), derandomize=True, print_blob=True)
settings.register_profile("thorough", parent=settings.get_profile("dev"), max_examples=THOROUGH_EXAMPLES,
                          suppress_health_check=list(HealthCheck))
settings.load_profile(PROFILE)


def examples(n):
    """The example count for a property that needs ``n`` under the default profiles.

    Under the "thorough" profile: ``max(n, THOROUGH_EXAMPLES)``.
    """
    if n < 1:
        raise ValueError(f"n must be an integer >= 1, got {n!r}")
    return max(n, THOROUGH_EXAMPLES) if PROFILE == "thorough" else n
