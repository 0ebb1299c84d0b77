from __future__ import annotations

import numpy as np
import pytest

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.sim.curve import GeronoCurve, PointCurve, PolylineCurve
from dnnmrft_cli.sim.min_snap import min_snap
from dnnmrft_cli.sim.trajectories import (
    FigureEight,
    Hover,
    Reference,
    Steps,
    TimeCurve,
    Waypoints,
    dense_sample,
    parse_size,
    peaks,
)

EPS = float(np.finfo(float).eps)


def _check_derivatives(trajectory, t, h=1e-5, rtol=1e-6):
    """v and a against central differences of p and v (exact derivatives are analytic)."""
    ref = trajectory.sample(t)
    plus, minus = trajectory.sample(t + h), trajectory.sample(t - h)
    v_num = (plus.p - minus.p) / (2 * h)
    a_num = (plus.v - minus.v) / (2 * h)
    a_num2 = (plus.p - 2 * ref.p + minus.p) / h**2
    v_scale = max(np.max(np.abs(ref.v)), 1e-12)
    a_scale = max(np.max(np.abs(ref.a)), 1e-12)
    np.testing.assert_allclose(ref.v, v_num, rtol=0, atol=rtol * v_scale)
    np.testing.assert_allclose(ref.a, a_num, rtol=0, atol=rtol * a_scale)
    np.testing.assert_allclose(ref.a, a_num2, rtol=0, atol=1e-3 * a_scale)  # cancellation


def _knot_rounding(times, values) -> float:
    """64 eps of the largest sum of term sizes of the minimum-snap pieces through ``values``
    (the trajectory's own, rebuilt): the rounding of a piece's value at its end, where its
    8 terms add up; at the start of a piece the value is its first coefficient, exactly."""
    pp = min_snap(np.asarray(times, dtype=float), np.asarray(values, dtype=float))
    return 64 * EPS * float(np.max(np.abs(pp.coefficients).sum(axis=1)))


def _assert_at_rest(trajectory, t, position):
    """At rest at ``position`` at the times ``t``, to the rounding of the trajectory's own
    size: 1e4 eps of its largest coordinate, speed and acceleration. Its pieces' terms
    cancel to zero there (a min-snap end derivative comes out at up to 200 eps of the
    derivative's peak, depending on the BLAS kernel); a trajectory that never moves is
    at rest exactly."""
    ref: Reference = trajectory.sample(np.asarray(t, dtype=float))
    speed, acceleration = peaks(dense_sample(trajectory))
    size = max(1.0, float(np.max(np.abs(position))))
    tol = 1e4 * np.finfo(float).eps
    expected = np.broadcast_to(position, ref.p.shape)
    np.testing.assert_allclose(ref.p, expected, rtol=0, atol=tol * size)
    np.testing.assert_allclose(ref.v, 0.0, rtol=0, atol=tol * speed)
    np.testing.assert_allclose(ref.a, 0.0, rtol=0, atol=tol * acceleration)


# --- figure-eight -------------------------------------------------------------------------


def test_figure_eight_starts_and_ends_at_rest_at_its_start_position():
    fig = FigureEight()
    assert fig.duration_s == 8.0
    assert fig.start_position == pytest.approx((0.0, 1.5, 1.0))  # long axis y, Eq. TrajGen
    _assert_at_rest(fig, np.array([0.0, 8.0]), fig.start_position)
    # Outside the run the reference holds the start/end point at rest.
    _assert_at_rest(fig, np.array([-3.0, -1e-3, 8.001, 50.0]), fig.start_position)
    ref = fig.sample(np.array([0.0]))
    assert ref.t.shape == (1,)
    assert ref.p.shape == (1, 3)
    assert ref.yaw.shape == (1,)
    np.testing.assert_array_equal(fig.sample(np.linspace(0, 8, 9)).yaw, 0.0)


