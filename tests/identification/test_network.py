"""The numpy network and its safetensors reader/writer: format, refusals, and torch equality."""

from __future__ import annotations

import itertools
import json
import os
import re
import struct

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from dnnmrft_cli.errors import EXIT_MODEL, ModelFileError
from dnnmrft_cli.identification.network import (
    MAX_FILE_BYTES,
    MAX_HEADER_BYTES,
    Network,
    decode_safetensors,
    encode_safetensors,
    read_safetensors,
    write_network,
    write_safetensors,
)

META = {"domain": "inner", "feature_version": "test/1"}


def require_torch():
    """torch, or a skip with the reason (a failure under CI, which installs the train extra)."""
    try:
        import torch
    except ImportError:
        reason = "torch is not installed (pip install -e '.[train]')"
        if os.environ.get("CI", "").strip().lower() == "true":
            pytest.fail(f"{reason}; CI needs it", pytrace=False)
        pytest.skip(reason)
    return torch


def _file(header: dict, data: bytes = b"", *, length: int | None = None) -> bytes:
    """A safetensors file built by hand from the format's description."""
    text = json.dumps(header).encode()
    return struct.pack("<Q", len(text) if length is None else length) + text + data


def _tensors(rng: np.random.Generator, widths=(5, 7, 4, 3)) -> dict[str, np.ndarray]:
    out = {
        "input.mean": rng.normal(size=widths[0]).astype(np.float32),
        "input.std": rng.uniform(0.5, 2.0, size=widths[0]).astype(np.float32),
    }
    for i, (n_in, n_out) in enumerate(itertools.pairwise(widths)):
        out[f"layer{i}.weight"] = rng.normal(size=(n_out, n_in)).astype(np.float32)
        out[f"layer{i}.bias"] = rng.normal(size=n_out).astype(np.float32)
    return out


# --- the format --------------------------------------------------------------------------


def test_reads_a_file_built_by_hand_from_the_format():
    a = np.array([[1.0, -2.5, 3.25]], dtype="<f4")
    b = np.array([0.5, 7.0], dtype="<f4")
    header = {
        "__metadata__": {"schema": "x"},
        "b": {"dtype": "F32", "shape": [2], "data_offsets": [12, 20]},
        "a": {"dtype": "F32", "shape": [1, 3], "data_offsets": [0, 12]},
    }
    tensors, metadata = decode_safetensors(_file(header, a.tobytes() + b.tobytes()), "f")
    assert metadata == {"schema": "x"}
    np.testing.assert_array_equal(tensors["a"], a)
    np.testing.assert_array_equal(tensors["b"], b)
    assert tensors["a"].dtype == np.float32
    assert not tensors["a"].flags.writeable


def test_written_files_follow_the_format():
    data = encode_safetensors({"w": np.eye(2), "v": [1.0, 2.0, 3.0]}, {"k": "v"})
    (length,) = struct.unpack("<Q", data[:8])
    assert length % 8 == 0  # padded so tensors are aligned
    header = json.loads(data[8 : 8 + length])
    assert header["__metadata__"] == {"k": "v"}
    assert header["v"] == {"dtype": "F32", "shape": [3], "data_offsets": [0, 12]}
    assert header["w"] == {"dtype": "F32", "shape": [2, 2], "data_offsets": [12, 28]}
    body = data[8 + length :]
    assert struct.unpack("<3f", body[:12]) == (1.0, 2.0, 3.0)
    assert struct.unpack("<4f", body[12:]) == (1.0, 0.0, 0.0, 1.0)


names = st.text(st.characters(codec="utf-8", exclude_categories=("Cs",)), min_size=1, max_size=8)
shapes = st.lists(st.integers(0, 4), max_size=3).map(tuple)
tensor = shapes.flatmap(lambda s: arrays(np.float32, s, elements=st.floats(width=32)))


