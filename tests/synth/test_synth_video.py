"""Files and pixels: codecs decode back, frames agree with the truth, both
polarities, mirroring, determinism, metadata and rig log formats, atomic writes."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import av
import cv2
import numpy as np
import pytest

from _synth_helpers import SMALL, TINY
from heaparchive.synth import Layout, SceneParams, generate, iter_frames, load_truth, simulate
from heaparchive.synth.render import Renderer
from heaparchive.synth.truth import build_model


def decode(path: Path) -> tuple[list[np.ndarray], object]:
    with av.open(str(path)) as c:
        s = c.streams.video[0]
        rate = s.average_rate
        frames = [f.to_ndarray(format="gray") for f in c.decode(s)]
    return frames, rate


@pytest.mark.parametrize(
    ("codec", "ext"), [("mpeg4", None), ("mpeg4", "avi"), ("mjpeg", None), ("ffv1", None), ("h264", None),
                       ("h264", "mkv"), ("png", None)]
)
def test_every_codec_decodes_with_count_size_and_rate(tmp_path, codec, ext):
    res = generate(tmp_path, codec=codec, video_ext=ext, stem="c", **TINY)
    assert res.n_frames == 30
    if codec == "png":
        assert res.video == tmp_path / "c_frames" and res.video.is_dir()
        files = sorted(res.video.glob("frame_*.png"))
        assert [f.name for f in files[:2]] == ["frame_000000.png", "frame_000001.png"]
        assert len(files) == 30
        assert cv2.imread(str(files[0]), cv2.IMREAD_UNCHANGED).shape == (240, 320)
        return
    assert res.video.suffix == "." + (ext or {"mpeg4": "mp4", "mjpeg": "avi", "ffv1": "mkv", "h264": "mp4"}[codec])
    frames, rate = decode(res.video)
    assert len(frames) == 30 and frames[0].shape == (240, 320)
    assert float(rate) == pytest.approx(15.0)


def test_non_integer_frame_rate(tmp_path):
    res = generate(tmp_path, **{**TINY, "fps": 29.97, "duration_s": 2.0})
    frames, rate = decode(res.video)
    assert len(frames) == res.n_frames == 60
    assert float(rate) == pytest.approx(29.97, abs=1e-3)


def test_lossless_video_holds_exactly_the_rendered_frames(small_scene, small_params):
    frames, _ = decode(small_scene.video)
    mem = [f for _, f in iter_frames(small_params)]
    assert len(frames) == len(mem) == small_scene.n_frames
    for i in (0, 40, len(mem) - 1):
        assert np.array_equal(frames[i], mem[i])


def test_lossy_codecs_keep_the_heap(tmp_path):
    p = SceneParams(**{**TINY, "duration_s": 4.0})
    mem = [f for _, f in iter_frames(p)]
    for codec in ("mpeg4", "mjpeg", "h264"):
        res = generate(tmp_path, p, codec=codec, stem=codec)
        frames, _ = decode(res.video)
        err = np.abs(frames[-1].astype(float) - mem[-1])
        assert 0.3 < err.mean() < 6  # real artefacts, bounded


def test_h264_has_b_frames_and_seek_points_two_seconds_apart(tmp_path):
    res = generate(tmp_path, **{**TINY, "duration_s": 6.0}, codec="h264", stem="h")
    with av.open(str(res.video)) as c:
        s = c.streams.video[0]
        kinds = [{1: "I", 2: "P", 3: "B"}.get(int(f.pict_type), "?") for f in c.decode(s)]  # AVPictureType
    assert len(kinds) == res.n_frames == 90
    assert "B" in kinds and kinds[0] == "I"
    assert [i for i, k in enumerate(kinds) if k == "I"] == [0, 30, 60]  # every 2 s at 15 fps


def _decoded(video: Path) -> list[np.ndarray]:
    with av.open(str(video)) as c:
        return [f.to_ndarray(format="gray") for f in c.decode(video=0)]


def test_h264_pictures_do_not_depend_on_the_cpu(tmp_path, monkeypatch):
    """A seed gives the same H.264 pictures whatever SIMD code x264 finds: the scene encoded as shipped
    equals the same scene encoded with x264's assembly turned off (`asm=0`, plain C). Without
    `cpu-independent` the two differ on a CPU with AVX2, as x264's choices follow its float SIMD."""
    from heaparchive.synth import writers

    shipped = _decoded(generate(tmp_path / "a", **{**TINY, "duration_s": 4.0}, codec="h264", stem="h").video)
    monkeypatch.setattr(writers, "X264_PARAMS", writers.X264_PARAMS + ":asm=0")
    plain_c = _decoded(generate(tmp_path / "b", **{**TINY, "duration_s": 4.0}, codec="h264", stem="h").video)
    assert len(shipped) == len(plain_c) == 60
    assert all(np.array_equal(a, b) for a, b in zip(shipped, plain_c))


