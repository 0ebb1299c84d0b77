"""Where the shipped models live, and checking them before use.

The models are the files of the top-level ``models/`` folder of the repository (network
weights, class tables, the model card). The package maps that folder to the package
``dnnmrft_cli.models`` (``pyproject.toml``), so the same lookup finds it in a checkout,
in an editable install and inside an installed wheel. ``models/manifest.json`` gives the
sha256 of every other file (``{"schema": "dnnmrft.models/1", "files": {name: sha256}}``);
:meth:`Models.load` reads every listed file once, checks its hash, and keeps the checked
bytes, so what is used is exactly what was checked. A missing, tampered or mismatched
file is one :class:`~dnnmrft_cli.errors.ModelFileError` line (exit 5) that names the
file, says what is wrong and how to fix it.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from dnnmrft_cli.errors import ModelFileError
from dnnmrft_cli.identification.network import MAX_FILE_BYTES, Network, read_model_file
from dnnmrft_cli.json_files import read_json_object
from dnnmrft_cli.staging import write_text_atomic

__all__ = [
    "FIX_HINT",
    "MANIFEST",
    "MANIFEST_SCHEMA",
    "MODELS_PACKAGE",
    "Models",
    "is_model_file",
    "manifest_text",
    "models_folder",
    "sha256",
    "write_manifest",
]

#: The manifest's file name inside the models folder.
MANIFEST = "manifest.json"
#: The class tables beside the networks.
INNER_TABLE = "inner_classes.json"
LATERAL_TABLE = "lateral_classes.json"
#: ``"schema"`` of the manifest.
MANIFEST_SCHEMA = "dnnmrft.models/1"
#: The package the ``models/`` folder is installed as.
MODELS_PACKAGE = "dnnmrft_cli.models"
#: How to repair the models, at the end of every message.
FIX_HINT = "reinstall dnnmrft, or regenerate the models with `dnnmrft train`"

_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")
_SHA256 = re.compile(r"[0-9a-f]{64}")
_NOT_MODELS = frozenset({MANIFEST, "__init__.py"})


def _refused(what: str) -> ModelFileError:
    return ModelFileError(f"{what}; {FIX_HINT}")


def sha256(data: bytes) -> str:
    """The lowercase hex sha256 of ``data``."""
    return hashlib.sha256(data).hexdigest()


def models_folder() -> Path:
    """The folder of the installed models (``models/`` of a checkout, or of the wheel)."""
    try:
        folder = resources.files(MODELS_PACKAGE)
    except ModuleNotFoundError as err:
        msg = f"the model package {MODELS_PACKAGE} is not installed"
        raise _refused(msg) from err
    if not isinstance(folder, Path):  # a zip import: the models are read as files
        msg = f"the model package {MODELS_PACKAGE} is not a folder on disk ({folder})"
        raise _refused(msg)
    return folder


def _manifest(folder: Path) -> dict[str, str]:
    """The manifest's ``{name: sha256}``, its shape checked."""
    path = folder / MANIFEST
    try:
        data = read_json_object(path, "model manifest", ModelFileError, MAX_FILE_BYTES)
    except ModelFileError as err:
        raise _refused(str(err)) from err
    if data.get("schema") != MANIFEST_SCHEMA:
        msg = f"model manifest {path}: schema is not {MANIFEST_SCHEMA!r}"
        raise _refused(msg)
    files = data.get("files")
    if not isinstance(files, dict):
        msg = f"model manifest {path}: has no files object"
        raise _refused(msg)
    for name, digest in files.items():
        if not _NAME.fullmatch(name) or name in _NOT_MODELS:
            msg = f"model manifest {path}: {name!r} is not a model file name"
            raise _refused(msg)
        if not isinstance(digest, str) or not _SHA256.fullmatch(digest):
            msg = f"model manifest {path}: the sha256 of {name} is not 64 hex digits"
            raise _refused(msg)
    return dict(files)


