"""The decode cache: leftovers of killed processes (`cache/.tmp-*`) break nothing and are cleaned."""

from __future__ import annotations

import hashlib
import os
import time

from heaparchive.archive import layout, lock
from heaparchive.archive.location import STALE_UNOWNED_S, clean_stale_scratch, parse_location
from heaparchive.archive.repo import Archive
from heaparchive.operations.ingest import ingest
from heaparchive.pipeline.process import process
from heaparchive.pipeline.source import local_video
from heaparchive.pipeline.spec import load_spec


def _age(path, seconds):
    t = time.time() - seconds
    os.utime(path, (t, t))


def _leftovers(cache):
    """What kill -9 at various moments leaves, plus a live process's scratch folder."""
    cache.mkdir(parents=True, exist_ok=True)
    crashed = cache / ".tmp-crashed"          # made by `scratch`, its owner is gone (lock free)
    crashed.mkdir()
    (crashed / ".owner").touch()
    (crashed / "video.avi").write_bytes(b"half a video")
    ancient = cache / ".tmp-ancient"           # no owner file at all, very old
    ancient.mkdir()
    _age(ancient, STALE_UNOWNED_S + 5)
    stray = cache / ".tmp-file"                # a stray file
    stray.write_bytes(b"x")
    _age(stray, STALE_UNOWNED_S + 5)
    young = cache / ".tmp-young"               # just made by another process (no owner file yet)
    young.mkdir()
    live = cache / ".tmp-live"                 # another process is extracting right now
    live.mkdir()
    (live / ".owner").touch()
    return {"gone": [crashed, ancient, stray], "kept": [young, live]}


def test_leftovers_do_not_break_processing_and_are_cleaned(tmp_path, scenes):
    s = scenes.get(4)
    arch = tmp_path / "arch"
    rid = ingest(arch, s.video, s.meta, s.rig_log).run_id
    cache = parse_location(arch).cache_dir
    left = _leftovers(cache)
    with lock.exclusive(left["kept"][1] / ".owner", 1.0):
        [rep] = process(arch, None, load_spec("quick"))
        assert rep.status == "processed", rep.error
        for p in left["gone"]:
            assert not p.exists(), p
        for p in left["kept"]:
            assert p.exists(), p
    assert not [p for p in cache.iterdir() if p.name.startswith(".tmp-") and p not in left["kept"]]
    # the live one is stale once its owner is gone
    assert clean_stale_scratch(cache) == [left["kept"][1]]
    assert Archive.open(arch).read().root[f"runs/{rid}/products"].attrs["summary"]["run_id"] == rid


def test_damaged_cache_entry_is_extracted_again(tmp_path, tiny_run):
    video, meta, rig = tiny_run
    arch = tmp_path / "arch"
    rid = ingest(arch, video, meta, rig).run_id
    loc = parse_location(arch)
    g = layout.run_group(Archive.open(arch).read().root, rid)
    path = local_video(loc, g)
    assert path.read_bytes() == video.read_bytes()
    mtime = path.stat().st_mtime_ns
    assert local_video(loc, g) == path and path.stat().st_mtime_ns == mtime  # reused as is
    path.write_bytes(video.read_bytes()[:100])  # cut short (by hand, by a full disk...)
    again = local_video(loc, g)
    assert again == path and hashlib.sha256(again.read_bytes()).hexdigest() == g.attrs["ingest"]["video_sha256"]
    assert not [p for p in loc.cache_dir.iterdir() if p.name.startswith(".tmp-")]


def test_cache_can_live_elsewhere(tmp_path, tiny_run, monkeypatch):
    video, meta, rig = tiny_run
    arch = tmp_path / "arch"
    rid = ingest(arch, video, meta, rig).run_id
    monkeypatch.setenv("HEAPARCHIVE_CACHE", str(tmp_path / "shared-cache"))
    loc = parse_location(arch)
    assert loc.cache_dir.parent == tmp_path / "shared-cache"
    assert loc.cache_dir == parse_location(str(arch)).cache_dir  # stable name per archive
    path = local_video(loc, layout.run_group(Archive.open(arch).read().root, rid))
    assert path.is_relative_to(tmp_path / "shared-cache") and path.read_bytes() == video.read_bytes()
