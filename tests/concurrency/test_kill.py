"""kill -9 at random moments of an ingest or a process: the archive opens, its last commit is intact, no
half-written run or product is visible, and running the same command again completes.

The moments are drawn from a seeded generator over the command's whole run
time (start-up, validation, raw copy or decoding, commit), on a video big
enough (915 frames, 9 MB) that most kills land in the middle of the work.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import time

import numpy as np
import pytest

from heaparchive.archive import layout
from heaparchive.archive.location import parse_location
from heaparchive.archive.repo import Archive
from heap_scenes import CLI, check_run_complete, cli

MEDIUM = dict(width_px=480, height_px=360, fps=30)
SEED = 20261214


def _kill_at(args, t: float) -> bool:
    """Run the CLI, SIGKILL it after t seconds; True when it had already finished."""
    p = subprocess.Popen([*CLI, *map(str, args)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                         start_new_session=True)
    try:
        p.wait(timeout=t)
        return True
    except subprocess.TimeoutExpired:
        os.kill(p.pid, signal.SIGKILL)
        p.wait(timeout=30)
        return False


def _check_after_kill(arch, base_head: str, base_runs: list[str], big, *, via_cli: bool = True) -> tuple[str, bool]:
    """The archive opens, the old history is intact, at most one commit more, everything visible is whole."""
    a = Archive.open(arch)
    hist = a.history()
    ids = [v.id for v in hist]
    assert base_head in ids, "the last commit before the kill is gone"
    extra = ids[: ids.index(base_head)]
    assert len(extra) <= 1, [v.message for v in hist[:3]]
    root = a.read().root
    runs = layout.run_ids(root)
    assert set(base_runs) <= set(runs) <= set(base_runs) | {big.run_id}
    for rid in runs:
        check_run_complete(root, rid, big.video.read_bytes() if rid == big.run_id else None)
    if via_cli:
        r = cli("log", "--json", "--archive", arch)
        assert json.loads(r.stdout)[0]["id"] == a.head()
    cache = parse_location(arch).cache_dir
    if cache.is_dir():  # a finished cache entry is always whole (written aside, checked, renamed)
        for entry in cache.glob("*/*"):
            if not entry.parent.name.startswith(".tmp-") and entry.is_file():
                assert hashlib.sha256(entry.read_bytes()).hexdigest() == entry.parent.name
    return (hist[0].message if extra else ""), big.run_id in runs


@pytest.fixture(scope="module")
def base(tmp_path_factory, scenes):
    """An archive with one small run (the 'last commit' a kill must not harm), and the big run's files."""
    d = tmp_path_factory.mktemp("kill")
    small, big = scenes.get(31), scenes.get(30, **MEDIUM)
    arch = d / "base"
    cli("ingest", small.video, "--meta", small.meta, "--rig-log", small.rig_log, "--archive", arch)
    return arch, small, big


@pytest.mark.slow
def test_kill_during_ingest(base, tmp_path):
    src, small, big = base
    rng = np.random.default_rng(SEED)
    moments = sorted(rng.uniform(0.3, 1.0, size=3))
    a = Archive.open(src)
    base_head, base_runs = a.head(), layout.run_ids(a.read().root)
    seen = []
    for k, t in enumerate(moments):
        arch = tmp_path / f"a{k}"
        shutil.copytree(src, arch)
        args = ["ingest", big.video, "--meta", big.meta, "--rig-log", big.rig_log, "--archive", arch]
        finished = _kill_at(args, t)
        msg, visible = _check_after_kill(arch, base_head, base_runs, big)
        assert msg in ("", f"ingest {big.run_id}")
        assert visible == bool(msg)
        seen.append((round(t, 2), finished, visible))
        r = cli(*args, "--json")  # running it again completes
        assert json.loads(r.stdout)["status"] == ("exists" if visible else "ingested")
        msg, visible = _check_after_kill(arch, base_head, base_runs, big, via_cli=False)
        assert visible and msg == f"ingest {big.run_id}"
    # killed writes leave unreferenced chunks behind: gc takes them and the archive stays whole
    cli("gc", "--older-than-days", "0", "--archive", arch)
    root = Archive.open(arch).read().root
    for rid in (small.run_id, big.run_id):
        check_run_complete(root, rid)
    print("ingest kills (t, finished, committed):", seen)
    assert any(not f for _, f, _ in seen), "no kill landed before the end: the video is too small"