def test_figure_eight_lies_on_its_curve_and_on_the_lemniscate():
    fig = FigureEight(length=3.0, width=1.5, centre=(0.5, -0.2, 1.2))
    curve = fig.curve()
    assert isinstance(curve, GeronoCurve)
    t = np.linspace(-1.0, 9.0, 401)
    ref = fig.sample(t)
    # The sample and the curve evaluate the same GeronoCurve at the same phase: bit for bit.
    np.testing.assert_array_equal(ref.p, curve.point(fig.phase(t)))
    # Implicit Gerono equation: Y^2 = 4 X^2 (1 - X^2), X = cos(sigma), Y = sin(2 sigma).
    x_long = (ref.p[:, 1] + 0.2) / 1.5
    y_short = (ref.p[:, 0] - 0.5) / 0.75
    # The coordinates' rounding (eps of their size, in short half-axes) through the
    # equation's slope in X and Y (at most 8): 32 eps of that size.
    atol = 32 * EPS * np.abs(ref.p[:, :2]).max() / 0.75
    np.testing.assert_allclose(y_short**2, 4 * x_long**2 * (1 - x_long**2), rtol=0, atol=atol)
    np.testing.assert_allclose(ref.p[:, 2], 1.2)


def test_figure_eight_phase_is_min_snap_through_the_laps():
    fig = FigureEight(lap_s=5.0, laps=2)
    assert fig.duration_s == 10.0
    np.testing.assert_allclose(fig.phase(np.array([0.0, 5.0, 10.0])), [0.0, 2 * np.pi, 4 * np.pi])
    # The phase there is 2 pi as a double; its rounding (eps of 2 pi) moves the point by the
    # curve's slope, at most max(length / 2, width) per radian.
    atol = 8 * EPS * 2 * np.pi * max(fig.length / 2, fig.width)
    np.testing.assert_allclose(
        fig.sample(np.array([5.0])).p[0], fig.start_position, rtol=0, atol=atol
    )
    assert fig.sample(np.array([5.0])).v[0, 0] != 0.0  # passes through, does not stop
    t = np.linspace(0.0, 10.0, 2001)
    assert np.all(fig.phase(t, 1) >= -1e-9)  # never runs backwards
    # One lap: the classic rest-to-rest closed form.
    one = FigureEight(lap_s=8.0)
    s = t[t <= 8.0] / 8.0
    closed = 2 * np.pi * (35 * s**4 - 84 * s**5 + 70 * s**6 - 20 * s**7)
    # Both sum terms that cancel: 64 eps of their sizes' sum, 2 pi (35 + 84 + 70 + 20) at s = 1.
    atol = 64 * EPS * 2 * np.pi * (35 + 84 + 70 + 20)
    np.testing.assert_allclose(one.phase(t[t <= 8.0]), closed, rtol=0, atol=atol)


@pytest.mark.parametrize(
    "fig", [FigureEight(), FigureEight(1.5, 0.75, plane="yz"), FigureEight(laps=2)]
)
def test_figure_eight_velocity_and_acceleration_match_numerical_differentiation(fig):
    t = np.linspace(0.01, fig.duration_s - 0.01, 301)
    _check_derivatives(fig, t)


def test_yz_figure_eight_puts_the_short_axis_on_z():
    fig = FigureEight(length=1.5, width=0.75, plane="yz", centre=(0.3, 0.0, 1.5))
    ref = dense_sample(fig, 1e-3)
    np.testing.assert_allclose(ref.p[:, 0], 0.3)
    np.testing.assert_allclose(ref.v[:, 0], 0.0)
    assert np.ptp(ref.p[:, 1]) == pytest.approx(1.5, rel=1e-6)  # long axis y
    assert np.ptp(ref.p[:, 2]) == pytest.approx(0.75, rel=1e-6)  # short axis z
    assert fig.start_position == pytest.approx((0.3, 0.75, 1.5))