@given(
    tensors=st.dictionaries(names.filter(lambda n: n != "__metadata__"), tensor, max_size=5),
    metadata=st.dictionaries(names, st.text(max_size=10), max_size=3),
)
def test_round_trip(tensors, metadata):
    back, meta = decode_safetensors(encode_safetensors(tensors, metadata), "mem")
    assert meta == metadata
    assert set(back) == set(tensors)
    for key, value in tensors.items():
        assert back[key].shape == value.shape
        np.testing.assert_array_equal(back[key], value)  # NaN equals NaN here


def test_round_trip_through_a_file(tmp_path):
    tensors = _tensors(np.random.default_rng(1))
    write_safetensors(tmp_path / "n.safetensors", tensors, {"a": "b"})
    back, meta = read_safetensors(tmp_path / "n.safetensors")
    assert meta == {"a": "b"}
    for key, value in tensors.items():
        np.testing.assert_array_equal(back[key], value)
    assert [p.name for p in tmp_path.iterdir()] == ["n.safetensors"]  # no staging left


GOOD = {"t": {"dtype": "F32", "shape": [2], "data_offsets": [0, 8]}}
EIGHT = b"\0" * 8


MALFORMED = [
    (b"\1\0\0", "3 bytes are too short for the 8-byte header length"),
    (
        struct.pack("<Q", MAX_HEADER_BYTES + 1) + b"{}",
        f"header length {MAX_HEADER_BYTES + 1} exceeds the limit of {MAX_HEADER_BYTES} bytes",
    ),
    (
        _file(GOOD, length=200),
        f"truncated: the header needs 200 bytes, {len(json.dumps(GOOD))} follow its length",
    ),
    (_file(GOOD, EIGHT[:5]), "tensor 't' has data_offsets [0, 8] outside the 5 data bytes"),
    (_file(GOOD, EIGHT + b"\0"), "truncated or padded: tensors end at 8 of 9 bytes"),
    (
        _file({"t": {"dtype": "F16", "shape": [4], "data_offsets": [0, 8]}}, EIGHT),
        "tensor 't' has dtype 'F16'; only F32 is read",
    ),
    (
        _file({"t": {"dtype": "F32", "shape": [3], "data_offsets": [0, 8]}}, EIGHT),
        "tensor 't' of shape [3] needs 12 bytes, its data_offsets give 8",
    ),
    (
        _file({"t": {"dtype": "F32", "shape": [-2], "data_offsets": [0, 8]}}, EIGHT),
        "tensor 't' has shape [-2], not a list of sizes",
    ),
    (
        _file({"t": {"dtype": "F32", "shape": [2], "data_offsets": [8, 0]}}, EIGHT),
        "tensor 't' has data_offsets [8, 0] ending before they begin",
    ),
    (
        _file({"t": {"dtype": "F32", "shape": [2], "data_offsets": [0]}}, EIGHT),
        "tensor 't' has data_offsets [0], not [begin, end]",
    ),
    (
        _file(
            {
                "a": {"dtype": "F32", "shape": [2], "data_offsets": [0, 8]},
                "b": {"dtype": "F32", "shape": [1], "data_offsets": [4, 8]},
            },
            EIGHT,
        ),
        "tensor 'b' at data offset 4 overlaps the one before",
    ),
    (
        _file({"t": {"dtype": "F32", "shape": [1], "data_offsets": [4, 8]}}, EIGHT),
        "tensor 't' at data offset 4 leaves a gap at 0",
    ),
    (
        _file({"t": {"dtype": "F32", "shape": [2]}}, EIGHT),
        "tensor 't' needs exactly dtype, shape and data_offsets",
    ),
    (_file({"__metadata__": {"a": 1}}), "the header's __metadata__ is not an object of strings"),
    (_file([1, 2]), "the header does not hold a JSON object"),
    (
        struct.pack("<Q", 13) + b'{"a":1,"a":2}',
        "the header is not valid JSON (duplicate key 'a')",
    ),
    (struct.pack("<Q", 9) + b'{"a":NaN}', "the header is not valid JSON (NaN is not JSON)"),
    (
        struct.pack("<Q", 200_000) + b"[" * 100_000 + b"]" * 100_000,
        "the header is nested too deeply",
    ),
    (struct.pack("<Q", 4) + b'{"\xff"', "the header is not UTF-8 text"),
]


