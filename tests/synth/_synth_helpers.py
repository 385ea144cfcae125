"""Shared settings of the synth tests (a module with a unique name: conftest
modules of different folders would shadow each other on import)."""

#: a fast scene that shows the transition: h = 0.5 cm puts X_c at ~6.2 cm, t_c ~4.8 s
SMALL = dict(width_px=320, height_px=240, fps=15.0, h_cm=0.5, duration_s=9.0, seed=3)

#: a two-second scene for format checks
TINY = dict(width_px=320, height_px=240, fps=15.0, h_cm=0.5, duration_s=2.0)
