"""Training the identification network (torch, the ``train`` extra; seed step 7).

:func:`train_classifier` fits an MLP (linear, batch norm, ReLU, dropout per hidden
layer; a linear output of N logits) with the modified softmax loss of the seed
(Ayyad 2020; method-notes section 5): for a sample whose lowest-cost class is k, with
logits z and ``J`` the deterioration of every class's controller on the sample's process
(clipped to [1, 1000]), ``p = softmax(J * z)`` and ``loss = -log p_k``, so a confusion
costs what it costs in control, not in label distance. Adam, learning rate 0.01 times
0.7 every 20 epochs, batches of 100. Runs are seeded and deterministic: the same seed,
data and thread count give the same bits (another thread count gives other bits: the sums
split differently). One thread by default: the matrices are small (batches of 100), and
on the shared 2-core machine two threads wait on each other (at a load of 8, 334 ms per
step against 11 ms for one thread, 67-256-128-48 network; ``python benchmarks/network.py
--training`` measures both). At export batch norm is folded into the linear layers, so
the float32 tensors are those :class:`~dnnmrft_cli.identification.network.Network`
reads (numpy only, no torch at run time).

torch is imported inside the functions: the package imports without it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dnnmrft_cli.errors import SpecError

if TYPE_CHECKING:
    import torch

__all__ = [
    "J_CLIP",
    "build_model",
    "export_tensors",
    "modified_softmax_loss",
    "require_torch",
    "standardisation",
    "train_classifier",
]

#: The deteriorations are clipped to this range in the loss (inf becomes 1000).
J_CLIP = (1.0, 1000.0)
#: Adam's initial learning rate, and its decay: times ``_LR_DECAY`` every ``_LR_STEP`` epochs.
_LR = 0.01
_LR_DECAY = 0.7
_LR_STEP = 20

#: Called after every epoch with (epoch, epochs, mean training loss of the epoch).
Progress = Callable[[int, int, float], None]


def require_torch() -> None:
    """Import torch, or say that training needs the ``train`` extra (:class:`SpecError`).

    Called before any work: a run without torch must fail before it writes anything.
    """
    try:
        import torch  # noqa: F401 - imported to learn whether it can be
    except (ImportError, OSError) as err:  # OSError: a broken install (a missing library)
        why = (str(err).splitlines() or [type(err).__name__])[0]
        msg = (
            f"training the networks needs torch, which cannot be imported ({why}):"
            " install the train extra, pip install 'dnnmrft[train]'"
        )
        raise SpecError(msg) from err


def standardisation(x: NDArray[np.floating]) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Per-feature mean and standard deviation of ``x`` (S, F), float32.

    A constant feature (std below 1e-6 of the largest, or zero) gets std 1, so the
    network's input stays finite.
    """
    x64 = np.asarray(x, dtype=np.float64)
    mean = x64.mean(axis=0)
    std = x64.std(axis=0)
    floor = 1e-6 * max(float(std.max(initial=0.0)), 1e-30)
    std = np.where(std > floor, std, 1.0)
    return mean.astype(np.float32), std.astype(np.float32)


def build_model(
    features: int, classes: int, hidden: Sequence[int], dropout: float
) -> torch.nn.Sequential:
    """The MLP: per hidden width (linear, batch norm, ReLU, dropout), then a linear output."""
    import torch

    layers: list[torch.nn.Module] = []
    width = features
    for size in hidden:
        layers += [
            torch.nn.Linear(width, size),
            torch.nn.BatchNorm1d(size),
            torch.nn.ReLU(),
            torch.nn.Dropout(dropout),
        ]
        width = size
    layers.append(torch.nn.Linear(width, classes))
    return torch.nn.Sequential(*layers)


