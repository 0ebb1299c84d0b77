"""Seeded byte-level fuzz of every reader through the public entry (``read_log``).

Each case mutates a small valid log of one format (a truncation, bit flips, random
bytes after the format's magic header, a random span overwritten, a chunk repeated)
and reads it with the format's profile. A case must end within :data:`CASE_SECONDS`
with a result or a :class:`~dnnmrft_cli.errors.DnnMrftError`; any other exception, or
running past the time guard (a ``SIGALRM`` timer raising a ``BaseException`` that no
reader's ``except Exception`` can swallow), is a failure, reported with the case's
seed and a copy of the file. The default run reads :data:`FAST_CASES` cases a format
(a few seconds in all); the ``slow`` campaign :data:`SLOW_CASES`.
"""

from __future__ import annotations

import shutil
import traceback
import zlib
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from dnnmrft_cli.errors import DnnMrftError
from dnnmrft_cli.logs.extract import read_log
from dnnmrft_cli.logs.profiles import load_profile
from dnnmrft_cli.logs.registry import MAGIC
from dnnmrft_cli.logs.write import Stream, write_flight
from tests.logs.binfixtures import write_dataflash, write_ulog
from tests.logs.guard import CaseTimeout, time_guard

CASE_SECONDS = 5.0
FAST_CASES = 20
SLOW_CASES = 300
#: format -> profile it is read with.
KINDS = {
    "csv": "dnnmrft",
    "ulog": "px4",
    "dataflash": "ardupilot",
    "bag": "dnnmrft",
    "mcap": "dnnmrft",
    "ros2-mcap": "dnnmrft",
    "ros2-sqlite3": "dnnmrft",
}
_MAGIC = {"bag": MAGIC["rosbag1"], "mcap": MAGIC["mcap"], "ros2-mcap": MAGIC["mcap"]}


def _flight_stream(n: int = 300, rate: float = 100.0) -> Stream:
    t = np.arange(n) / rate
    roll = 0.05 * np.sin(2 * np.pi * 2.5 * t)
    relay = np.where(np.sin(2 * np.pi * 2.5 * t - 0.3) > 0, 0.08, -0.04)
    marker = np.where((t > 0.5) & (t < 2.5), 1, 0)
    channels = {
        "x": 0.1 * t,
        "y": -0.2 * t,
        "z": 1.0 + 0.01 * t,
        "roll": roll,
        "pitch": 0.5 * roll,
        "yaw": 0.1 + 0 * t,
        "roll_ref": 0 * t,
        "u_thrust": 0.5 + 0 * t,
        "u_roll": relay,
        "u_pitch": 0 * t,
        "u_yaw": 0 * t,
        "mrft": marker,
    }
    return Stream(t, channels)


def _ulog_seed(path: Path) -> Path:
    n = 200
    t = 5_000_000 + np.arange(n, dtype=np.uint64) * 4000
    s = (t - t[0]) * 1e-6
    half = 0.5 * 0.05 * np.sin(2 * np.pi * 2.5 * s)
    q = np.column_stack([np.cos(half), np.sin(half), 0 * s, 0 * s]).astype(np.float32)
    topics = {
        "vehicle_attitude": {"q": q},
        "vehicle_local_position": {
            "x": (0.5 * s).astype(np.float32),
            "y": np.zeros(n, np.float32),
            "z": np.full(n, -1.5, np.float32),
        },
        "actuator_controls_0": {
            "control": np.column_stack([np.sign(np.sin(2 * np.pi * 2.5 * s))] * 4).astype(
                np.float32
            )
        },
    }
    stamps = {name: t + k for k, name in enumerate(topics)}
    return write_ulog(path, topics, stamps, strings=[(int(t[3]), "armed")])


def _dataflash_seed(path: Path) -> Path:
    n = 200
    t = 30_000_000 + np.arange(n, dtype=np.uint64) * 2500
    s = (t - t[0]) * 1e-6
    zeros = np.zeros(n)
    roll = 3.0 * np.sin(2 * np.pi * 3 * s)
    messages = {
        "ATT": {
            "TimeUS": t,
            "DesRoll": zeros,
            "Roll": roll,
            "DesPitch": zeros,
            "Pitch": zeros,
            "DesYaw": zeros + 10,
            "Yaw": zeros + 10,
        },
        "PIDR": {
            "TimeUS": t + 1,
            "Tar": zeros,
            "Act": zeros,
            "P": np.sign(roll),
            "I": zeros,
            "D": zeros,
            "FF": zeros,
        },
        "CTUN": {"TimeUS": t[::40] + 2, "ThO": zeros[::40] + 0.4},
        "MSG": {"TimeUS": t[:2] + 3, "Message": ["hello", "world"]},
    }
    formats = {"ATT": "Qcccccc", "PIDR": "Qffffff", "CTUN": "Qf", "MSG": "QZ"}
    return write_dataflash(path, messages, formats)


