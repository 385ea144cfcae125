"""Figures: every matplotlib figure the project draws, by file suffix (PNG, PDF, SVG).

Modules: `plots` (the series, space-time, scaling and Fig. 5 figures and the shared figure
helpers), `fig5` (the drawing steps of Fig. 5), `events` (the avalanche statistics and the
dh/dt space-time diagram, the paper's Fig. 1b), `paper` (Figs. 2, 3, 4b and 5 with the paper's
own values), `folder` (`heaparchive figures`: every figure of a version into a folder),
`for_report` (the report's figures into OUTDIR/figures/). Each module imports matplotlib at its
top; this package imports nothing until a module is asked for.
"""
