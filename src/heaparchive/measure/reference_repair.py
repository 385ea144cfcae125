"""Reference repair: put the back plate back where an object was frozen into the reference.

Something that later moved away (a container resting low before the run, an
early heap when the video starts late, a jet) can be in the reference. The
sand frame (a late frame of the video, see `BackgroundModel.with_sand_frame`)
shows it:

1. The sand of the sand frame: its drift-corrected change, signed by the
   polarity and in units of the contrast, smoothed over ~0.3 cm; "air" is the
   near-zero change connected to the top of the ROI (enclosed holes are sand).
2. The heap interior of that sand (`_heap_interior`).
3. Weak change: inside the heap, pixels where the change (smoothed over
   0.5 cm) is below 0.65 of the smaller of the contrast and the heap's median
   change within ~3 cm. Skipped when such pixels are over half of the heap
   (then the contrast is merely uneven, not the reference wrong).
4. Moved objects: where an object stood above the sand frame's heap the change
   has the wrong sign (revealed background). Weak and wrong-sign blobs seed
   the object's extent in the reference (connected pixels of similar grey
   level), kept where it lies in the heap or in the seed itself, and only
   when it stands out from the reference around it. "In the heap" is judged
   with those extents counted as sand: sand of the object's own grey level
   over its old place shows no change and would end the heap below it.
5. The repair mask: the blobs closed, holes filled, blobs of some size only,
   grown by ~0.25 cm to take in outlines; the reference there is interpolated
   smoothly from the reference around it (the hidden back plate).
6. Contrast model: inside the heap the observed contrast is compared with a
   uniform one and with one proportional to the illumination (the smoothed
   reference: front- and back-lit sand both scale with the light); the better
   one becomes the contrast map (None = uniform).
7. A veiled glass (`_veiled`): haze or dust on the glass dims sand and back
   plate alike, in patches (0.4-1.8 cm) that the empty cell's picture already
   shows. Where the heap shows such patches, its contrast is taken as seen
   (cell medians, carried beyond the heap by a smooth fill), and only changes
   below WEAK_VEILED of the heap's around them count as weak (step 3): a haze
   patch is the back plate, veiled, not an object to repair. A sand-grey object
   frozen into the reference (a low container) dims the contrast the same way,
   but in one blob: a veil needs VEIL_PATCHES separate patches.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from heaparchive.measure._columns import column_heights
from heaparchive.measure._median import nan_block_median, nan_median_filter
from heaparchive.measure._regions import fill_holes4, label4

__all__ = ["RepairedReference", "repaired_reference"]


@dataclass(frozen=True, eq=False)
class RepairedReference:
    """The reference after the repair, how many pixels were replaced, and the
    contrast map (None: the contrast is uniform)."""

    ref: np.ndarray
    n_repaired_px: int
    contrast_map: np.ndarray | None


def _odd_width(cm: float, px_per_cm: float) -> int:
    """An odd kernel width of about `cm`, at least 3 px."""
    return max(3, int(round(cm * px_per_cm)) | 1)


def _label_mask(labels: np.ndarray, n_labels: int, ids) -> np.ndarray:
    """Pixels whose label is one of `ids` (label 0, the background, never): a
    lookup table, instead of `np.isin` sorting the whole label image."""
    lut = np.zeros(n_labels + 1, bool)
    lut[np.asarray(ids, dtype=np.intp)] = True
    lut[0] = False
    return lut[labels]


def _local_heap_median(C: np.ndarray, inside: np.ndarray, ppc: float) -> np.ndarray:
    """Median of C over heap pixels within ~3 cm, per pixel (computed on 0.5 cm
    cells, NaN-aware, upsampled; the global value where no heap is near)."""
    ny, nx = C.shape
    cell = max(1, int(round(0.5 * ppc)))
    cell_medians = nan_block_median(np.where(inside, C, np.nan).astype(np.float32), cell)
    local = nan_median_filter(np.ascontiguousarray(cell_medians), 6)  # 6 cells each side: ~3 cm
    overall = float(np.median(C[inside])) if inside.any() else 0.0
    local = np.where(np.isfinite(local), local, overall).astype(np.float32)
    return np.repeat(np.repeat(local, cell, axis=0), cell, axis=1)[:ny, :nx]


def _heap_interior(sand: np.ndarray, ppc: float) -> np.ndarray:
    """Pixels of the heap in a sand mask (uint8 0/255, oriented ROI): below each
    column's surface (`column_heights`: gaps of 0.5 cm end it) less a 0.2 cm
    margin, columns of narrow peaks (under 1 cm) cut down, low columns left out."""
    ny, nx = sand.shape
    heights = column_heights(sand, max(1, int(round(0.2 * ppc))), max(1, int(round(0.5 * ppc))))
    peak_width = _odd_width(1.0, ppc)
    if nx > 2 * peak_width:
        heights = cv2.morphologyEx(heights.astype(np.float32)[None], cv2.MORPH_OPEN,
                                   np.ones((1, peak_width), np.uint8))[0]
    margin = max(1, int(round(0.2 * ppc)))
    top = ny - heights.astype(np.int64) + margin
    return (np.arange(ny)[:, None] >= top[None, :]) & (heights > 2 * margin)[None, :]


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
    outliers = np.zeros_like(ring)
    rows, cols = np.flatnonzero(ring.any(axis=1)), np.flatnonzero(ring.any(axis=0))
    if rows.size:
        # the 7x7 median only where it is used: around the ring (3 px margin, so
        # the windows there are whole; at the image edge the border is the same)
        r0, r1 = max(0, rows[0] - 3), min(ring.shape[0], rows[-1] + 4)
        c0, c1 = max(0, cols[0] - 3), min(ring.shape[1], cols[-1] + 4)
        box = np.ascontiguousarray(np.clip(first[r0:r1, c0:c1], 0, 255).astype(np.uint8))
        median7 = cv2.medianBlur(box, 7).astype(np.float32)
        outliers[r0:r1, c0:c1] = ring[r0:r1, c0:c1] & (np.abs(out[r0:r1, c0:c1] - median7) > 15.0)
    return _smooth_fill(out, hole, known & ~outliers) if outliers.any() else first


def _smooth_fill(img: np.ndarray, hole: np.ndarray, known: np.ndarray) -> np.ndarray:
    """Normalised Gaussian convolution of the `known` pixels at growing scales;
    each hole pixel takes the finest scale at which enough of them reach it."""
    out = img.copy()
    weight = known.astype(np.float32)
    if not known.any():
        return out
    weighted = img * weight
    todo = hole.copy()
    sigma = 2.0
    ny, nx = img.shape
    while todo.any():
        # scales beyond 4 px are computed on a grid 1/f as fine (the result is
        # smooth at that scale anyway), then interpolated back
        f = int(min(8, 2 ** int(np.log2(sigma / 2.0)))) if sigma >= 8 else 1
        if f > 1 and ny // f >= 4 and nx // f >= 4:
            size = (nx // f, ny // f)
            vs = cv2.resize(weighted, size, interpolation=cv2.INTER_AREA)
            ws = cv2.resize(weight, size, interpolation=cv2.INTER_AREA)
            sg = sigma / f
        else:
            f, vs, ws, sg = 1, weighted, weight, sigma
        k = int(2 * round(3 * sg) + 1)
        num = cv2.GaussianBlur(vs, (k, k), sg, borderType=cv2.BORDER_REFLECT)
        den = cv2.GaussianBlur(ws, (k, k), sg, borderType=cv2.BORDER_REFLECT)
        if f > 1:
            num = cv2.resize(num, (nx, ny), interpolation=cv2.INTER_LINEAR)
            den = cv2.resize(den, (nx, ny), interpolation=cv2.INTER_LINEAR)
        reached = todo & (den > 0.05)
        out[reached] = num[reached] / den[reached]
        todo &= ~reached
        if sigma > 4 * max(img.shape):
            out[todo] = float(np.mean(img[known]))
            break
        sigma *= 2.0
    return out


def _illumination(ref: np.ndarray, band: tuple[slice, slice], ppc: float) -> np.ndarray:
    """Relative illumination from the (smoothed) reference, 1 in the band."""
    kb = _odd_width(1.0, ppc)
    smoothed = cv2.blur(ref.astype(np.float32), (kb, kb))
    in_band = float(np.median(smoothed[band]))
    if not in_band > 1.0:
        return np.ones_like(smoothed)
    return np.clip(smoothed / in_band, 0.3, 3.0).astype(np.float32)


def _parametric_contrast(ref: np.ndarray, observed: np.ndarray, inside: np.ndarray, contrast: float,
                         band: tuple[slice, slice], ppc: float) -> np.ndarray | None:
    """Uniform contrast (None) or one proportional to the illumination
    (map), whichever fits the sand frame's heap better."""
    sel = inside & (observed > 0.05 * contrast)
    if np.count_nonzero(sel) <= 50:
        return None
    light = _illumination(ref, band, ppc)
    seen = observed[sel]
    err_uniform = float(np.median(np.abs(np.log(seen / contrast))))
    err_lit = float(np.median(np.abs(np.log(seen / (contrast * light[sel])))))
    if err_lit < 0.8 * err_uniform:
        return (contrast * light).astype(np.float32)
    return None


