"""auvctl cache: show or empty the compile cache.

'auvctl cache info' prints the cache folder ($AUVCTL_CACHE_DIR, else $XDG_CACHE_HOME/auvctl,
else ~/.cache/auvctl), one line per file (kind, size, the loop a library holds and whether it
verifies against its manifest: "ok", or why the next run will rebuild it) and the total;
'--json' prints the same as one JSON document. 'auvctl cache clear' removes auvctl's files
from it (libraries, manifests, locks, temporary files, cached certificates); the next run
compiles again. The folder must be private to you: one owned by another user, or
world-writable without the sticky bit, is refused (exit 2).
"""

from __future__ import annotations

import argparse
import json
import sys

from .. import compiled

NAME = "cache"


def register(sub) -> None:
    p = sub.add_parser(NAME, help="show (info) or empty (clear) the compile cache",
                       description=__doc__.split("\n\n")[1])
    p.add_argument("action", choices=("info", "clear"),
                   help="info: list the cache folder's files; clear: remove them")
    p.add_argument("--json", action="store_true", help="info: print one JSON document")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    folder = compiled.cache_dir()
    compiled.check_cache_folder(folder)
    if args.action == "clear":
        n, nbytes = compiled.clear_cache(folder)
        print(f"removed {n} files ({nbytes / 1e6:.2f} MB) from {folder}")
        return 0
    rows = compiled.cache_entries(folder)
    total = sum(r["bytes"] for r in rows)
    if args.json:
        json.dump({"folder": str(folder), "exists": folder.is_dir(), "entries": rows,
                   "bytes": total}, sys.stdout, indent=1)
        print()
        return 0
    print(f"cache folder: {folder}" + ("" if folder.is_dir() else " (not created yet)"))
    for r in rows:
        extra = f"  {r.get('name') or '?'}  {r['status']}" if r["kind"] == "library" else ""
        print(f"  {r['kind']:<11} {r['bytes']:>10d} B  {r['file']}{extra}")
    nlib = sum(r["kind"] == "library" for r in rows)
    print(f"{len(rows)} files, {nlib} libraries, {total / 1e6:.2f} MB")
    return 0