def _sand_mask(img: np.ndarray, lay: Layout, polarity: str) -> np.ndarray:
    roi = img[: lay.floor_row_px]
    m = roi > 100 if polarity == "bright" else roi < 130  # between sand and back plate
    cols = np.zeros(img.shape[1], bool)
    c0 = lay.wall_col_left
    c1 = lay.cell_end_col
    cols[c0:c1] = True
    if lay.mirrored:
        cols = cols[::-1]
    return m & cols[None, :]


@pytest.mark.parametrize("polarity", ["bright", "dark"])
def test_frames_agree_with_the_truth(polarity):
    p = SceneParams(**{**SMALL, "duration_s": 7.0}, polarity=polarity, show_jet=False,
                    show_container=False)
    lay = Layout.for_params(p)
    s = simulate(p)["series"]
    for i, (_, img) in enumerate(iter_frames(p)):
        if i not in (30, 70, 100):
            continue
        sand = _sand_mask(img, lay, polarity)
        area = sand.sum() / lay.px_per_cm**2
        assert area == pytest.approx(s["area"][i], rel=0.03)
        bottom = np.flatnonzero(sand[lay.floor_row_px - 2])
        X_img = (bottom.max() + 1 - lay.wall_col_left) / lay.px_per_cm
        assert X_img == pytest.approx(s["X"][i], abs=2.5 / lay.px_per_cm)


@pytest.mark.parametrize("polarity", ["bright", "dark"])
def test_polarity(polarity):
    p = SceneParams(**{**SMALL, "duration_s": 6.0}, polarity=polarity)
    lay = Layout.for_params(p)
    *_, (_, img) = iter_frames(p)
    doc_X = build_model(p).kin.state(6.0 - p.t0_video_s - 1 / p.fps).X[0]
    col = lay.wall_col_px + int(0.6 * doc_X * lay.px_per_cm)
    sand = img[lay.floor_row_px - 12 : lay.floor_row_px - 4, col].mean()
    back = img[10:40, col].mean()
    if polarity == "bright":
        assert sand > back + 60
    else:
        assert sand < back - 60


def test_closed_wall_right_is_mirrored():
    left = SceneParams(**{**TINY, "duration_s": 1.5})
    right = left.replace(closed_wall="right")
    ll, lr = Layout.for_params(left), Layout.for_params(right)
    assert lr.wall_col_px == left.width_px - 1 - ll.wall_col_px
    assert (lr.px_per_cm, lr.floor_row_px) == (ll.px_per_cm, ll.floor_row_px)
    for (_, a), (_, b) in zip(iter_frames(left), iter_frames(right)):
        assert np.array_equal(b, a[:, ::-1])


def test_empty_cell_before_t0_and_jet(tmp_path):
    p = SceneParams(**TINY, t0_video_s=1.0)
    lay = Layout.for_params(p)
    frames = [f for _, f in iter_frames(p)]
    nojet = [f for _, f in iter_frames(p.replace(show_jet=False))]
    # first frames: no heap, no jet yet (the jet falls ~60 ms before t0)
    assert np.array_equal(frames[0], nojet[0])
    # later: the jet is a thin stream next to the wall, above the apex
    diff = np.abs(frames[-1].astype(int) - nojet[-1]).sum(axis=0)
    cols = np.flatnonzero(diff > diff.max() * 0.3)
    x = (cols - lay.wall_col_px + 0.5) / lay.px_per_cm
    assert x.min() > 0.1 and x.max() < 0.7


def test_determinism_and_seeds(tmp_path):
    a = generate(tmp_path / "a", **TINY, seed=5)
    b = generate(tmp_path / "b", **TINY, seed=5)
    c = generate(tmp_path / "c", **TINY, seed=6)
    assert a.truth.read_bytes() == b.truth.read_bytes()
    assert a.rig_log.read_bytes() == b.rig_log.read_bytes()
    assert a.meta.read_bytes() == b.meta.read_bytes()
    fa, fb, fc = decode(a.video)[0], decode(b.video)[0], decode(c.video)[0]
    assert all(np.array_equal(x, y) for x, y in zip(fa, fb))
    assert not np.array_equal(fa[-1], fc[-1])
    assert a.truth.read_bytes() != c.truth.read_bytes()


