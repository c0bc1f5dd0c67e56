"""The layers of casshell._layers, checked on the import graph of the source (``ast``:
every import, inside functions too): no module imports a layer above its own, no two
modules import each other (directly or around a longer cycle), and imports inside
functions are only of the standard library, of declared deferred dependencies, or in
the app layer."""
import ast
import sys
from pathlib import Path

import pytest

from casshell._layers import DEFERRED, LAYERS, layer_of, rank_of

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "casshell"

# Known exceptions, each to be removed when its module is next edited: these modules are
# being changed on other branches at the time of writing.  (source, target): why.
ALLOWED_EDGES = {
    # the progress protocol moved to casshell.progress; casshell.app.progress re-exports it
    ("casshell.azimuthal.modes", "casshell.app.progress"): "import casshell.progress instead",
    ("casshell.continuation.contacttrace", "casshell.app.progress"):
        "import casshell.progress instead",
    # a cycle with casshell.continuation.trace, which calls trace_contact: trace_contact
    # imports _new_branch and _start_state from .trace; they are in .start now
    ("casshell.continuation.contacttrace", "casshell.continuation.trace"):
        "import _new_branch, _start_state from casshell.continuation.start instead",
}

# Imports inside functions of casshell modules outside the app layer, in modules being
# changed on other branches (source, target): to be moved to the top of their modules
# (none of them is needed for a cycle any more, but for contacttrace -> trace above).
ALLOWED_NESTED = {
    # casshell.azimuthal.modes
    ("casshell.azimuthal.modes", "casshell.app.progress"),
    ("casshell.azimuthal.modes", "casshell.continuation.branch"),
    ("casshell.azimuthal.modes", "casshell.discrete.boxscheme"),
    ("casshell.azimuthal.modes", "casshell.discrete.mesh"),
    ("casshell.azimuthal.modes", "casshell.errors"),
    ("casshell.azimuthal.modes", "casshell.jit"),
    ("casshell.azimuthal.modes", "casshell.linalg.inertia"),
    ("casshell.azimuthal.modes", "casshell.results"),
    ("casshell.azimuthal.modes", "casshell.solvers.cascade"),
    # casshell.continuation.contact
    ("casshell.continuation.contact", "casshell.continuation.core"),
    ("casshell.continuation.contact", "casshell.discrete.kkt"),
    # casshell.continuation.contacttrace
    ("casshell.continuation.contacttrace", "casshell.continuation.analysis"),
    ("casshell.continuation.contacttrace", "casshell.continuation.system"),
    ("casshell.continuation.contacttrace", "casshell.continuation.trace"),
    ("casshell.continuation.contacttrace", "casshell.discrete.boxscheme"),
    ("casshell.continuation.contacttrace", "casshell.results"),
}


def _modules() -> dict[str, tuple[Path, bool]]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        package = parts[-1] == "__init__"
        if package:
            parts = parts[:-1]
        out[".".join(parts)] = (path, package)
    return out


MODULES = _modules()


def _imports(module: str) -> list[tuple[str, int, bool]]:
    """(imported module, line, inside a function) of every import statement of a module
    (casshell modules resolved; ``from X import name`` is X.name if that is a module)."""
    path, package = MODULES[module]
    tree = ast.parse(path.read_text(), str(path))
    out = []

    def visit(node, nested):
        for child in ast.iter_child_nodes(node):
            inner = nested or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef,
                                                 ast.Lambda))
            if isinstance(child, ast.Import):
                out.extend((a.name, child.lineno, nested) for a in child.names)
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    base = module.split(".") if package else module.split(".")[:-1]
                    base = base[: len(base) - child.level + 1]
                    target = ".".join(base + ([child.module] if child.module else []))
                else:
                    target = child.module
                for a in child.names:
                    full = f"{target}.{a.name}"
                    out.append((full if full in MODULES else target, child.lineno, nested))
            visit(child, inner)

    visit(tree, False)
    return out


GRAPH = {m: _imports(m) for m in MODULES}


def _internal(target: str) -> bool:
    return target == "casshell" or target.startswith("casshell.")


def test_every_module_has_a_layer():
    for m in MODULES:
        layer_of(m)  # KeyError if not
    assert [name for name, _ in LAYERS][0] == "foundation" and LAYERS[-1][0] == "app"


