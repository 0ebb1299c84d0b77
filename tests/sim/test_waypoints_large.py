"""A long waypoint flight: its contouring errors in memory that does not grow per point.

``simulate --scenario waypoints`` with 5,000 rows 0.1 s apart (a 500 s flight) once took
over 150 s and 1.77 GB and was still growing: the contouring errors against the
time-parameterised reference curve held every point's candidate intervals at once and
evaluated every waypoint polynomial (position, velocity, acceleration, yaw) for each of
position, velocity and acceleration. They now run on blocks of points, evaluate only what
they read, and rule out intervals that cannot be nearer (a speed bound); the time ratio to
a figure-eight of the same duration is ``benchmarks/waypoints.py``'s (no timing here).
"""

from __future__ import annotations

import math
import tracemalloc

import numpy as np
import pytest

from dnnmrft_cli.sim import contouring
from dnnmrft_cli.sim.metrics import contouring_errors
from dnnmrft_cli.sim.waypoints import Waypoints

STEP_S = 0.1
ROWS = 5000


def _mission(rows: int = ROWS) -> Waypoints:
    """A 500 s path that never repeats: a slow drift in x, a 20 s swing in y."""
    t = np.arange(rows) * STEP_S
    w = 2.0 * math.pi / 20.0
    xyz = np.column_stack([0.02 * t, 0.75 * (1.0 - np.cos(w * t)), np.ones_like(t)])
    return Waypoints(tuple(t), tuple(map(tuple, xyz)))


def _flown(path: Waypoints, n: int) -> np.ndarray:
    """``n`` points along the path, each off it by up to 5 mm (as a flight, 500 Hz)."""
    t = np.linspace(0.0, path.duration_s, n)
    off = np.random.default_rng(3).uniform(-0.005, 0.005, (n, 3))
    return path.sample(t).p + off


def _peak_bytes(q, curve) -> int:
    tracemalloc.start()
    try:
        contouring_errors(q, curve, axes=(0, 1))
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_the_memory_of_the_contouring_errors_does_not_grow_per_point():
    """Four times the points: the peak grows by the points' own arrays, not their work.

    The peak of 25,000 points is the blocks' working set (about 30 MB, set by
    ``_INTERVALS_PER_BLOCK``); 100,000 points add their result and projected arrays
    (about 40 bytes each), where holding every point's 16 candidate intervals took
    kilobytes per point.
    """
    curve = _mission().curve()
    small, large = _flown(_mission(), 25_000), _flown(_mission(), 100_000)
    grown = _peak_bytes(large, curve) - _peak_bytes(small, curve)
    per_point = grown / (large.shape[0] - small.shape[0])
    assert per_point <= 256, f"{per_point:.0f} bytes per extra point"


def test_pruned_intervals_change_no_distance(monkeypatch):
    """The speed bound only skips work: the same distances and parameters without it."""
    path = _mission(400)  # 40 s
    curve = path.curve()
    q = _flown(path, 4000)
    pruned = contouring_errors(q, curve, axes=(0, 1))
    monkeypatch.setattr(type(curve), "speed_bounds", None, raising=False)
    assert getattr(curve, "speed_bounds", None) is None
    full = contouring_errors(q, curve, axes=(0, 1))
    np.testing.assert_array_equal(pruned[0], full[0])
    np.testing.assert_array_equal(pruned[1], full[1])


def test_the_blocks_give_the_distances_of_one_block(monkeypatch):
    """Blocks of points are independent: one block or many, the same result."""
    path = _mission(400)
    curve = path.curve()
    q = _flown(path, 3000)
    blocked = contouring_errors(q, curve, axes=(0, 1))
    monkeypatch.setattr(contouring, "_INTERVALS_PER_BLOCK", 1 << 30)
    whole = contouring_errors(q, curve, axes=(0, 1))
    np.testing.assert_array_equal(blocked[0], whole[0])
    np.testing.assert_array_equal(blocked[1], whole[1])


@pytest.mark.slow
def test_a_500_s_waypoint_flight_stays_within_the_memory_of_a_figure_eight(tmp_path):
    """The issue's case, whole: 5,000 rows 0.1 s apart, peak traced memory within 2x of
    a figure-eight of the same duration (both flown here, the kernel loaded first)."""
    from dnnmrft_cli.sim.simulate import simulate

    path = _mission()
    csv = tmp_path / "w.csv"
    rows = ["t,x,y,z"] + [f"{t!r},{p[0]!r},{p[1]!r},{p[2]!r}"
                          for t, p in zip(path.times, path.positions, strict=True)]  # fmt: skip
    csv.write_text("\n".join(rows) + "\n")
    simulate("hover", duration_s=2.0)

    def peak(*args, **kwargs) -> int:
        tracemalloc.start()
        try:
            result = simulate(*args, **kwargs)
            assert result.status == "ok"
            return tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()

    waypoints = peak("waypoints", waypoints=str(csv))
    figure_eight = peak("figure8", lap_s=path.duration_s / 50, laps=50)
    assert waypoints <= 2 * figure_eight, (waypoints, figure_eight)