def test_peak_speed_and_acceleration_of_the_seed_figure_eights():
    # Measured (1 ms sample): the seed's 3 x 1.5 m figure-eight in 8 s peaks at 3.08 m/s and
    # 8.76 m/s^2 (cf. the ~3.2 m/s of the comparable 4 x 2 m flight the seed cites).
    fig = FigureEight(3.0, 1.5, lap_s=8.0)
    assert fig.peak_speed() == pytest.approx(3.0795, abs=1e-3)
    assert fig.peak_acceleration() == pytest.approx(8.763, abs=1e-2)
    # The 1.5 x 0.75 m y-z one in 8 s is the same shape at half the size: 1.54 m/s, 4.38 m/s^2.
    small = FigureEight(1.5, 0.75, lap_s=8.0, plane="yz")
    assert small.peak_speed() == pytest.approx(fig.peak_speed() / 2, rel=1e-9)
    assert small.peak_acceleration() == pytest.approx(fig.peak_acceleration() / 2, rel=1e-9)
    assert peaks(dense_sample(fig)) == (fig.peak_speed(), fig.peak_acceleration())


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"length": 0.0}, "length"),
        ({"width": -1.0}, "width"),
        ({"length": float("nan")}, "length"),
        ({"lap_s": 0.0}, "lap time"),
        ({"laps": 0}, "laps"),
        ({"laps": 1.5}, "laps"),
        ({"laps": True}, "laps"),
        ({"plane": "xz"}, "plane"),
        ({"centre": (0.0, 1.0)}, "centre"),
    ],
)
def test_figure_eight_validation(kwargs, match):
    with pytest.raises(SpecError, match=match):
        FigureEight(**kwargs)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("3x1.5", (3.0, 1.5)),
        (" 1.5 X 0.75 m", (1.5, 0.75)),
        ("4×2", (4.0, 2.0)),
        ("2*1", (2.0, 1.0)),
    ],
)
def test_parse_size(text, expected):
    assert parse_size(text) == expected


@pytest.mark.parametrize(
    "text", ["", "3", "3x", "x1.5", "ax1", "-1x2", "0x1", "3x1.5x2", "infx1", "3 1.5"]
)
def test_parse_size_rejects_bad_text(text):
    with pytest.raises(SpecError, match="figure-eight size"):
        parse_size(text)


# --- hover and steps ----------------------------------------------------------------------


def test_hover_is_constant():
    hover = Hover(position=(1.0, 2.0, 3.0), duration_s=5.0)
    assert hover.start_position == (1.0, 2.0, 3.0)
    _assert_at_rest(hover, np.linspace(-1.0, 6.0, 8), (1.0, 2.0, 3.0))
    curve = hover.curve()
    assert isinstance(curve, PointCurve)
    assert curve.position == (1.0, 2.0, 3.0)
    assert peaks(dense_sample(hover)) == (0.0, 0.0)
    with pytest.raises(SpecError, match="duration"):
        Hover(duration_s=0.0)


def test_steps_default_schedule():
    steps = Steps()
    assert steps.duration_s == 14.0
    assert steps.start_position == (0.0, 0.0, 1.0)
    t = np.array([-1.0, 0.0, 1.999, 2.0, 5.0, 6.0, 9.9, 10.0, 14.0, 20.0])
    ref = steps.sample(t)
    expected = np.array(
        [[0, 0, 1], [0, 0, 1], [0, 0, 1], [1, 0, 1], [1, 0, 1], [1, 1, 1], [1, 1, 1]]
        + [[1, 1, 1.5]] * 3,
        dtype=float,
    )
    np.testing.assert_array_equal(ref.p, expected)
    np.testing.assert_array_equal(ref.v, 0.0)
    np.testing.assert_array_equal(ref.a, 0.0)
    np.testing.assert_array_equal(ref.yaw, 0.0)
    curve = steps.curve()
    assert isinstance(curve, PolylineCurve)
    np.testing.assert_array_equal(curve.vertices, [[0, 0, 1], [1, 0, 1], [1, 1, 1], [1, 1, 1.5]])


def test_steps_without_steps_is_a_point():
    steps = Steps(start=(1.0, 1.0, 1.0), steps=(), duration_s=3.0)
    assert isinstance(steps.curve(), PointCurve)
    _assert_at_rest(steps, np.linspace(0.0, 3.0, 4), (1.0, 1.0, 1.0))


