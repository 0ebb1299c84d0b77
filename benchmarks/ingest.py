"""Ingest speed: ``read_log`` against rosbags' own iterate+deserialize rate, same bags.

``python benchmarks/ingest.py`` writes (in a temp dir) a ROS1 bag and ROS2 bags with
sqlite3 and MCAP storage holding the dnnmrft profile's topics (about 1.4e5 messages:
pose, command and attitude set-point at 200 Hz, reference and acceleration command at
50 Hz, the MRFT marker at 1 Hz), then times on each bag

(a) rosbags: ``AnyReader`` open, ``for conn, t, raw in reader.messages():
    reader.deserialize(raw, conn.msgtype)``;
(b) ours: ``read_log(path, load_profile("dnnmrft"))`` (open, topics, every profile
    channel as float arrays),

both over the same messages, interleaved, best of ``--repeats``. It prints the machine
(CPU model, load), both rates [msg/s] and wall times, the ratio ours/rosbags and
PASS/FAIL against the target ratio: >= 3 for the ROS1 bag and the ROS2 MCAP bag (read by
the package's own record readers and bulk decoder), >= 0.8 for ROS2 sqlite3 (read
through rosbags). ``--log PATH`` (repeatable) times existing logs the same way, e.g. a
600 s log from ``dnnmrft simulate --scenario mrft --loop roll --duration 600 -o r.ros2
--format ros2-mcap`` (target >= 3 for ROS1 and MCAP logs). Exit status 0, or with
``--check`` 1 when a log misses its target.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from dnnmrft_cli.logs.profiles import Profile

#: A decoded message of rosbags' type store (its classes are made at run time).
Message = Any

#: Target ratio ours/rosbags per kind of log.
TARGETS = {"ROS1 bag": 3.0, "ROS2 sqlite3": 0.8, "ROS2 mcap": 3.0}
#: topic -> (type, rate [Hz]).
TOPICS = {
    "/uav/pose": ("geometry_msgs/msg/PoseStamped", 200),
    "/uav/command": ("geometry_msgs/msg/WrenchStamped", 200),
    "/uav/attitude_setpoint": ("geometry_msgs/msg/Vector3Stamped", 200),
    "/uav/reference": ("geometry_msgs/msg/PoseStamped", 50),
    "/uav/accel_command": ("geometry_msgs/msg/Vector3Stamped", 50),
    "/uav/mrft": ("std_msgs/msg/String", 1),
}


def _messages(typestore: Any, duration: float) -> list[tuple[int, str, str, Message]]:
    """``(t_ns, topic, type, message)`` in time order, built from the type store's classes."""
    types = typestore.types
    header, stamp = types["std_msgs/msg/Header"], types["builtin_interfaces/msg/Time"]
    point, quat = types["geometry_msgs/msg/Point"], types["geometry_msgs/msg/Quaternion"]
    vec = types["geometry_msgs/msg/Vector3"]
    ros1 = "seq" in typestore.fielddefs["std_msgs/msg/Header"][1][0][0]

    def head(t_ns: int) -> Message:
        kw = {"stamp": stamp(sec=t_ns // 10**9, nanosec=t_ns % 10**9), "frame_id": "map"}
        return header(seq=0, **kw) if ros1 else header(**kw)

    def pose(t_ns: int, s: float) -> Message:
        q = quat(x=0.1 * math.sin(s), y=0.05 * math.cos(s), z=0.02, w=1.0)
        body = types["geometry_msgs/msg/Pose"](position=point(x=s, y=2 * s, z=1.0), orientation=q)
        return types["geometry_msgs/msg/PoseStamped"](header=head(t_ns), pose=body)

    def vector(t_ns: int, s: float) -> Message:
        v = vec(x=math.sin(s), y=math.cos(s), z=0.5)
        return types["geometry_msgs/msg/Vector3Stamped"](header=head(t_ns), vector=v)

    def wrench(t_ns: int, s: float) -> Message:
        force, torque = vec(x=0.0, y=0.0, z=0.6), vec(x=s, y=-s, z=0.1)
        w = types["geometry_msgs/msg/Wrench"](force=force, torque=torque)
        return types["geometry_msgs/msg/WrenchStamped"](header=head(t_ns), wrench=w)

    def marker(_t_ns: int, s: float) -> Message:
        return types["std_msgs/msg/String"](data="roll" if int(s) % 20 < 10 else "")

    build = {
        "/uav/pose": pose, "/uav/reference": pose, "/uav/command": wrench,
        "/uav/attitude_setpoint": vector, "/uav/accel_command": vector, "/uav/mrft": marker,
    }
    out: list[tuple[int, str, str, Message]] = []
    t0 = 1_700_000_000_000_000_000
    for offset, (topic, (msgtype, rate)) in enumerate(TOPICS.items()):
        period = 10**9 // rate
        for i in range(int(duration * rate)):
            t_ns = t0 + i * period + offset * 1000
            out.append((t_ns, topic, msgtype, build[topic](t_ns, i / rate)))
    out.sort(key=lambda m: m[0])
    return out


def write_bags(folder: Path, duration: float) -> tuple[dict[str, Path], int]:
    """Write the three bags; returns ``{label: path}`` and the message count."""
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Writer2
    from rosbags.typesys import Stores, get_typestore

    paths: dict[str, Path] = {}
    ros1 = get_typestore(Stores.ROS1_NOETIC)
    messages = _messages(ros1, duration)
    paths["ROS1 bag"] = folder / "ingest.bag"
    with Writer1(paths["ROS1 bag"]) as writer:
        conns = {t: writer.add_connection(t, m, typestore=ros1) for t, (m, _) in TOPICS.items()}
        for t_ns, topic, msgtype, msg in messages:
            writer.write(conns[topic], t_ns, ros1.serialize_ros1(msg, msgtype))
    ros2 = get_typestore(Stores.ROS2_HUMBLE)
    messages = _messages(ros2, duration)
    plugins = (("ROS2 sqlite3", StoragePlugin.SQLITE3), ("ROS2 mcap", StoragePlugin.MCAP))
    for label, plugin in plugins:
        paths[label] = folder / label.replace(" ", "_")
        with Writer2(paths[label], version=9, storage_plugin=plugin) as writer:
            conns = {t: writer.add_connection(t, m, typestore=ros2) for t, (m, _) in TOPICS.items()}
            for t_ns, topic, msgtype, msg in messages:
                writer.write(conns[topic], t_ns, ros2.serialize_cdr(msg, msgtype))
    return paths, len(messages)


def rosbags_pass(path: Path) -> tuple[float, int]:
    """(a): rosbags' raw iterate+deserialize; returns (seconds, messages)."""
    from rosbags.highlevel import AnyReader

    start = time.perf_counter()
    count = 0
    with AnyReader([path]) as reader:
        for conn, _, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            count += 1
    return time.perf_counter() - start, count


def ours_pass(path: Path, profile: Profile) -> tuple[float, int]:
    """(b): read_log with the dnnmrft profile; returns (seconds, samples read)."""
    from dnnmrft_cli.logs.extract import read_log

    start = time.perf_counter()
    data = read_log(str(path), profile)
    elapsed = time.perf_counter() - start
    return elapsed, sum(c.samples for c in data.channels.values())


def machine() -> str:
    """CPU model and load average, for the wall times printed."""
    model = platform.processor() or platform.machine()
    lscpu = shutil.which("lscpu")
    if lscpu:
        out = subprocess.run([lscpu], capture_output=True, text=True, check=False).stdout  # noqa: S603 - a fixed tool
        model = next((line.split(":", 1)[1].strip() for line in out.splitlines()
                      if line.startswith("Model name")), model)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return f"{model}, {os.cpu_count()} CPUs, load {load:.2f}"


def target_of(path: str | Path) -> float:
    """The target ratio of an existing log: 3 for ROS1 bags and MCAP, 0.8 for sqlite3 bags."""
    path = Path(path)
    if path.is_dir():
        return 3.0 if any(path.glob("*.mcap")) else 0.8
    return 3.0


def compare(label: str, path: Path, profile: Profile, repeats: int, target: float) -> bool:
    """Time (a) and (b) on one log; print one row; True when the target is met."""
    rosbags_pass(path), ours_pass(path, profile)  # warm-up (imports, caches)
    raw_times: list[float] = []
    our_times: list[float] = []
    raw_count = 0
    for _ in range(repeats):
        seconds, raw_count = rosbags_pass(path)
        raw_times.append(seconds)
        seconds, _ = ours_pass(path, profile)
        our_times.append(seconds)
    raw_best, our_best = min(raw_times), min(our_times)
    ratio = raw_best / our_best
    verdict = "PASS" if ratio >= target else "FAIL"
    print(f"{label:<22}{raw_count:>10,}{raw_count / raw_best:>12,.0f}{raw_count / our_best:>12,.0f}"
          f"{raw_best:>9.2f}{our_best:>8.2f}{ratio:>7.2f}  >= {target:g} {verdict}")
    return ratio >= target


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    parser.add_argument("--duration", type=float, default=200.0, help="seconds of flight")
    parser.add_argument("--repeats", type=int, default=3, help="timed passes of each (best counts)")
    parser.add_argument("--log", action="append", default=[], help="also time this existing log")
    parser.add_argument("--check", action="store_true", help="exit 1 when a target is missed")
    args = parser.parse_args(argv)

    from dnnmrft_cli.logs.profiles import load_profile

    profile = load_profile("dnnmrft")
    ok = True
    print("machine:", machine())
    header = (f"{'log':<22}{'messages':>10}{'rosbags/s':>12}{'ours/s':>12}"
              f"{'rosbags':>9}{'ours':>8}{'ratio':>7}  target")
    with tempfile.TemporaryDirectory(prefix="dnnmrft-ingest-") as tmp:
        start = time.perf_counter()
        paths, count = write_bags(Path(tmp), args.duration)
        print(f"wrote 3 bags of {count} messages ({args.duration:g} s of dnnmrft topics) "
              f"in {time.perf_counter() - start:.1f} s; times [s] are the best of {args.repeats}")
        print(header)
        for label, path in paths.items():
            ok = compare(label, path, profile, args.repeats, TARGETS[label]) and ok
    for log in args.log:
        ok = compare(Path(log).name[:21], Path(log), profile, args.repeats, target_of(log)) and ok
    print("overall:", "PASS" if ok else "FAIL")
    return 0 if ok or not args.check else 1


if __name__ == "__main__":
    sys.exit(main())
