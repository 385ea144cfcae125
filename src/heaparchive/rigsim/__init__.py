"""rigsim: a second synthetic-footage generator, written apart from heaparchive.synth, that films the heap
the way another rig would (its own heap geometry, hopper, stream, glass frame, light and codec).

    from heaparchive.rigsim import make_run
    paths = make_run("out/run0", seed=0, px_per_cm=21.0, polarity="front")

or  python -m heaparchive.rigsim OUT --seed N [--set key=value ...].  Parameters: make_run's docstring.  It imports nothing from heaparchive.
"""
from .run import make_run

__all__ = ["make_run"]