@pytest.mark.parametrize(
    ("steps", "match"),
    [
        (((3.0, (1, 0, 0)), (2.0, (0, 1, 0))), "increasing"),
        (((3.0, (1, 0, 0)), (3.0, (0, 1, 0))), "increasing"),
        (((15.0, (1, 0, 0)),), "outside"),
        (((-1.0, (1, 0, 0)),), "outside"),
        (((1.0, (1, 0)),), "offset"),
        ((("soon", (1, 0, 0)),), "each step"),
    ],
)
def test_steps_validation(steps, match):
    with pytest.raises(SpecError, match=match):
        Steps(steps=steps)


# --- waypoints ----------------------------------------------------------------------------

TIMES = (0.0, 2.0, 3.5, 6.0)
POSITIONS = ((0.0, 0.0, 1.0), (1.0, 0.5, 1.2), (1.5, -0.5, 1.0), (0.0, 0.0, 1.0))


def test_waypoints_pass_through_and_rest_at_ends():
    wp = Waypoints(TIMES, POSITIONS)
    assert wp.duration_s == 6.0
    assert wp.start_position == (0.0, 0.0, 1.0)
    ref = wp.sample(np.asarray(TIMES))
    positions = np.asarray(POSITIONS)
    atol = max(_knot_rounding(TIMES, positions[:, k]) for k in range(3))
    np.testing.assert_allclose(ref.p, POSITIONS, rtol=0, atol=atol)
    np.testing.assert_array_equal(ref.yaw, 0.0)
    _assert_at_rest(wp, np.array([-1.0, 0.0]), POSITIONS[0])
    _assert_at_rest(wp, np.array([6.0, 9.0]), POSITIONS[-1])
    _check_derivatives(wp, np.linspace(0.01, 5.99, 200))
    assert np.max(np.abs(ref.v[1:3])) > 0.1  # does not stop at interior waypoints


def test_waypoints_yaw_and_late_start():
    yaws = (3.0, -3.0, 0.0, 1.0)  # 3.0 -> -3.0 is unwrapped to 3.0 -> 2 pi - 3.0
    wp = Waypoints((1.0, 2.0, 3.5, 6.0), POSITIONS, yaws=yaws)
    ref = wp.sample(np.array([0.0, 1.0, 2.0, 3.5, 6.0]))
    expected = [3.0, 3.0, 2 * np.pi - 3.0, 2 * np.pi, 2 * np.pi + 1.0]
    # numpy.unwrap's rounding of 2 pi - 3, 2 pi, 2 pi + 1 (eps of their size) is inside the
    # rounding of the pieces' terms, which are at least as large.
    atol = _knot_rounding((1.0, 2.0, 3.5, 6.0), np.unwrap(yaws))
    np.testing.assert_allclose(ref.yaw, expected, rtol=0, atol=atol)
    _assert_at_rest(wp, np.array([0.0, 0.5, 1.0]), POSITIONS[0])  # holds until 1 s


def test_waypoints_curve_is_time_parameterised():
    wp = Waypoints(TIMES, POSITIONS)
    curve = wp.curve()
    assert isinstance(curve, TimeCurve)
    assert (curve.u_min, curve.u_max, curve.closed) == (0.0, 6.0, False)
    u = np.linspace(0.0, 6.0, 13)
    ref = wp.sample(u)
    # The curve evaluates the axes together (a dot product with the powers of s, where
    # sample runs Horner's rule): equal to the rounding of the terms each value sums.
    durations = np.diff(TIMES)
    for order, (got, want) in enumerate(
        [(curve.point(u), ref.p), (curve.d1(u), ref.v), (curve.d2(u), ref.a)]
    ):
        terms = max(
            float(np.max(np.abs(axis._derivative_coefficients(order)).sum(axis=1) / durations**order))
            for axis in wp._axes
        )
        np.testing.assert_allclose(got, want, rtol=0, atol=16 * EPS * terms)
    p, v, a = curve.derivatives(u)  # all three at once, as the contouring errors read them
    np.testing.assert_array_equal(p, curve.point(u))
    np.testing.assert_array_equal(v, curve.d1(u))
    np.testing.assert_array_equal(a, curve.d2(u))
    np.testing.assert_array_equal(curve.point_on(u, (0, 2)), curve.point(u)[:, [0, 2]])


