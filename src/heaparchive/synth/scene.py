"""What a synthetic scene is: one frozen, validated set of parameters.

`SceneParams` is the single input of the generator. It is a frozen dataclass so
a scene is a value (hashable, comparable, reproducible from its `to_dict()`);
every field is checked in `__post_init__` and a bad value raises
`heaparchive.errors.InputError` naming the parameter, what was expected and
what came. Defaults reproduce the paper's example run (F = 2.68 cm^2/s,
h = 1.5 cm, theta_s = 33.5 deg) at 640x480, 30 fps.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import numbers
import re
from dataclasses import dataclass
from typing import Any

from heaparchive._tables import dataclass_from_dict
from heaparchive.errors import InputError

__all__ = ["SceneParams", "CODEC_EXTENSIONS", "CAMERA_FILE_CODECS", "RUN_ID_PATTERN", "frame_geometry"]

#: codec -> allowed file extensions (first one is the default). "png" writes a
#: folder ``<stem>_frames/`` of numbered PNGs instead of a file.
CODEC_EXTENSIONS: dict[str, tuple[str, ...]] = {
    "mpeg4": ("mp4", "avi"),
    "mjpeg": ("avi",),
    "ffv1": ("mkv",),
    "h264": ("mp4", "mkv"),
    "png": ("",),
    "hdf5": ("h5", "hdf5"),  # a scientific camera's file: a (n, height, width) dataset, frame times beside it
    "tiff": ("tif", "tiff"),  # a multi-page TIFF, a page per frame
}
#: codecs that write a scientific camera's file, with 8-, 12- or 16-bit pixels (`bit_depth`)
CAMERA_FILE_CODECS = ("hdf5", "tiff")

RUN_ID_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$")
_DATE_PATTERN = re.compile(r"^[0-9]{4}-[0-9]{2}-[0-9]{2}$")

#: Hard cap on the number of frames of one scene (keeps a typo from filling a disk).
MAX_FRAMES = 500_000


def frame_geometry(width_px: int, height_px: int, length_cm: float,
                   theta_s_deg: float) -> tuple[int, int, float]:
    """(wall_col, floor_row, largest px_per_cm): the closed wall's first interior
    column and the first floor row of the left-wall drawing, and the scale
    (rounded to 0.001) that fits the cell's length in the width with margins
    and the tallest heap (length * tan(theta_s + 2 deg)) under the top edge."""
    W, H = width_px, height_px
    wall_col = max(3, round(0.06 * W))
    margin_open = max(2, round(0.04 * W))
    floor_row = H - max(4, round(0.07 * H))
    ppc_w = (W - wall_col - margin_open) / length_cm
    top_margin = max(2, round(0.04 * H))
    ppc_h = (floor_row - top_margin) / (length_cm * math.tan(math.radians(theta_s_deg + 2.0)))
    return wall_col, floor_row, round(min(ppc_w, ppc_h), 3)


def _err(name: str, expected: str, got: Any) -> InputError:
    return InputError(f"SceneParams.{name}: expected {expected}. Got {got!r} instead.")


def _real(name: str, value: Any, lo: float | None = None, hi: float | None = None, *,
          lo_open: bool = False, hi_open: bool = False) -> float:
    """Parse a real number in a range; bools and non-finite values are refused."""
    lo_s = "" if lo is None else (f"> {lo:g}" if lo_open else f">= {lo:g}")
    hi_s = "" if hi is None else (f"< {hi:g}" if hi_open else f"<= {hi:g}")
    rng = " and ".join(s for s in (lo_s, hi_s) if s)
    expected = "a finite number" + (f" {rng}" if rng else "")
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise _err(name, expected, value)
    v = float(value)
    if not math.isfinite(v):
        raise _err(name, expected, value)
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise _err(name, expected, value)
    if hi is not None and (v > hi or (hi_open and v == hi)):
        raise _err(name, expected, value)
    return v


def _int(name: str, value: Any, lo: int, hi: int) -> int:
    expected = f"an integer in the inclusive range ({lo}, {hi})"
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            raise _err(name, expected, value)
    v = int(value)
    if not lo <= v <= hi:
        raise _err(name, expected, value)
    return v


def _choice(name: str, value: Any, choices: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in choices:
        raise _err(name, "one of " + ", ".join(repr(c) for c in choices), value)
    return value


def _bool(name: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise _err(name, "true or false", value)
    return value


@dataclass(frozen=True)
class SceneParams:
    """Parameters of one synthetic run. Times in s, lengths in cm unless the
    name says otherwise; every field has a sensible default.

    Physics
        mode: "fixed" (container kept ~h_cm above the apex by a laser/motor
            loop) or "variable" (container fixed at h0_cm above the floor).
        F_cm2_s: input flux F_in = Q_in / w (side-view area per second).
        h_cm: nominal deposition height of a fixed run.
        h0_cm: container height above the floor of a variable run (if the
            apex comes within 0.3 cm of it the feed chokes and growth stops).
        P_s_cm1_5: prefactor of the transition law X_c = P F sqrt(h).
        theta_s_deg: angle around which the intermittent sawtooth oscillates.
        length_cm, width_mm: cell floor length and plate gap.
    Rig (fixed runs)
        motor_step_cm: container rise per motor step.
        motor_speed_cm_s: speed of the container during a step.
        laser_offset_cm: height of the laser beam below the outlet; None means
            h_cm - motor_step_cm / 2, then corrected once against the heap so
            the mean h over the continuous regime is h_cm (the value used is
            in the truth's ``model.laser_offset_cm``).
    Video
        width_px, height_px (even), fps, duration_s (None: the transition plus
        ~15 s of the intermittent regime, or up to the open end + 2 s),
        t0_video_s (video time of the first grains on the floor; earlier
        frames show the empty cell; negative: the video starts mid-growth),
        stop_at_open_end (end ~2 s after the heap stops growing: toe at the
        open end, or choked outlet), spill_s (0: the heap freezes at the open end; > 0:
        it keeps cycling at the lip, the sand it spills leaving the cell, and the video
        ends spill_s after the toe reached the open end: `synth.spill`; not with
        duration_s), codec ("mpeg4", "mjpeg", "ffv1", "h264", "png",
        or a scientific camera's file: "hdf5", "tiff"),
        video_ext (None: codec default; mpeg4 also allows "avi", h264 "mkv"), qscale
        (encoder quantiser 1..31, lower is better; h264: CRF qscale + 18, with
        3 B-frames and a seek point every ~2 s; ignored by lossless codecs).
        bit_depth (hdf5, tiff: 8, or 12 or 16 significant bits in uint16; the
        rendered grey level g is written as g (2^bits - 1) / 255 plus a seeded
        dither of +-half a grey level), hdf5_times (hdf5: write the frame times,
        in ms, as the dataset /timestamps beside /frames; False: camera.fps only).
    Look
        polarity ("bright": front-lit sand on a dark back plate; "dark":
        back-lit sand darker than the background), noise (sensor noise std in
        grey levels), texture (relative contrast of the grain texture),
        light_gradient (strength of the uneven illumination), light_drift
        (relative brightness change per minute), show_jet, show_container,
        closed_wall ("left", or "right": the image is mirrored), colour
        ("none": grey; "natural": orange sand on a dark background, or dark
        sand on a pale one for polarity "dark"; "hue": sand and background
        differing in hue, luma only ~10 grey levels apart; see
        `synth.colour`; written as 4:2:0 by H.264, MPEG-4 and MJPEG, 4:4:4
        by FFV1, RGB by PNG).
    Camera
        roll_deg: camera roll (counter-clockwise as seen in the picture, the
            floor rising to the right), about the cell's inner corner.
        k1: radial lens distortion (negative: barrel), OpenCV's model with
            f = max(width, height) and the centre at the image centre.
        camera_model_in_meta: write that model into the metadata's
            ``camera.model`` (a lab that calibrated its lens).
        turn_deg: the camera turned about a vertical axis (not square to
            the glass; positive: the picture's right side farther away, its
            scale smaller), re-aimed so the floor's middle stays in place:
            a perspective homography (`camera.turn_homography`).
        control_points_in_meta: write the mapping as the lab measures it,
            ``camera.control_points`` (the picture's pixels of four glass
            marks: the floor's two ends and 0.6 of the ROI's height above
            them, to 0.1 px).
        ticks: "none", or "floor": ruler ticks on the glass every 1 cm along
            the floor (0.25 cm tall, 0.5 cm every 5 cm), in front of the sand.
        occluder: "none", or "hand" (an opaque ~3 x 6 cm blob crossing the
            frame in front of the cell for 0.7 s, entering at video time
            occluder_t_s; None: 60 % into the continuous regime).
        haze_opacity, haze_cover, dust_specks: a dusty front glass
            (`synth.glass`): static haze patches 0.4-1.8 cm across of opacity
            up to haze_opacity over haze_cover of the cell, and dust_specks
            fine specks per 100 cm^2 (0: a clean glass).
        px_per_cm: image scale (None: the largest that fits the cell and the
            tallest heap in the frame; a larger one is refused).
    Stress
        frame_jitter_s: std of the capture-time jitter of each frame (clipped
            to +-0.49 frame intervals); drop_frames: fraction of captured
            frames the camera drops (never the first).
    Identity
        seed, run_id (None: derived from the parameters), date (written to the
        metadata; fixed so the outputs are reproducible).
    Variability (all 0 = off: the scene, its frames and its draws are those
        of the plain model)
        sawtooth_cv: relative standard deviation of each cycle's sawtooth
            amplitude (theta_hi - theta_lo), seeded.
        partial_avalanche_frac: fraction of the avalanches that stop before
            the toe (X does not step; never two in a row, so at most 0.5).
        pre_onset_slope_noise_deg: standard deviation of a smooth fluctuation
            of the measured slope over the continuous regime (X keeps growing).
        mass_loss_frac: fraction of the poured flux F_cm2_s that never joins
            the visible heap; the heap grows at (1 - loss) F_cm2_s, which is
            the truth's F_in_cm2_s (what the area's slope shows) and the flux
            of the transition law.
        law_break_frac: variable runs only: X_c is (1 + law_break_frac) times
            the fixed-h law's crossing (the truth gives both).
    """

    mode: str = "fixed"
    F_cm2_s: float = 2.68
    h_cm: float = 1.5
    h0_cm: float = 23.5
    P_s_cm1_5: float = 3.27
    theta_s_deg: float = 33.5
    length_cm: float = 28.0
    width_mm: float = 12.0
    motor_step_cm: float = 0.3
    motor_speed_cm_s: float = 5.0
    laser_offset_cm: float | None = None
    width_px: int = 640
    height_px: int = 480
    fps: float = 30.0
    duration_s: float | None = None
    t0_video_s: float = 1.0
    stop_at_open_end: bool = True
    spill_s: float = 0.0
    codec: str = "mpeg4"
    video_ext: str | None = None
    qscale: int = 5
    bit_depth: int = 8
    hdf5_times: bool = True
    polarity: str = "bright"
    noise: float = 4.0
    texture: float = 0.12
    light_gradient: float = 0.25
    light_drift: float = 0.0
    show_jet: bool = True
    show_container: bool = True
    closed_wall: str = "left"
    colour: str = "none"
    frame_jitter_s: float = 0.0
    drop_frames: float = 0.0
    seed: int = 0
    run_id: str | None = None
    date: str = "2026-01-01"
    roll_deg: float = 0.0
    k1: float = 0.0
    camera_model_in_meta: bool = False
    turn_deg: float = 0.0
    control_points_in_meta: bool = False
    ticks: str = "none"
    occluder: str = "none"
    occluder_t_s: float | None = None
    haze_opacity: float = 0.0
    haze_cover: float = 0.25
    dust_specks: float = 0.0
    px_per_cm: float | None = None
    sawtooth_cv: float = 0.0
    partial_avalanche_frac: float = 0.0
    pre_onset_slope_noise_deg: float = 0.0
    mass_loss_frac: float = 0.0
    law_break_frac: float = 0.0

    def __post_init__(self) -> None:
        self._check_rig()
        self._check_video()
        self._check_look()
        self._check_camera()
        self._check_variability()
        self._check_physics()

    def _check_rig(self) -> None:
        """Feed mode, flux, heights, slope, cell and motor: each in its range."""
        s = object.__setattr__
        s(self, "mode", _choice("mode", self.mode, ("fixed", "variable")))
        s(self, "F_cm2_s", _real("F_cm2_s", self.F_cm2_s, 0, 100, lo_open=True))
        s(self, "h_cm", _real("h_cm", self.h_cm, 0, 100, lo_open=True, hi_open=True))
        s(self, "h0_cm", _real("h0_cm", self.h0_cm, 1, 100))
        s(self, "P_s_cm1_5", _real("P_s_cm1_5", self.P_s_cm1_5, 0, 100, lo_open=True))
        s(self, "theta_s_deg", _real("theta_s_deg", self.theta_s_deg, 10, 60))
        s(self, "length_cm", _real("length_cm", self.length_cm, 2, 200))
        s(self, "width_mm", _real("width_mm", self.width_mm, 0, 100, lo_open=True))
        s(self, "motor_step_cm", _real("motor_step_cm", self.motor_step_cm, 0, 10, lo_open=True))
        s(self, "motor_speed_cm_s",
          _real("motor_speed_cm_s", self.motor_speed_cm_s, 0, 1000, lo_open=True))
        if self.laser_offset_cm is not None:
            s(self, "laser_offset_cm",
              _real("laser_offset_cm", self.laser_offset_cm, 0, 100, lo_open=True))

    def _check_video(self) -> None:
        """Frame size, rate, duration, start time, codec and container."""
        s = object.__setattr__
        for name in ("width_px", "height_px"):
            v = _int(name, getattr(self, name), 64, 8192)
            if v % 2:
                raise _err(name, "an even number of pixels (video codecs need 4:2:0 sizes)", v)
            s(self, name, v)
        s(self, "fps", _real("fps", self.fps, 0, 10000, lo_open=True))
        if self.duration_s is not None:
            s(self, "duration_s", _real("duration_s", self.duration_s, 0, 86400, lo_open=True))
            if self.duration_s * self.fps > MAX_FRAMES:
                raise _err("duration_s", f"at most {MAX_FRAMES} frames (duration_s * fps)",
                           self.duration_s)
        s(self, "t0_video_s", _real("t0_video_s", self.t0_video_s, -3600, 3600))
        if self.duration_s is not None and self.t0_video_s >= self.duration_s:
            raise _err("t0_video_s", f"a time before the end of the video ({self.duration_s:g} s)",
                       self.t0_video_s)
        s(self, "stop_at_open_end", _bool("stop_at_open_end", self.stop_at_open_end))
        s(self, "spill_s", _real("spill_s", self.spill_s, 0, 3600))
        if self.spill_s > 0 and self.duration_s is not None:
            raise _err("spill_s", "0 when duration_s is given (spill_s sets where the video ends)", self.spill_s)
        s(self, "codec", _choice("codec", self.codec, tuple(CODEC_EXTENSIONS)))
        if self.video_ext is not None:
            allowed = CODEC_EXTENSIONS[self.codec]
            ext = self.video_ext.lstrip(".").lower() if isinstance(self.video_ext, str) else None
            if self.codec == "png" or ext not in allowed:
                exp = ("None for codec 'png' (it writes a folder)" if self.codec == "png"
                       else f"one of {', '.join(allowed)} for codec {self.codec!r}")
                raise _err("video_ext", exp, self.video_ext)
            s(self, "video_ext", ext)
        s(self, "qscale", _int("qscale", self.qscale, 1, 31))
        s(self, "bit_depth", _int("bit_depth", self.bit_depth, 8, 16))
        if self.bit_depth not in ((8, 12, 16) if self.codec in CAMERA_FILE_CODECS else (8,)):
            exp = ("8, 12 or 16" if self.codec in CAMERA_FILE_CODECS
                   else f"8 for codec {self.codec!r} (deeper pixels: codec hdf5 or tiff)")
            raise _err("bit_depth", exp, self.bit_depth)
        s(self, "hdf5_times", _bool("hdf5_times", self.hdf5_times))

    def _check_look(self) -> None:
        """Rendering (polarity, noise, light, jet, container), timing faults, seed, run id and date."""
        s = object.__setattr__
        s(self, "polarity", _choice("polarity", self.polarity, ("bright", "dark")))
        s(self, "noise", _real("noise", self.noise, 0, 64))
        s(self, "texture", _real("texture", self.texture, 0, 1))
        s(self, "light_gradient", _real("light_gradient", self.light_gradient, 0, 1))
        s(self, "light_drift", _real("light_drift", self.light_drift, -0.5, 0.5))
        s(self, "show_jet", _bool("show_jet", self.show_jet))
        s(self, "show_container", _bool("show_container", self.show_container))
        s(self, "closed_wall", _choice("closed_wall", self.closed_wall, ("left", "right")))
        s(self, "colour", _choice("colour", self.colour, ("none", "natural", "hue")))
        if self.colour != "none" and self.codec in ("hdf5", "tiff"):
            raise _err("colour", "'none' with a scientific camera's file (codec hdf5 or tiff is written grey)",
                       self.colour)
        s(self, "frame_jitter_s", _real("frame_jitter_s", self.frame_jitter_s, 0, 10))
        s(self, "drop_frames", _real("drop_frames", self.drop_frames, 0, 0.5))
        s(self, "seed", _int("seed", self.seed, 0, 2**63 - 1))
        if self.run_id is not None and (
            not isinstance(self.run_id, str) or not RUN_ID_PATTERN.match(self.run_id)
        ):
            raise _err("run_id", f"None or a string matching {RUN_ID_PATTERN.pattern}", self.run_id)
        if not isinstance(self.date, str) or not _DATE_PATTERN.match(self.date):
            raise _err("date", "a date YYYY-MM-DD", self.date)

    def _check_camera(self) -> None:
        """Lens roll and distortion, the camera model in the metadata, occluder and scale."""
        s = object.__setattr__
        s(self, "roll_deg", _real("roll_deg", self.roll_deg, -5, 5))
        s(self, "k1", _real("k1", self.k1, -0.3, 0.3))
        s(self, "camera_model_in_meta", _bool("camera_model_in_meta", self.camera_model_in_meta))
        s(self, "turn_deg", _real("turn_deg", self.turn_deg, -10, 10))
        s(self, "control_points_in_meta", _bool("control_points_in_meta", self.control_points_in_meta))
        s(self, "ticks", _choice("ticks", self.ticks, ("none", "floor")))
        s(self, "occluder", _choice("occluder", self.occluder, ("none", "hand")))
        if self.occluder_t_s is not None:
            s(self, "occluder_t_s", _real("occluder_t_s", self.occluder_t_s, 0, 86400))
        s(self, "haze_opacity", _real("haze_opacity", self.haze_opacity, 0, 0.9))
        s(self, "haze_cover", _real("haze_cover", self.haze_cover, 0, 1))
        s(self, "dust_specks", _real("dust_specks", self.dust_specks, 0, 1000))
        if self.px_per_cm is not None:
            s(self, "px_per_cm", _real("px_per_cm", self.px_per_cm, 0, 10000, lo_open=True))
            fit = frame_geometry(self.width_px, self.height_px, self.length_cm, self.theta_s_deg)[2]
            if self.px_per_cm > fit:
                raise _err("px_per_cm", f"at most {fit:g} px/cm, so the {self.length_cm:g} cm cell and "
                           f"its tallest heap fit in {self.width_px}x{self.height_px} px", self.px_per_cm)

    def _check_variability(self) -> None:
        """The run-to-run variability knobs (0 = off)."""
        s = object.__setattr__
        s(self, "sawtooth_cv", _real("sawtooth_cv", self.sawtooth_cv, 0, 1))
        s(self, "partial_avalanche_frac",
          _real("partial_avalanche_frac", self.partial_avalanche_frac, 0, 0.5))
        s(self, "pre_onset_slope_noise_deg",
          _real("pre_onset_slope_noise_deg", self.pre_onset_slope_noise_deg, 0, 2))
        s(self, "mass_loss_frac", _real("mass_loss_frac", self.mass_loss_frac, 0, 0.9))
        s(self, "law_break_frac", _real("law_break_frac", self.law_break_frac, -0.5, 1))

    def _check_physics(self) -> None:
        """Cross-field checks: refuse scenes the rig could not produce."""
        if self.mode == "fixed":
            off = self.laser_offset
            if off <= 0:
                raise _err("motor_step_cm", f"a step smaller than 2 * h_cm = {2 * self.h_cm:g}"
                           " (the default laser offset h_cm - step/2 must be > 0)",
                           self.motor_step_cm)
        if self.law_break_frac != 0 and self.mode != "variable":
            raise _err("law_break_frac", "0 for a fixed-h run (the fixed-h runs define the law; "
                       "only variable-h runs break it)", self.law_break_frac)

    # ------------------------------------------------------------------ derived
    @property
    def F_visible(self) -> float:
        """The flux the visible heap grows with: (1 - mass_loss_frac) F_cm2_s."""
        return self.F_cm2_s * (1.0 - self.mass_loss_frac)

    @property
    def laser_offset(self) -> float:
        """Laser beam height below the outlet (resolved default)."""
        if self.laser_offset_cm is not None:
            return self.laser_offset_cm
        return self.h_cm - self.motor_step_cm / 2.0

    @property
    def extension(self) -> str:
        """File extension of the video ("" for a PNG folder)."""
        return self.video_ext if self.video_ext is not None else CODEC_EXTENSIONS[self.codec][0]

    @property
    def derived_run_id(self) -> str:
        """`run_id`, or ``synth-<mode>-F<F>-h<h>-s<seed>`` (variable: ``h0``), with
        a short hash of the other parameters appended when they differ from the
        defaults, so two different scenes never share a run id."""
        if self.run_id is not None:
            return self.run_id
        hpart = f"h{self.h_cm:g}" if self.mode == "fixed" else f"h0_{self.h0_cm:g}"
        base = f"synth-{self.mode}-F{self.F_cm2_s:g}-{hpart}-s{self.seed}"
        named = {"mode", "F_cm2_s", "h_cm", "h0_cm", "seed", "run_id",
                 "h0_cm" if self.mode == "fixed" else "h_cm"}
        default = SceneParams(mode=self.mode)
        extra = {k: v for k, v in self.to_dict().items()
                 if k not in named and v != getattr(default, k)}
        if extra:
            digest = hashlib.sha256(json.dumps(extra, sort_keys=True).encode()).hexdigest()[:8]
            base = f"{base}-{digest}"
        return base[:64]

    # ------------------------------------------------------------ serialisation
    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able dict of every parameter (None kept for 'derived')."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SceneParams:
        """Inverse of `to_dict`; unknown keys are refused (they are typos here)."""
        return dataclass_from_dict(
            cls, data,
            not_a_dict=lambda v: InputError(f"SceneParams: expected a dict of parameters. Got {v!r} instead."),
            unknown=lambda bad, known: InputError(
                f"SceneParams: unknown parameter(s) {', '.join(map(repr, bad))}; known: {', '.join(known)}"))

    def replace(self, **changes: Any) -> SceneParams:
        """A copy with some parameters changed (validated; unknown names refused)."""
        return SceneParams.from_dict({**self.to_dict(), **changes})
