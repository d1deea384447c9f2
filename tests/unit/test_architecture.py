"""The layering of docs/architecture.md, read from the code itself (ast): every import of a fleet
module runs downwards, sibling shells never import each other, and no module outgrows one job
(400 lines, a 30-line docstring)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

FLEET = Path(__file__).resolve().parents[2] / "fleet"

# docs/architecture.md draws these; a lower number is a lower layer
LAYERS: dict[str, int] = {
    "errors": 0,
    "log": 1, "clock": 1, "keys": 1, "mavlink": 1, "tomlfile": 1, "wire": 1, "camera_wire": 1,
    "sites": 1, "stopping": 1,
    "consensus": 2, "mission": 2, "vision": 2, "px4": 2, "gripper": 2,
    "config": 3,
    "trust": 4,
    "peer": 5,
    "worker": 6, "gcs": 6, "sim": 6,
    "fastsim": 7,
    "app": 8,
}
MAX_LINES, MAX_DOC_LINES = 400, 30
# modules known to be over the line limit, each with the work that will bring it back (an open
# issue); the test fails when one of them grows, or is fixed and still listed here
KNOWN_LONG: dict[str, tuple[int, str]] = {}


def _modules() -> list[Path]:
    return sorted(p for p in FLEET.rglob("*.py") if "__pycache__" not in p.parts)


def _name(path: Path) -> str:
    rel = path.relative_to(FLEET.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _unit(module: str) -> str:
    """The layer unit of a module: its package under fleet, or ``app`` for command-line fronts."""
    parts = module.split(".")
    last = parts[-1]
    if last in ("cli", "cli_main", "demo") or last.endswith("_cli"):
        return "app"
    return parts[1] if len(parts) > 1 else "fleet"


def _target_unit(target: str) -> str:
    parts = target.split(".")
    if len(parts) == 2 and not (FLEET / parts[1]).is_dir() and not (FLEET / f"{parts[1]}.py").exists():
        return "fleet"  # a name the package itself offers (``from fleet import __version__``)
    return _unit(target)


def _imports(path: Path) -> list[tuple[int, str]]:
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module == "fleet":
                out += [(node.lineno, f"fleet.{a.name}") for a in node.names]
            elif node.module.startswith("fleet."):
                out.append((node.lineno, node.module))
        elif isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names if a.name.startswith("fleet.")]
    return out


def test_every_package_has_a_layer():
    units = {_unit(_name(p)) for p in _modules()} - {"fleet"}
    assert units <= set(LAYERS), f"add to docs/architecture.md and LAYERS: {units - set(LAYERS)}"


def test_imports_run_downwards_and_shells_never_import_each_other():
    bad = []
    for path in _modules():
        src = _unit(_name(path))
        if src == "fleet":
            continue
        for line, target in _imports(path):
            dst = _target_unit(target)
            if dst in ("fleet", src):
                continue
            if LAYERS[dst] >= LAYERS[src] and src != "app":
                bad.append(f"{path.relative_to(FLEET.parent)}:{line}: {src} (layer {LAYERS[src]}) "
                           f"imports {target} ({dst}, layer {LAYERS[dst]})")
    assert not bad, "imports against docs/architecture.md:\n" + "\n".join(bad)


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(FLEET.parent)))
def test_one_job_per_module(path):
    text = path.read_text()
    lines = text.count("\n")
    rel = str(path.relative_to(FLEET.parent))
    if rel in KNOWN_LONG:
        most, why = KNOWN_LONG[rel]
        assert MAX_LINES < lines <= most, f"{lines} lines (listed as known long: {why})"
    else:
        assert lines <= MAX_LINES, f"{lines} lines: split it by job (at most {MAX_LINES})"
    doc = ast.get_docstring(ast.parse(text), clean=False) or ""
    assert doc.count("\n") + 1 <= MAX_DOC_LINES, \
        f"module docstring of {doc.count(chr(10)) + 1} lines: the long story belongs in docs/"