def modified_softmax_loss(
    logits: torch.Tensor, deterioration: torch.Tensor, labels: torch.Tensor
) -> torch.Tensor:
    """Mean over the batch of ``-log p_k``, ``p_i ~ J_ki exp(z_i)`` (J clipped to :data:`J_CLIP`).

    The J-weighted softmax: each class's exponentiated logit is weighted by the
    deterioration its controller causes on the sample's process (``J_kk = 1``), so a
    confusion costs in proportion to its control cost, and the network must put its own
    logit of the true class above every other by at least ``log J`` of that class. The
    weights only raise wrong classes, so ``J`` cannot be read back as the answer. (The
    literal ``softmax(J * z)`` can: a row of ``J`` has its minimum at the true class, so a
    constant negative answer for every input meets it; the first full training did
    that, 0.7 % accuracy on 9 classes. Through a softplus the logits saturate at zero and
    stop learning: the second stayed at ``log 9``.) The network's class is the argmax of
    its logits.
    """
    import torch

    weighted = logits + torch.log(deterioration.clamp(*J_CLIP))
    return torch.nn.functional.cross_entropy(weighted, labels)


def export_tensors(
    model: torch.nn.Sequential, mean: NDArray[np.float32], std: NDArray[np.float32]
) -> dict[str, NDArray[np.float32]]:
    """The float32 tensors of a model built by :func:`build_model`, batch norm folded.

    A linear layer ``W x + b`` followed by batch norm (running mean m, variance v, scale
    g, shift c, eps) is ``W' x + b'`` with ``W' = W g / sqrt(v + eps)`` (per output row)
    and ``b' = (b - m) g / sqrt(v + eps) + c``, computed in float64.
    """
    import torch

    tensors = {"input.mean": np.asarray(mean, np.float32), "input.std": np.asarray(std, np.float32)}
    modules = list(model)
    index = 0
    for position, module in enumerate(modules):
        if not isinstance(module, torch.nn.Linear):
            continue
        weight = module.weight.detach().double().numpy()
        bias = module.bias.detach().double().numpy()
        following = modules[position + 1] if position + 1 < len(modules) else None
        if isinstance(following, torch.nn.BatchNorm1d):
            running_mean, running_var = following.running_mean, following.running_var
            if running_mean is None or running_var is None:
                msg = "batch norm without running statistics cannot be folded"
                raise TypeError(msg)
            scale = following.weight.detach().double().numpy() / np.sqrt(
                running_var.detach().double().numpy() + following.eps
            )
            bias = (bias - running_mean.detach().double().numpy()) * scale
            bias += following.bias.detach().double().numpy()
            weight = weight * scale[:, None]
        tensors[f"layer{index}.weight"] = weight.astype(np.float32)
        tensors[f"layer{index}.bias"] = bias.astype(np.float32)
        index += 1
    return tensors


def _checked(
    x: ArrayLike, labels: ArrayLike, deterioration: ArrayLike
) -> tuple[NDArray[np.float32], NDArray[np.int64], NDArray[np.float32]]:
    xs = np.asarray(x, dtype=np.float32)
    ys = np.asarray(labels)
    js = np.asarray(deterioration, dtype=np.float64)
    if xs.ndim != 2 or xs.shape[0] < 2 or xs.shape[1] < 1:
        msg = f"training inputs must be (samples >= 2, features >= 1), got shape {xs.shape}"
        raise SpecError(msg)
    if ys.shape != (xs.shape[0],) or not np.issubdtype(ys.dtype, np.integer):
        msg = f"labels must be {xs.shape[0]} whole numbers, got {ys.dtype} of shape {ys.shape}"
        raise SpecError(msg)
    if js.ndim != 2 or js.shape[0] != xs.shape[0] or js.shape[1] < 2:
        msg = f"deteriorations must be ({xs.shape[0]}, classes >= 2), got shape {js.shape}"
        raise SpecError(msg)
    if ys.min() < 0 or ys.max() >= js.shape[1]:
        msg = f"labels must lie in [0, {js.shape[1] - 1}], got {ys.min()}..{ys.max()}"
        raise SpecError(msg)
    if not np.all(np.isfinite(xs)):
        msg = "training inputs hold non-finite values"
        raise SpecError(msg)
    if np.any(np.isnan(js)):
        msg = "deteriorations hold NaN (an infinite cost is allowed: it is clipped to 1000)"
        raise SpecError(msg)
    return xs, ys.astype(np.int64), np.clip(js, *J_CLIP).astype(np.float32)


