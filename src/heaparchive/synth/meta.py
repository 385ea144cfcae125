"""The run metadata a lab would write for this scene (contract format).

Kept apart from the truth: the metadata is what an operator knows before any
analysis (cell, camera geometry, nominal feed); the truth is what the
analysis should find.
"""

from __future__ import annotations

from typing import Any

from heaparchive.synth.camera import measured_camera
from heaparchive.synth.render import Layout
from heaparchive.synth.scene import SceneParams

__all__ = ["metadata_dict"]

MATERIAL = {"name": "synthetic sand (Santa Teresa-like silica)", "grain_diameter_mm": 0.1}


def metadata_dict(p: SceneParams, layout: Layout, *, truth_name: str) -> dict[str, Any]:
    """Metadata JSON object: the contract's keys, plus ``synthetic`` (every
    scene parameter, enough to regenerate the run)."""
    feed: dict[str, Any] = {"mode": p.mode}
    if p.mode == "fixed":
        feed["h_cm"] = p.h_cm
    else:
        feed["h0_cm"] = p.h0_cm
    return {
        "run_id": p.derived_run_id,
        "date": p.date,
        "operator": "heaparchive.synth",
        "material": dict(MATERIAL),
        "cell": {"width_mm": p.width_mm, "length_cm": p.length_cm, "closed_wall": p.closed_wall},
        "camera": measured_camera(p, layout),
        "feed": feed,
        "notes": f"synthetic scene; ground truth in {truth_name}",
        "synthetic": p.to_dict(),
    }
