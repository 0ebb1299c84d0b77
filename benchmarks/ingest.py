"""Ingest speed: ``read_log`` against rosbags' own iterate+deserialize rate, same bags.

``python benchmarks/ingest.py`` writes (in a temp dir) a ROS1 bag and ROS2 bags with
sqlite3 and MCAP storage holding the dnnmrft profile's topics (about 1.4e5 messages:
pose, command and attitude set-point at 200 Hz, reference and acceleration command at
50 Hz, the MRFT marker at 1 Hz), then times on each bag

(a) rosbags: ``AnyReader`` open, ``for conn, t, raw in reader.messages():
    reader.deserialize(raw, conn.msgtype)``;
(b) ours: ``read_log(path, load_profile("dnnmrft"))`` (open, topics, every profile
    channel as float arrays),

both over the same messages, interleaved, best of ``--repeats``. It prints both rates
[msg/s], the ratio ours/rosbags and PASS/FAIL against the target ratio >= 0.8. Exit
status 0, or with ``--check`` 1 when a bag misses the target.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

TARGET = 0.8
#: topic -> (type, rate [Hz]).
TOPICS = {
    "/uav/pose": ("geometry_msgs/msg/PoseStamped", 200),
    "/uav/command": ("geometry_msgs/msg/WrenchStamped", 200),
    "/uav/attitude_setpoint": ("geometry_msgs/msg/Vector3Stamped", 200),
    "/uav/reference": ("geometry_msgs/msg/PoseStamped", 50),
    "/uav/accel_command": ("geometry_msgs/msg/Vector3Stamped", 50),
    "/uav/mrft": ("std_msgs/msg/String", 1),
}


def _messages(typestore, duration):
    """``(t_ns, topic, type, message)`` in time order, built from the type store's classes."""
    types = typestore.types
    header, stamp = types["std_msgs/msg/Header"], types["builtin_interfaces/msg/Time"]
    point, quat = types["geometry_msgs/msg/Point"], types["geometry_msgs/msg/Quaternion"]
    vec = types["geometry_msgs/msg/Vector3"]
    ros1 = "seq" in typestore.fielddefs["std_msgs/msg/Header"][1][0][0]

    def head(t_ns):
        kw = {"stamp": stamp(sec=t_ns // 10**9, nanosec=t_ns % 10**9), "frame_id": "map"}
        return header(seq=0, **kw) if ros1 else header(**kw)

    def pose(t_ns, s):
        q = quat(x=0.1 * math.sin(s), y=0.05 * math.cos(s), z=0.02, w=1.0)
        body = types["geometry_msgs/msg/Pose"](position=point(x=s, y=2 * s, z=1.0), orientation=q)
        return types["geometry_msgs/msg/PoseStamped"](header=head(t_ns), pose=body)

    def vector(t_ns, s):
        v = vec(x=math.sin(s), y=math.cos(s), z=0.5)
        return types["geometry_msgs/msg/Vector3Stamped"](header=head(t_ns), vector=v)

    def wrench(t_ns, s):
        force, torque = vec(x=0.0, y=0.0, z=0.6), vec(x=s, y=-s, z=0.1)
        w = types["geometry_msgs/msg/Wrench"](force=force, torque=torque)
        return types["geometry_msgs/msg/WrenchStamped"](header=head(t_ns), wrench=w)

    def marker(_t_ns, s):
        return types["std_msgs/msg/String"](data="roll" if int(s) % 20 < 10 else "")

    build = {
        "/uav/pose": pose, "/uav/reference": pose, "/uav/command": wrench,
        "/uav/attitude_setpoint": vector, "/uav/accel_command": vector, "/uav/mrft": marker,
    }
    out = []
    t0 = 1_700_000_000_000_000_000
    for offset, (topic, (msgtype, rate)) in enumerate(TOPICS.items()):
        period = 10**9 // rate
        for i in range(int(duration * rate)):
            t_ns = t0 + i * period + offset * 1000
            out.append((t_ns, topic, msgtype, build[topic](t_ns, i / rate)))
    out.sort(key=lambda m: m[0])
    return out


def write_bags(folder, duration):
    """Write the three bags; returns ``{label: path}`` and the message count."""
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Writer2
    from rosbags.typesys import Stores, get_typestore

    paths = {}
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


def rosbags_pass(path):
    """(a): rosbags' raw iterate+deserialize; returns (seconds, messages)."""
    from rosbags.highlevel import AnyReader

    start = time.perf_counter()
    count = 0
    with AnyReader([path]) as reader:
        for conn, _, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            count += 1
    return time.perf_counter() - start, count


def ours_pass(path, profile):
    """(b): read_log with the dnnmrft profile; returns (seconds, samples read)."""
    from dnnmrft_cli.logs.extract import read_log

    start = time.perf_counter()
    data = read_log(str(path), profile)
    elapsed = time.perf_counter() - start
    return elapsed, sum(c.samples for c in data.channels.values())


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--duration", type=float, default=200.0, help="seconds of flight")
    parser.add_argument("--repeats", type=int, default=3, help="timed passes of each (best counts)")
    parser.add_argument("--check", action="store_true", help="exit 1 when a target is missed")
    args = parser.parse_args(argv)

    from dnnmrft_cli.logs.profiles import load_profile

    profile = load_profile("dnnmrft")
    ok = True
    with tempfile.TemporaryDirectory(prefix="dnnmrft-ingest-") as tmp:
        start = time.perf_counter()
        paths, count = write_bags(Path(tmp), args.duration)
        print(f"wrote 3 bags of {count} messages ({args.duration:g} s of dnnmrft topics) "
              f"in {time.perf_counter() - start:.1f} s")
        print(f"{'bag':<14}{'rosbags msg/s':>15}{'ours msg/s':>13}{'ratio':>8}  target >= {TARGET}")
        for label, path in paths.items():
            rosbags_pass(path), ours_pass(path, profile)  # warm-up (imports, caches)
            raw_times, our_times = [], []
            for _ in range(args.repeats):
                seconds, raw_count = rosbags_pass(path)
                raw_times.append(seconds)
                seconds, _ = ours_pass(path, profile)
                our_times.append(seconds)
            raw_rate = raw_count / min(raw_times)
            our_rate = raw_count / min(our_times)
            ratio = our_rate / raw_rate
            verdict = "PASS" if ratio >= TARGET else "FAIL"
            ok = ok and ratio >= TARGET
            print(f"{label:<14}{raw_rate:>15,.0f}{our_rate:>13,.0f}{ratio:>8.2f}  {verdict}")
    print("overall:", "PASS" if ok else "FAIL")
    return 0 if ok or not args.check else 1


if __name__ == "__main__":
    sys.exit(main())
