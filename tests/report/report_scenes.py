"""The scenes of the report tests' archive (see conftest.py)."""

SMALL = dict(width_px=320, height_px=240, fps=20, codec="mjpeg")
SCENES = {
    "fixed-h05": dict(mode="fixed", F_cm2_s=3.0, h_cm=0.5, duration_s=12, seed=1),
    "fixed-h1": dict(mode="fixed", F_cm2_s=3.0, h_cm=1.0, duration_s=10, seed=2),
    "variable-h06": dict(mode="variable", F_cm2_s=3.0, h0_cm=6.0, duration_s=10, seed=3),
    "raw-only": dict(mode="fixed", F_cm2_s=2.0, h_cm=1.0, duration_s=3, seed=4),
}
PROCESSED = ("fixed-h05", "fixed-h1", "variable-h06")
