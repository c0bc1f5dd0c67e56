"""Write docs/api.md, the API reference, from the docstrings of casshell's public API
(``casshell.__all__``).  Run: ``python docs/make_api.py``; ``--check`` exits 1 if the
committed file is stale (tests/test_docs.py runs it in a fresh process, where only the
built-in models are registered)."""
from __future__ import annotations

import inspect
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _doc(obj) -> str:
    return inspect.cleandoc(obj.__doc__ or "(no docstring)")


def _signature(obj) -> str:
    try:
        return str(inspect.signature(obj))
    except (TypeError, ValueError):
        return ""


def render() -> str:
    import casshell

    out = ["# casshell API reference", "",
           f"Generated from the docstrings of casshell {casshell.__version__} by "
           "`docs/make_api.py`; the model and its conventions are in [model.md](model.md).", ""]
    groups = {"Functions": [], "Classes": [], "Constants": []}
    for name in casshell.__all__:
        if name.startswith("__"):
            continue
        obj = getattr(casshell, name)
        if inspect.isclass(obj):
            groups["Classes"].append((name, obj))
        elif callable(obj):
            groups["Functions"].append((name, obj))
        else:
            groups["Constants"].append((name, obj))
    for title, items in groups.items():
        out += [f"## {title}", ""]
        for name, obj in items:
            if title == "Constants":
                shown = repr(obj) if not isinstance(obj, dict) else "{" + ", ".join(map(repr, obj)) + "}"
                out += [f"### `{name}`", "", f"`{shown}`", ""]
                continue
            module = getattr(obj, "__module__", "")
            out += [f"### `{name}{_signature(obj)}`", "", f"*{module}*", "", _doc(obj), ""]
            if inspect.isclass(obj):
                for mname, member in inspect.getmembers(obj):
                    if mname.startswith("_") or mname not in obj.__dict__:
                        continue
                    if callable(member) or isinstance(inspect.getattr_static(obj, mname), property):
                        doc = inspect.getdoc(member) if callable(member) else \
                            inspect.getdoc(inspect.getattr_static(obj, mname))
                        if not doc:
                            continue
                        sig = _signature(member) if callable(member) else ""
                        out += [f"- `{mname}{sig}`: " + doc.split("\n\n")[0].replace("\n", " "), ""]
    return "\n".join(out).rstrip() + "\n"


if __name__ == "__main__":
    sys.path.insert(0, str(HERE.parent))
    if "--check" in sys.argv:  # exit 1 if the committed file is stale
        sys.exit(0 if (HERE / "api.md").read_text() == render() else 1)
    (HERE / "api.md").write_text(render())
    print(f"wrote {HERE / 'api.md'}")
