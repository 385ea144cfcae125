"""What the camera makes of the rendered picture: a turn away from square, a
roll, a wide-angle lens, and a hand passing in front of the cell.

`render` draws the cell with a level, distortion-free camera. `CameraEffects`
then, per frame and in this order,

* paints the hand (an opaque skin-grey blob, `HAND_W_CM` x `HAND_H_CM`,
  crossing the frame from left to right in `HAND_PASS_S`; the heap goes on
  underneath, the truth does not see it),
* turns the camera by `turn_deg` about its vertical axis (the glass seen in
  perspective: ``K R K^-1`` with K the lens's camera matrix below, then
  shifted so the floor's middle stays where it was; `turn_homography`),
* rolls the picture by `roll_deg` (counter-clockwise as seen in the picture)
  about the cell's inner corner (the closed wall's inner face on the floor),
* distorts it with OpenCV's radial model: camera matrix
  ``[[f, 0, cx], [0, f, cy], [0, 0, 1]]``, f = max(width, height), (cx, cy)
  the image centre ((W - 1) / 2, (H - 1) / 2 with pixel centres at integers),
  distortion ``[k1, 0, 0, 0, 0]``. Each output pixel samples the undistorted
  picture where `cv2.undistortPoints` puts it; the map is built once.

Turn, roll and lens are one resampling (bilinear, border replicated). The
metadata gives what a user measures on the finished picture: the corner where
the picture shows it, px_per_cm the undistorted scale at the centre (turned:
the floor's length in the picture over `length_cm`); the roll, the turn's
mapping and the lens model are in the truth (the model also in the metadata
when `camera_model_in_meta`, four control points when
`control_points_in_meta`, their pixels those of the picture before the lens).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from heaparchive.synth.render import Layout
from heaparchive.synth.scene import SceneParams

if TYPE_CHECKING:
    from heaparchive.synth.truth import SceneModel

__all__ = ["CameraEffects", "camera_matrix", "lens_model", "corner_edge_xy", "distort_edge_xy", "turn_homography",
           "camera_edge_xy", "cell_edge_xy", "control_points", "true_mapping",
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


def turn_homography(p: SceneParams, layout: Layout) -> np.ndarray:
    """3x3, index coordinates (pixel centres at integers): the level picture -> the turned camera's. A rotation
    by turn_deg about the camera's vertical axis (``K R K^-1``), then the shift that puts the floor's middle back."""
    K = camera_matrix(p.width_px, p.height_px)
    a = math.radians(p.turn_deg)
    R = np.array([[math.cos(a), 0.0, -math.sin(a)], [0.0, 1.0, 0.0], [math.sin(a), 0.0, math.cos(a)]])
    H0 = K @ R @ np.linalg.inv(K)
    c = cell_edge_xy(layout, np.array([[0.5 * layout.length_cm, 0.0]]))[0] - 0.5
    d = H0 @ np.array([c[0], c[1], 1.0])
    shift = np.array([[1.0, 0.0, c[0] - d[0] / d[2]], [0.0, 1.0, c[1] - d[1] / d[2]], [0.0, 0.0, 1.0]])
    return shift @ H0


def cell_edge_xy(layout: Layout, cm: np.ndarray) -> np.ndarray:
    """Cell points (N x 2 cm: x from the wall's inner face, y up from the floor) in the level picture's edge
    coordinates."""
    cm = np.asarray(cm, np.float64).reshape(-1, 2)
    x0, y0 = corner_edge_xy(layout)
    sign = -1.0 if layout.mirrored else 1.0
    return np.column_stack([x0 + sign * cm[:, 0] * layout.px_per_cm, y0 - cm[:, 1] * layout.px_per_cm])


def _roll_affine(p: SceneParams, layout: Layout) -> np.ndarray:
    """2x3 forward affine (pixel centres at integers) of the roll about the corner."""
    import cv2

    x, y = corner_edge_xy(layout)
    return cv2.getRotationMatrix2D((x - 0.5, y - 0.5), float(p.roll_deg), 1.0)


def camera_edge_xy(p: SceneParams, layout: Layout, pts: np.ndarray) -> np.ndarray:
    """Level-picture points (N x 2, edge coordinates) in the picture the camera makes before its lens:
    turned, then rolled."""
    c = np.asarray(pts, np.float64).reshape(-1, 2) - 0.5
    if p.turn_deg != 0.0:
        q = np.column_stack([c, np.ones(len(c))]) @ turn_homography(p, layout).T
        c = q[:, :2] / q[:, 2:3]
    if p.roll_deg != 0.0:
        A = _roll_affine(p, layout)
        c = c @ A[:, :2].T + A[:, 2]
    return c + 0.5


def true_mapping(p: SceneParams, layout: Layout) -> np.ndarray:
    """3x3: the picture before the lens (edge px) -> the cell (cm), what `camera.homography` should be."""
    import cv2

    cm = np.array([[0.0, 0.0], [layout.length_cm, 0.0], [0.0, 10.0], [layout.length_cm, 10.0]])
    H, _ = cv2.findHomography(camera_edge_xy(p, layout, cell_edge_xy(layout, cm)), cm, 0)
    return H / H[2, 2]


def control_points(p: SceneParams, layout: Layout) -> list[dict]:
    """Four glass marks as a lab measures them (px to 0.1): the floor's two ends, and the points 0.6 of the
    ROI's height (whole cm) above them."""
    L = layout.length_cm
    up = float(max(1, round(0.6 * layout.floor_row_px / layout.px_per_cm)))
    cm = np.array([[0.0, 0.0], [L, 0.0], [0.0, up], [L, up]])
    px = camera_edge_xy(p, layout, cell_edge_xy(layout, cm))
    return [{"px": [round(float(x), 1), round(float(y), 1)], "cm": [float(a), float(b)]}
            for (x, y), (a, b) in zip(px, cm)]


def measured_camera(p: SceneParams, layout: Layout) -> dict[str, Any]:
    """The metadata's `camera` block: the corner where the finished picture
    shows it (a roll about the corner leaves it in place), px_per_cm at the
    centre (turned: the floor's length in the picture over length_cm), the lens
    model when the lab calibrated it, the control points when it measured them."""
    cam = layout.camera_dict(p.fps)
    if p.k1 != 0.0 or p.turn_deg != 0.0:
        ends = camera_edge_xy(p, layout, cell_edge_xy(layout, np.array([[0.0, 0.0], [layout.length_cm, 0.0]])))
        if p.turn_deg != 0.0:
            cam["px_per_cm"] = round(float(np.hypot(*(ends[1] - ends[0]))) / layout.length_cm, 3)
        x, y = distort_edge_xy(p, ends[:1])[0] if p.k1 != 0.0 else ends[0]
        cam["floor_row_px"] = int(round(y))
        cam["wall_col_px"] = int(round(x)) - (1 if layout.mirrored else 0)
    if p.camera_model_in_meta:
        cam["model"] = lens_model(p)
    if p.control_points_in_meta:
        cam["control_points"] = control_points(p, layout)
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
    model, the turn and its true mapping (turned only) and the hand's pass (null without one)."""
    p = model.params
    cam = measured_camera(p, layout)
    cam["roll_deg"] = p.roll_deg
    cam["model"] = lens_model(p)
    if p.turn_deg != 0.0:
        cam["turn_deg"] = p.turn_deg
        cam["homography"] = [[round(float(v), 10) for v in row] for row in true_mapping(p, layout)]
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
        self.active = self.window is not None or p.roll_deg != 0.0 or p.k1 != 0.0 or p.turn_deg != 0.0
        self._affine = self._map = None
        if p.k1 != 0.0 or p.turn_deg != 0.0:
            self._map = self._source_map()
        elif p.roll_deg != 0.0:
            self._affine = self._roll_matrix()
        if self.window is not None:
            self._hand_setup()

    # ------------------------------------------------------------- geometry
    def _roll_matrix(self) -> np.ndarray:
        """2x3 forward affine (pixel centres at integers) of the roll about the corner."""
        return _roll_affine(self.p, self.lay)

    def _source_map(self) -> tuple[np.ndarray, np.ndarray]:
        """For each output pixel, where to sample the level, undistorted, square frame."""
        import cv2

        p = self.p
        W, H = p.width_px, p.height_px
        uu, vv = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
        src = np.stack([uu.ravel(), vv.ravel()], axis=1)
        if p.k1 != 0.0:
            K = camera_matrix(W, H)
            src = cv2.undistortPoints(src.reshape(-1, 1, 2), K, np.array(lens_model(p)["dist"]), P=K,
                                      criteria=_UNDISTORT_CRITERIA).reshape(-1, 2)
        if p.roll_deg != 0.0:  # undo the roll: sample the level picture
            inv = cv2.invertAffineTransform(self._roll_matrix())
            src = src @ inv[:, :2].T + inv[:, 2]
        if p.turn_deg != 0.0:  # undo the turn: sample the square camera's picture
            q = np.column_stack([src, np.ones(len(src))]) @ np.linalg.inv(turn_homography(p, self.lay)).T
            src = q[:, :2] / q[:, 2:3]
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
