"""The shipped models: where they are found, the manifest's check, and the wheel."""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pytest

import dnnmrft_cli
from dnnmrft_cli.errors import EXIT_MODEL, ModelFileError
from dnnmrft_cli.identification.model_files import (
    FIX_HINT,
    MANIFEST,
    Models,
    models_folder,
    write_manifest,
)
from dnnmrft_cli.identification.network import write_network

ROOT = Path(__file__).resolve().parents[2]


def _tiny_tensors(seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {
        "input.mean": rng.normal(size=4).astype(np.float32),
        "input.std": np.ones(4, np.float32),
        "layer0.weight": rng.normal(size=(6, 4)).astype(np.float32),
        "layer0.bias": rng.normal(size=6).astype(np.float32),
        "layer1.weight": rng.normal(size=(3, 6)).astype(np.float32),
        "layer1.bias": rng.normal(size=3).astype(np.float32),
    }


def make_models(folder: Path) -> dict[str, str]:
    """A small but complete models folder (a network, a class table, a card, the manifest)."""
    folder.mkdir(parents=True, exist_ok=True)
    write_network(
        folder / "inner.safetensors", _tiny_tensors(), {"domain": "inner", "feature_version": "t"}
    )
    (folder / "inner_classes.json").write_text('{"schema": "dnnmrft.classes/1"}\n')
    (folder / "card.md").write_text("# test models\n")
    return write_manifest(folder)


@pytest.fixture
def models(tmp_path) -> Path:
    folder = tmp_path / "models"
    make_models(folder)
    return folder


def _refusal(folder: Path, what: str) -> str:
    return f"{what}; {FIX_HINT}"


def test_loads_checked_files(models):
    loaded = Models.load(models)
    manifest = json.loads((models / MANIFEST).read_text())
    assert manifest["schema"] == "dnnmrft.models/1"
    assert set(loaded.files) == {"inner.safetensors", "inner_classes.json", "card.md"}
    for name, digest in manifest["files"].items():  # an independent hash of each file
        assert hashlib.sha256((models / name).read_bytes()).hexdigest() == digest
        assert loaded.files[name] == digest
    assert loaded.read_text("card.md") == "# test models\n"
    assert loaded.path("inner_classes.json") == models / "inner_classes.json"
    network = loaded.network("inner")
    assert (network.features, network.classes) == (4, 3)
    assert network.logits(np.zeros((2, 4))).shape == (2, 3)


def test_write_manifest_hashes_only_model_files(models):
    (models / "__init__.py").write_text('"""models"""\n')
    (models / ".card.md.123.abc.tmp").write_text("staging")
    (models / "__pycache__").mkdir()
    assert set(write_manifest(models)) == {"inner.safetensors", "inner_classes.json", "card.md"}


def test_refuses_a_tampered_file(models):
    path = models / "inner.safetensors"
    data = bytearray(path.read_bytes())
    data[-1] ^= 0x01  # one bit of the last weight
    path.write_bytes(bytes(data))
    expected_digest = json.loads((models / MANIFEST).read_text())["files"]["inner.safetensors"]
    actual = hashlib.sha256(bytes(data)).hexdigest()
    with pytest.raises(ModelFileError) as info:
        Models.load(models)
    assert str(info.value) == (
        f"model file {path}: its sha256 {actual[:12]}... does not match the manifest's "
        f"{expected_digest[:12]}... (modified or from another release); {FIX_HINT}"
    )
    assert info.value.exit_code == EXIT_MODEL
    assert "\n" not in str(info.value)


def test_refuses_a_missing_file_and_a_missing_manifest(models):
    (models / "card.md").unlink()
    with pytest.raises(ModelFileError) as info:
        Models.load(models)
    assert str(info.value) == f"model file {models / 'card.md'} does not exist; {FIX_HINT}"
    (models / MANIFEST).unlink()
    with pytest.raises(ModelFileError) as info:
        Models.load(models)
    assert str(info.value) == f"model manifest {models / MANIFEST} does not exist; {FIX_HINT}"


@pytest.mark.parametrize(
    ("manifest", "what"),
    [
        ("not json", "not valid JSON"),
        ('{"schema": "other/1", "files": {}}', "schema is not 'dnnmrft.models/1'"),
        ('{"schema": "dnnmrft.models/1"}', "has no files object"),
        (
            '{"schema": "dnnmrft.models/1", "files": {"../etc/passwd": "' + "0" * 64 + '"}}',
            "'../etc/passwd' is not a model file name",
        ),
        (
            '{"schema": "dnnmrft.models/1", "files": {"card.md": "abc"}}',
            "the sha256 of card.md is not 64 hex digits",
        ),
    ],
)
def test_refuses_a_malformed_manifest(models, manifest, what):
    (models / MANIFEST).write_text(manifest)
    with pytest.raises(ModelFileError, match=re.escape(what) + ".*" + re.escape(FIX_HINT)):
        Models.load(models)


def test_refuses_files_the_manifest_does_not_list(models):
    loaded = Models.load(models)
    with pytest.raises(ModelFileError, match=r"lateral\.safetensors: not in the manifest"):
        loaded.network("lateral")


def test_refuses_a_network_of_another_domain(models):
    write_network(
        models / "inner.safetensors", _tiny_tensors(), {"domain": "lateral", "feature_version": "t"}
    )
    write_manifest(models)
    with pytest.raises(ModelFileError, match="trained for domain 'lateral', not 'inner'"):
        Models.load(models).network("inner")


def test_refuses_a_network_of_other_features_or_classes(models):
    loaded = Models.load(models)
    assert loaded.network("inner", feature_version="t", classes=3).classes == 3
    path = models / "inner.safetensors"
    with pytest.raises(ModelFileError) as info:
        loaded.network("inner", feature_version="phase64/2")
    assert str(info.value) == (
        f"model file {path}: trained on features 't', this version computes 'phase64/2'; {FIX_HINT}"
    )
    with pytest.raises(ModelFileError, match="3 classes, its class table has 5"):
        loaded.network("inner", classes=5)


def test_refuses_a_listed_network_that_is_not_one(models):
    (models / "inner.safetensors").write_bytes(b"\0" * 16)
    write_manifest(models)  # matching hash: the content itself is refused
    with pytest.raises(ModelFileError, match=r"header is not valid JSON.*" + re.escape(FIX_HINT)):
        Models.load(models).network("inner")


def test_loading_the_models_imports_neither_torch_nor_scipy():
    script = (
        "import sys\n"
        "import dnnmrft_cli.identification.model_files, dnnmrft_cli.training.training\n"
        "print(sorted(m for m in ('torch', 'scipy', 'numba', 'control') if m in sys.modules))\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", script], check=True, capture_output=True, text=True, timeout=60
    )
    assert result.stdout.strip() == "[]"