@pytest.mark.parametrize(("data", "message"), MALFORMED, ids=[m for _, m in MALFORMED])
def test_refuses_malformed_files_with_one_line(tmp_path, data, message):
    path = tmp_path / "bad.safetensors"
    path.write_bytes(data)
    with pytest.raises(ModelFileError) as info:
        read_safetensors(path)
    assert str(info.value) == f"model file {path}: {message}"
    assert info.value.exit_code == EXIT_MODEL


VALID = encode_safetensors({"a": np.eye(3), "b": [1.0, 2.0]}, {"k": "v"})


def _edited(edits: list[tuple[int, int]]) -> bytes:
    data = bytearray(VALID)
    for index, value in edits:
        data[index] = value
    return bytes(data)


@given(
    st.one_of(
        st.binary(max_size=200),
        st.lists(st.tuples(st.integers(0, len(VALID) - 1), st.integers(0, 255)), max_size=4).map(
            _edited
        ),
        st.integers(0, len(VALID) - 1).map(lambda n: VALID[:n]),
    )
)
def test_any_bytes_give_tensors_or_one_model_file_error(data):
    """Random bytes, valid files with a few bytes changed, and truncations of them."""
    message = ""
    try:
        tensors, _ = decode_safetensors(data, "fuzz")
    except ModelFileError as err:
        message = str(err)
    else:
        assert all(t.dtype == np.float32 for t in tensors.values())
    if message:
        assert message.startswith("model file fuzz: ")
        assert "\n" not in message


def test_refuses_a_file_over_the_size_limit_without_reading_it(tmp_path):
    path = tmp_path / "big.safetensors"
    with path.open("wb") as handle:
        handle.truncate(MAX_FILE_BYTES + 1)  # sparse: no 10 MB written
    with pytest.raises(ModelFileError) as info:
        Network.load(path)
    message = f"is {MAX_FILE_BYTES + 1} bytes, more than the {MAX_FILE_BYTES} read"
    assert str(info.value) == f"model file {path} {message}"


def test_refuses_a_missing_file_and_a_folder(tmp_path):
    with pytest.raises(ModelFileError, match=r"missing\.safetensors does not exist$"):
        Network.load(tmp_path / "missing.safetensors")
    with pytest.raises(ModelFileError, match="is not a regular file"):
        Network.load(tmp_path)


# --- the network -------------------------------------------------------------------------


