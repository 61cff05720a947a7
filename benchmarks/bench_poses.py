"""Writing tool poses and 5-axis G-code of a 1M-sample path, beside ``numpy.savetxt`` of the
same numbers, in the same run.

The path: the spiral alpha = 1, theta in [0, 6 pi], on the sphere R = 38.1, with 1,000,000
samples (made once, not timed). Each format is timed whole: from the toolpath to the file's
text (frames, quaternions or joints, and the formatting), against ``numpy.savetxt`` into a
string buffer of the numbers the file holds, already computed, in the same format:

* ``poses`` (CSV): ``x,y,z,qx,qy,qz,qw`` at full precision (``%.17g``), lead 10, tilt 5;
* ``gcode-5axis ac-table``: ``G1 X Y Z A C`` with 4 decimals;
* ``gcode-5axis tool-vector``: ``G1 X Y Z I J K`` with 4 and 6 decimals.

The two are interleaved, ``--repeat`` times (default 5); medians and their ratio are printed.
Goal: within 2x of ``numpy.savetxt``.

    python benchmarks/bench_poses.py [--samples 1000000] [--repeat 5]
"""

from __future__ import annotations

import argparse
import io
import math
import statistics
import time

import numpy as np


def _savetxt(data: np.ndarray, **kwargs) -> str:
    buf = io.StringIO()
    np.savetxt(buf, data, **kwargs)
    return buf.getvalue()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=1_000_000)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()

    from meshmap import make_pattern, make_surface, map_pattern
    from meshmap.export import WRITERS
    from meshmap.export.gcode_5axis import FiveAxisSettings
    from meshmap.machine.kinematics import ac_table_inverse
    from meshmap.machine.poses import PoseSettings, tool_poses

    t0 = time.perf_counter()
    path = map_pattern(make_surface("sphere", {"R": 38.1}), make_pattern("spiral"),
                       (0, 6 * math.pi), samples=args.samples)
    print(f"path: {len(path):,} samples on the sphere R = 38.1, made in"
          f" {time.perf_counter() - t0:.1f} s")
    pose = PoseSettings(lead_deg=10.0, tilt_deg=5.0)
    poses = tool_poses(path, pose)
    joints = ac_table_inverse(poses.positions, poses.tool_vectors, along=path.parameter)
    pose_rows = np.column_stack([poses.positions, poses.quaternions])
    joint_rows = np.column_stack([joints.xyz, np.degrees(joints.a), np.degrees(joints.c)])
    vector_rows = np.column_stack([poses.positions, poses.tool_vectors])
    cases = {
        "poses (CSV)": (
            lambda: WRITERS["poses"].render(path, pose, "poses.csv"),
            lambda: _savetxt(pose_rows, delimiter=",", fmt="%.17g")),
        "gcode-5axis ac-table": (
            lambda: WRITERS["gcode-5axis"].render(path, FiveAxisSettings(pose=pose)),
            lambda: _savetxt(joint_rows, fmt="G1 X%.4f Y%.4f Z%.4f A%.4f C%.4f")),
        "gcode-5axis tool-vector": (
            lambda: WRITERS["gcode-5axis"].render(
                path, FiveAxisSettings(kinematics="tool-vector", pose=pose)),
            lambda: _savetxt(vector_rows, fmt="G1 X%.4f Y%.4f Z%.4f I%.6f J%.6f K%.6f")),
    }
    print(f"median of {args.repeat} runs, interleaved")
    print(f"{'file':<26}{'meshmap ms':>12}{'savetxt ms':>12}{'ratio':>8}  goal <= 2")
    for name, (ours, theirs) in cases.items():
        times: dict[str, list[float]] = {"ours": [], "theirs": []}
        for _ in range(args.repeat):
            for key, job in (("ours", ours), ("theirs", theirs)):
                t0 = time.perf_counter()
                job()
                times[key].append(time.perf_counter() - t0)
        a, b = statistics.median(times["ours"]), statistics.median(times["theirs"])
        print(f"{name:<26}{1000 * a:>12.0f}{1000 * b:>12.0f}{a / b:>8.2f}"
              f"  {'ok' if a / b <= 2 else 'MISSED'}")


if __name__ == "__main__":
    main()