#: a veil on the glass (haze, dust) shows as patches of heap pixels whose contrast departs from the heap's
#: around them (its median within ~3 cm, `_local_heap_median`: uneven light is smooth on that scale, haze
#: patches 0.4-1.8 cm across are not) by more than VEIL_LOG (|log|: ~20 %), over more than VEILED_FRACTION of
#: the heap; the contrast is then taken as the sand frame shows it
VEIL_LOG = 0.2
VEILED_FRACTION = 0.05
VEIL_MIN_KEPT = 0.3  # the contrast a veil keeps at the least (haze of opacity up to 0.7)
VEIL_PATCHES = 3  # separate dimmed patches (each at least 0.2 cm square) a veil shows at the least


def _seen_contrast(observed: np.ndarray, inside: np.ndarray, contrast: float, ppc: float) -> np.ndarray:
    """The contrast the sand frame's heap shows, as medians of ~0.25 cm cells (a median of their 3x3
    neighbours), carried beyond the heap by a smooth fill (`_smooth_fill`) and interpolated back to pixels."""
    ny, nx = observed.shape
    cell = max(1, int(round(0.25 * ppc)))
    grid = nan_median_filter(np.ascontiguousarray(
        nan_block_median(np.where(inside, observed, np.nan).astype(np.float32), cell)), 1)
    known = np.isfinite(grid)
    filled = _smooth_fill(np.where(known, grid, contrast).astype(np.float32), ~known, known)
    gy, gx = filled.shape
    full = cv2.resize(filled, (gx * cell, gy * cell), interpolation=cv2.INTER_LINEAR)[:ny, :nx]
    return np.clip(full, 0.1 * contrast, 3.0 * contrast).astype(np.float32)


