"""The compiled getters and array transforms agree with get_field/apply_transform."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from dnnmrft_cli.logs.base import Source
from dnnmrft_cli.logs.fields import (
    apply_transform,
    compile_getter,
    get_field,
    read_plan,
    transform_columns,
)

FLOATS = st.floats(-10.0, 10.0, allow_nan=False)
#: numpy's and libm's atan2 and asin on the same arguments: a few ulps of angles up to pi.
ANGLE_ULPS = 8 * float(np.finfo(float).eps) * np.pi
QUATS = st.tuples(FLOATS, FLOATS, FLOATS, FLOATS).filter(lambda q: sum(v * v for v in q) > 1e-3)


def _pose(q: tuple[float, float, float, float], x: float, as_dict: bool) -> object:
    tree = {"pose": {"position": {"x": x}, "orientation": dict(zip("xyzw", q, strict=True))},
            "controls": [x, -x]}
    if as_dict:
        return tree
    return SimpleNamespace(
        pose=SimpleNamespace(position=SimpleNamespace(x=x),
                             orientation=SimpleNamespace(**tree["pose"]["orientation"])),
        controls=[x, -x],
    )


@given(rows=st.lists(st.tuples(QUATS, FLOATS), min_size=1, max_size=20), as_dict=st.booleans())
def test_fast_path_equals_slow_path(rows, as_dict) -> None:
    messages = [_pose(q, x, as_dict) for q, x in rows]
    sources = [
        Source("/p", "pose.orientation", "quaternion_roll"),
        Source("/p", "pose.orientation", "quaternion_pitch"),
        Source("/p", "pose.orientation", "quaternion_yaw"),
        Source("/p", "pose.position.x", scale=2.0, offset=1.0),
        Source("/p", "controls[1]"),
    ]
    paths, columns_of = read_plan(sources, messages[0])
    assert len(paths) == 6  # w, x, y, z once for the three angles
    getter = compile_getter(paths, messages[0])
    table = [getter(m) for m in messages]
    assert table == [tuple(get_field(m, p) for p in paths) for m in messages]
    columns = list(zip(*table, strict=True))
    for source, indices in zip(sources, columns_of, strict=True):
        fast = transform_columns([columns[i] for i in indices], source)
        slow = [apply_transform(get_field(m, source.field), source) for m in messages]
        if not str(source.transform).startswith("quaternion_"):
            np.testing.assert_array_equal(fast, slow)  # the same arithmetic, the same doubles
        else:
            np.testing.assert_allclose(fast, slow, rtol=0, atol=ANGLE_ULPS)
        assert all(math.isfinite(v) for v in fast)
