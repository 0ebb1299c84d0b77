"""Training the network: the modified softmax loss, accuracy, determinism, export."""

from __future__ import annotations

import numpy as np
import pytest

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.identification.network import Network
from dnnmrft_cli.training.training import standardisation, train_classifier
from tests.identification.test_network import require_torch

META = {
    "schema": "dnnmrft.network/1",
    "domain": "inner",
    "feature_version": "test/1",
}


def _problem(seed: int, samples: int, classes: int = 4, features: int = 6):
    """Gaussian clusters far apart (separable), J growing with the class distance."""
    rng = np.random.default_rng(seed)
    centres = np.random.default_rng(100).normal(size=(classes, features)) * 4.0
    labels = rng.integers(0, classes, samples)
    x = (centres[labels] + rng.normal(size=(samples, features))).astype(np.float32)
    J = 1.0 + 0.3 * np.abs(labels[:, None] - np.arange(classes)[None, :])
    return x * 50.0 + 7.0, labels, J  # a scale and offset the standardisation must undo


def _network(tensors) -> Network:
    widths = {"features": str(tensors["input.mean"].shape[0])}
    last = max(int(k[5:-7]) for k in tensors if k.endswith(".weight"))
    widths["classes"] = str(tensors[f"layer{last}.weight"].shape[0])
    return Network.from_tensors(tensors, {**META, **widths}, "trained")


@pytest.mark.slow  # imports torch (2-6 s here)
def test_modified_loss_equals_a_hand_computation():
    torch = require_torch()
    from dnnmrft_cli.training.training import modified_softmax_loss

    z = np.array([[0.5, -1.0, 2.0], [1.5, 0.2, -0.3]])
    J = np.array([[1.0, 1.5, np.inf], [0.5, 2.0, 1.2]])  # inf -> 1000, 0.5 -> 1
    k = np.array([0, 2])
    weighted = z + np.log(np.clip(J, 1.0, 1000.0))  # p_i ~ J_ki exp(z_i)
    hand = np.mean(
        [np.log(np.exp(w - w.max()).sum()) + w.max() - w[c] for w, c in zip(weighted, k, strict=True)]
    )
    loss = modified_softmax_loss(torch.tensor(z), torch.tensor(J), torch.tensor(k))
    assert float(loss) == pytest.approx(hand, rel=1e-12)


@pytest.mark.slow
def test_modified_loss_cannot_be_met_by_a_constant_answer():
    """J names the class; a constant output must not make the loss small (label leak)."""
    torch = require_torch()
    from dnnmrft_cli.training.training import modified_softmax_loss

    rng = np.random.default_rng(0)
    labels = rng.integers(0, 4, 200)
    J = rng.uniform(1.2, 50.0, (200, 4))
    J[np.arange(200), labels] = 1.0
    for constant in (-20.0, 0.0, 20.0):
        z = torch.full((200, 4), constant, dtype=torch.float64)
        assert float(modified_softmax_loss(z, torch.tensor(J), torch.tensor(labels))) > 0.5
    right = torch.tensor(np.where(np.eye(4)[labels] > 0, 20.0, -20.0))
    assert float(modified_softmax_loss(right, torch.tensor(J), torch.tensor(labels))) < 1e-6


