"""What the camera makes of the rendered picture: a roll, a wide-angle lens,
and a hand passing in front of the cell.

`render` draws the cell with a level, distortion-free camera. `CameraEffects`
then, per frame and in this order,

* paints the hand (an opaque skin-grey blob, `HAND_W_CM` x `HAND_H_CM`,
  crossing the frame from left to right in `HAND_PASS_S`; the heap goes on
  underneath, the truth does not see it),
* rolls the picture by `roll_deg` (counter-clockwise as seen in the picture)
  about the cell's inner corner (the closed wall's inner face on the floor),
* distorts it with OpenCV's radial model: camera matrix
  ``[[f, 0, cx], [0, f, cy], [0, 0, 1]]``, f = max(width, height), (cx, cy)
  the image centre ((W - 1) / 2, (H - 1) / 2 with pixel centres at integers),
  distortion ``[k1, 0, 0, 0, 0]``. Each output pixel samples the undistorted
  picture where `cv2.undistortPoints` puts it; the map is built once.

Roll and lens are one resampling (bilinear, border replicated). The metadata
gives what a user measures on the finished picture: the corner where the
picture shows it, px_per_cm the undistorted scale at the centre; the roll and
the lens model are in the truth (the model also in the metadata when
`camera_model_in_meta`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from heaparchive.synth.render import Layout
from heaparchive.synth.scene import SceneParams

if TYPE_CHECKING:
    from heaparchive.synth.truth import SceneModel

__all__ = ["CameraEffects", "camera_matrix", "lens_model", "corner_edge_xy", "distort_edge_xy",
           "measured_camera", "truth_camera", "hand_window", "HAND_W_CM", "HAND_H_CM",
           "HAND_PASS_S", "HAND_LEVEL"]

HAND_W_CM, HAND_H_CM = 3.0, 6.0
#: height of the hand's centre above the floor (cm): it hides the heap's lower part
HAND_Y_CM = 3.0
HAND_PASS_S = 0.7
HAND_LEVEL = 120.0
#: where the hand passes by default: this far into the continuous regime
HAND_PHASE = 0.6
_UNDISTORT_CRITERIA = (3, 50, 1e-9)  # cv2.TERM_CRITERIA_COUNT + EPS, iterations, px


def camera_matrix(width_px: int, height_px: int) -> np.ndarray:
    f = float(max(width_px, height_px))
    return np.array([[f, 0.0, (width_px - 1) / 2.0], [0.0, f, (height_px - 1) / 2.0], [0.0, 0.0, 1.0]])


def lens_model(p: SceneParams) -> dict[str, list]:
    """The lens as a checkerboard calibration gives it: {"matrix", "dist"}."""
    return {"matrix": camera_matrix(p.width_px, p.height_px).tolist(),
            "dist": [float(p.k1), 0.0, 0.0, 0.0, 0.0]}


def corner_edge_xy(layout: Layout) -> tuple[float, float]:
    """The cell's inner corner in edge coordinates (pixel i spans [i, i + 1]):
    the left edge of the first interior column, or for a wall on the right
    its right edge; the top edge of the first floor row."""
    x = layout.wall_col_px + (1 if layout.mirrored else 0)
    return float(x), float(layout.floor_row_px)


def distort_edge_xy(p: SceneParams, pts: np.ndarray) -> np.ndarray:
    """Where the lens puts undistorted points (N x 2, edge coordinates)."""
    import cv2

    K = camera_matrix(p.width_px, p.height_px)
    c = np.asarray(pts, dtype=np.float64).reshape(-1, 2) - 0.5
    norm = np.column_stack([(c[:, 0] - K[0, 2]) / K[0, 0], (c[:, 1] - K[1, 2]) / K[1, 1],
                            np.ones(len(c))])
    img, _ = cv2.projectPoints(norm.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K,
                               np.array(lens_model(p)["dist"]))
    return img.reshape(-1, 2) + 0.5


def measured_camera(p: SceneParams, layout: Layout) -> dict[str, Any]:
    """The metadata's `camera` block: the corner where the finished picture
    shows it (a roll about the corner leaves it in place), px_per_cm at the
    centre, and the lens model when the lab calibrated it."""
    cam = layout.camera_dict(p.fps)
    if p.k1 != 0.0:
        x, y = distort_edge_xy(p, np.array([corner_edge_xy(layout)]))[0]
        cam["floor_row_px"] = int(round(y))
        cam["wall_col_px"] = int(round(x)) - (1 if layout.mirrored else 0)
    if p.camera_model_in_meta:
        cam["model"] = lens_model(p)
    return cam


def hand_window(model: SceneModel) -> tuple[float, float] | None:
    """Video-clock span [start, end) of the hand's pass, or None without a hand.
    Default start: `HAND_PHASE` of the continuous regime, kept in the video."""
    p = model.params
    if p.occluder == "none":
        return None
    if p.occluder_t_s is not None:
        start = p.occluder_t_s
    else:
        kin = model.kin
        t_cont = kin.t_c if kin.transition_before_stop else kin.t_stop
        last = float(model.t_capture[-1])
        start = min(max(0.0, p.t0_video_s + HAND_PHASE * float(t_cont)), max(0.0, last - HAND_PASS_S))
    return round(float(start), 6), round(float(start) + HAND_PASS_S, 6)


def truth_camera(model: SceneModel, layout: Layout) -> dict[str, Any]:
    """The truth's `camera` block: the metadata's, plus the roll, the lens
    model and the hand's pass (null without one)."""
    p = model.params
    cam = measured_camera(p, layout)
    cam["roll_deg"] = p.roll_deg
    cam["model"] = lens_model(p)
    win = hand_window(model)
    cam["occluder"] = None if win is None else {"kind": p.occluder, "t_start_s": win[0],
                                                "t_end_s": win[1]}
    return cam


