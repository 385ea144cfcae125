"""Colour footage: which grey picture a run is measured on.

The measuring code sees one grey level a pixel. Greyscale footage, and
colour-encoded footage whose chroma is flat (most grey cameras and encoders
write yuv420p), is measured on its luma, decoded as ever (`video._gray`):
nothing here touches it. Colour footage whose sand differs from the
background in hue more than in brightness (dyed sand, coloured light) would
show little or no sand in luma; it is measured on the projection of its
(Y, Cb, Cr) pixels that separates sand from background best, in the run's own
frames (`choose_projection`):

* the empty cell: the first frames (the background model's), before the
  first grains; the sand: the pipeline's late "sand frame" (90 % into the
  video, `calibrate.late_frame_index`), where the heap covers the floor;
* the pixels of the cell's lower half that changed between the two (by more
  than `CHANGE_SIGMAS` times the empty frames' noise in some component),
  eroded so that no edge pixel mixes the two, in the parts that reach the
  floor, give the sand colours; the same region of the first frame (mostly
  back plate) the background colours; each class is trimmed to its robust
  core (a container resting low in the first frames, then lifted, is neither);
* the Fisher direction ``w = S^-1 (mu_sand - mu_bg)`` (S the pooled
  within-class covariance) maximises the separation over the spread,
  ``J = (w . dmu)^2 / (w' S w)``; luma's is ``dmu_Y^2 / S_YY``;
* the projection is used only when it separates clearly better than luma
  (``J >= FISHER_GAIN * J_luma`` and ``J >= FISHER_MIN``); otherwise the run
  is read as today. It is mapped affinely to uint8 with the background's mean
  at `LEVEL_BG` and the sand's at `LEVEL_SAND`, well inside 0..255.

The conversion happens in the decode loop (`Projection.av_frame`,
`Projection.image_file`): a frame is decoded once, straight into the
projected grey picture: the chroma planes of 4:2:0 / 4:2:2 video are weighted
at their own resolution and brought to full resolution once (bilinear);
formats that are not planar 8-bit YCbCr (RGB, 10-bit) are converted by FFmpeg
first.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: a pixel "changed" when some component moved by more than this many noise spreads
CHANGE_SIGMAS = 6.0
#: fewer changed (interior) pixels than this: no colour evidence, read as luma
MIN_PIXELS = 200
#: the projection is used when its Fisher ratio is at least this many times luma's...
FISHER_GAIN = 4.0
#: ...and at least this (a separation of 3 spreads)
FISHER_MIN = 9.0
#: where the two class means land in the projected uint8 picture
LEVEL_BG, LEVEL_SAND = 64.0, 192.0
#: pixel formats that carry no colour (never read in colour)
_GREY_FORMATS = ("gray", "ya8", "ya16", "monow", "monob")
COMPONENTS = ("Y", "Cb", "Cr")


@dataclass(frozen=True)
class Projection:
    """``grey = clip(round(w . (Y, Cb, Cr) + offset))``, and the evidence it was chosen on
    (picklable: it travels to the decode tasks with the setup)."""

    weights: tuple[float, float, float]
    offset: float
    fisher: float
    fisher_luma: float
    pixels: int

    def to_dict(self) -> dict:
        """The `projection` entry of the summary's calibration block."""
        return {"name": "fisher", "space": "YCbCr", "weights": [round(float(w), 5) for w in self.weights],
                "offset": round(float(self.offset), 3), "fisher_ratio": round(float(self.fisher), 2),
                "fisher_ratio_luma": round(float(self.fisher_luma), 3), "pixels": int(self.pixels)}

    def _grey(self, y: np.ndarray, chroma: np.ndarray) -> np.ndarray:
        """``w_Y Y + chroma + offset`` rounded and clipped to uint8 (chroma: the weighted Cb, Cr)."""
        acc = y.astype(np.float32)
        acc *= np.float32(self.weights[0])
        acc += chroma
        acc += np.float32(self.offset + 0.5)
        np.clip(acc, 0.0, 255.0, out=acc)
        return acc.astype(np.uint8)

    def av_frame(self, frame, box: tuple[int, int, int, int]) -> np.ndarray:
        """The projected grey picture of a decoded PyAV frame, cropped to `box`: the chroma planes
        weighted at their own resolution, then brought to full resolution (one resampling)."""
        y, cb, cr, sub = _yuv_planes(frame)
        chroma = cb.astype(np.float32)
        chroma *= np.float32(self.weights[1])
        chroma += cr.astype(np.float32) * np.float32(self.weights[2])
        r0, r1, c0, c1 = box
        return self._grey(y[r0:r1, c0:c1], _upsample(chroma, sub, box))

    def image_file(self, path: Path, depth_bits: int, box: tuple[int, int, int, int]) -> np.ndarray:
        comps = image_components(path, depth_bits, box)
        return self._grey(comps[0], comps[1] * np.float32(self.weights[1]) + comps[2] * np.float32(self.weights[2]))


