"""The identification network at run time: a numpy MLP read from safetensors.

The shipped weights are float32 tensors in the safetensors format: an 8-byte
little-endian header length, a JSON header that gives each tensor's ``dtype``, ``shape``
and ``data_offsets`` (begin, end) into the data that follows, and an optional
``"__metadata__"`` object of strings, then the raw little-endian bytes. This module reads
and writes that format itself: reading never unpickles, bounds the sizes (header
:data:`MAX_HEADER_BYTES`, file :data:`MAX_FILE_BYTES`) and checks every offset, dtype
and shape; anything wrong is one :class:`~dnnmrft_cli.errors.ModelFileError` line that
names the file. Inference needs numpy only (torch takes seconds to import).

The network (Ayyad 2020, seed step 7) is an MLP: the input is standardised by the
tensors ``input.mean`` and ``input.std`` (F,), then ``layer{i}.weight`` (out, in) and
``layer{i}.bias`` (out,) for i = 0..L-1 with a ReLU between layers and none after the
last, whose N outputs are the class logits. Batch norm is folded into the linear layers
when the weights are exported (:mod:`dnnmrft_cli.training.training`); dropout is
the identity at inference.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dnnmrft_cli.errors import ModelFileError
from dnnmrft_cli.json_files import json_object, read_bounded
from dnnmrft_cli.staging import write_bytes_atomic

__all__ = [
    "MAX_FILE_BYTES",
    "MAX_HEADER_BYTES",
    "NETWORK_SCHEMA",
    "Network",
    "decode_safetensors",
    "encode_safetensors",
    "read_model_file",
    "read_safetensors",
    "write_network",
    "write_safetensors",
]

#: The largest JSON header read (bytes).
MAX_HEADER_BYTES = 1_000_000
#: The largest model file read (bytes): the issue's bound on all shipped weights.
MAX_FILE_BYTES = 10_000_000
#: ``"schema"`` in the metadata of a network file.
NETWORK_SCHEMA = "dnnmrft.network/1"
#: Metadata keys a network file must carry (besides the schema, features and classes).
REQUIRED_METADATA = ("domain", "feature_version")

_METADATA_KEY = "__metadata__"
_DTYPE = "F32"  # the only dtype of the shipped weights
_ITEM = np.dtype("<f4")
_ENTRY_KEYS = frozenset({"dtype", "shape", "data_offsets"})
_MAX_RANK = 8

Tensors = Mapping[str, NDArray[np.float32]]


def _error(name: str, what: str) -> ModelFileError:
    return ModelFileError(f"model file {name}: {what}")


# --- safetensors -----------------------------------------------------------------------


def _parse_header(raw: bytes, name: str) -> dict[str, object]:
    """The header's JSON object, strictly (no repeated key, no NaN or Infinity)."""
    return json_object(raw, f"model file {name}: the header", ModelFileError, strict=True)


def _metadata(value: object, name: str) -> dict[str, str]:
    if not isinstance(value, dict) or not all(
        isinstance(k, str) and isinstance(v, str) for k, v in value.items()
    ):
        raise _error(name, "the header's __metadata__ is not an object of strings")
    return dict(value)


