"""The architecture of ARCHITECTURE.md, enforced: no module imports a higher layer.

Every ``import`` and ``from ... import`` statement of every module (including imports
inside functions) is read with :mod:`ast`; a module of layer L may import only modules of
layers strictly below L, or modules of its own subpackage.  The test fails on the first
breach and names the file, the line and the two layers.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: (module prefix, rank).  The longest matching prefix decides a module's layer;
#: a module may import modules of strictly lower rank, or of its own prefix.
LAYERS = [
    ("periodic.errors", 0),
    ("periodic.validation", 1),
    ("periodic.linalg", 2),
    ("periodic.systems", 3),
    ("periodic.equations", 4),
    ("periodic.analysis", 5),
    ("periodic.transforms", 5),
    ("periodic.design", 6),
    ("periodic.simulation", 6),
    ("periodic.identification", 7),
    ("periodic", 8),  # the package's own __init__ re-exports every layer
    ("plants", 10),
    ("lmi.errors", 10),
    ("lmi.problem", 11),
    ("lmi.formulations", 12),
    ("lmi.backends", 12),
    ("lmi.design", 13),
    ("lmi", 14),
    ("robustness", 14),
    ("studio", 20),
]
PACKAGES = ("periodic", "plants", "lmi", "robustness", "studio")


def _layer(module: str) -> tuple[str, int] | None:
    best = None
    for prefix, rank in LAYERS:
        if module == prefix or module.startswith(prefix + "."):
            if best is None or len(prefix) > len(best[0]):
                best = (prefix, rank)
    return best


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path, module: str):
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            yield node.lineno, target
            for alias in node.names:  # `from pkg import submodule`
                yield node.lineno, f"{target}.{alias.name}"


def _sources():
    for pkg in PACKAGES:
        yield from sorted((ROOT / pkg).rglob("*.py"))


def _breaches():
    for path in _sources():
        module = _module_name(path)
        own = _layer(module)
        assert own is not None, f"{module} has no layer in LAYERS"
        for line, target in _imports(path, module):
            if target.split(".")[0] not in PACKAGES:
                continue
            theirs = _layer(target)
            if theirs is None or theirs[0] == own[0] or module.startswith(theirs[0] + "."):
                continue
            if target.startswith(own[0] + ".") or theirs[1] < own[1]:
                continue
            yield f"{path.relative_to(ROOT)}:{line}: {own[0]} (layer {own[1]}) imports {target} (layer {theirs[1]})"


def test_no_module_imports_a_higher_or_peer_layer():
    breaches = list(_breaches())
    assert not breaches, "layer breaches:\n" + "\n".join(breaches)


@pytest.mark.parametrize(
    "source, target",
    [("periodic/linalg/x.py", "periodic.analysis.floquet"), ("periodic/analysis/x.py", "periodic.transforms.lifting")],
)
def test_the_checker_catches_a_breach(tmp_path, monkeypatch, source, target):
    """The checker itself must fail on a planted upward (or peer) import."""
    planted = tmp_path / source
    planted.parent.mkdir(parents=True)
    planted.write_text(f"from {target} import something\n")
    monkeypatch.setattr(__import__(__name__), "ROOT", tmp_path)
    monkeypatch.setattr(__import__(__name__), "PACKAGES", ("periodic",))
    assert any(target in b for b in _breaches())