def _veiled(observed: np.ndarray, inside: np.ndarray, local: np.ndarray, ref: np.ndarray, *, contrast: float,
            noise: float, ppc: float) -> np.ndarray | None:
    """The seen contrast map (`_seen_contrast`) when the heap shows a veil, else None. A veil dims the
    contrast without removing it (an object in front of the heap, the hopper, removes it), and it is on
    the glass from the first frame: the empty cell's picture shows it, standing out of the back plate
    around it (the hopper's place in the sand frame is plain back plate there)."""
    sel = inside & (observed > 0.05 * contrast)
    if np.count_nonzero(sel) <= 50:
        return None
    seen = _seen_contrast(observed, inside, contrast, ppc)
    ratio = seen / np.maximum(local, 0.05 * contrast)
    everywhere = np.ones(ref.shape, bool)
    plate = _local_heap_median(ref.astype(np.float32), everywhere, ppc)
    in_ref = np.abs(cv2.blur(ref.astype(np.float32), (3, 3)) - plate) > max(4.0 * noise, 0.1 * contrast)
    veiled = sel & (ratio < math.exp(-VEIL_LOG)) & (ratio > VEIL_MIN_KEPT) & in_ref
    if not float(np.count_nonzero(veiled)) > VEILED_FRACTION * np.count_nonzero(sel):
        return None
    # haze and dust come in patches, an object frozen into the reference (a low container) is one blob
    labels, n = label4(veiled)
    sizes = np.bincount(labels.ravel(), minlength=n + 1)[1:]
    patches = int(np.count_nonzero(sizes >= (0.2 * ppc) ** 2))
    return seen if patches >= VEIL_PATCHES else None


