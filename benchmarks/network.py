"""The numpy network at run time against ``import torch``, as fresh processes, in one run.

``python benchmarks/network.py`` writes a network of the shipped shape (67 features, hidden
256 and 128, 48 classes) with a manifest to a temporary folder, then times, each as a fresh
Python process (median of the repeats):

- baseline: ``python -c "import torch"`` (what identification would pay with torch);
- ours: ``python -c`` that imports the package's network, checks the manifest's sha256,
  loads the weights and computes the logits of one cycle.

It prints both, their ratio, the in-process times of ``Models.load`` + ``network()`` and of
``logits`` for 1 and 1000 inputs, and PASS/FAIL against the targets: ours <= 0.5 s and at
least 3x faster than importing torch. ``--check`` exits 1 on a FAIL.

``--training`` also times training steps of that network (2000 samples, batches of 100)
with one and with two torch threads, in the same run, and prints their ratio: on the
shared 2-core machine two threads can wait on each other (``train_classifier`` defaults
to one).
"""

from __future__ import annotations

import argparse
import itertools
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from dnnmrft_cli.identification.model_files import Models, write_manifest
from dnnmrft_cli.identification.network import write_network

FEATURES, HIDDEN, CLASSES = 67, (256, 128), 48
OURS = (
    "import sys, numpy as np\n"
    "from pathlib import Path\n"
    "from dnnmrft_cli.identification.model_files import Models\n"
    "net = Models.load(Path(sys.argv[1])).network('inner')\n"
    "net.probabilities(np.zeros((1, net.features)))\n"
)


def _machine() -> str:
    try:
        lscpu = ["lscpu"]
        text = subprocess.run(lscpu, capture_output=True, text=True, check=False).stdout  # noqa: S603
        name = next(
            line.split(":", 1)[1].strip() for line in text.splitlines() if "Model name" in line
        )
    except (OSError, StopIteration):
        name = platform.processor() or "unknown"
    return f"{name}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}"


def _fresh(args: list[str], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run([sys.executable, *args], check=True, capture_output=True)  # noqa: S603
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def _in_process(fn: Callable[[], object], repeats: int = 20) -> float:
    fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def _training(epochs: int = 2) -> None:
    from dnnmrft_cli.training.training import train_classifier

    rng = np.random.default_rng(1)
    samples = 2000
    x = rng.normal(size=(samples, FEATURES)).astype(np.float32)
    labels = rng.integers(0, CLASSES, samples)
    costs = rng.uniform(1.0, 3.0, size=(samples, CLASSES))
    train_classifier(x[:200], labels[:200], costs[:200], epochs=1)  # torch's first-use set-up
    steps = epochs * samples // 100
    per_step = {}
    for threads in (1, 2):
        start = time.perf_counter()
        train_classifier(x, labels, costs, hidden=HIDDEN, epochs=epochs, threads=threads)
        per_step[threads] = (time.perf_counter() - start) / steps
        print(f"training, {threads} thread(s): {per_step[threads] * 1e3:.1f} ms per step")
    print(f"ratio 2 threads / 1 thread: {per_step[2] / per_step[1]:.2f} (load {_load()})")


def _load() -> str:
    return f"{os.getloadavg()[0]:.2f}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--check", action="store_true")
    parser.add_argument("--training", action="store_true")
    options = parser.parse_args()
    rng = np.random.default_rng(0)
    widths = (FEATURES, *HIDDEN, CLASSES)
    tensors = {"input.mean": np.zeros(FEATURES), "input.std": np.ones(FEATURES)}
    for i, (n_in, n_out) in enumerate(itertools.pairwise(widths)):
        tensors[f"layer{i}.weight"] = rng.normal(size=(n_out, n_in)) / np.sqrt(n_in)
        tensors[f"layer{i}.bias"] = rng.normal(size=n_out) * 0.1
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        write_network(
            folder / "inner.safetensors", tensors, {"domain": "inner", "feature_version": "b"}
        )
        write_manifest(folder)
        size = (folder / "inner.safetensors").stat().st_size
        print(f"machine: {_machine()}; python {platform.python_version()}")
        print(f"network {widths}: {size / 1e6:.2f} MB")
        try:
            torch_s = _fresh(["-c", "import torch"], options.repeats)
        except subprocess.CalledProcessError:
            print("torch is not installed (pip install -e '.[train]'): no baseline")
            torch_s = float("nan")
        ours_s = _fresh(["-c", OURS, str(folder)], options.repeats)
        load_s = _in_process(lambda: Models.load(folder).network("inner"))
        net = Models.load(folder).network("inner")
        one = rng.normal(size=(1, FEATURES)).astype(np.float32)
        many = rng.normal(size=(1000, FEATURES)).astype(np.float32)
        one_s = _in_process(lambda: net.logits(one))
        many_s = _in_process(lambda: net.logits(many))
    print(f"fresh process, import torch (baseline):        {torch_s:.3f} s")
    print(f"fresh process, check + load + logits (ours):   {ours_s:.3f} s")
    print(f"ratio baseline / ours:                          {torch_s / ours_s:.1f}x")
    print(f"in process: Models.load + network():  {load_s * 1e3:.2f} ms")
    print(f"in process: logits of 1 input:        {one_s * 1e6:.0f} us")
    print(f"in process: logits of 1000 inputs:    {many_s * 1e3:.2f} ms")
    if options.training:
        _training()
    passed = ours_s <= 0.5 and not torch_s / ours_s < 3.0
    print(f"{'PASS' if passed else 'FAIL'}: ours <= 0.5 s and >= 3x faster than import torch")
    return 0 if passed or not options.check else 1


if __name__ == "__main__":
    sys.exit(main())