def test_different_seeds_change_the_avalanches():
    a = simulate(SceneParams(seed=1, fps=10.0))
    b = simulate(SceneParams(seed=2, fps=10.0))
    assert a["events"]["avalanches"] != b["events"]["avalanches"]
    assert a["summary"]["X_c_cm"] == b["summary"]["X_c_cm"]  # the law does not depend on the seed


def test_metadata_matches_the_contract(small_scene, small_params):
    meta = json.loads(small_scene.meta.read_text())
    example = {
        "run_id": str, "date": str, "operator": str,
        "material": {"name": str, "grain_diameter_mm": float},
        "cell": {"width_mm": float, "length_cm": float, "closed_wall": str},
        "camera": {"px_per_cm": float, "floor_row_px": int, "wall_col_px": int, "fps": (int, float)},
        "feed": {"mode": str, "h_cm": float},
        "notes": str,
    }
    for key, typ in example.items():
        assert key in meta
        if isinstance(typ, dict):
            assert set(meta[key]) == set(typ)
            for k, t in typ.items():
                assert isinstance(meta[key][k], t), (key, k)
        else:
            assert isinstance(meta[key], typ)
    assert meta["run_id"] == small_scene.run_id
    assert meta["feed"] == {"mode": "fixed", "h_cm": 0.5}
    assert SceneParams.from_dict(meta["synthetic"]) == small_params.replace(codec="ffv1")
    lay = Layout.for_params(small_params)
    assert meta["camera"] == {"px_per_cm": lay.px_per_cm, "floor_row_px": lay.floor_row_px,
                              "wall_col_px": lay.wall_col_px, "fps": 15}
    try:
        import jsonschema

        from heaparchive.resources import schema_path

        schema = json.loads(schema_path("run_metadata").read_text())
    except (ImportError, FileNotFoundError):  # pragma: no cover - schema owned elsewhere
        return
    jsonschema.validate(meta, schema)


def test_variable_metadata_feed(tmp_path):
    res = generate(tmp_path, **{**TINY, "mode": "variable", "h0_cm": 24.0})
    meta = json.loads(res.meta.read_text())
    assert meta["feed"] == {"mode": "variable", "h0_cm": 24.0}
    rows = list(csv.DictReader(res.rig_log.open()))
    assert {r["event"] for r in rows} == {"position"}
    assert {float(r["container_cm"]) for r in rows} == {24.0}


def test_rig_log_format(small_scene, small_params):
    lines = small_scene.rig_log.read_text().splitlines()
    assert lines[0] == "t_s,event,container_cm"
    rows = list(csv.DictReader(lines))
    t = np.array([float(r["t_s"]) for r in rows])
    assert t[0] == 0 and np.all(np.diff(t) >= 0) and t[-1] <= small_params.duration_s
    events = [r["event"] for r in rows]
    assert set(events) == {"position", "laser_interrupt", "motor_step"}
    pos = t[[e == "position" for e in events]]
    assert np.allclose(np.diff(pos), 0.1)
    assert len(pos) == math.floor((small_scene.n_frames - 1) / small_params.fps * 10 + 1e-9) + 1
    for i, r in enumerate(rows):
        if r["event"] == "motor_step":
            before = rows[i - 1]
            assert before["event"] == "laser_interrupt" and before["t_s"] == r["t_s"]
            assert float(r["container_cm"]) == pytest.approx(float(before["container_cm"]) + 0.3, abs=2e-3)
    # the log agrees with the truth's container series
    truth = load_truth(small_scene.truth)
    s = truth["series"]
    tv = s["t"] + truth["summary"]["t0_video_s"]
    logged = np.interp(tv, pos, [float(r["container_cm"]) for r in rows if r["event"] == "position"])
    assert np.abs(logged - s["container_cm"]).max() < 0.31  # 10 Hz readings of 0.3 cm steps


def test_truth_file(small_scene):
    truth = load_truth(small_scene.truth)
    assert set(truth) >= {"summary", "params", "series"}
    sm = truth["summary"]
    assert set(sm) == {"mode", "F_in_cm2_s", "h_cm", "h0_cm", "X_c_cm", "t_c_s", "theta_s_deg",
                       "regime", "X_c_min_cm", "t0_video_s", "t_open_s", "t_outlet_s", "n_avalanches", "P_s_cm1_5",
                       "F_pour_cm2_s", "X_c_law_cm", "n_partial_avalanches", "tc_ratio", "tc_ratio_pour"}
    assert sm == small_scene.summary
    assert sm["regime"] == "intermittent" and sm["n_avalanches"] >= 1
    s = truth["series"]
    assert set(s) == {"t_video_s", "t", "area", "X", "theta", "apex", "h", "container_cm"}
    assert all(len(v) == small_scene.n_frames for v in s.values())
    assert np.allclose(s["t_video_s"], np.arange(small_scene.n_frames) / 15.0)
    assert np.allclose(s["t"], s["t_video_s"] - 1.0)