# --- packaging ---------------------------------------------------------------------------


def test_refuses_a_missing_model_package(monkeypatch):
    from dnnmrft_cli.identification import model_files

    monkeypatch.setattr(model_files, "MODELS_PACKAGE", "dnnmrft_cli.no_such_models")
    with pytest.raises(ModelFileError) as info:
        Models.load()
    assert str(info.value) == (
        f"the model package dnnmrft_cli.no_such_models is not installed; {FIX_HINT}"
    )


def test_the_models_folder_of_a_checkout_is_models():
    if Path(dnnmrft_cli.__file__).resolve().parent != ROOT / "dnnmrft_cli":
        pytest.skip("the package is not imported from this checkout")
    assert models_folder().resolve() == ROOT / "models"


def test_pyproject_lists_every_package_and_maps_models():
    setuptools = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    folders = {
        ".".join(path.parent.relative_to(ROOT).parts)
        for path in (ROOT / "dnnmrft_cli").rglob("*.py")
        if "__pycache__" not in path.parts
    }
    assert set(setuptools["packages"]) == folders | {"dnnmrft_cli.models"}
    assert setuptools["package-dir"] == {"dnnmrft_cli.models": "models"}
    assert (ROOT / "models" / "__init__.py").is_file()
    patterns = setuptools["package-data"]["dnnmrft_cli.models"]
    for path in (ROOT / "models").iterdir():  # every shipped model file is package data
        if path.is_file() and path.name != "__init__.py":
            assert any(path.match(p) for p in patterns), path.name


