"""The pages hold to the code: their examples run, and what they name exists.

The ``>>>`` examples of docs/api.md and of every module of the package run as written;
every path, module, name and dotted name the pages of docs/ (and the README) give exists;
the layers of docs/architecture.md's picture are the imports' (docs/testing.md, "Docs
that cannot go stale").
"""

from __future__ import annotations

import ast
import doctest
import functools
import importlib
import pkgutil
import re
import shutil
from pathlib import Path

import pytest

import dnnmrft_cli

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "dnnmrft_cli"
DOCS = sorted((ROOT / "docs").glob("*.md"))
FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


def _modules_with_examples() -> list[str]:
    """The package and every module of it whose source has a ``>>>`` line.

    Read from the source: the walk imports the subpackages' ``__init__`` only.
    """
    found = ["dnnmrft_cli"]
    for info in pkgutil.walk_packages(dnnmrft_cli.__path__, "dnnmrft_cli."):
        spec = info.module_finder.find_spec(info.name, None)
        origin = spec.origin if spec is not None else None
        if origin and origin.endswith(".py") and ">>> " in Path(origin).read_text("utf-8"):
            found.append(info.name)
    return found


@pytest.mark.slow
def test_api_md_examples_run(monkeypatch, tmp_path):
    # In a folder of its own with a copy of the samples its paths name: a workspace or a
    # file that the repository's folder holds (./dnnmrft_results after the README's first
    # command) is never read, and nothing is written there. $DNNMRFT_WORKSPACE names an
    # empty folder (tests/conftest.py).
    shutil.copytree(ROOT / "samples", tmp_path / "samples")
    monkeypatch.chdir(tmp_path)
    result = doctest.testfile(
        str(ROOT / "docs" / "api.md"), module_relative=False, optionflags=FLAGS, verbose=False
    )
    assert result.attempted > 10
    assert result.failed == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["samples"]


def test_every_module_with_examples_is_found():
    # The walk sees subpackages and modules alike (a fixed list went stale before).
    modules = _modules_with_examples()
    assert {"dnnmrft_cli", "dnnmrft_cli.serialise", "dnnmrft_cli.tuning.results"} <= set(modules)
    assert "dnnmrft_cli.mrft.law" in modules
    assert len(modules) == len(set(modules))


@pytest.mark.parametrize("module", _modules_with_examples())
def test_docstring_examples_run(module, monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)  # the same: nothing read from or written to the cwd
    result = doctest.testmod(importlib.import_module(module), optionflags=FLAGS)
    assert result.attempted > 0
    assert result.failed == 0
    assert list(tmp_path.iterdir()) == []


# ----------------------------------------------------------------- names in docs/*.md

