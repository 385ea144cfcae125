"""python -m heaparchive.rigsim OUT --seed N [--set key=value ...]: write one run into OUT and print its paths.

Values of --set are read as JSON when they parse (numbers, true/false, null, [1, 2]), else as text.
"""
import argparse
import json
import sys

from .params import DEFAULTS
from .run import make_run


def _value(s):
    try:
        return json.loads(s)
    except ValueError:
        return s


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m heaparchive.rigsim", description=__doc__)
    ap.add_argument("out")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a make_run parameter: " + ", ".join(sorted(DEFAULTS)))
    a = ap.parse_args(argv)
    kw = {}
    for item in a.set:
        k, sep, v = item.partition("=")
        if not sep:
            ap.error(f"--set {item!r}: expected KEY=VALUE")
        kw[k.strip()] = _value(v)
    paths = make_run(a.out, seed=a.seed, **kw)
    print(json.dumps(paths, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
