"""Pictures of the cell's corner with the falling stream in view, drawn here from scratch (not by
`heaparchive.synth`), for the wall's tests: the empty cell before the first grains, and a late frame
whose heap covers the floor next to the wall. Each distractor has its own switch."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class Corner:
    px_per_cm: float = 20.0
    width: int = 640
    height: int = 480
    wall_col: int = 30  # the first interior column (metadata convention), left wall; mirrored for "right"
    floor_row: int = 440
    closed_wall: str = "left"
    polarity: str = "bright"  # bright sand on a dark back plate, or dark on bright
    stream_cm: float | None = 0.35  # the stream's distance from the wall (None: no stream)
    stream_px: float = 6.0
    frame: str = "brighter"  # the wall's frame beyond the wall: "brighter" | "darker" than the back plate
    ticks: bool = False  # ruler ticks on the glass, every cm along the floor and up the wall
    dust: bool = False  # dust specks on the glass
    roll_deg: float = 0.0
    noise: float = 2.0
    hopper_bottom_cm: float = 9.0  # the hopper's box hides the wall above this height
    seed: int = 0


def _levels(c: Corner) -> dict:
    bg, sand = (30.0, 150.0) if c.polarity == "bright" else (190.0, 60.0)
    frame = bg + 70.0 if c.frame == "brighter" else bg - 25.0
    return {"bg": bg, "sand": sand, "frame": frame, "floor": 110.0, "hopper": 80.0}


def _draw(c: Corner, *, heap_apex_cm: float | None, rng: np.random.Generator) -> np.ndarray:
    L = _levels(c)
    H, W, p = c.height, c.width, c.px_per_cm
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    img = L["bg"] * (1.0 + 0.08 * (xx / W) - 0.05 * (yy / H))  # uneven light
    u = xx + 0.5 - c.wall_col  # distance from the wall's face (px), + inside
    v = c.floor_row - (yy + 0.5)  # height above the floor (px)
    img = np.where(u < 0, L["frame"], img)
    img = np.where(v < 0, L["floor"], img)
    texture = rng.normal(0.0, 12.0, (H, W)).astype(np.float32)
    if heap_apex_cm is not None:
        top = heap_apex_cm * p - np.maximum(u, 0) * np.tan(np.radians(33.0))
        heap = (u >= 0) & (v >= 0) & (v < top)
        img = np.where(heap, L["sand"] + texture, img)
    else:
        top = np.zeros_like(img)
    hop = (v > c.hopper_bottom_cm * p) & (u > -15) & (u < 2.0 * p)
    if c.stream_cm is not None:
        s0 = c.stream_cm * p
        flicker = rng.normal(0.0, 10.0, (H, W)).astype(np.float32)
        stream = (u >= s0) & (u < s0 + c.stream_px) & (v >= np.maximum(top, 0)) & ~hop
        img = np.where(stream, L["sand"] + flicker, img)
    img = np.where(hop, L["hopper"], img)
    if c.ticks:
        ink = 0.0 if c.polarity == "bright" else 255.0
        for k in range(1, 28):  # along the floor: 1 px marks 0.3 cm tall at every cm
            col = int(round(c.wall_col + k * p))
            if col < W:
                img[max(0, c.floor_row - int(0.3 * p)):c.floor_row, col] = ink
        for k in range(1, 9):  # up the wall: 0.4 cm marks reaching into the cell
            row = int(round(c.floor_row - k * p))
            if row > 0:
                img[row, max(0, c.wall_col - int(0.2 * p)):c.wall_col + int(0.4 * p)] = ink
    if c.dust:
        d = np.random.default_rng(c.seed + 99)
        for _ in range(60):
            r, q = int(d.integers(0, H)), int(d.integers(0, W))
            cv2.circle(img, (q, r), int(d.integers(1, 3)), float(d.choice([10.0, 240.0])), -1)
    if c.roll_deg:
        M = cv2.getRotationMatrix2D((float(c.wall_col), float(c.floor_row)), c.roll_deg, 1.0)
        img = cv2.warpAffine(img, M, (W, H), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    img = img + rng.normal(0.0, c.noise, img.shape).astype(np.float32)
    img = np.clip(img, 0, 255).astype(np.float32)
    return img[:, ::-1].copy() if c.closed_wall == "right" else img


def pictures(c: Corner) -> tuple[np.ndarray, np.ndarray]:
    """(the empty cell with the stream falling, a late frame with a heap of apex 5 cm at the wall)."""
    rng = np.random.default_rng(c.seed)
    return _draw(c, heap_apex_cm=None, rng=rng), _draw(c, heap_apex_cm=5.0, rng=rng)


def true_wall_col(c: Corner) -> float:
    """The wall's column in the metadata's convention (the first interior column; for a right wall,
    the first interior column counted in the picture)."""
    return float(c.wall_col) if c.closed_wall == "left" else float(c.width - 1 - c.wall_col)