def _contrast_model(ref: np.ndarray, observed: np.ndarray, inside: np.ndarray, contrast: float,
                    band: tuple[slice, slice], ppc: float, *, seen: np.ndarray | None) -> np.ndarray | None:
    """The parametric contrast (`_parametric_contrast`), or `seen` (the contrast the heap shows, when it
    shows a veil: `_veiled`)."""
    return _parametric_contrast(ref, observed, inside, contrast, band, ppc) if seen is None else seen


def _sand_of_frame(change: np.ndarray, polarity: int, contrast: float, ppc: float) -> np.ndarray:
    """Sand of the sand frame (uint8 0/255), with enclosed holes filled
    (background not connected to the top of the ROI is not air)."""
    k = _odd_width(0.3, ppc)
    relative = cv2.blur(polarity * change / contrast, (k, k))
    air_labels, n_air = label4((relative <= 0.25) & (relative >= -0.15))
    air = _label_mask(air_labels, n_air, air_labels[0])
    return np.where(air, 0, 255).astype(np.uint8)


#: heap pixels whose change is below this fraction of the heap's around them are weak (an object frozen into
#: the reference); behind a veiled glass only those below WEAK_VEILED are (a haze patch of opacity a keeps
#: 1 - a of the contrast: it is the back plate, veiled, not an object)
WEAK = 0.65
WEAK_VEILED = 0.3


def _weak_change(observed: np.ndarray, inside: np.ndarray, local: np.ndarray, contrast: float,
                 frac: float = WEAK) -> np.ndarray:
    """Heap pixels whose change is weak for the heap around them (`local`: `_local_heap_median`; none when
    they are over half of the heap: the contrast is then merely uneven)."""
    weak = inside & (observed < frac * np.clip(local, 0.25 * contrast, contrast))
    if np.count_nonzero(weak) > 0.5 * int(np.count_nonzero(inside)):
        weak[:] = False
    return weak


@dataclass(frozen=True, eq=False)
class _ObjectTest:
    """Whether a region of the reference stands out from the reference around it."""

    ref_smooth: np.ndarray  # the reference, 3x3 box mean
    tol: float              # grey levels that count as "similar"
    ring_px: int            # width of the ring around a region

    def stands_out(self, region: np.ndarray, region_grey: float) -> bool:
        # an object stands out from the reference around it; a seed in
        # plain background would "grow" into the whole heap: not taken
        w = 2 * self.ring_px + 1
        ring = cv2.dilate(region.astype(np.uint8), np.ones((w, w), np.uint8)) > 0
        ring &= ~region
        return bool(ring.any() and abs(float(np.median(self.ref_smooth[ring])) - region_grey) >= self.tol
                    and np.count_nonzero(region) < 0.25 * region.size)


def _add_moved_objects(weak: np.ndarray, observed: np.ndarray, sand: np.ndarray, inside: np.ndarray,
                       ref: np.ndarray, *, contrast: float, noise: float, n_ref: int, ppc: float) -> None:
    """Add to `weak` (in place) the extents in the reference of objects that
    moved away, seeded by the weak and the wrong-sign (revealed background) blobs."""
    seeds = weak | (observed < -0.4 * contrast)
    if not seeds.any():
        return
    seed_labels, n_seeds = label4(seeds)
    seed_sizes = np.bincount(seed_labels.ravel(), minlength=n_seeds + 1)[1:]
    ref_smooth = cv2.blur(ref, (3, 3))
    # the reference is a median of n_ref frames: its noise is ~1.25 noise / sqrt(n_ref)
    tol = max(0.25 * contrast, 5.0 * noise / np.sqrt(max(1, n_ref)))
    test = _ObjectTest(ref_smooth, tol, max(2, int(round(0.3 * ppc))))
    candidates = []  # (seed, its grey level in the reference, its extent, whether that stands out)
    for label in 1 + np.flatnonzero(seed_sizes >= max(9, (0.3 * ppc) ** 2)):
        seed = seed_labels == label
        grey = float(np.median(ref_smooth[seed]))
        similar_labels, n_similar = label4(np.abs(ref_smooth - grey) < tol)
        extent = _label_mask(similar_labels, n_similar, similar_labels[seed])
        candidates.append((seed, grey, extent, test.stands_out(extent, grey)))
    # sand as dark (or bright) as an object frozen into the reference looks like
    # air where it covers the object's place, and that "air" can reach the air
    # above through a gap of a few pixels: the heap then seems to end below the
    # object. Objects (extents that stand out) count as sand for where the heap
    # ends; the heap's own column then goes on above them
    objects = [extent for _, _, extent, out in candidates if out]
    inside_objects = _heap_interior(np.where(np.logical_or.reduce(objects), 255, sand).astype(np.uint8), ppc) \
        if objects else inside
    for seed, grey, extent, extent_out in candidates:
        kept = extent & (inside_objects | seed)
        # (the extent lying wholly in the heap was judged already)
        if extent_out if np.array_equal(kept, extent) else test.stands_out(kept, grey):
            weak |= kept


