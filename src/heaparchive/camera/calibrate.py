"""`heaparchive calibrate`: the floor, the wall and the roll found in a video's first frames.

For a user's first run with a new camera: it reads the frames before the
first grains land (the first `EMPTY_S` seconds, at most `EMPTY_FRAMES`
frames, median-combined so that noise and a passing grain average out), finds
the lines (`measure.calibration`), compares them with the metadata, and can
write the keys into the metadata file (atomically, the other keys kept) and
save a picture with the lines drawn on the frame. With a checkerboard picture
(`--board`) it finds the picture -> cell mapping of a camera not square to
the glass (`measure.board`) and writes that instead.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import AnalysisError, InputError
from ..inputs.metadata import load_metadata
from ..inputs.colour import run_projection
from ..inputs.video import probe, read_frames
from ..measure.board import BoardMapping, board_mapping, parse_squares
from ..measure.calibration import Calibration, estimate_k1, find_calibration
from ..measure.calibration_choice import DISAGREE_PX, CalibrationChoice, choose_calibration
from ..measure.perspective import cell_mapping, corner_edge_x
from ..measure.rectify import CameraModel, undistort, undistorted_camera

__all__ = ["CalibrateResult", "calibrate_video", "empty_cell_frame", "calibrate_frame", "late_frame_index"]

EMPTY_S = 0.3
EMPTY_FRAMES = 9


@dataclass(frozen=True)
class CalibrateResult:
    found: Calibration
    choice: CalibrationChoice
    k1_estimate: float | None  # where no camera model is given and the lines are bowed
    written: Path | None
    picture: Path | None
    board: BoardMapping | None = None  # the mapping found from a checkerboard picture (`--board`)
    written_keys: dict | None = None  # the camera keys --write put into the metadata

    def to_dict(self) -> dict:
        d = self.found.to_dict()
        out = {k: d[k] for k in ("floor_row_px", "wall_col_px", "roll_deg", "residual_px")}
        out.update({k: v for k, v in d.items() if k not in out})
        out["k1_estimate"] = self.k1_estimate
        out["given"] = self.choice.given
        out["disagreement_px"] = self.choice.to_dict()["disagreement_px"]
        out["disagreement_deg"] = self.choice.to_dict()["disagreement_deg"]
        out["evidence"] = self.choice.evidence
        out["unresolved"] = self.choice.unresolved
        out["scale"] = self.choice.scale
        out["used"] = self.choice.used
        out["written"] = str(self.written) if self.written else None
        out["written_keys"] = self.written_keys
        out["picture"] = str(self.picture) if self.picture else None
        out["board"] = None if self.board is None else self.board.to_dict()
        return out


def empty_cell_frame(frames: list[np.ndarray]) -> np.ndarray:
    """Median of the first frames (float32): noise, flicker and a grain in flight average out."""
    if not frames:
        raise AnalysisError("calibrate: no frame could be decoded")
    stack = np.stack(frames)
    if stack.dtype == np.uint8:
        from ..measure import median_image

        return median_image(stack)  # np.median's numbers, a compiled sorting network (several times faster)
    return np.median(stack.astype(np.float32), axis=0)


def calibrate_frame(empty: np.ndarray, meta: dict, late: np.ndarray | None = None
                    ) -> tuple[Calibration | None, CameraModel | None, dict]:
    """Find the lines in an empty-cell picture with the metadata's corner as the anchor;
    `late`, a frame whose heap covers the floor next to the wall, is the wall's second cue.
    With a camera model the search runs on the undistorted pictures, from the metadata's
    corner moved there too. Returns (found, model, the camera block in those coordinates)."""
    cam, cell = meta["camera"], meta.get("cell", {})
    closed = cell.get("closed_wall", "left")
    model = CameraModel.from_metadata(cam.get("model"))
    img = undistort(empty, model) if model is not None else empty
    if late is not None:
        late = undistort(np.asarray(late, np.float32), model) if model is not None else late
    if model is not None:
        cam = undistorted_camera(cam, closed, model)
    found = find_calibration(img, px_per_cm=float(cam["px_per_cm"]), floor_row_px=float(cam["floor_row_px"]),
                             wall_col_px=float(cam["wall_col_px"]), closed_wall=closed,
                             length_cm=float(cell.get("length_cm", 28.0)), late=late)
    return found, model, cam


def late_frame_index(n_frames: int, n_background: int) -> int:
    """The frame whose heap certainly covers the floor next to the wall: 90 % into the video
    (the pipeline's sand frame, `BackgroundModel.with_sand_frame`, is the same one)."""
    return max(n_background, int(0.9 * (n_frames - 1)))


def _k1(found: Calibration, shape: tuple[int, int]) -> float | None:
    f, w = found.floor, found.wall
    cols = np.linspace(f.s_ref + (f.quad[3] - f.quad[4] / 2), f.s_ref + (f.quad[3] + f.quad[4] / 2), 64)
    rows = np.linspace(w.s_ref + (w.quad[3] - w.quad[4] / 2), w.s_ref + (w.quad[3] + w.quad[4] / 2), 64)
    if found.closed_wall == "right":
        W = shape[1]
        fl = np.stack([W - cols, f.curve_at(cols)], axis=1)
        wl = np.stack([W - w.curve_at(rows), rows], axis=1)
    else:
        fl = np.stack([cols, f.curve_at(cols)], axis=1)
        wl = np.stack([w.curve_at(rows), rows], axis=1)
    return estimate_k1([fl, wl], shape)


def _lens_model(k1: float, shape) -> dict:
    """OpenCV's radial model with the estimated k1: focal length max(W, H) px, centre at the picture's centre."""
    H, W = shape
    f = float(max(H, W))
    return {"matrix": [[f, 0.0, (W - 1) / 2.0], [0.0, f, (H - 1) / 2.0], [0.0, 0.0, 1.0]],
            "dist": [round(k1, 5), 0.0, 0.0, 0.0, 0.0]}


def _to_write(found: Calibration, k1: float | None, empty: np.ndarray, meta: dict, late) -> dict:
    """The camera keys `--write` puts into the metadata: the corner sub-pixel (2 decimals) and the roll; with a
    lens model estimated here, the corner and roll found again in the picture undistorted by that model (what
    `process` will search), the corner moved back to where the distorted picture shows it (the metadata's
    convention): otherwise the bowed lines' corner would disagree with the one `process` finds."""
    cam = meta["camera"]
    if k1 is None or cam.get("model"):
        return {"floor_row_px": round(found.floor_row_px, 2), "wall_col_px": round(found.wall_col_px, 2),
                "roll_deg": round(found.roll_deg, 3)}
    model_d = _lens_model(k1, empty.shape)
    first = {"floor_row_px": found.floor_row_px, "wall_col_px": found.wall_col_px}
    again, model, _ = calibrate_frame(empty, {**meta, "camera": {**cam, **first, "model": model_d}}, late)
    if again is None:  # not found in the undistorted picture: the distorted picture's lines
        return {**{k: round(v, 2) for k, v in first.items()}, "roll_deg": round(found.roll_deg, 3), "model": model_d}
    right = meta.get("cell", {}).get("closed_wall", "left") == "right"
    x = np.array([again.wall_col_px + (1.0 if right else 0.0) - 0.5])  # edge -> index coordinates
    y = np.array([again.floor_row_px - 0.5])
    dx, dy = model.distort_index(x, y)
    return {"floor_row_px": round(float(dy[0]) + 0.5, 2),
            "wall_col_px": round(float(dx[0]) + 0.5 - (1.0 if right else 0.0), 2),
            "roll_deg": round(again.roll_deg, 3), "model": model_d}


def _write_meta(path: Path, meta_raw: dict, camera_keys: dict) -> None:
    """Replace the camera keys in the metadata file atomically, every other key kept."""
    _replace_json(path, {**meta_raw, "camera": {**meta_raw.get("camera", {}), **camera_keys}})


def _write_mapping(path: Path, meta_raw: dict, board: BoardMapping) -> None:
    """The board's mapping as camera.homography (a control_points key it replaces is removed: one mapping)."""
    cam = {k: v for k, v in meta_raw.get("camera", {}).items() if k != "control_points"}
    cam["homography"] = board.to_dict()["homography"]
    _replace_json(path, {**meta_raw, "camera": cam})


def _replace_json(path: Path, doc: dict) -> None:
    """Write `doc` to `path` atomically (a temporary file renamed over it)."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    os.chmod(tmp, path.stat().st_mode & 0o7777)  # the file keeps its mode (mkstemp's is 0600)
    with os.fdopen(fd, "w") as fh:
        json.dump(doc, fh, indent=2)
        fh.write("\n")
    os.replace(tmp, path)


def _board(path: str | Path, squares: str, square_cm: float | None, meta: dict, *, model, found: Calibration,
           cam: dict) -> BoardMapping:
    """The mapping from a checkerboard picture (`measure.board`), its origin the corner the lines meet at
    (sub-pixel: half a pixel of floor is ~1 % of a small heap's area) when it is within DISAGREE_PX of the
    metadata's, else the metadata's."""
    import cv2

    closed = meta.get("cell", {}).get("closed_wall", "left")
    corner = None
    if math.hypot(found.wall_col_px - cam["wall_col_px"], found.floor_row_px - cam["floor_row_px"]) <= DISAGREE_PX:
        corner = (corner_edge_x(found.wall_col_px, closed), float(found.floor_row_px))

    if square_cm is None:
        raise InputError("calibrate: --board needs --square-cm (the side of one square, cm)")
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise InputError(f"calibrate: --board: {str(path)!r} is not a readable image")
    return board_mapping(img, parse_squares(squares), float(square_cm), meta, model, corner)


def _picture(path: Path, frame: np.ndarray, found: Calibration) -> None:
    import cv2

    img = cv2.cvtColor(np.clip(frame, 0, 255).astype(np.uint8), cv2.COLOR_GRAY2BGR)
    H, W = frame.shape
    f, w = found.floor, found.wall
    s = np.arange(0, W, 4, dtype=float) + 0.5
    oriented = W - s if found.closed_wall == "right" else s
    floor = np.stack([s, f.curve_at(oriented)], axis=1) - 0.5
    rows = np.arange(0, H, 4, dtype=float) + 0.5
    wc = w.curve_at(rows)
    wall = np.stack([W - wc if found.closed_wall == "right" else wc, rows], axis=1) - 0.5
    for pts, colour in ((floor, (0, 200, 255)), (wall, (255, 120, 0))):
        cv2.polylines(img, [np.round(pts * 4).astype(np.int32)], False, colour, 1, cv2.LINE_AA, shift=2)
    cx, cy = found.wall_col_px, found.floor_row_px
    cv2.circle(img, (int(round(cx * 4)), int(round(cy * 4))), 4 * 4, (0, 0, 255), 1, cv2.LINE_AA, shift=2)
    text = f"roll {found.roll_deg:+.2f} deg, floor {cy:.1f}, wall {cx:.1f}, residual {found.residual_px:.2f} px"
    cv2.putText(img, text, (8, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 255, 0), 1, cv2.LINE_AA)
    if not cv2.imwrite(str(path), img):
        raise InputError(f"calibrate: could not write the picture {str(path)!r}")


def calibrate_video(video: str | Path, meta_path: str | Path, *, write: bool = False,
                    picture: str | Path | None = None, board: str | Path | None = None,
                    board_squares: str | None = None, square_cm: float | None = None) -> CalibrateResult:
    """Find the calibration of `video` (see the module doc), and with `board` the picture -> cell mapping
    from a checkerboard picture (`measure.board`; `write` then writes that mapping alone). Refuses, with one
    line, a video that cannot be read, metadata that is not valid, a picture whose lines cannot be found near
    the metadata's corner, or a board that cannot be found."""
    meta_path = Path(meta_path)
    meta = load_metadata(meta_path)
    info = probe(video, fps=(meta.get("camera") or {}).get("fps"))
    n = int(np.clip(round(EMPTY_S * info.fps), 1, EMPTY_FRAMES))
    k = late_frame_index(info.n_frames, min(n, info.n_frames))
    proj = run_projection(video, info, meta, n, k)  # colour footage: the picture `process` measures
    frames = [f for _, f in read_frames(video, info, 0, min(n, info.n_frames), colour=proj)]
    empty = empty_cell_frame(frames)
    late = next((f for _, f in read_frames(video, info, k, k + 1, colour=proj)), None) if k < info.n_frames else None
    found, model, cam = calibrate_frame(empty, meta, late)
    if found is None:
        raise AnalysisError("calibrate: no floor and wall edges found within reach of the metadata's corner "
                            f"(camera.floor_row_px={meta['camera']['floor_row_px']}, "
                            f"camera.wall_col_px={meta['camera']['wall_col_px']}); check those keys")
    choice = choose_calibration(cam, meta.get("cell", {}).get("closed_wall", "left"), found,
                                has_model=model is not None, length_cm=float(meta.get("cell", {}).get("length_cm", 28.0)),
                                mapping=cell_mapping(meta))
    bowed = max(abs(found.floor_bow_px), abs(found.wall_bow_px)) > max(1.0, 3 * found.residual_px)
    k1 = _k1(found, empty.shape) if model is None and bowed else None
    mapping = None
    if board is not None:
        mapping = _board(board, board_squares or "", square_cm, meta, model=model, found=found, cam=cam)
    written = keys = None
    if write:
        raw = json.loads(meta_path.read_text())
        if mapping is not None:
            _write_mapping(meta_path, raw, mapping)
        else:
            keys = _to_write(found, k1, empty, meta, late)
            _write_meta(meta_path, raw, keys)
        written = meta_path
    pic = None
    if picture is not None:
        pic = Path(picture)
        _picture(pic, undistort(empty, model) if model is not None else empty, found)
    return CalibrateResult(found, choice, k1, written, pic, mapping, keys)