def test_waypoint_speed_bounds_hold_over_each_interval():
    """The bound the contouring errors prune with is above the speed everywhere between."""
    wp = Waypoints(TIMES, POSITIONS)
    u = np.linspace(-0.5, 6.5, 23)  # intervals across knots and beyond both ends
    bounds = wp.speed_bounds(u, (0, 1))
    fine = np.linspace(u[:-1], u[1:], 200, axis=1)  # (22, 200): each interval finely
    speed = np.linalg.norm(wp.sample(fine.ravel()).v[:, :2], axis=1).reshape(fine.shape)
    assert np.all(speed.max(axis=1) <= bounds)
    assert np.all(np.isfinite(bounds))


@pytest.mark.parametrize(
    ("times", "positions", "yaws", "match"),
    [
        ((0.0,), POSITIONS[:1], None, "at least two"),
        ((0.0, 2.0, 2.0, 6.0), POSITIONS, None, "strictly increasing"),
        ((-1.0, 2.0, 3.5, 6.0), POSITIONS, None, "after 0"),
        (TIMES, POSITIONS[:3], None, "positions"),
        (TIMES, ((0, 0), *POSITIONS[1:]), None, "waypoint 1 position"),
        (TIMES, POSITIONS, (0.0, 1.0), "yaws"),
        ((0.0, 1.0, float("nan"), 3.0), POSITIONS, None, "finite"),
    ],
)
def test_waypoints_validation(times, positions, yaws, match):
    with pytest.raises(SpecError, match=match):
        Waypoints(times, positions, yaws)


def test_from_csv_round_trip(tmp_path):
    path = tmp_path / "wp.csv"
    rows = [
        f"{t},{x},{y},{z},{yaw}"
        for t, (x, y, z), yaw in zip(TIMES, POSITIONS, (0, 1, 2, 3), strict=True)
    ]
    path.write_text("t,x,y,z,yaw\n" + "\n".join(rows) + "\n")
    wp = Waypoints.from_csv(path)
    assert wp == Waypoints(TIMES, POSITIONS, yaws=(0.0, 1.0, 2.0, 3.0))
    atol = _knot_rounding(TIMES, [0.0, 1.0, 2.0, 3.0])
    np.testing.assert_allclose(wp.sample(np.asarray(TIMES)).yaw, [0, 1, 2, 3], rtol=0, atol=atol)


def test_from_csv_whitespace_reordered_and_comments(tmp_path):
    path = tmp_path / "wp.txt"
    body = "\n".join(
        f"  {x}\t{t} {z}  {y} 99" for t, (x, y, z) in zip(TIMES, POSITIONS, strict=True)
    )
    path.write_text("# planned by hand\nX T Z Y note\n\n" + body + "\n")
    wp = Waypoints.from_csv(str(path))
    assert wp == Waypoints(TIMES, POSITIONS)
    assert wp.yaws is None


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("t,x,y\n0,0,0\n1,1,1\n", "missing column.*z"),
        ("t,x,y,z\n0,0,0,1\n1,1,1,1\n1,2,2,1\n", "strictly increasing"),
        ("t,x,y,z\n0,0,0,1\n", "at least two"),
        ("t,x,y,z\n0,0,0,1\n1,one,1,1\n", "line 3: not a number"),
        ("t,x,y,z\n0,0,0,1\n1,1,1\n", "line 3: 3 values for 4 columns"),
        ("", "empty"),
    ],
)
def test_from_csv_rejects_bad_files(tmp_path, text, match):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(SpecError, match=match) as info:
        Waypoints.from_csv(path)
    assert "bad.csv" in str(info.value)


def test_from_csv_missing_file(tmp_path):
    with pytest.raises(SpecError, match="cannot read"):
        Waypoints.from_csv(tmp_path / "nope.csv")