def _repair_mask(weak: np.ndarray, ppc: float) -> np.ndarray | None:
    """Whole blobs of `weak`: the speckle (texture) closed, holes filled, blobs
    of some size only, grown to take in the object's outline (None: no blob)."""
    kc = _odd_width(0.3, ppc)
    closed = cv2.morphologyEx(weak.astype(np.uint8), cv2.MORPH_CLOSE, np.ones((kc, kc), np.uint8))
    blobs = fill_holes4(closed > 0)
    labels, n_labels = label4(blobs)
    if n_labels == 0:
        return None
    sizes = np.bincount(labels.ravel(), minlength=n_labels + 1)[1:]
    min_px = max(9, int(round((0.2 * ppc) ** 2)))
    keep = _label_mask(labels, n_labels, 1 + np.flatnonzero(sizes >= min_px))
    if not keep.any():
        return None
    # grown by ~0.25 cm: an object's outline or shadow (a dark rim of a few px)
    # must not be taken as the background around it
    grow = max(2, int(round(0.25 * ppc)))
    return cv2.dilate(keep.astype(np.uint8), np.ones((2 * grow + 1, 2 * grow + 1), np.uint8)) > 0


def repaired_reference(ref: np.ndarray, change: np.ndarray, polarity: int, contrast: float,
                       band: tuple[slice, slice], *, px_per_cm: float, noise: float,
                       n_ref: int) -> RepairedReference:
    """The reference `ref` (float32, oriented ROI) repaired from the sand
    frame's drift-corrected `change` (see the module doc). `band` is the
    polarity band (rows, columns), where the illumination is 1; `noise` the
    frames' noise and `n_ref` how many frames `ref` is the median of."""
    ppc = px_per_cm
    sand = _sand_of_frame(change, polarity, contrast, ppc)
    inside = _heap_interior(sand, ppc)
    ks = _odd_width(0.5, ppc)
    observed = cv2.blur((polarity * change).astype(np.float32), (ks, ks))
    local = _local_heap_median(observed, inside, ppc)  # the heap's change within ~3 cm: veil and weak alike
    veil = _veiled(observed, inside, local, ref, contrast=contrast, noise=noise, ppc=ppc)
    weak = _weak_change(observed, inside, local, contrast, WEAK if veil is None else WEAK_VEILED)
    _add_moved_objects(weak, observed, sand, inside, ref, contrast=contrast, noise=noise, n_ref=n_ref, ppc=ppc)
    mask = _repair_mask(weak, ppc)
    if mask is None:
        return RepairedReference(ref, 0, _contrast_model(ref, observed, inside, contrast, band, ppc, seen=veil))
    # the hidden background: interpolated from the reference around the blob
    fixed = _fill_from_surroundings(ref, mask)
    observed_fixed = cv2.blur((polarity * (change + ref - fixed)).astype(np.float32), (ks, ks))
    return RepairedReference(fixed, int(np.count_nonzero(mask)),
                             _contrast_model(fixed, observed_fixed, inside & ~mask, contrast, band, ppc,
                                             seen=None if veil is None else
                                             _seen_contrast(observed_fixed, inside & ~mask, contrast, ppc)))