@pytest.fixture(scope="module")
def seeds(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """One small valid log a format."""
    folder = tmp_path_factory.mktemp("seeds")
    out = {
        "ulog": _ulog_seed(folder / "seed.ulg"),
        "dataflash": _dataflash_seed(folder / "seed.bin"),
    }
    suffixes = {"csv": ".csv", "bag": ".bag", "mcap": ".mcap"}
    for kind in ("csv", "bag", "mcap", "ros2-mcap", "ros2-sqlite3"):
        out[kind] = write_flight(
            folder / f"seed_{kind}{suffixes.get(kind, '')}", kind, [_flight_stream()]
        )
    return out


def _storage(path: Path) -> Path:
    """The file a case mutates: the log, or a ROS2 bag's storage file."""
    if not path.is_dir():
        return path
    return next(p for p in sorted(path.iterdir()) if p.suffix in {".mcap", ".db3"})


Mutation = Callable[[bytes, np.random.Generator], tuple[str, bytes]]


def _truncate(data: bytes, rng: np.random.Generator) -> tuple[str, bytes]:
    cut = int(rng.integers(0, len(data)))
    return f"truncated at {cut}", data[:cut]


def _flip(data: bytes, rng: np.random.Generator) -> tuple[str, bytes]:
    out = bytearray(data)
    count = int(rng.integers(1, 9))
    where = rng.integers(0, len(out), count)
    bits = rng.integers(0, 8, count)
    for k, b in zip(where.tolist(), bits.tolist(), strict=True):
        out[k] ^= 1 << b
    return f"bits flipped at {where.tolist()}", bytes(out)


def _span(data: bytes, rng: np.random.Generator) -> tuple[str, bytes]:
    start = int(rng.integers(0, len(data)))
    length = int(rng.integers(1, 65))
    out = data[:start] + rng.bytes(length) + data[start + length :]
    return f"{length} random bytes at {start}", out[: len(data)]


def _repeat(data: bytes, rng: np.random.Generator) -> tuple[str, bytes]:
    start = int(rng.integers(0, len(data)))
    length = int(rng.integers(1, 200))
    return f"{length} bytes repeated at {start}", data[: start + length] + data[start:]


def _after_magic(magic: bytes) -> Mutation:
    def mutate(data: bytes, rng: np.random.Generator) -> tuple[str, bytes]:
        del data
        length = int(rng.integers(0, 5000))
        return f"magic and {length} random bytes", magic + rng.bytes(length)

    return mutate


def _mutations(kind: str) -> list[Mutation]:
    mutations: list[Mutation] = [_truncate, _flip, _flip, _span, _repeat]
    magic = MAGIC.get(kind) or _MAGIC.get(kind)
    if magic is not None:
        mutations.append(_after_magic(magic))
    return mutations


def _case(seed_path: Path, kind: str, index: int, rng: np.random.Generator, folder: Path) -> Path:
    """Write case ``index`` (a mutated copy of the seed) and return the path to read."""
    target = folder / f"case{index}_{seed_path.name}"
    if seed_path.is_dir():
        shutil.copytree(seed_path, target)
    else:
        shutil.copyfile(seed_path, target)
    storage = _storage(target)
    mutations = _mutations(kind)
    mutate = mutations[int(rng.integers(0, len(mutations)))]
    how, data = mutate(storage.read_bytes(), rng)
    storage.write_bytes(data)
    (folder / f"case{index}.txt").write_text(how)
    return target


def campaign(kind: str, seed_path: Path, cases: int, seed: int, folder: Path) -> list[str]:
    """Run ``cases`` mutations of ``seed_path``; the failures, one line each."""
    profile = load_profile(KINDS[kind])
    rng = np.random.default_rng(seed)
    failures = []
    for index in range(cases):
        path = _case(seed_path, kind, index, rng, folder)
        how = (folder / f"case{index}.txt").read_text()
        try:
            with time_guard(CASE_SECONDS):
                read_log(str(path), profile)
        except DnnMrftError as err:
            assert "\n" not in str(err), f"{kind} {how}: a message of several lines: {err}"  # noqa: PT017
        except CaseTimeout:
            failures.append(
                f"{kind} case {index} ({how}, {path}): still running after {CASE_SECONDS} s"
            )
            continue
        except Exception as err:  # noqa: BLE001 - the failure the fuzz looks for
            where = traceback.extract_tb(err.__traceback__)[-1]
            failures.append(
                f"{kind} case {index} ({how}, {path}): {type(err).__name__}: {err} "
                f"at {where.filename}:{where.lineno}"
            )
            continue
        if path.is_dir():
            shutil.rmtree(path)
        else:
            path.unlink()
    return failures


@pytest.mark.parametrize("kind", list(KINDS))
def test_fuzzed_logs_end_with_a_result_or_one_error_line(kind, seeds, tmp_path):
    failures = campaign(kind, seeds[kind], FAST_CASES, zlib.crc32(kind.encode()), tmp_path)
    assert not failures, "\n".join(failures)


@pytest.mark.slow
@pytest.mark.parametrize("kind", list(KINDS))
def test_fuzz_campaign(kind, seeds, tmp_path):
    failures = campaign(kind, seeds[kind], SLOW_CASES, 1000 + zlib.crc32(kind.encode()), tmp_path)
    assert not failures, "\n".join(failures)


def test_the_seeds_are_read(seeds):
    """The mutations start from logs that read: the cases test the readers, not the seeds."""
    for kind, path in seeds.items():
        data = read_log(str(path), load_profile(KINDS[kind]))
        assert "roll" in data.channels, kind


def _spin() -> None:
    while True:
        pass


def test_the_time_guard_stops_a_python_loop():
    with pytest.raises(CaseTimeout), time_guard(0.05):
        _spin()