def test_logits_are_the_standardised_mlp(tmp_path):
    rng = np.random.default_rng(2)
    tensors = _tensors(rng)
    path = tmp_path / "inner.safetensors"
    written = write_network(path, tensors, {**META, "seed": "7"})
    network = Network.load(path)
    assert (network.features, network.classes, network.domain) == (5, 3, "inner")
    assert network.metadata == {
        "schema": "dnnmrft.network/1",
        "domain": "inner",
        "feature_version": "test/1",
        "seed": "7",
        "features": "5",
        "classes": "3",
    }
    x = rng.normal(size=(9, 5)).astype(np.float32)
    h = (x.astype(np.float64) - tensors["input.mean"]) / tensors["input.std"]
    for i in range(3):
        h = h @ tensors[f"layer{i}.weight"].T.astype(np.float64) + tensors[f"layer{i}.bias"]
        h = np.maximum(h, 0.0) if i < 2 else h
    logits = network.logits(x)
    assert logits.dtype == np.float32
    assert logits.shape == (9, 3)
    np.testing.assert_allclose(logits, h, rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(written.logits(x), logits)
    p = network.probabilities(x)
    expected = np.exp(h - h.max(axis=1, keepdims=True))
    np.testing.assert_allclose(p, expected / expected.sum(axis=1, keepdims=True), atol=1e-6)
    np.testing.assert_allclose(p.sum(axis=1), 1.0, atol=1e-6)


def test_logits_refuse_inputs_of_another_width(tmp_path):
    network = write_network(tmp_path / "n.safetensors", _tensors(np.random.default_rng(0)), META)
    with pytest.raises(ModelFileError, match=r"takes inputs of 5 features, got shape \(2, 4\)"):
        network.logits(np.zeros((2, 4)))


def _broken(change):
    tensors = _tensors(np.random.default_rng(3))
    metadata = {**META, "schema": "dnnmrft.network/1", "features": "5", "classes": "3"}
    change(tensors, metadata)
    return tensors, metadata


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda t, m: m.update(schema="other/1"), "metadata schema is 'other/1'"),
        (lambda t, m: m.pop("domain"), "metadata has no domain"),
        (lambda t, m: m.update(classes="3.0"), "metadata classes is '3.0', not a positive whole"),
        (lambda t, m: m.update(classes="4"), "the last layer has 3 outputs for 4 classes"),
        (lambda t, m: t.pop("layer1.bias"), r"layer1.bias has shape None, expected \(4,\)"),
        (
            lambda t, m: t.update({"layer1.weight": np.zeros((4, 6), np.float32)}),
            r"layer1.weight has shape \(4, 6\), expected \(out, 7\)",
        ),
        (lambda t, m: t.pop("input.std"), r"input.std has shape None, expected \(5,\)"),
        (
            lambda t, m: t.update({"layer4.weight": np.zeros((1, 1), np.float32)}),
            "has unexpected tensors layer4.weight",
        ),
        (lambda t, m: t["layer0.bias"].__setitem__(2, np.inf), "layer0.bias holds non-finite"),
        (lambda t, m: t["input.std"].__setitem__(0, 0.0), "input.std is not positive everywhere"),
    ],
)
def test_refuses_tensors_that_are_not_a_network(tmp_path, change, message):
    tensors, metadata = _broken(change)
    path = tmp_path / "n.safetensors"
    write_safetensors(path, tensors, metadata)
    with pytest.raises(ModelFileError, match=f"^model file {re.escape(str(path))}: {message}"):
        Network.load(path)


def test_write_network_never_writes_a_network_that_would_be_refused(tmp_path):
    tensors = _tensors(np.random.default_rng(4))
    tensors["input.std"][1] = -1.0
    path = tmp_path / "n.safetensors"
    with pytest.raises(ModelFileError, match=r"input\.std is not positive"):
        write_network(path, tensors, META)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow  # imports torch (2-6 s here)
def test_numpy_logits_equal_the_torch_model_in_eval_mode(tmp_path):
    """The exported (batch norm folded) numpy network against the torch model, float32."""
    torch = require_torch()
    from dnnmrft_cli.training.training import build_model, export_tensors

    rng = np.random.default_rng(5)
    features, classes = 40, 12
    x = rng.normal(3.0, 2.0, size=(256, features)).astype(np.float32)
    mean, std = x.mean(axis=0), x.std(axis=0)
    torch.manual_seed(0)
    model = build_model(features, classes, (64, 32), dropout=0.3)
    with torch.no_grad():  # batch norm with statistics and affine parameters far from 1/0
        for module in model:
            if isinstance(module, torch.nn.BatchNorm1d):
                size = module.num_features
                module.running_mean.copy_(torch.from_numpy(rng.normal(size=size)))
                module.running_var.copy_(torch.from_numpy(rng.uniform(0.2, 3.0, size)))
                module.weight.copy_(torch.from_numpy(rng.uniform(0.5, 2.0, size)))
                module.bias.copy_(torch.from_numpy(rng.normal(size=size)))
    model.eval()
    path = tmp_path / "inner.safetensors"
    write_network(path, export_tensors(model, mean, std), META)
    with torch.no_grad():
        expected = model(torch.from_numpy((x - mean) / std)).numpy()
    logits = Network.load(path).logits(x)
    assert np.abs(expected).max() > 1.0  # logits of a useful size, not all near zero
    np.testing.assert_allclose(logits, expected, rtol=0, atol=1e-5)
