import numpy as np
import pytest

# Helper modules the tests import (tests/ is on the path); they hold no doctests, and
# collecting them as doctest modules would import them a second time under another name.
collect_ignore = ["curve_distance.py", "meshes.py", "quiet_place.py", "recentred.py",
                  "triangulated.py"]


@pytest.fixture
def rng():
    return np.random.default_rng(20261214)
