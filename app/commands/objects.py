"""``softgrasp objects [--json] [--source ycb|primitive] [--category C]`` — the object library.

Prints one line per object (name, category, mass in g, source), or with ``--json`` a JSON
list of :meth:`collector.objects.ObjectSpec.to_dict` records (mass in kg).
"""

from __future__ import annotations

import argparse
import json
import sys

CATEGORIES = ("cylindrical", "rectangular", "spherical", "flat", "other")  # = collector.objects.CATEGORIES; not imported: trimesh would slow every CLI start


def register(sub) -> None:
    p = sub.add_parser("objects", help="list the object library (YCB meshes + primitives)",
                       description=__doc__.split("\n\n")[0])
    p.add_argument("--json", action="store_true", help="machine-readable JSON list")
    p.add_argument("--source", choices=("ycb", "primitive"), help="only this source")
    p.add_argument("--category", choices=CATEGORIES, help="only this category")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from collector.objects import list_objects

    objs = list_objects(source=args.source, category=args.category)
    if args.json:
        json.dump([o.to_dict() for o in objs], sys.stdout, indent=1)
        sys.stdout.write("\n")
        return 0
    width = max((len(o.name) for o in objs), default=4)
    print(f"{'name':<{width}}  {'category':<11}  {'mass_g':>8}  source")
    for o in objs:
        print(f"{o.name:<{width}}  {o.category:<11}  {o.mass * 1000:8.1f}  {o.source}")
    print(f"{len(objs)} objects", file=sys.stderr)
    return 0
