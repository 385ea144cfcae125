"""The scenes of the report tests' archive (see conftest.py)."""

SMALL = dict(width_px=320, height_px=240, fps=20, codec="mjpeg")
SCENES = {
    "fixed-h05": dict(mode="fixed", F_cm2_s=3.0, h_cm=0.5, duration_s=12, seed=1),
    "fixed-h1": dict(mode="fixed", F_cm2_s=3.0, h_cm=1.0, duration_s=10, seed=2),
    "variable-h06": dict(meta_scale=1.05, mode="variable", F_cm2_s=3.0, h0_cm=6.0, duration_s=10, seed=3),
    "raw-only": dict(mode="fixed", F_cm2_s=2.0, h_cm=1.0, duration_s=3, seed=4),
}
PROCESSED = ("fixed-h05", "fixed-h1", "variable-h06")


def write_scene(generate, folder, rid: str, small: dict, p: dict):
    """One scene; `meta_scale` (popped) writes px_per_cm into the metadata that much off the truth (a scale
    read wrong: the open end in view disagrees, the `scale` flag: a run likely outside the targets)."""
    import json

    p = dict(p)
    scale = p.pop("meta_scale", None)
    res = generate(folder, stem=rid, run_id=rid, **{**small, **p})
    if scale is not None:
        meta = json.loads(res.meta.read_text())
        meta["camera"]["px_per_cm"] = round(meta["camera"]["px_per_cm"] * scale, 3)
        res.meta.write_text(json.dumps(meta, indent=1))
    return res