class CameraEffects:
    """Applied to each rendered frame (uint8) by `synth._FramePainter`; a
    no-op, drawing no random numbers, when the scene has none of them."""

    def __init__(self, model: SceneModel, layout: Layout, rng: np.random.Generator | None) -> None:
        p = model.params
        self.p, self.lay = p, layout
        self.window = hand_window(model)
        self.rng = rng
        self.active = self.window is not None or p.roll_deg != 0.0 or p.k1 != 0.0
        self._affine = self._map = None
        if p.k1 != 0.0:
            self._map = self._lens_map()
        elif p.roll_deg != 0.0:
            self._affine = self._roll_matrix()
        if self.window is not None:
            self._hand_setup()

    # ------------------------------------------------------------- geometry
    def _roll_matrix(self) -> np.ndarray:
        """2x3 forward affine (pixel centres at integers) of the roll about the corner."""
        import cv2

        x, y = corner_edge_xy(self.lay)
        return cv2.getRotationMatrix2D((x - 0.5, y - 0.5), float(self.p.roll_deg), 1.0)

    def _lens_map(self) -> tuple[np.ndarray, np.ndarray]:
        """For each output pixel, where to sample the level, undistorted frame."""
        import cv2

        p = self.p
        W, H = p.width_px, p.height_px
        uu, vv = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
        K = camera_matrix(W, H)
        src = cv2.undistortPoints(np.stack([uu.ravel(), vv.ravel()], axis=1).reshape(-1, 1, 2), K,
                                  np.array(lens_model(p)["dist"]), P=K,
                                  criteria=_UNDISTORT_CRITERIA).reshape(-1, 2)
        if p.roll_deg != 0.0:  # undo the roll: sample the level picture
            inv = cv2.invertAffineTransform(self._roll_matrix())
            src = src @ inv[:, :2].T + inv[:, 2]
        return (src[:, 0].reshape(H, W).astype(np.float32), src[:, 1].reshape(H, W).astype(np.float32))

    # ------------------------------------------------------------------ hand
    def _hand_setup(self) -> None:
        ppc = self.lay.px_per_cm
        self.hand_a = 0.5 * HAND_W_CM * ppc
        self.hand_b = 0.5 * HAND_H_CM * ppc
        self.hand_y = self.lay.row_of_height(HAND_Y_CM)
        rows = np.arange(self.p.height_px) + 0.5
        self.hand_rows = np.flatnonzero(np.abs(rows - self.hand_y) < self.hand_b + 1.0)

    def _paint_hand(self, img: np.ndarray, t_video: float) -> np.ndarray:
        t0, t1 = self.window
        if not t0 <= t_video < t1:
            return img
        W = self.p.width_px
        a, b = self.hand_a, self.hand_b
        xc = -a + (W + 2.0 * a) * (t_video - t0) / (t1 - t0)
        c0, c1 = max(0, int(math.floor(xc - a))), min(W, int(math.ceil(xc + a)) + 1)
        r = self.hand_rows
        if c1 <= c0 or r.size == 0:
            return img
        dx = (np.arange(c0, c1) + 0.5 - xc)[None, :] / a
        dy = (r + 0.5 - self.hand_y)[:, None] / b
        rho = np.sqrt(dx * dx + dy * dy)
        alpha = np.clip((1.0 - rho) * min(a, b) + 0.5, 0.0, 1.0)
        shade = HAND_LEVEL * (1.0 + 0.08 * dy - 0.1 * rho * rho)
        shade = shade + self.p.noise * self.rng.standard_normal(shade.shape)
        out = img.copy()
        reg = out[r[0]:r[-1] + 1, c0:c1].astype(np.float64)
        if reg.ndim == 3:  # a colour scene: a grey hand
            alpha, shade = alpha[..., None], shade[..., None]
        reg += alpha * (shade - reg)
        out[r[0]:r[-1] + 1, c0:c1] = np.clip(np.round(reg), 0, 255).astype(np.uint8)
        return out

    # ----------------------------------------------------------------- frame
    def __call__(self, img: np.ndarray, t_video: float) -> np.ndarray:
        if not self.active:
            return img
        import cv2

        if self.window is not None:
            img = self._paint_hand(img, t_video)
        W, H = self.p.width_px, self.p.height_px
        if self._map is not None:
            img = cv2.remap(img, self._map[0], self._map[1], cv2.INTER_LINEAR,
                            borderMode=cv2.BORDER_REPLICATE)
        elif self._affine is not None:
            img = cv2.warpAffine(img, self._affine, (W, H), flags=cv2.INTER_LINEAR,
                                 borderMode=cv2.BORDER_REPLICATE)
        return img
