"""``casshell cache``: the disk cache of compiled kernels ($CASSHELL_CACHE)."""
from __future__ import annotations

from ... import jit
from ...results import to_json


def arguments(p) -> None:
    p.add_argument("action", choices=("info", "clear"), help="show the cache, or empty it")
    p.add_argument("--all", action="store_true",
                   help="with clear: also other CasADi versions' and architectures' folders")
    p.add_argument("--json", action="store_true", help="with info: print one JSON object")


def run(args) -> int:
    if args.action == "clear":
        count = jit.cache_clear(all_directories=args.all)
        print(f"removed {count} compiled libraries")
        return 0
    info = jit.cache_info()
    if args.json:
        print(to_json(info))
        return 0
    limit = info["max_bytes"]
    limit = "none" if not limit else f"{limit / 2**20:.0f} MiB"
    print(f"compiled-kernel cache {info['directory']}: {info['files']} files, "
          f"{info['bytes'] / 2**20:.1f} MiB (limit {limit}), {len(info['entries'])} entries")
    return 0