@pytest.mark.slow
def test_training_separates_a_separable_problem_and_is_bit_reproducible():
    torch = require_torch()
    x, labels, J = _problem(0, 600)
    epochs: list[tuple[int, int, float]] = []
    threads_before = torch.get_num_threads()
    deterministic_before = torch.are_deterministic_algorithms_enabled()
    state_before = torch.random.get_rng_state()
    first = train_classifier(
        x, labels, J, hidden=(32, 16), epochs=12, seed=3, progress=lambda *a: epochs.append(a)
    )
    assert [(e, n) for e, n, _ in epochs] == [(e, 12) for e in range(1, 13)]
    assert epochs[-1][2] < epochs[0][2]  # the loss fell
    # torch's global settings are as they were
    assert torch.get_num_threads() == threads_before
    assert torch.are_deterministic_algorithms_enabled() == deterministic_before
    assert torch.equal(torch.random.get_rng_state(), state_before)

    expected_keys = {"input.mean", "input.std"} | {
        f"layer{i}.{p}" for i in range(3) for p in ("weight", "bias")
    }
    assert set(first) == expected_keys
    assert all(v.dtype == np.float32 for v in first.values())
    mean, std = standardisation(x)
    np.testing.assert_array_equal(first["input.mean"], mean)
    np.testing.assert_array_equal(first["input.std"], std)

    network = _network(first)
    held_x, held_labels, _ = _problem(1, 400)
    accuracy = float(np.mean(network.logits(held_x).argmax(axis=1) == held_labels))
    assert accuracy >= 0.98

    again = train_classifier(x, labels, J, hidden=(32, 16), epochs=12, seed=3)
    for key, value in first.items():
        assert value.tobytes() == again[key].tobytes(), key
    other = train_classifier(x, labels, J, hidden=(32, 16), epochs=12, seed=4)
    assert any(value.tobytes() != other[key].tobytes() for key, value in first.items())


def test_standardisation_keeps_constant_features_finite():
    x = np.array([[1.0, 5.0, 0.0], [3.0, 5.0, 0.0]], dtype=np.float32)
    mean, std = standardisation(x)
    np.testing.assert_array_equal(mean, [2.0, 5.0, 0.0])
    np.testing.assert_array_equal(std, [1.0, 1.0, 1.0])  # constant columns get 1
    assert mean.dtype == std.dtype == np.float32


@pytest.mark.parametrize(
    ("x", "labels", "J", "message"),
    [
        (np.zeros((1, 3)), [0], np.ones((1, 2)), r"\(samples >= 2, features >= 1\)"),
        (np.zeros((3, 2)), [0, 1], np.ones((3, 2)), "labels must be 3 whole numbers"),
        (np.zeros((3, 2)), [0.0, 1.0, 1.0], np.ones((3, 2)), "labels must be 3 whole numbers"),
        (np.zeros((3, 2)), [0, 1, 2], np.ones((3, 2)), r"labels must lie in \[0, 1\], got 0..2"),
        (np.zeros((3, 2)), [0, 1, 1], np.ones((3, 1)), r"deteriorations must be \(3, classes"),
        (np.full((3, 2), np.nan), [0, 1, 1], np.ones((3, 2)), "non-finite"),
        (np.zeros((3, 2)), [0, 1, 1], np.full((3, 2), np.nan), "deteriorations hold NaN"),
    ],
)
def test_refuses_training_data_of_the_wrong_shape(x, labels, J, message):
    with pytest.raises(SpecError, match=message):
        train_classifier(x, np.asarray(labels), J, epochs=1)


def test_refuses_bad_training_settings():
    x, labels, J = _problem(0, 10)
    with pytest.raises(SpecError, match="epochs >= 1"):
        train_classifier(x, labels, J, epochs=0)
    with pytest.raises(SpecError, match="hidden layer widths"):
        train_classifier(x, labels, J, hidden=(8, 0))


@pytest.mark.slow
def test_numpy_logits_equal_a_trained_torch_model():
    """After real training (weights and batch norm statistics of a fit), within 1e-5."""
    torch = require_torch()
    from dnnmrft_cli.training.training import _fit, export_tensors

    x, labels, J = _problem(2, 600, classes=8, features=67)  # the shipped feature width
    mean, std = standardisation(x)
    torch.manual_seed(0)
    inputs = torch.from_numpy((x - mean) / std)
    model = _fit(
        inputs,
        torch.from_numpy(labels.astype(np.int64)),
        torch.from_numpy(J.astype(np.float32)),
        hidden=(256, 128),
        epochs=20,
        batch=100,
        dropout=0.2,
        progress=None,
    )
    with torch.no_grad():
        expected = model(inputs).numpy()
    logits = _network(export_tensors(model, mean, std)).logits(x)
    assert np.abs(expected).max() > 3.0
    np.testing.assert_allclose(logits, expected, rtol=0, atol=1e-5)
