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
* Reference repair: the same sand frame also repairs the reference where an
  object that later moved (a container resting low before the run, an early
  heap when the video starts late, a jet) was frozen into it (see
  `_repaired_ref`).

The model is a frozen dataclass of plain numpy arrays and numbers: picklable.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Iterable

import cv2
import numpy as np

from heaparchive.errors import AnalysisError, InputError
from heaparchive.measure._columns import column_heights
from heaparchive.measure._drift import drift_fit
from heaparchive.measure._median import median_and_mad, nan_block_median, nan_median_filter
from heaparchive.measure._regions import fill_holes4, label4
from heaparchive.measure.geometry import CellGeometry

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


def _label_mask(lab: np.ndarray, n_labels: int, ids) -> np.ndarray:
    """Pixels whose label is one of `ids` (label 0, the background, never): a
    lookup table, instead of `np.isin` sorting the whole label image."""
    lut = np.zeros(n_labels + 1, bool)
    lut[np.asarray(ids, dtype=np.intp)] = True
    lut[0] = False
    return lut[lab]


def _local_heap_median(C: np.ndarray, inside: np.ndarray, ppc: float) -> np.ndarray:
    """Median of C over heap pixels within ~3 cm, per pixel (computed on 0.5 cm
    cells, NaN-aware, upsampled; the global value where no heap is near)."""
    ny, nx = C.shape
    cell = max(1, int(round(0.5 * ppc)))
    g = nan_block_median(np.where(inside, C, np.nan).astype(np.float32), cell)
    loc = nan_median_filter(np.ascontiguousarray(g), 6)  # 6 cells each side: ~3 cm
    glob = float(np.median(C[inside])) if inside.any() else 0.0
    loc = np.where(np.isfinite(loc), loc, glob).astype(np.float32)
    up = np.repeat(np.repeat(loc, cell, axis=0), cell, axis=1)[:ny, :nx]
    return up


def _heap_interior(sand: np.ndarray, ppc: float) -> np.ndarray:
    """Pixels of the heap in a sand mask (uint8 0/255, oriented ROI): below each
    column's surface (`column_heights`: gaps of 0.5 cm end it) less a 0.2 cm
    margin, columns of narrow peaks (under 1 cm) cut down, low columns left out."""
    ny, nx = sand.shape
    hts = column_heights(sand, max(1, int(round(0.2 * ppc))), max(1, int(round(0.5 * ppc))))
    kw = max(3, int(round(1.0 * ppc)) | 1)
    if nx > 2 * kw:
        hts = cv2.morphologyEx(hts.astype(np.float32)[None], cv2.MORPH_OPEN, np.ones((1, kw), np.uint8))[0]
    margin = max(1, int(round(0.2 * ppc)))
    top = ny - hts.astype(np.int64) + margin
    return (np.arange(ny)[:, None] >= top[None, :]) & (hts > 2 * margin)[None, :]


def _fill_from_surroundings(img: np.ndarray, hole: np.ndarray) -> np.ndarray:
    """`img` with the `hole` pixels replaced by a smooth interpolation of the
    pixels around it (`_smooth_fill`).

    Unlike inpainting by gradient extrapolation (Telea, Navier-Stokes), an edge
    on the hole's rim is not continued into it: the back plate behind an object
    is smooth (uneven light, not structure), so a smooth fill is the right prior.
    Thin structures hugging the hole (the object's outline, a shadow line) are
    not the plate either: known pixels next to the hole that stand out of a 7x7
    median of a first fill are left out of the second."""
    out = np.ascontiguousarray(img, dtype=np.float32).copy()
    if not hole.any() or hole.all():
        return out
    known = ~hole
    first = _smooth_fill(out, hole, known)
    ring = (cv2.dilate(hole.astype(np.uint8), np.ones((7, 7), np.uint8)) > 0) & known
    odd = np.zeros_like(ring)
    rows, cols = np.flatnonzero(ring.any(axis=1)), np.flatnonzero(ring.any(axis=0))
    if rows.size:
        # the 7x7 median only where it is used: around the ring (3 px margin, so
        # the windows there are whole; at the image edge the border is the same)
        r0, r1 = max(0, rows[0] - 3), min(ring.shape[0], rows[-1] + 4)
        c0, c1 = max(0, cols[0] - 3), min(ring.shape[1], cols[-1] + 4)
        box = np.ascontiguousarray(np.clip(first[r0:r1, c0:c1], 0, 255).astype(np.uint8))
        med = cv2.medianBlur(box, 7).astype(np.float32)
        odd[r0:r1, c0:c1] = ring[r0:r1, c0:c1] & (np.abs(out[r0:r1, c0:c1] - med) > 15.0)
    return _smooth_fill(out, hole, known & ~odd) if odd.any() else first


