"""The size of casshell's modules: every module of the package has at most 500 lines and a
docstring saying what it holds (the project's standard; a module that grows past it is
split by concept, its public names re-exported where they were)."""
import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "casshell"
MAX_LINES = 500

def _modules() -> dict[str, Path]:
    return {path.relative_to(ROOT).as_posix(): path for path in sorted(PACKAGE.rglob("*.py"))}


def _lines(path: Path) -> int:
    return len(path.read_text().splitlines())


def test_every_module_has_at_most_500_lines():
    modules = _modules()
    assert len(modules) > 50  # the package was found
    long = {name: _lines(path) for name, path in modules.items()
            if _lines(path) > MAX_LINES}
    assert not long, "modules over %d lines: %s" % (MAX_LINES, long)


def test_every_module_has_a_docstring():
    bare = [name for name, path in _modules().items()
            if not (ast.get_docstring(ast.parse(path.read_text(), name)) or "").strip()]
    assert not bare, f"modules without a docstring: {bare}"