@pytest.mark.slow
def test_kill_during_process(base, tmp_path):
    src, small, big = base
    prepared = tmp_path / "prepared"
    shutil.copytree(src, prepared)
    cli("ingest", big.video, "--meta", big.meta, "--rig-log", big.rig_log, "--archive", prepared)
    a = Archive.open(prepared)
    base_head, base_runs = a.head(), layout.run_ids(a.read().root)
    rng = np.random.default_rng(SEED + 1)
    moments = sorted(rng.uniform(0.4, 2.8, size=3))
    seen = []
    for k, t in enumerate(moments):
        arch = tmp_path / f"p{k}"
        shutil.copytree(prepared, arch)
        args = ["process", big.run_id, "--archive", arch]
        finished = _kill_at(args, t)
        msg, _ = _check_after_kill(arch, base_head, base_runs, big)
        assert msg in ("", f"process {big.run_id} with pipeline standard")
        root = Archive.open(arch).read().root
        assert (f"runs/{big.run_id}/products" in root) == bool(msg)
        leftovers = [p.name for p in parse_location(arch).cache_dir.glob(".tmp-*")]
        seen.append((round(t, 2), finished, bool(msg), len(leftovers)))
        r = cli(*args, "--json")  # running it again completes (and clears what the kill left)
        [rep] = json.loads(r.stdout)["runs"]
        assert rep["status"] == ("current" if msg else "processed")
        msg, _ = _check_after_kill(arch, base_head, base_runs, big, via_cli=False)
        assert msg == f"process {big.run_id} with pipeline standard"
        assert not list(parse_location(arch).cache_dir.glob(".tmp-*"))
        summary = Archive.open(arch).read().root[f"runs/{big.run_id}/products"].attrs["summary"]
        assert summary["run_id"] == big.run_id
    print("process kills (t, finished, committed, scratch leftovers):", seen)
    assert any(not f for _, f, _, _ in seen), "no kill landed before the end: the video is too small"


@pytest.mark.slow
def test_kill_while_holding_the_lock_frees_it(base, tmp_path):
    """The commit lock is an flock: a writer killed inside its transaction does not block the next one."""
    src, small, big = base
    arch = tmp_path / "arch"
    shutil.copytree(src, arch)
    holder = subprocess.Popen([*CLI[:1], "-c", (
        "import sys, time\n"
        "from heaparchive.archive.repo import Archive\n"
        f"a = Archive.open({str(arch)!r})\n"
        "with a.transaction('never', command='test') as root:\n"
        "    root.require_group('runs/half-written').attrs['x'] = 1\n"
        "    print('inside', flush=True)\n"
        "    time.sleep(60)\n")], stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "inside"
    t0 = time.monotonic()
    blocked = subprocess.Popen([*CLI, "ingest", big.video, "--meta", big.meta, "--archive", str(arch)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(1.0)
    assert blocked.poll() is None, "the ingest did not wait for the lock"
    holder.kill()
    holder.wait()
    out, err = blocked.communicate(timeout=60)
    assert blocked.returncode == 0, err
    assert time.monotonic() - t0 < 30
    root = Archive.open(arch).read().root
    assert layout.run_ids(root) == sorted([small.run_id, big.run_id])


@pytest.mark.slow
def test_kill_during_cache_extraction(base, tmp_path):
    """A kill while the raw video is copied out of the archive leaves `cache/.tmp-*`; the next run clears it."""
    src, small, big = base
    arch = tmp_path / "arch"
    shutil.copytree(src, arch)
    holder = subprocess.Popen([*CLI[:1], "-c", (
        "import time\n"
        "from heaparchive.archive import layout\n"
        "from heaparchive.archive.location import parse_location\n"
        "from heaparchive.archive.repo import Archive\n"
        "from heaparchive.pipeline import source\n"
        "real = layout.read_bytes\n"
        "def slow(arr, chunk=1 << 16):\n"
        "    for i, piece in enumerate(real(arr, 1 << 16)):\n"
        "        yield piece\n"
        "        if i == 2:\n"
        "            print('copying', flush=True)\n"
        "            time.sleep(60)\n"
        "source.layout.read_bytes = slow\n"
        f"a = Archive.open({str(arch)!r})\n"
        f"source.local_video(parse_location({str(arch)!r}), layout.run_group(a.read().root, {small.run_id!r}))\n")],
        stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "copying"
    cache = parse_location(arch).cache_dir
    [tmp] = list(cache.glob(".tmp-*"))
    assert (tmp / ".owner").exists() and any(p.stat().st_size > 0 for p in tmp.iterdir())
    os.kill(holder.pid, signal.SIGKILL)
    holder.wait()
    assert tmp.exists()  # what the kill left
    r = cli("process", small.run_id, "--pipeline", "quick", "--json", "--archive", arch)
    assert json.loads(r.stdout)["runs"][0]["status"] == "processed"
    assert not tmp.exists() and not list(cache.glob(".tmp-*"))
