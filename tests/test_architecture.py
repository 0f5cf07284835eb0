"""The layers of docs/architecture.md hold in the code: core imports neither analysis nor cli,
analysis does not import cli, only the command layer imports inside a function, no module uses
another's private name, and nothing imports JAX's private modules."""

import ast
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "prr3jax"
pytestmark = pytest.mark.quick

LAYERS = ("core", "analysis", "cli")  # each may import only those before it


def _modules():
    return sorted(p for p in PACKAGE.rglob("*.py"))


def _layer(path: pathlib.Path) -> str | None:
    parts = path.relative_to(PACKAGE).parts
    return parts[0] if len(parts) > 1 and parts[0] in LAYERS else None


def _imported(path: pathlib.Path, node: ast.ImportFrom | ast.Import) -> list[str]:
    """Dotted names that ``node`` imports, resolved against ``path``'s package."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    if node.level == 0:
        return [node.module or ""]
    package = list(path.relative_to(ROOT).with_suffix("").parts[:-1])
    base = package[: len(package) - node.level + 1]
    target = ".".join([*base, *([node.module] if node.module else [])])
    return [target] if node.module else [f"{target}.{a.name}" for a in node.names]


def _imports(path):
    tree = ast.parse(path.read_text())
    functions = [n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)]
    inner = {id(n) for f in functions for n in ast.walk(f) if isinstance(n, ast.Import | ast.ImportFrom)}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import | ast.ImportFrom):
            for name in _imported(path, node):
                yield node, name, id(node) in inner


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_run_only_downward(path):
    layer = _layer(path)
    allowed = LAYERS[: LAYERS.index(layer) + 1] if layer else LAYERS
    for node, name, inside in _imports(path):
        parts = name.split(".")
        assert not name.startswith("jax." + "_src"), f"{path.name}:{node.lineno} imports {name}"
        if parts[0] != "prr3jax" or len(parts) < 2 or parts[1] not in LAYERS:
            continue
        assert parts[1] in allowed, f"{path.name}:{node.lineno}: the {layer} layer imports {name}"
        if inside and layer != "cli" and path.name != "__main__.py":
            pytest.fail(f"{path.name}:{node.lineno}: import of {name} inside a function")


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_private_name_crosses_a_module(path):
    for node, name, _ in _imports(path):
        if isinstance(node, ast.ImportFrom) and name.startswith("prr3jax"):
            private = [a.name for a in node.names if a.name.startswith("_") and not a.name.startswith("__")]
            assert not private, f"{path.name}:{node.lineno} imports {private} from {name}"


def test_the_check_sees_an_upward_import():
    """The resolution above is what makes the first test able to fail: a core module's
    ``from ..cli import plots`` resolves to the cli layer."""
    fake = PACKAGE / "core" / "kinematics.py"
    node = ast.parse("from ..cli import plots").body[0]
    assert _imported(fake, node) == ["prr3jax.cli"]
    node = ast.parse("from .model import RobotParams").body[0]
    assert _imported(fake, node) == ["prr3jax.core.model"]