def _setuptools_version() -> tuple[int, ...]:
    try:
        import setuptools
    except ImportError:
        return (0,)
    return tuple(int(part) for part in re.findall(r"\d+", setuptools.__version__)[:2])


@pytest.mark.slow
def test_the_wheel_carries_the_models_and_identifies_with_them(tmp_path):
    """Build the wheel offline from a copy of the checkout, then load its models from it."""
    if _setuptools_version() < (77, 0):  # the licence expression in pyproject needs 77
        reason = "setuptools >= 77 is needed to build the wheel offline (the train extra has it)"
        if os.environ.get("CI", "").strip().lower() == "true":
            pytest.fail(f"{reason}; CI needs it", pytrace=False)
        pytest.skip(reason)
    source = tmp_path / "source"
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    shutil.copytree(ROOT / "dnnmrft_cli", source / "dnnmrft_cli", ignore=ignore)
    shutil.copytree(ROOT / "models", source / "models", ignore=ignore)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, source / name)
    if not (source / "models" / MANIFEST).exists():  # no trained models yet: a small set
        make_models(source / "models")
    shipped = sorted(p.name for p in (source / "models").iterdir() if p.is_file())
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            str(source),
            "--no-deps",
            "--no-build-isolation",
            "--no-index",
            "-q",
            "-w",
            str(tmp_path / "dist"),
        ],
        check=True,
        capture_output=True,
        timeout=300,
    )
    (wheel,) = (tmp_path / "dist").glob("dnnmrft-*.whl")
    with zipfile.ZipFile(wheel) as archive:
        names = set(archive.namelist())
        archive.extractall(tmp_path / "installed")
    assert {f"dnnmrft_cli/models/{name}" for name in shipped} <= names
    modules = [*(ROOT / "dnnmrft_cli").rglob("*.py"), *(ROOT / "dnnmrft_cli").rglob("*.toml")]
    for path in modules:  # every module and log profile made it into the wheel
        assert path.relative_to(ROOT).as_posix() in names
    script = (
        "import dnnmrft_cli, sys\n"
        "from pathlib import Path\n"
        "from dnnmrft_cli.identification.model_files import Models, models_folder\n"
        "folder = models_folder()\n"
        "assert Path(dnnmrft_cli.__file__).is_relative_to(sys.argv[1]), dnnmrft_cli.__file__\n"
        "assert folder.is_relative_to(sys.argv[1]), folder\n"
        "models = Models.load()\n"
        "import numpy as np\n"
        "net = models.network('inner')\n"
        "print(sorted(models.files), net.logits(np.zeros((1, net.features))).shape)\n"
        "if len(sys.argv) > 2:  # the trained models: identify the sample with them\n"
        "    found = dnnmrft_cli.identify(sys.argv[2], write=False)\n"
        "    print('identified', [entry.loop for entry in found.loops])\n"
    )
    trained = (ROOT / "models" / MANIFEST).exists()
    sample = str(ROOT / "samples" / "flights" / "qdrone_mrft.bag")
    env = {**os.environ, "PYTHONPATH": str(tmp_path / "installed")}
    result = subprocess.run(
        [sys.executable, "-c", script, str(tmp_path / "installed"), *([sample] if trained else [])],
        check=True,
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=env,
        timeout=120,
    )
    files = json.loads((source / "models" / MANIFEST).read_text())["files"]
    assert result.stdout.startswith(str(sorted(files)))
    if trained:
        assert "identified ['roll', 'pitch', 'altitude', 'x', 'y']" in result.stdout