def test_no_module_imports_a_higher_layer():
    bad = []
    for m, imports in GRAPH.items():
        for target, line, _ in imports:
            if _internal(target) and rank_of(target) > rank_of(m) \
                    and (m, target) not in ALLOWED_EDGES:
                bad.append(f"{m}:{line} ({layer_of(m)}) imports {target} ({layer_of(target)})")
    assert not bad, "imports of higher layers:\n" + "\n".join(sorted(set(bad)))


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]
    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10000))

    def strong(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in edges:
        if v not in index:
            strong(v)
    return out


def test_no_import_cycles():
    edges = {m: {t for t, _, _ in imports if _internal(t) and t in MODULES and t != m
                 and (m, t) not in ALLOWED_EDGES}
             for m, imports in GRAPH.items()}
    # a package's __init__ that re-exports its modules is imported with them: not a cycle
    for m, (_, package) in MODULES.items():
        if package:
            edges[m] = {t for t in edges[m] if not t.startswith(m + ".")}
    cycles = _cycles(edges)
    assert not cycles, "import cycles:\n" + "\n".join(" <-> ".join(c) for c in cycles)


def test_imports_inside_functions_are_declared():
    stdlib = set(sys.stdlib_module_names) | {"__future__"}
    bad = []
    for m, imports in GRAPH.items():
        for target, line, nested in imports:
            if not nested:
                continue
            top = target.split(".")[0]
            if _internal(target):
                if layer_of(m) == "app" or (m, target) in ALLOWED_NESTED:
                    continue
                bad.append(f"{m}:{line} imports {target} inside a function")
            elif top not in stdlib and top not in DEFERRED:
                bad.append(f"{m}:{line} imports {target} inside a function (not in "
                           f"casshell._layers.DEFERRED)")
    assert not bad, "\n".join(sorted(set(bad)))


def test_allow_lists_name_real_edges():
    """An exception that no longer occurs is removed from the lists."""
    for source, target in list(ALLOWED_EDGES) + list(ALLOWED_NESTED):
        assert source in MODULES, source
        assert any(t == target for t, _, _ in GRAPH[source]), (source, target)
    for source, target in ALLOWED_NESTED:
        assert any(t == target and nested for t, _, nested in GRAPH[source]), (source, target)


@pytest.mark.parametrize("module, layer", [
    ("casshell", "foundation"), ("casshell.discrete.kkt", "discrete"),
    ("casshell.solvers.cascade", "solvers"), ("casshell.app.commands.solve", "app"),
    ("casshell.api", "api"), ("casshell.linalg.banded", "linalg"),
])
def test_layer_of(module, layer):
    assert layer_of(module) == layer


def test_layer_of_refuses_modules_outside_the_package():
    with pytest.raises(KeyError):
        layer_of("numpy")
    with pytest.raises(KeyError):
        layer_of("casshellx")


# ---------------------------------------------------------------- the callbacks across layers
def test_progress_reaches_the_continuation_as_a_callable():
    """A trace reports to a callable progress(value, note) instead of a bar."""
    import casshell

    calls = []
    br = casshell.trace("volvox", "classical", "k", 0.0, 2.0, n=100, levels=1, contact=False,
                        progress=lambda value, note: calls.append((value, note)))
    assert len(calls) >= 3
    values = [v for v, _ in calls]
    assert values == sorted(values) and 1.5 < values[-1] <= 2.0
    assert all(min(abs(v - q.value) for q in br.points) < 1e-12 for v in values)  # its points
    assert all(isinstance(note, str) and "points" in note for _, note in calls)


def test_progress_protocol_without_a_bar():
    from casshell.progress import Progress

    seen = []
    with Progress("work", 0, 10, lambda v, n: seen.append((v, n))) as bar:
        bar.update(3.0, "three")
        bar.update(10.0, "ten")
    assert seen == [(3.0, "three"), (10.0, "ten")] and not bar.enabled
    with Progress("quiet", 0, 1, False) as bar:
        bar.update(0.5, "half")  # no bar, no error
    assert bar.note == ""


def test_lower_layers_refuse_what_only_a_higher_one_can_do():
    """The contact-free solve and the continuation's trace say which function does what
    they cannot (a solve with contact, the modes of a trace), instead of importing it."""
    from casshell.continuation.trace import trace as core_trace
    from casshell.errors import InputError
    from casshell.solvers.cascade import solve as core_solve

    with pytest.raises(InputError, match="casshell.solve"):
        core_solve("volvox", n=100, contact=True)
    with pytest.raises(InputError, match="casshell.trace"):
        core_trace("volvox", "classical", "k", 0.0, 1.0, n=100, levels=1, modes=1)


def test_public_solve_and_trace_keep_the_documented_signatures():
    import inspect

    import casshell
    from casshell.continuation.trace import trace as core_trace
    from casshell.solvers.cascade import solve as core_solve

    for public, core in ((casshell.solve, core_solve), (casshell.trace, core_trace)):
        mine = inspect.signature(public).parameters
        theirs = {k: v for k, v in inspect.signature(core).parameters.items()
                  if not k.startswith("_")}
        assert list(mine) == list(theirs) and public.__doc__ == core.__doc__