def _is_count(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def _entry(tensor: str, value: object, name: str, size: int) -> tuple[tuple[int, ...], int, int]:
    """Shape and (begin, end) of one tensor entry, checked against the data's size."""
    if not isinstance(value, dict) or set(value) != _ENTRY_KEYS:
        raise _error(name, f"tensor {tensor!r} needs exactly dtype, shape and data_offsets")
    if value["dtype"] != _DTYPE:
        raise _error(name, f"tensor {tensor!r} has dtype {value['dtype']!r}; only F32 is read")
    shape = value["shape"]
    if not isinstance(shape, list) or len(shape) > _MAX_RANK or not all(map(_is_count, shape)):
        raise _error(name, f"tensor {tensor!r} has shape {shape!r}, not a list of sizes")
    offsets = value["data_offsets"]
    if not (isinstance(offsets, list) and len(offsets) == 2 and all(map(_is_count, offsets))):
        raise _error(name, f"tensor {tensor!r} has data_offsets {offsets!r}, not [begin, end]")
    begin, end = offsets
    if begin > end:
        raise _error(
            name, f"tensor {tensor!r} has data_offsets [{begin}, {end}] ending before they begin"
        )
    if end > size:
        raise _error(
            name,
            f"tensor {tensor!r} has data_offsets [{begin}, {end}] outside the {size} data bytes",
        )
    count = int(np.prod(shape, dtype=object))
    if end - begin != count * _ITEM.itemsize:
        raise _error(
            name,
            f"tensor {tensor!r} of shape {shape} needs {count * _ITEM.itemsize} bytes, "
            f"its data_offsets give {end - begin}",
        )
    return tuple(shape), begin, end


def decode_safetensors(
    data: bytes, name: str
) -> tuple[dict[str, NDArray[np.float32]], dict[str, str]]:
    """Tensors (read-only float32 arrays) and metadata of a safetensors file's bytes.

    ``name`` (the file) is only used in the messages. The tensors' byte ranges must cover
    the data exactly, in order, without gaps or overlaps.
    """
    if len(data) > MAX_FILE_BYTES:
        raise _error(name, f"{len(data)} bytes exceed the limit of {MAX_FILE_BYTES} bytes")
    if len(data) < 8:
        raise _error(name, f"{len(data)} bytes are too short for the 8-byte header length")
    (length,) = struct.unpack("<Q", data[:8])
    if length > MAX_HEADER_BYTES:
        raise _error(name, f"header length {length} exceeds the limit of {MAX_HEADER_BYTES} bytes")
    if 8 + length > len(data):
        raise _error(
            name, f"truncated: the header needs {length} bytes, {len(data) - 8} follow its length"
        )
    header = _parse_header(data[8 : 8 + length], name)
    payload = memoryview(data)[8 + length :]
    metadata = _metadata(header.pop(_METADATA_KEY, {}), name)
    entries = {key: _entry(key, value, name, len(payload)) for key, value in header.items()}
    position = 0
    for tensor, (_, begin, end) in sorted(entries.items(), key=lambda item: item[1][1:]):
        if begin != position:
            what = "overlaps the one before" if begin < position else f"leaves a gap at {position}"
            raise _error(name, f"tensor {tensor!r} at data offset {begin} {what}")
        position = end
    if position != len(payload):
        raise _error(
            name, f"truncated or padded: tensors end at {position} of {len(payload)} bytes"
        )
    tensors = {
        tensor: np.frombuffer(payload[begin:end], dtype=_ITEM).astype(np.float32).reshape(shape)
        for tensor, (shape, begin, end) in entries.items()
    }
    for array in tensors.values():
        array.flags.writeable = False
    return tensors, metadata


def read_safetensors(path: Path) -> tuple[dict[str, NDArray[np.float32]], dict[str, str]]:
    """Tensors and metadata of the safetensors file ``path`` (see :func:`decode_safetensors`)."""
    return decode_safetensors(read_model_file(path), str(path))


def read_model_file(path: Path) -> bytes:
    """The bytes of a model file, at most :data:`MAX_FILE_BYTES` (``json_files.read_bounded``)."""
    return read_bounded(path, "model file", ModelFileError, MAX_FILE_BYTES)


def encode_safetensors(tensors: Mapping[str, ArrayLike], metadata: Mapping[str, str]) -> bytes:
    """The safetensors bytes of ``tensors`` (as float32, in name order) and ``metadata``.

    The header is padded with spaces to a multiple of 8 bytes, as the reference
    implementation does, so every tensor's data is aligned.
    """
    arrays = {key: np.asarray(tensors[key], dtype=_ITEM, order="C") for key in sorted(tensors)}
    header: dict[str, object] = {}
    if metadata:
        header[_METADATA_KEY] = {str(k): str(v) for k, v in metadata.items()}
    position = 0
    for key, array in arrays.items():
        if not key or key == _METADATA_KEY:
            msg = f"tensor name {key!r} is not allowed"
            raise ValueError(msg)
        header[key] = {
            "dtype": _DTYPE,
            "shape": list(array.shape),
            "data_offsets": [position, position + array.nbytes],
        }
        position += array.nbytes
    text = json.dumps(header, separators=(",", ":"), allow_nan=False).encode("utf-8")
    text += b" " * (-len(text) % 8)
    return b"".join([struct.pack("<Q", len(text)), text, *(a.tobytes() for a in arrays.values())])




def write_safetensors(
    path: Path, tensors: Mapping[str, ArrayLike], metadata: Mapping[str, str]
) -> None:
    """Write ``tensors`` and ``metadata`` to ``path`` as safetensors, atomically."""
    try:
        write_bytes_atomic(path, encode_safetensors(tensors, metadata))
    except OSError as err:
        raise _error(str(path), f"cannot be written ({err.strerror or err})") from err


# --- the network -------------------------------------------------------------------------


def _count(metadata: Mapping[str, str], key: str, name: str) -> int:
    text = metadata.get(key, "")
    if not text.isdigit() or int(text) < 1:
        raise _error(name, f"metadata {key} is {text!r}, not a positive whole number")
    return int(text)


def _checked_metadata(metadata: Mapping[str, str], name: str) -> tuple[int, int]:
    """Features F and classes N of a network's metadata, its schema and keys checked."""
    if metadata.get("schema") != NETWORK_SCHEMA:
        schema = metadata.get("schema")
        raise _error(name, f"metadata schema is {schema!r}, not {NETWORK_SCHEMA!r}")
    for key in REQUIRED_METADATA:
        if not metadata.get(key):
            raise _error(name, f"metadata has no {key}")
    return _count(metadata, "features", name), _count(metadata, "classes", name)


def _checked_layers(
    tensors: Mapping[str, NDArray[np.float32]], features: int, name: str
) -> list[tuple[NDArray[np.float32], NDArray[np.float32]]]:
    layers: list[tuple[NDArray[np.float32], NDArray[np.float32]]] = []
    width = features
    while f"layer{len(layers)}.weight" in tensors:
        i = len(layers)
        weight, bias = tensors[f"layer{i}.weight"], tensors.get(f"layer{i}.bias")
        if weight.ndim != 2 or weight.shape[1] != width or weight.shape[0] < 1:
            raise _error(name, f"layer{i}.weight has shape {weight.shape}, expected (out, {width})")
        if bias is None or bias.shape != (weight.shape[0],):
            shape = None if bias is None else bias.shape
            raise _error(name, f"layer{i}.bias has shape {shape}, expected ({weight.shape[0]},)")
        layers.append((weight, bias))
        width = weight.shape[0]
    if not layers:
        raise _error(name, "has no layer0.weight")
    return layers


@dataclass(frozen=True)
class Network:
    """The identification MLP, float32, numpy only.

    ``mean`` and ``std`` (F,) standardise the input; ``layers`` are (weight (out, in),
    bias (out,)) pairs with a ReLU between them; ``metadata`` is the file's header
    metadata (``schema``, ``domain``, ``features``, ``classes``, ``feature_version``, and
    whatever else the training wrote). ``source`` names the file in messages.
    """

    mean: NDArray[np.float32] = field(repr=False)
    std: NDArray[np.float32] = field(repr=False)
    layers: tuple[tuple[NDArray[np.float32], NDArray[np.float32]], ...] = field(repr=False)
    metadata: Mapping[str, str]
    source: str

    @classmethod
    def load(cls, path: Path) -> Network:
        """The network in the safetensors file ``path``, every tensor checked."""
        return cls.from_bytes(read_model_file(path), str(path))

    @classmethod
    def from_bytes(cls, data: bytes, name: str) -> Network:
        """The network in safetensors bytes (``name``: the file, for messages)."""
        tensors, metadata = decode_safetensors(data, name)
        return cls.from_tensors(tensors, metadata, name)

    @classmethod
    def from_tensors(
        cls, tensors: Mapping[str, ArrayLike], metadata: Mapping[str, str], name: str
    ) -> Network:
        """The network of ``tensors`` and ``metadata``, checked as a file would be."""
        arrays = {k: np.asarray(v, dtype=np.float32) for k, v in tensors.items()}
        features, classes = _checked_metadata(metadata, name)
        for key in ("input.mean", "input.std"):
            if key not in arrays or arrays[key].shape != (features,):
                shape = arrays[key].shape if key in arrays else None
                raise _error(name, f"{key} has shape {shape}, expected ({features},)")
        layers = _checked_layers(arrays, features, name)
        if layers[-1][0].shape[0] != classes:
            raise _error(
                name, f"the last layer has {layers[-1][0].shape[0]} outputs for {classes} classes"
            )
        expected = {"input.mean", "input.std"} | {
            f"layer{i}.{part}" for i in range(len(layers)) for part in ("weight", "bias")
        }
        if extra := sorted(set(arrays) - expected):
            raise _error(name, f"has unexpected tensors {', '.join(extra)}")
        for key, array in arrays.items():
            if not np.all(np.isfinite(array)):
                raise _error(name, f"{key} holds non-finite values")
        if not np.all(arrays["input.std"] > 0):
            raise _error(name, "input.std is not positive everywhere")
        return cls(
            mean=arrays["input.mean"],
            std=arrays["input.std"],
            layers=tuple(layers),
            metadata=dict(metadata),
            source=name,
        )

    @property
    def features(self) -> int:
        """F, the input width."""
        return int(self.mean.shape[0])

    @property
    def classes(self) -> int:
        """N, the number of classes (logits)."""
        return int(self.layers[-1][0].shape[0])

    @property
    def domain(self) -> str:
        """The domain the network was trained on (``inner`` or ``lateral``)."""
        return self.metadata["domain"]

    def tensors(self) -> dict[str, NDArray[np.float32]]:
        """The tensors as they are stored (for writing the network back)."""
        out = {"input.mean": self.mean, "input.std": self.std}
        for i, (weight, bias) in enumerate(self.layers):
            out[f"layer{i}.weight"] = weight
            out[f"layer{i}.bias"] = bias
        return out

    def logits(self, x: ArrayLike) -> NDArray[np.float32]:
        """Class logits (B, N) of inputs ``x`` (B, F), in float32."""
        h = np.asarray(x, dtype=np.float32)
        if h.ndim != 2 or h.shape[1] != self.features:
            raise _error(
                self.source,
                f"takes inputs of {self.features} features, got shape {h.shape}: "
                "the model does not match this version's features",
            )
        h = (h - self.mean) / self.std
        last = len(self.layers) - 1
        for i, (weight, bias) in enumerate(self.layers):
            h = h @ weight.T + bias
            if i < last:
                np.maximum(h, 0.0, out=h)
        return h

    def probabilities(self, x: ArrayLike) -> NDArray[np.float32]:
        """Softmax of :meth:`logits` (B, N); each row sums to one."""
        z = self.logits(x)
        e: NDArray[np.float32] = np.exp(z - z.max(axis=1, keepdims=True))
        out: NDArray[np.float32] = e / e.sum(axis=1, keepdims=True)
        return out


def write_network(
    path: Path, tensors: Mapping[str, ArrayLike], metadata: Mapping[str, str]
) -> Network:
    """Write a network file atomically and return the network as it will load.

    ``metadata`` gives at least ``domain`` and ``feature_version`` (strings; more keys
    such as the seed are kept); ``schema``, ``features`` and ``classes`` are filled in
    from the tensors. The tensors are checked as :meth:`Network.load` checks a file, so
    a file that would be refused is never written.
    """
    full = dict(metadata)
    full["schema"] = NETWORK_SCHEMA
    arrays = {k: np.asarray(v, dtype=np.float32) for k, v in tensors.items()}
    if "input.mean" in arrays:
        full["features"] = str(arrays["input.mean"].shape[0])
    depth = 0
    while f"layer{depth}.weight" in arrays:
        depth += 1
    if depth:
        full["classes"] = str(arrays[f"layer{depth - 1}.weight"].shape[0])
    network = Network.from_tensors(arrays, full, str(path))
    write_safetensors(path, network.tensors(), full)
    return network