LUMA = {"name": "luma"}  # the `projection` entry of a run read as greyscale


class _Components:
    """The decode hook that yields the (3, h, w) components themselves (for the choice)."""

    @staticmethod
    def av_frame(frame, box):
        return av_components(frame, box)

    @staticmethod
    def image_file(path, depth_bits, box):
        return image_components(path, depth_bits, box)


#: planar 8-bit YCbCr formats read straight from their planes -> chroma subsampling (rows, columns)
_PLANAR = {"yuv420p": (2, 2), "yuvj420p": (2, 2), "yuv422p": (1, 2), "yuvj422p": (1, 2),
           "yuv444p": (1, 1), "yuvj444p": (1, 1), "yuv440p": (2, 1), "yuvj440p": (2, 1)}


def _yuv_planes(frame) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[int, int]]:
    """Y, Cb, Cr planes (uint8 views) of a decoded frame and the chroma subsampling; other
    formats (RGB, 10-bit, semi-planar) are converted to yuv444p by FFmpeg first."""
    sub = _PLANAR.get(frame.format.name)
    if sub is None:
        frame, sub = frame.reformat(format="yuv444p"), (1, 1)
    planes = []
    for k, plane in enumerate(frame.planes[:3]):
        buf = np.frombuffer(plane, np.uint8).reshape(plane.height, plane.line_size)
        planes.append(buf[:, : (frame.width if k == 0 else -(-frame.width // sub[1]))])
    return planes[0][: frame.height], planes[1], planes[2], sub


def _upsample(c: np.ndarray, sub: tuple[int, int], box: tuple[int, int, int, int]) -> np.ndarray:
    """A chroma plane (float32) at full resolution over `box` (bilinear). Only the box and a margin
    of one chroma sample are resampled: the pixels are those of resampling the whole plane."""
    import cv2

    fy, fx = sub
    r0, r1, c0, c1 = box
    if sub == (1, 1):
        return c[r0:r1, c0:c1]
    a0, a1 = max(0, r0 // fy - 1), min(c.shape[0], -(-r1 // fy) + 1)
    b0, b1 = max(0, c0 // fx - 1), min(c.shape[1], -(-c1 // fx) + 1)
    up = cv2.resize(np.ascontiguousarray(c[a0:a1, b0:b1]), ((b1 - b0) * fx, (a1 - a0) * fy),
                    interpolation=cv2.INTER_LINEAR)
    return up[r0 - a0 * fy:r1 - a0 * fy, c0 - b0 * fx:c1 - b0 * fx]


def av_components(frame, box: tuple[int, int, int, int]) -> np.ndarray:
    """(3, h, w) float32 Y, Cb, Cr of a decoded PyAV frame, cropped to `box` = (row0, row1, col0, col1)."""
    y, cb, cr, sub = _yuv_planes(frame)
    r0, r1, c0, c1 = box
    return np.stack([y[r0:r1, c0:c1].astype(np.float32), _upsample(cb.astype(np.float32), sub, box),
                     _upsample(cr.astype(np.float32), sub, box)])


def image_components(path: Path, depth_bits: int, box: tuple[int, int, int, int]) -> np.ndarray:
    """(3, h, w) float32 Y, Cb, Cr of a colour image file (16-bit scaled by its significant bits)."""
    import cv2

    from ..errors import VideoError

    img = cv2.imread(str(path), cv2.IMREAD_COLOR | cv2.IMREAD_ANYDEPTH)
    if img is None:
        raise VideoError(f"video: frame {Path(path).name} is not a readable image")
    if img.dtype != np.uint8:
        img = cv2.convertScaleAbs(img, alpha=255.0 / float(2 ** (max(8, int(depth_bits)) if depth_bits else 16) - 1))
    r0, r1, c0, c1 = box
    ycc = cv2.cvtColor(np.ascontiguousarray(img[r0:r1, c0:c1]), cv2.COLOR_BGR2YCrCb)
    return np.ascontiguousarray(ycc.transpose(2, 0, 1)[[0, 2, 1]], dtype=np.float32)


def has_colour(path: str | Path, info) -> bool:
    """Whether the video can hold colour: a stream whose pixel format has chroma,
    or a frame folder of 3-channel images whose channels differ."""
    p = Path(path)
    if info.kind == "frames":
        import cv2

        from .video import list_frame_files

        img = cv2.imread(str(list_frame_files(p)[0]), cv2.IMREAD_UNCHANGED)
        return img is not None and img.ndim == 3 and img.shape[2] >= 3 and not (
            np.array_equal(img[..., 0], img[..., 1]) and np.array_equal(img[..., 1], img[..., 2]))
    if info.kind != "file":
        return False
    import av

    with av.open(str(p)) as c:
        fmt = c.streams.video[0].codec_context.pix_fmt or ""
    return not fmt.startswith(_GREY_FORMATS)


def choose_projection(path: str | Path, info, first_idx: np.ndarray, late_idx: int,
                      region: tuple[int, int, int, int]) -> Projection | None:
    """The projection to measure the run on (None: luma, read as today). `first_idx`: the
    empty-cell frames; `late_idx`: the sand frame; `region` = (row0, row1, col0, col1): where
    sand is looked for (the cell's lower half)."""
    if late_idx >= info.n_frames or not has_colour(path, info):
        return None
    from .video import read_frames

    hook = _Components()
    empty = [c for _, c in read_frames(path, info, indices=np.asarray(first_idx), crop=region, colour=hook)]
    late = next((c for _, c in read_frames(path, info, late_idx, late_idx + 1, crop=region, colour=hook)), None)
    if not empty or late is None:
        return None
    empty = np.stack(empty)
    if flat_chroma(empty, late):
        return None
    return fisher_projection(empty, late)


def flat_chroma(empty: np.ndarray, sand: np.ndarray) -> bool:
    """Whether Cb and Cr are each one value over every pixel of the empty frames and the sand frame (a
    grey camera's yuv420p). The choice is then luma's, without the classes: with constant chroma the
    Fisher direction has no chroma part and its ratio is luma's (up to rounding), below `FISHER_GAIN`
    times it, so `fisher_projection` returns None (tests/inputs/test_colour.py compares the two)."""
    for k in (1, 2):
        c = float(sand[k].flat[0])
        if not (np.all(sand[k] == c) and np.all(empty[:, k] == c)):
            return False
    return True


class _LumaAndChroma:
    """The decode hook that yields (the frame's luma cropped to `box`, as a plain decode gives it; the
    (Cb, Cr) value when each is one value over the whole frame, else None)."""

    @staticmethod
    def av_frame(frame, box):
        from .video import _gray

        r0, r1, c0, c1 = box
        luma = _gray(frame)[r0:r1, c0:c1]
        if _PLANAR.get(frame.format.name) is None:
            return luma, None
        _, cb, cr, _ = _yuv_planes(frame)
        b, r = int(cb.flat[0]), int(cr.flat[0])
        flat = bool(np.all(cb == b) and np.all(cr == r))
        return luma, ((b, r) if flat else None)


def grey_camera_frames(path: str | Path, info, first_idx: np.ndarray, late_idx: int
                       ) -> tuple[list[np.ndarray], np.ndarray | None] | None:
    """The luma of the empty-cell frames and of the sand frame, decoded once, when the footage is a grey
    camera's colour encoding: Cb and Cr each one value over every pixel of those frames. Then
    `choose_projection` is luma's (`flat_chroma`: its region's chroma is flat too) and the run is read
    as luma with these very frames. None: colour may be there (or the video is no stream); choose."""
    if info.kind != "file" or late_idx >= info.n_frames:
        return None
    from .video import read_frames

    hook = _LumaAndChroma()
    first = [v for _, v in read_frames(path, info, indices=np.asarray(first_idx), colour=hook)]
    late = next((v for _, v in read_frames(path, info, late_idx, late_idx + 1, colour=hook)), None)
    if not first or late is None:
        return None
    values = {c for _, c in first + [late]}
    if len(values) != 1 or None in values:
        return None
    return [f for f, _ in first], late[0]


def run_projection(path: str | Path, info, meta: dict, n_first: int, late_idx: int) -> Projection | None:
    """`choose_projection` for a run: its first `n_first` frames against its sand frame, on the
    lower half of the cell the metadata places."""
    from ..measure.geometry import CellGeometry

    r = CellGeometry.from_metadata(meta).roi((info.height, info.width))
    top = max(r.row0, r.row1 - max(2, (r.row1 - r.row0) // 2))
    return choose_projection(path, info, np.arange(min(n_first, info.n_frames)), late_idx,
                             (top, r.row1, r.col0, r.col1))


def _noise(empty: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Per-component noise spread of one empty frame: the larger of the temporal spread (MAD
    over the frames) and the spatial one (MAD of the difference of diagonal neighbours). A
    compressed static scene has next to no temporal noise left, its texture is still there.
    (On every third row and column: a spread needs no more, and the choice stays cheap.)"""
    e = empty[:, :, ::3, ::3].astype(np.float32)
    ref = ref[:, ::3, ::3]
    hp = e[0, :, 1:, 1:] - e[0, :, :-1, :-1]
    s = 1.4826 * np.median(np.abs(hp - np.median(hp.reshape(3, -1), axis=1)[:, None, None]).reshape(3, -1),
                           axis=1) / np.sqrt(2.0)
    if e.shape[0] >= 3:
        s = np.maximum(s, 1.4826 * np.median(np.abs(e - ref).transpose(1, 0, 2, 3).reshape(3, -1), axis=1))
    return np.maximum(s, 0.5)


def changed_pixels(empty: np.ndarray, sand: np.ndarray) -> np.ndarray:
    """Pixels (h, w bool) of the heap: where the sand frame differs from the empty cell beyond the
    noise in some component, eroded by 2 px (no pixel straddling an edge, nor a chroma sample
    across it), in the connected parts that reach the bottom (the floor: a container or jet that
    moved does not)."""
    import cv2

    ref = np.median(empty.astype(np.float32), axis=0)
    z = np.abs(sand.astype(np.float32) - ref) / _noise(empty, ref)[:, None, None]
    mask = (z.max(axis=0) > CHANGE_SIGMAS).astype(np.uint8)
    mask = cv2.erode(mask, np.ones((3, 3), np.uint8), iterations=2)
    n, labels = cv2.connectedComponents(mask, connectivity=4)
    h = mask.shape[0]
    bottom = np.unique(labels[max(0, h - max(4, h // 10)):])
    return np.isin(labels, bottom[bottom > 0])


def _robust_class(x: np.ndarray) -> np.ndarray:
    """The core of one colour class (k, 3): within 4 robust spreads of the median in every
    component, then within a Mahalanobis distance of 4 of the class (twice). A container or
    jet that moved, a glint, a pixel the erosion left are not the class."""
    med = np.median(x, axis=0)
    mad = np.maximum(1.4826 * np.median(np.abs(x - med), axis=0), 0.5)
    x = x[np.all(np.abs(x - med) < 4.0 * mad, axis=1)]
    for _ in range(2):
        if x.shape[0] < MIN_PIXELS:
            break
        m = x.mean(axis=0)
        inv = np.linalg.inv(np.cov(x, rowvar=False) + np.eye(3) / 12.0)
        x = x[np.einsum("ij,jk,ik->i", x - m, inv, x - m) < 16.0]
    return x


def fisher_projection(empty: np.ndarray, sand: np.ndarray) -> Projection | None:
    """The Fisher projection of (n, 3, h, w) empty-cell and (3, h, w) sand-frame components (float32),
    or None when it does not separate clearly better than luma (module doc). The sand class: the
    heap's pixels in the sand frame (`changed_pixels`); the background class: the same region of the
    first empty frame (mostly back plate); each class its robust core (`_robust_class`)."""
    mask = changed_pixels(empty, sand)
    if int(np.count_nonzero(mask)) < MIN_PIXELS:
        return None
    xs = _robust_class(np.asarray(sand)[:, mask].T.astype(np.float64))
    xb = _robust_class(np.asarray(empty[0]).reshape(3, -1).T.astype(np.float64))
    if min(xs.shape[0], xb.shape[0]) < MIN_PIXELS:
        return None
    ms, mb = xs.mean(axis=0), xb.mean(axis=0)
    cov = 0.5 * (np.cov(xs, rowvar=False) + np.cov(xb, rowvar=False)) + np.eye(3) / 12.0  # + quantisation
    d = ms - mb
    w = np.linalg.solve(cov, d)
    J = float(d @ w)
    J_luma = float(d[0] ** 2 / cov[0, 0])
    if J < FISHER_MIN or J < FISHER_GAIN * J_luma:
        return None
    gain = (LEVEL_SAND - LEVEL_BG) / J  # w . d = J: the means land LEVEL_SAND - LEVEL_BG apart
    weights = w * gain
    offset = LEVEL_BG - float(weights @ mb)
    return Projection(tuple(float(v) for v in weights), offset, J, J_luma, int(xs.shape[0]))


def projection_entry(proj: Projection | None) -> dict:
    """The summary's `calibration.projection`: "luma", or the Fisher weights."""
    return dict(LUMA) if proj is None else proj.to_dict()