@dataclass(frozen=True)
class Models:
    """The model files of one folder, every one checked against the manifest.

    ``files`` maps each file name to its sha256; ``contents`` holds the checked bytes.
    """

    folder: Path
    files: Mapping[str, str]
    contents: Mapping[str, bytes] = field(repr=False)

    @classmethod
    def load(cls, folder: Path | None = None) -> Models:
        """Read and check every file of the manifest (the installed models by default)."""
        folder = models_folder() if folder is None else folder
        files = _manifest(folder)
        contents: dict[str, bytes] = {}
        for name, digest in sorted(files.items()):
            path = folder / name
            try:
                data = read_model_file(path)
            except ModelFileError as err:
                raise _refused(str(err)) from err
            if sha256(data) != digest:
                msg = (
                    f"model file {path}: its sha256 {sha256(data)[:12]}... does not match "
                    f"the manifest's {digest[:12]}... (modified or from another release)"
                )
                raise _refused(msg)
            contents[name] = data
        return cls(folder=folder, files=files, contents=contents)

    def path(self, name: str) -> Path:
        """The path of the checked file ``name``."""
        self.read_bytes(name)
        return self.folder / name

    def read_bytes(self, name: str) -> bytes:
        """The checked bytes of ``name``; a file the manifest does not list is refused."""
        try:
            return self.contents[name]
        except KeyError:
            msg = f"model file {self.folder / name}: not in the manifest {self.folder / MANIFEST}"
            raise _refused(msg) from None

    def read_text(self, name: str) -> str:
        """The checked text (UTF-8) of ``name``."""
        try:
            return self.read_bytes(name).decode("utf-8")
        except UnicodeDecodeError as err:
            msg = f"model file {self.folder / name}: not UTF-8 text"
            raise _refused(msg) from err

    def network(
        self, domain: str, *, feature_version: str | None = None, classes: int | None = None
    ) -> Network:
        """The network of ``domain`` (``inner`` or ``lateral``): ``<domain>.safetensors``.

        Where given, the network must have been trained on ``feature_version`` (the
        features this code computes) and have ``classes`` outputs (its class table's).
        """
        name = f"{domain}.safetensors"
        path = self.folder / name
        data = self.read_bytes(name)
        try:
            network = Network.from_bytes(data, str(path))
        except ModelFileError as err:
            raise _refused(str(err)) from err
        found = network.metadata["feature_version"]
        if network.domain != domain:
            msg = f"model file {path}: trained for domain {network.domain!r}, not {domain!r}"
            raise _refused(msg)
        if feature_version is not None and found != feature_version:
            msg = (
                f"model file {path}: trained on features {found!r}, "
                f"this version computes {feature_version!r}"
            )
            raise _refused(msg)
        if classes is not None and network.classes != classes:
            msg = f"model file {path}: {network.classes} classes, its class table has {classes}"
            raise _refused(msg)
        return network


def is_model_file(path: Path) -> bool:
    """Whether ``path`` is a model file the manifest lists (when it is a plain file).

    Model files are a models folder's plain files but the manifest itself,
    ``__init__.py``, hidden files (staging entries) and compiled Python.
    """
    return (
        _NAME.fullmatch(path.name) is not None
        and path.name not in _NOT_MODELS
        and path.suffix != ".pyc"
        and path.is_file()
    )


def manifest_text(files: Mapping[str, str]) -> str:
    """The manifest listing ``files`` (``{name: sha256}``), as :func:`write_manifest` writes."""
    listing = {"schema": MANIFEST_SCHEMA, "files": dict(sorted(files.items()))}
    return json.dumps(listing, indent=2) + "\n"


def write_manifest(folder: Path) -> dict[str, str]:
    """Hash every model file of ``folder`` into its ``manifest.json``; return the hashes.

    Model files are those :func:`is_model_file` names; the manifest is written atomically.
    """
    files = {
        path.name: sha256(read_model_file(path))
        for path in sorted(folder.iterdir())
        if is_model_file(path)
    }
    write_text_atomic(folder / MANIFEST, manifest_text(files))
    return files