def _smooth_fill(img: np.ndarray, hole: np.ndarray, known: np.ndarray) -> np.ndarray:
    """Normalised Gaussian convolution of the `known` pixels at growing scales;
    each hole pixel takes the finest scale at which enough of them reach it."""
    out = img.copy()
    w = known.astype(np.float32)
    if not known.any():
        return out
    val = img * w
    todo = hole.copy()
    sigma = 2.0
    ny, nx = img.shape
    while todo.any():
        # scales beyond 4 px are computed on a grid 1/f as fine (the result is
        # smooth at that scale anyway), then interpolated back
        f = int(min(8, 2 ** int(np.log2(sigma / 2.0)))) if sigma >= 8 else 1
        if f > 1 and ny // f >= 4 and nx // f >= 4:
            sz = (nx // f, ny // f)
            vs, ws, sg = cv2.resize(val, sz, interpolation=cv2.INTER_AREA), cv2.resize(w, sz, interpolation=cv2.INTER_AREA), sigma / f
        else:
            f, vs, ws, sg = 1, val, w, sigma
        k = int(2 * round(3 * sg) + 1)
        num = cv2.GaussianBlur(vs, (k, k), sg, borderType=cv2.BORDER_REFLECT)
        den = cv2.GaussianBlur(ws, (k, k), sg, borderType=cv2.BORDER_REFLECT)
        if f > 1:
            num = cv2.resize(num, (nx, ny), interpolation=cv2.INTER_LINEAR)
            den = cv2.resize(den, (nx, ny), interpolation=cv2.INTER_LINEAR)
        ok = todo & (den > 0.05)
        out[ok] = num[ok] / den[ok]
        todo &= ~ok
        if sigma > 4 * max(img.shape):
            out[todo] = float(np.mean(img[known]))
            break
        sigma *= 2.0
    return out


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
        big = np.abs(low) > max(5.0 * self.noise, 4.0)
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
        ref, n_fixed, cmap = self._repaired_ref(D, pol, c, (slice(r0, r1), slice(c0, c1)))
        return replace(self, polarity=pol, contrast=c, ref=ref, repaired_px=n_fixed, contrast_map=cmap)

    def contrast_at(self) -> np.ndarray | float:
        """The expected sand contrast per ROI pixel (map) or everywhere (number)."""
        return self.contrast_map if self.contrast_map is not None else self.contrast

    def _illum(self, ref: np.ndarray, band: tuple[slice, slice]) -> np.ndarray:
        """Relative illumination from the (smoothed) reference, 1 in the band."""
        kb = max(3, int(round(1.0 * self.geometry.px_per_cm)) | 1)
        rs = cv2.blur(ref.astype(np.float32), (kb, kb))
        rb = float(np.median(rs[band]))
        if not rb > 1.0:
            return np.ones_like(rs)
        return np.clip(rs / rb, 0.3, 3.0).astype(np.float32)

    def _repaired_ref(self, D: np.ndarray, pol: int, c: float, band: tuple[slice, slice]
                      ) -> tuple[np.ndarray, int, np.ndarray | None]:
        """Repair the reference where something that later moved away (a
        container resting low before the run, an early heap when the video
        starts late, a jet) was frozen into it: inside the heap of the sand
        frame, blobs where the change (smoothed over 0.5 cm) is below 0.65 of
        the smaller of the contrast and the heap's median change within ~3 cm
        (closed, holes filled, grown by ~0.1 cm to take in outlines) are
        interpolated smoothly from the reference around them (the hidden back plate).
        Skipped when such pixels are a large part of the heap (then the
        contrast is merely uneven, not the reference wrong). Where the object
        stood above the sand frame's heap the change has the wrong sign
        (revealed background): such blobs seed the object's extent in the
        reference (connected pixels of similar grey level, in the heap or the
        revealed part), which is inpainted too. "In the heap" is judged with
        those extents counted as sand: sand of the object's own grey level
        over its old place shows no change and would end the heap below it.

        Contrast model: inside that heap the observed contrast is compared with
        a uniform one and with one proportional to the illumination (the
        smoothed reference, front- and back-lit sand both scale with the
        light); the better one becomes the contrast map (None = uniform)."""
        ppc = self.geometry.px_per_cm
        ny, nx = D.shape
        k = max(3, int(round(0.3 * ppc)) | 1)
        Ds = cv2.blur(pol * D / c, (k, k))
        # sand of the sand frame, with enclosed holes filled (background not
        # connected to the top of the ROI is not air)
        air_lab, n_air = label4((Ds <= 0.25) & (Ds >= -0.15))
        air = _label_mask(air_lab, n_air, air_lab[0])
        sand = np.where(air, 0, 255).astype(np.uint8)
        inside = _heap_interior(sand, ppc)
        n_in = int(np.count_nonzero(inside))
        ks = max(3, int(round(0.5 * ppc)) | 1)
        Cobs = cv2.blur((pol * D).astype(np.float32), (ks, ks))
        Cloc = _local_heap_median(Cobs, inside, ppc)
        weak = inside & (Cobs < 0.65 * np.clip(Cloc, 0.25 * c, c))
        n_weak = int(np.count_nonzero(weak))
        if n_weak > 0.5 * n_in:
            weak[:] = False
        # an object that moved away: where it stood above the sand frame's heap
        # the change has the wrong sign (revealed background). Weak and
        # wrong-sign blobs seed the object's extent in the reference (connected
        # pixels of similar grey level), kept where it lies in the heap or in
        # the seed itself
        anti = Cobs < -0.4 * c
        seeds = weak | anti
        if seeds.any():
            alab, na = label4(seeds)
            asz = np.bincount(alab.ravel(), minlength=na + 1)[1:]  # blob sizes
            rsm = cv2.blur(self.ref, (3, 3))
            # the reference is a median of n_ref frames: its noise is ~1.25 noise / sqrt(n_ref)
            tol = max(0.25 * c, 5.0 * self.noise / np.sqrt(max(1, self.n_ref)))
            rw = max(2, int(round(0.3 * ppc)))

            def stands_out(grown: np.ndarray, mref: float) -> bool:
                # an object stands out from the reference around it; a seed in
                # plain background would "grow" into the whole heap: not taken
                ring = cv2.dilate(grown.astype(np.uint8), np.ones((2 * rw + 1, 2 * rw + 1), np.uint8)) > 0
                ring &= ~grown
                return bool(ring.any() and abs(float(np.median(rsm[ring])) - mref) >= tol
                            and np.count_nonzero(grown) < 0.25 * grown.size)

            blobs = []
            for lab_i in 1 + np.flatnonzero(asz >= max(9, (0.3 * ppc) ** 2)):
                seed = alab == lab_i
                mref = float(np.median(rsm[seed]))
                slab, n_sim = label4(np.abs(rsm - mref) < tol)
                full = _label_mask(slab, n_sim, slab[seed])
                blobs.append((seed, mref, full, stands_out(full, mref)))
            # sand as dark (or bright) as an object frozen into the reference looks like
            # air where it covers the object's place, and that "air" can reach the air
            # above through a gap of a few pixels: the heap then seems to end below the
            # object. Objects (extents that stand out) count as sand for where the heap
            # ends; the heap's own column then goes on above them
            extents = [full for _, _, full, out in blobs if out]
            inside_ext = _heap_interior(np.where(np.logical_or.reduce(extents), 255, sand).astype(np.uint8), ppc) \
                if extents else inside
            for seed, mref, full, full_out in blobs:
                grown = full & (inside_ext | seed)
                # (the extent lying wholly in the heap was judged already)
                if full_out if np.array_equal(grown, full) else stands_out(grown, mref):
                    weak |= grown
        # whole blobs: close the speckle (texture), fill holes, grow a little to
        # take in the object's outline, keep blobs of some size only
        kc = max(3, int(round(0.3 * ppc)) | 1)
        m = cv2.morphologyEx(weak.astype(np.uint8), cv2.MORPH_CLOSE, np.ones((kc, kc), np.uint8))
        m = fill_holes4(m > 0)
        lab, nlab = label4(m)
        if nlab == 0:
            return self.ref, 0, self._contrast_model(self.ref, Cobs, inside, c, band)
        sizes = np.bincount(lab.ravel(), minlength=nlab + 1)[1:]
        min_px = max(9, int(round((0.2 * ppc) ** 2)))
        keep = _label_mask(lab, nlab, 1 + np.flatnonzero(sizes >= min_px))
        if not keep.any():
            return self.ref, 0, self._contrast_model(self.ref, Cobs, inside, c, band)
        # grown by ~0.25 cm: an object's outline or shadow (a dark rim of a few px)
        # must not be taken as the background around it
        grow = max(2, int(round(0.25 * ppc)))
        keep = cv2.dilate(keep.astype(np.uint8), np.ones((2 * grow + 1, 2 * grow + 1), np.uint8)) > 0
        # the hidden background: interpolated from the reference around the blob
        ref = _fill_from_surroundings(self.ref, keep)
        Cobs2 = cv2.blur((pol * (D + self.ref - ref)).astype(np.float32), (ks, ks))
        cmap = self._contrast_model(ref, Cobs2, inside & ~keep, c, band)
        return ref, int(np.count_nonzero(keep)), cmap

    def _contrast_model(self, ref, Cobs, inside, c, band) -> np.ndarray | None:
        """Uniform contrast (None) or one proportional to the illumination
        (map), whichever fits the sand frame's heap better."""
        sel = inside & (Cobs > 0.05 * c)
        if np.count_nonzero(sel) <= 50:
            return None
        fmul = self._illum(ref, band)
        co = Cobs[sel]
        e_add = float(np.median(np.abs(np.log(co / c))))
        e_mul = float(np.median(np.abs(np.log(co / (c * fmul[sel])))))
        if e_mul < 0.8 * e_add:
            return (c * fmul).astype(np.float32)
        return None

    def require_resolved(self) -> None:
        if not self.resolved:
            raise AnalysisError(
                "background: sand polarity is unresolved; expected a frame showing sand "
                "(BackgroundModel.with_sand_frame)"
            )