def test_dropped_and_jittered_frames(tmp_path):
    res = generate(tmp_path, **{**TINY, "duration_s": 4.0}, drop_frames=0.2, frame_jitter_s=0.01,
                   codec="mjpeg", seed=2)
    truth = load_truth(res.truth)
    s = truth["series"]
    assert truth["model"]["n_frames_captured"] == 60 and 30 < res.n_frames < 60
    assert len(decode(res.video)[0]) == res.n_frames == len(s["t"])
    assert np.all(np.diff(s["t"]) > 0)
    assert np.allclose(s["t_video_s"], np.arange(res.n_frames) / 15.0)
    assert s["t"][-1] + 1.0 > s["t_video_s"][-1] + 0.5  # the true clock ran ahead


def test_open_end_stationary_heap(tmp_path):
    p = SceneParams(width_px=320, height_px=240, fps=15.0, length_cm=8.0, h_cm=3.0)
    res = generate(tmp_path, p)
    sm = res.summary
    assert sm["regime"] == "continuous" and sm["t_open_s"] is not None
    assert sm["X_c_min_cm"] == pytest.approx(8.0)
    assert res.n_frames == round((1.0 + sm["t_open_s"] + 2.0) * 15)
    s = load_truth(res.truth)["series"]
    assert s["X"][-1] == pytest.approx(8.0)


def test_light_drift_brightens_the_background():
    p = SceneParams(**{**TINY, "duration_s": 6.0}, light_drift=0.5)
    frames = [f for _, f in iter_frames(p)]
    first, last = frames[0][5:40, -60:-20].mean(), frames[-1][5:40, -60:-20].mean()
    assert last / first == pytest.approx(1 + 0.5 * (89 / 15) / 60, rel=0.02)


def test_writes_are_atomic(tmp_path, monkeypatch):
    ok = generate(tmp_path, **TINY, stem="run")
    before = {f.name: f.read_bytes() for f in tmp_path.iterdir()}
    calls = {"n": 0}
    real = Renderer.frame

    def failing(self, *a, **k):
        calls["n"] += 1
        if calls["n"] > 10:
            raise RuntimeError("disk on fire")
        return real(self, *a, **k)

    monkeypatch.setattr(Renderer, "frame", failing)
    with pytest.raises(RuntimeError, match="disk on fire"):
        generate(tmp_path, **TINY, stem="run", seed=9)
    with pytest.raises(RuntimeError):
        generate(tmp_path, **TINY, stem="png", codec="png")
    assert {f.name: f.read_bytes() for f in tmp_path.iterdir()} == before
    assert ok.video.exists()


def test_progress_and_stem_checks(tmp_path):
    seen = []
    res = generate(tmp_path, **{**TINY, "duration_s": 1.5}, progress=lambda i, n: seen.append((i, n)))
    assert seen[0] == (1, 22) and seen[-1] == (22, 22) and res.n_frames == 22
    from heaparchive.errors import InputError

    with pytest.raises(InputError, match="stem"):
        generate(tmp_path, stem="../evil")


@pytest.mark.parametrize("size", [(320, 240), (640, 480), (1024, 768), (1280, 720), (480, 640)])
def test_layout_fits_the_frame(size):
    p = SceneParams(width_px=size[0], height_px=size[1])
    lay = Layout.for_params(p)
    assert 0 < lay.wall_col_px < lay.cell_end_col <= p.width_px
    assert 0 < lay.floor_row_px < p.height_px
    tallest = p.length_cm * math.tan(math.radians(p.theta_s_deg + 2)) * lay.px_per_cm
    assert tallest < lay.floor_row_px


def test_video_starting_after_the_first_grains(tmp_path):
    res = generate(tmp_path, **{**TINY, "duration_s": 2.0}, t0_video_s=-3.0)
    truth = load_truth(res.truth)
    s = truth["series"]
    assert s["t"][0] == pytest.approx(3.0) and s["area"][0] == pytest.approx(2.68 * 3.0, rel=1e-3)
    rows = list(csv.DictReader(res.rig_log.open()))
    assert float(rows[0]["t_s"]) == 0.0 and float(rows[0]["container_cm"]) > 0.5 + 1.0
