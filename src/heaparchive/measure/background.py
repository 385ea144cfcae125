"""Background model: the empty cell, the sand polarity and contrast, light drift.

* Reference: the per-pixel median of a few frames taken before the first grains
  land (the pipeline passes the first ~0.5 s). It holds the uneven lighting, the
  wall/floor bands, a container that does not move, so subtracting it leaves
  what changed.
* Noise: the median over pixels of the temporal spread (MAD) of those frames
  (a spatial high-pass estimate when fewer than 3 frames are given).
* Light drift: each frame is modelled as ``gain * reference + offset`` on a fixed
  grid of 400 pixels in the upper half of the ROI, on the open-end side (far
  from the container, the jet and, most of the time, from the heap). The offset
  is a median, the gain a least-squares fit on the inliers (only when those
  reference pixels span enough grey levels to pin a gain down).
* Polarity rule (no flag): take a frame where sand certainly covers the bottom
  next to the wall (late in the video: the pipeline passes one, see
  `with_sand_frame`) and look at the drift-corrected change in the band
  0.1-0.6 cm above the floor, 0.2-3 cm from the wall. Its median's sign is the
  polarity (+1 sand brighter than the background, -1 darker) and its magnitude
  the contrast, when it stands clearly above the noise and agrees with the
  dominant significant change over the lower half of the ROI (more pixels
  changed one way than the other; the median size of those changes is at most
  twice the band's). Otherwise that dominant change decides (e.g. a video
  starting after the first grains: sand in the reference already covers the
  band). If nothing changed significantly the polarity stays 0 (unresolved)
  and the frame measures as "no sand".
* The falling stream, when it is in view before the first grains, is taken out
  of the reference (`heaparchive.measure.stream_repair`): sand in flight is
  never the back plate.
* Reference repair: the same sand frame also repairs the reference where an
  object that later moved (a container resting low before the run, an early
  heap when the video starts late, a jet) was frozen into it (see
  `heaparchive.measure.reference_repair`).

The model is a frozen dataclass of plain numpy arrays and numbers: picklable.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Iterable

import cv2
import numpy as np

from heaparchive.errors import AnalysisError, InputError
from heaparchive.measure._drift import drift_fit
from heaparchive.measure._median import median_and_mad
from heaparchive.measure.geometry import CellGeometry
from heaparchive.measure.reference_repair import repaired_reference
from heaparchive.measure.stream_repair import remove_stream

__all__ = ["BackgroundModel"]

_N_DRIFT = 20  # drift sample grid is _N_DRIFT x _N_DRIFT


def _as_stack(frames: np.ndarray | Iterable[np.ndarray]) -> np.ndarray:
    if isinstance(frames, np.ndarray):
        arr = frames
        if arr.ndim == 2:
            arr = arr[None]
    else:
        lst = [np.asarray(f) for f in frames]
        if not lst:
            raise InputError("background: expected at least one frame, got none")
        arr = np.stack(lst)
    if arr.ndim != 3:
        raise InputError(f"background: expected grey frames (n, H, W), got an array of shape {arr.shape}")
    if arr.shape[0] == 0:
        raise InputError("background: expected at least one frame, got none")
    if arr.dtype != np.uint8:
        raise InputError(f"background: expected uint8 grey frames, got dtype {arr.dtype}")
    return arr


@dataclass(frozen=True, eq=False)
class BackgroundModel:
    """Reference image of the empty cell (oriented ROI, float32), noise, polarity
    (+1 sand brighter, -1 darker, 0 unresolved), contrast (grey levels of
    |sand - background|, NaN when unresolved) and the drift sample grid
    (oriented ROI row/column indices and the reference values there)."""

    geometry: CellGeometry
    frame_shape: tuple[int, int]
    ref: np.ndarray
    noise: float
    polarity: int = 0
    contrast: float = float("nan")
    drift_rows: np.ndarray = None  # type: ignore[assignment]
    drift_cols: np.ndarray = None  # type: ignore[assignment]
    drift_ref: np.ndarray = None  # type: ignore[assignment]
    drift_gain: bool = False
    repaired_px: int = 0
    contrast_map: np.ndarray | None = None
    n_ref: int = 1  # frames the reference is the median of

    # ---------------------------------------------------------------- build
    @classmethod
    def from_frames(
        cls,
        frames: np.ndarray | Iterable[np.ndarray],
        geometry: CellGeometry,
        sand_frame: np.ndarray | None = None,
    ) -> "BackgroundModel":
        """Build from full frames (n, H, W) uint8 taken before the first grains
        land; `sand_frame` (H, W), optional, resolves the polarity (see module doc)."""
        stack = _as_stack(frames)
        H, W = stack.shape[1:]
        roi = geometry.orient(stack)  # (n, ny, nx) view
        if roi.shape[0] == 1:
            ref = np.ascontiguousarray(roi[0], dtype=np.float32)
        else:
            ref, mad = median_and_mad(roi)
        if roi.shape[0] >= 3:
            noise = float(1.4826 * np.median(mad)) * 1.1
        else:
            hp = ref - cv2.blur(ref, (3, 3))
            noise = float(1.4826 * np.median(np.abs(hp))) * 1.2
        noise = max(noise, 0.5)
        ny, nx = ref.shape
        r_hi = max(1, int(round(0.35 * ny)))
        c_lo = min(nx - 1, int(nx * 0.5))
        rows = np.unique(np.linspace(0, r_hi - 1, _N_DRIFT).round().astype(np.intp))
        cols = np.unique(np.linspace(c_lo, nx - 1, _N_DRIFT).round().astype(np.intp))
        rr, cc = np.meshgrid(rows, cols, indexing="ij")
        rr = rr.ravel()
        cc = cc.ravel()
        # the regressor of the gain fit must be nearly noise-free (else the gain
        # is biased low): a 5x5 box mean of the reference
        dref = cv2.blur(ref, (5, 5))[rr, cc].astype(np.float32)
        use_gain = bool(np.std(dref) > max(3.0, 0.5 * noise))
        model = cls(
            geometry=geometry,
            frame_shape=(int(H), int(W)),
            ref=ref,
            noise=noise,
            drift_rows=rr,
            drift_cols=cc,
            drift_ref=dref,
            drift_gain=use_gain,
            n_ref=int(roi.shape[0]),
        )
        if sand_frame is not None:
            model = model.with_sand_frame(sand_frame)
        return model

    # ---------------------------------------------------------------- drift
    def _check(self, frame: np.ndarray) -> None:
        if frame.shape[-2:] != self.frame_shape:
            raise InputError(
                f"background: expected frames of shape {self.frame_shape}, got {frame.shape[-2:]}"
            )

    def drift_roi(self, roi: np.ndarray, enabled: bool = True) -> tuple[float, float]:
        """(gain, offset) such that ``roi ~ gain * ref + offset`` on background
        pixels, for one oriented ROI frame."""
        if not enabled or self.drift_rows is None or self.drift_rows.size < 8:
            return 1.0, 0.0
        return drift_fit(roi, self.drift_rows, self.drift_cols, self.drift_ref, bool(self.drift_gain),
                         float(self.noise))

    def corrected_diff(self, frame: np.ndarray, drift: bool = True) -> np.ndarray:
        """Drift-corrected change ``(roi - offset) / gain - ref`` (float32, oriented
        ROI) of one full frame (H, W)."""
        self._check(frame)
        roi = self.geometry.orient(frame)
        g, o = self.drift_roi(roi, drift)
        return ((roi.astype(np.float32) - o) / g - self.ref).astype(np.float32)

    # ---------------------------------------------------------------- polarity
    @property
    def resolved(self) -> bool:
        return self.polarity in (-1, 1) and np.isfinite(self.contrast) and self.contrast > 0

    def with_sand_frame(self, frame: np.ndarray) -> "BackgroundModel":
        """A copy with polarity and contrast decided from `frame` (H, W), a frame
        in which sand covers the bottom of the cell next to the wall (see the
        module doc for the rule). Unchanged (unresolved) if `frame` shows no
        significant change."""
        frame = np.asarray(frame)
        if frame.ndim != 2 or frame.dtype != np.uint8:
            raise InputError(f"background: expected a uint8 grey frame (H, W), got {frame.dtype} {frame.shape}")
        D = self.corrected_diff(frame)
        ny, nx = D.shape
        ppc = self.geometry.px_per_cm
        r0 = max(0, ny - max(3, int(round(0.6 * ppc))))
        r1 = max(r0 + 1, ny - max(1, int(round(0.1 * ppc))))
        c0 = min(nx - 1, int(round(0.2 * ppc)))
        c1 = max(c0 + 3, min(nx, int(round(3.0 * ppc))))
        band = D[r0:r1, c0:c1]
        sig = max(4.0 * self.noise, 3.0)
        m = float(np.median(band))
        # the dominant significant change over the lower half of the ROI
        low = D[ny // 2:]
        # significant: beyond the noise, and beyond a quarter of the band's change when that is large (a
        # flicker the offset-only drift fit leaves, a few grey levels over the whole picture, must not outvote
        # the sand: a back-lit rigsim run was read as bright sand of a few grey levels against its dark band)
        big = np.abs(low) > max(5.0 * self.noise, 4.0, 0.25 * abs(m))
        npos = int(np.count_nonzero(big & (low > 0)))
        nneg = int(np.count_nonzero(big & (low < 0)))
        dom = 0
        c_dom = float("nan")
        if max(npos, nneg) >= max(20, 0.005 * low.size):
            dom = 1 if npos >= nneg else -1
            c_dom = float(np.median(np.abs(low[big & (dom * low > 0)])))
        if abs(m) > sig and (dom == 0 or (np.sign(m) == dom and abs(m) >= 0.5 * c_dom)):
            pol = 1 if m > 0 else -1
            c = abs(m)
        elif dom != 0:
            pol, c = dom, c_dom
        else:
            return self
        ref, n_stream, _ = remove_stream(self.ref, pol, c, ppc)
        if n_stream:
            D = D + (self.ref - ref)  # the change against the reference without the stream
        repair = repaired_reference(ref, D, pol, c, (slice(r0, r1), slice(c0, c1)),
                                    px_per_cm=ppc, noise=self.noise, n_ref=self.n_ref)
        return replace(self, polarity=pol, contrast=c, ref=repair.ref,
                       repaired_px=repair.n_repaired_px + n_stream, contrast_map=repair.contrast_map)

    def contrast_at(self) -> np.ndarray | float:
        """The expected sand contrast per ROI pixel (map) or everywhere (number)."""
        return self.contrast_map if self.contrast_map is not None else self.contrast

    def require_resolved(self) -> None:
        if not self.resolved:
            raise AnalysisError(
                "background: sand polarity is unresolved; expected a frame showing sand "
                "(BackgroundModel.with_sand_frame)"
            )