def train_classifier(
    x: ArrayLike,
    labels: ArrayLike,
    J: ArrayLike,
    *,
    hidden: Sequence[int] = (256, 128),
    epochs: int = 100,
    seed: int = 0,
    batch: int = 100,
    dropout: float = 0.2,
    threads: int = 1,
    progress: Progress | None = None,
) -> dict[str, NDArray[np.float32]]:
    """Train the classifier; return its float32 tensors, batch norm folded.

    ``x`` (S, F) are the inputs, ``labels`` (S,) each sample's lowest-cost class, ``J``
    (S, N) the deterioration of every class's controller on the sample's process. The
    inputs are standardised by their own mean and std (returned as ``input.mean`` and
    ``input.std``). ``threads`` is torch's intra-op thread count for the run (part of
    what makes it reproducible). ``progress`` is called after each epoch. torch's global settings
    (deterministic algorithms, thread count, random state) are restored afterwards.
    """
    xs, ys, js = _checked(x, labels, J)
    if epochs < 1 or batch < 2 or threads < 1 or not 0.0 <= dropout < 1.0:
        msg = (
            f"training needs epochs >= 1, batch >= 2, threads >= 1 and dropout in [0, 1); "
            f"got {epochs}, {batch}, {threads}, {dropout}"
        )
        raise SpecError(msg)
    if any(size < 1 for size in hidden):
        msg = f"hidden layer widths must be >= 1, got {tuple(hidden)}"
        raise SpecError(msg)
    import torch

    mean, std = standardisation(xs)
    deterministic = torch.are_deterministic_algorithms_enabled()
    threads_before = torch.get_num_threads()
    try:
        torch.use_deterministic_algorithms(mode=True)
        torch.set_num_threads(threads)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            model = _fit(
                torch.from_numpy((xs - mean) / std),
                torch.from_numpy(ys),
                torch.from_numpy(js),
                hidden=hidden,
                epochs=epochs,
                batch=batch,
                dropout=dropout,
                progress=progress,
            )
    finally:
        torch.use_deterministic_algorithms(mode=deterministic)
        torch.set_num_threads(threads_before)
    return export_tensors(model, mean, std)


def _fit(
    x: torch.Tensor,
    labels: torch.Tensor,
    deterioration: torch.Tensor,
    *,
    hidden: Sequence[int],
    epochs: int,
    batch: int,
    dropout: float,
    progress: Progress | None,
) -> torch.nn.Sequential:
    import torch

    model = build_model(x.shape[1], deterioration.shape[1], hidden, dropout)
    optimiser = torch.optim.Adam(model.parameters(), lr=_LR)
    schedule = torch.optim.lr_scheduler.StepLR(optimiser, step_size=_LR_STEP, gamma=_LR_DECAY)
    samples = x.shape[0]
    for epoch in range(epochs):
        model.train()
        order = torch.randperm(samples)
        total, seen = 0.0, 0
        for start in range(0, samples, batch):
            rows = order[start : start + batch]
            if rows.numel() < 2:  # batch norm needs two samples
                continue
            optimiser.zero_grad()
            loss = modified_softmax_loss(model(x[rows]), deterioration[rows], labels[rows])
            loss.backward()  # type: ignore[no-untyped-call]
            optimiser.step()
            total += float(loss.detach()) * rows.numel()
            seen += rows.numel()
        schedule.step()
        if progress is not None:
            progress(epoch + 1, epochs, total / max(seen, 1))
    model.eval()
    return model
