"""The paper's experiment end to end, on data shipped with meshmap.

A scan of the paper's 38.1 mm ball (its upper hemisphere, seen from above) is fitted; the
paper's rose and spiral are placed through the paper's way points on the fitted sphere (the
way points projected onto it, their offsets reported); each path is then ready for the
paper's printer, a Lulzbot TAZ 5. :func:`paper_experiment` does the work; ``meshmap demo``
writes its files (:mod:`meshmap.cli.demo`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

__all__ = ["DEMO_DATA", "Experiment", "paper_experiment"]

#: The folder of the demo's data inside the package: ``hemisphere.xyz`` and the way points.
DEMO_DATA = resources.files("meshmap") / "demo_data"

#: The paper's patterns and their way-point files: (name, pattern, parameters, theta range).
PATTERNS = (
    ("rose", "rose", {}, None, "paper-sphere-rose.csv"),
    ("spiral", "spiral", {"alpha": 1.0, "omega": 1.0}, (0.0, 6 * math.pi),
     "paper-sphere-spiral.csv"),
)


@dataclass(frozen=True)
class Experiment:
    """What :func:`paper_experiment` made.

    Attributes
    ----------
    scan : Path
        The scan that was fitted.
    fit : meshmap.fitting.Fit
        The fit of the scan (a sphere).
    placements : dict of str to Placement
        The rose and the spiral, placed through their way points on the fitted sphere.
    """

    scan: Path
    fit: object
    placements: dict


def paper_experiment(samples: int = 130, seed: int = 0) -> Experiment:
    """Fit the shipped hemisphere scan and place the paper's rose and spiral on it.

    Parameters
    ----------
    samples : int
        Samples of each placed path (the paper printed 130).
    seed : int
        Seed of the fit's subsampling and of the placement's starts.

    Returns
    -------
    Experiment
    """
    from meshmap.fitting import fit, load_points
    from meshmap.patterns import make_pattern
    from meshmap.placement import place
    from meshmap.tables import read_points

    with resources.as_file(DEMO_DATA / "hemisphere.xyz") as scan:
        points = load_points(scan, seed=seed)
    result = fit(points, seed=seed)
    placements = {}
    for name, kind, params, theta, waypoints in PATTERNS:
        with resources.as_file(DEMO_DATA / waypoints) as wp:
            goals = read_points(wp)
        placements[name] = place(make_pattern(kind, params), result.surface, goals,
                                 theta_range=theta, project_waypoints_=True, samples=samples,
                                 seed=seed)
    return Experiment(scan=Path(str(DEMO_DATA / "hemisphere.xyz")), fit=result,
                      placements=placements)