#: Subpackages of dnnmrft_cli: a backticked ``sim/options.py`` names dnnmrft_cli/sim/options.py.
SUBPACKAGES = {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").is_file()}
#: Folders of the repository a backticked path may start with.
TOP_FOLDERS = {"dnnmrft_cli", "tests", "benchmarks", "docs", "samples", "models", ".ci"}
_CODE = re.compile(r"`([^`\n]+)`")
_PATH = re.compile(r"(?<![\w/.])((?:\.ci|[\w]+)(?:/[\w.*-]+)+/?)(?:::(\w+))?")
_DOTTED = re.compile(r"\bdnnmrft_cli(?:\.\w+)+")


def _code_spans(text: str) -> list[str]:
    return _CODE.findall(text)


def _named_paths(text: str) -> list[tuple[Path, str | None]]:
    """The files a page names in code spans, with the ``::name`` after a test file's path.

    Paths of the repository (``tests/...``, ``dnnmrft_cli/...``) and of the package
    (``sim/options.py``: a module of a subpackage; its workspace files, ``tuning/roll.json``,
    are not modules). Generated folders (``__pycache__``) and ``dnnmrft_cli/...`` are left out.
    """
    out = []
    for span in _code_spans(text):
        for path, name in _PATH.findall(span):
            head = path.split("/")[0]
            if "__pycache__" in path or "..." in path:
                continue
            if head in TOP_FOLDERS:
                out.append((ROOT / path, name or None))
            elif head in SUBPACKAGES and path.endswith(".py"):
                out.append((PACKAGE / path, name or None))
    return out


def _exists(path: Path) -> bool:
    return any(path.parent.glob(path.name)) if "*" in path.name else path.exists()


def _defines(source: Path, name: str) -> bool:
    return any(
        isinstance(node, ast.FunctionDef | ast.ClassDef) and node.name == name
        for node in ast.walk(_tree(source))
    )


@pytest.mark.parametrize("page", [*DOCS, ROOT / "README.md"], ids=lambda p: p.name)
def test_every_path_a_page_names_exists(page):
    text = page.read_text(encoding="utf-8")
    missing = [str(p.relative_to(ROOT)) for p, _ in _named_paths(text) if not _exists(p)]
    assert missing == [], f"{page.name} names files that are gone"
    undefined = [
        f"{p.relative_to(ROOT)}::{name}"
        for p, name in _named_paths(text)
        if name and p.suffix == ".py" and _exists(p) and not _defines(p, name)
    ]
    assert undefined == [], f"{page.name} names tests or helpers that are gone"


def _resolves(dotted: str) -> bool:
    """``dnnmrft_cli.a.b.c``: the longest importable module, then attributes."""
    parts = dotted.split(".")
    for split in range(len(parts), 0, -1):
        try:
            target = importlib.import_module(".".join(parts[:split]))
        except ModuleNotFoundError:
            continue
        for attribute in parts[split:]:
            if not hasattr(target, attribute):
                return False
            target = getattr(target, attribute)
        return True
    return False


@pytest.mark.parametrize("page", [*DOCS, ROOT / "README.md"], ids=lambda p: p.name)
def test_every_dotted_name_a_page_names_resolves(page):
    names = sorted(set(_DOTTED.findall(page.read_text(encoding="utf-8"))))
    assert [n for n in names if not _resolves(n)] == [], f"{page.name} names what is gone"


def _architecture_rows() -> list[tuple[list[str], str]]:
    """The table of docs/architecture.md: each row's modules and what it says of them."""
    rows = []
    for line in (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8").splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if not line.startswith("| ") or len(cells) < 3 or cells[1] in {"module", "---"}:
            continue
        rows.append((_code_spans(cells[1]), " | ".join(cells[2:])))
    return rows


@functools.cache
def _tree(source: Path) -> ast.Module:
    return ast.parse(source.read_text(encoding="utf-8"))


def _top_level(body: list[ast.stmt]) -> list[ast.stmt]:
    """The statements of a module or class body, those under ``if``/``try``/``with`` included."""
    out = []
    for node in body:
        out.append(node)
        if isinstance(node, ast.If | ast.Try | ast.With):
            nested = [*node.body, *getattr(node, "orelse", []), *getattr(node, "finalbody", [])]
            nested += [s for h in getattr(node, "handlers", []) for s in h.body]
            out += _top_level(nested)
    return out


@functools.cache
def _names_in(source: Path) -> frozenset[str]:
    """What ``source`` defines or imports: its module's and classes' names (not locals)."""
    names: set[str] = set()
    pending = _top_level(_tree(source).body)
    while pending:
        node = pending.pop()
        if isinstance(node, ast.FunctionDef | ast.ClassDef):
            names.add(node.name)
            if isinstance(node, ast.ClassDef):
                pending += _top_level(node.body)
        elif isinstance(node, ast.Assign | ast.AnnAssign):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            names.update(n.id for t in targets for n in ast.walk(t) if isinstance(n, ast.Name))
        elif isinstance(node, ast.ImportFrom | ast.Import):
            names.update((a.asname or a.name).split(".")[0] for a in node.names)
    return frozenset(names)


#: An import of the package, at the start of a line (lazy ones inside functions included).
_IMPORT = re.compile(r"^[ \t]*(?:from|import)[ \t]+dnnmrft_cli\.([\w.]+)", flags=re.MULTILINE)


@functools.cache
def _imports_in(source: Path) -> tuple[str, ...]:
    """The package's modules that ``source`` imports (dotted, without ``dnnmrft_cli.``)."""
    return tuple(_IMPORT.findall(source.read_text(encoding="utf-8")))


def _module_names(files: list[Path]) -> set[str]:
    return set().union(*(_names_in(f) for f in files))


def _imported_files(files: list[Path]) -> list[Path]:
    """The package's modules that ``files`` import from (one level)."""
    out = []
    for module in {m for f in files for m in _imports_in(f)}:
        base = PACKAGE / Path(*module.split("."))
        out += [p for p in (base.with_suffix(".py"), base / "__init__.py") if p.is_file()]
    return out


#: A code span that names code: snake_case with an underscore, CamelCase, or UPPER_CASE.
_CODE_NAME = re.compile(r"[A-Za-z_]\w*")


def _is_code_name(span: str) -> bool:
    if not _CODE_NAME.fullmatch(span):
        return False
    return "_" in span.strip("_") or span[0].isupper()


def test_every_module_of_the_architecture_table_exists_with_the_names_its_row_gives():
    rows = _architecture_rows()
    assert len(rows) > 50  # the table was found
    stale = []
    for modules, text in rows:
        files: list[Path] = []
        for module in modules:
            matches = sorted(PACKAGE.glob(re.sub(r"<\w+>", "*", module)))  # cli/<command>.py
            if not matches:
                stale.append(f"dnnmrft_cli/{module} is gone")
            files += [p for p in matches if p.suffix == ".py"]
        # A name the row gives is defined (or imported) by its modules, or by the
        # package's modules they import from (a result type they hand out).
        known = _module_names(files) | _module_names(_imported_files(files))
        stale += [
            f"{', '.join(modules)}: {span} is gone"
            for span in _code_spans(text)
            if _is_code_name(span) and span not in known
        ]
    assert stale == []


def _layers() -> list[set[str]]:
    """The layers of docs/architecture.md's picture, top first: package names per line."""
    text = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    picture = text.split("```\n", 2)[1]
    layers = []
    for line in picture.splitlines():
        head = line.split("  ")[0].strip()
        if head == "root modules":
            layers.append({Path(m).stem for m in re.findall(r"[\w]+\.py", line)})
        else:
            layers.append({head.rstrip("/").removesuffix(".py")})
    return layers


def _imports_of_part(part: str) -> set[str]:
    """The parts of the package (subpackages, root modules) that ``part`` imports."""
    folder = PACKAGE / part
    files = sorted(folder.rglob("*.py")) if folder.is_dir() else [PACKAGE / f"{part}.py"]
    return {m.split(".")[0] for f in files for m in _imports_in(f)} - {part}


def test_imports_point_down_the_layers_of_the_architecture_picture():
    layers = _layers()
    placed = set().union(*layers)
    parts = {p.stem if p.suffix == ".py" else p.name for p in PACKAGE.iterdir()}
    parts = {p for p in parts if not p.startswith("__") and p != "py.typed"}
    assert parts - placed == set(), "parts of the package missing from the picture"
    assert placed - parts == set(), "the picture names parts that are gone"
    upward = []
    for level, layer in enumerate(layers):
        below = set().union(*layers[level + 1 :]) if level + 1 < len(layers) else set()
        for part in layer:
            roots = layers[-1]
            allowed = below | (roots if part in roots else set())
            upward += [f"{part} imports {p}" for p in sorted(_imports_of_part(part) - allowed)]
    assert upward == []
