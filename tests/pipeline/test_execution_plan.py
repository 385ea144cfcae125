"""How a run's passes are carried out (`execution.plan_execution`), decided without any video."""

from __future__ import annotations

import dataclasses
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from heaparchive.inputs.video import VideoInfo
from heaparchive.pipeline import decoder_tuning, execution, passes
from heaparchive.pipeline.execution import (HEAD_BATCH, IN_MEMORY_TASK_FRAMES, ONE_WORKER_DECODER_THREADS,
                                            PREFETCH_BYTES, plan_execution, prefetch_depth)
from heaparchive.pipeline.spec import DecodeStep, PipelineSpec, ProductsStep
from heaparchive.pipeline.tasks import BATCH

SPILL = Path("/scratch/spill")
N = 3000  # 100 s at 30 fps


def video(*, intra: bool, n: int = N, width: int = 64, height: int = 48) -> VideoInfo:
    """An inter-coded video with a seek point every second, or an all-intra one."""
    key = np.ones(n, bool) if intra else (np.arange(n) % 30 == 0)
    codec = "mjpeg" if intra else "mpeg4"
    return VideoInfo("file", n, width, height, 30.0, "container", codec, np.arange(n) / 30.0, np.arange(n), key)


def spec(*, surface: bool = True, wall_line: bool = True, **decode) -> PipelineSpec:
    return PipelineSpec("test", decode=DecodeStep(**decode), products=ProductsStep(surface, wall_line))


@pytest.fixture
def two_intra_decoders(monkeypatch):
    monkeypatch.setattr(execution, "INTRA_DECODERS", 2)


def test_one_worker_on_inter_coded_video_tunes_one_decoder_and_streams():
    ex = plan_execution(video(intra=False), spec(), workers=1, scheduler=None, spill_dir=SPILL)
    assert ex.one_worker and ex.local and ex.streaming and ex.tune
    assert (ex.decoder.threads, ex.decoder.decode_ahead, ex.decoder.decoders) == (ONE_WORKER_DECODER_THREADS, True, 1)
    assert ex.decoder.tuner is None and ex.outputs.spill is None  # made per pass, not planned
    # a head-only coarse pass over the seek points, decoded during the setup with FFmpeg's threads
    assert ex.coarse.head and ex.coarse.keyframes_only and not ex.coarse_to_fine
    assert (ex.prefetch_depth, ex.prefetch_threads, ex.coarse_batch) == (2, ONE_WORKER_DECODER_THREADS, HEAD_BATCH)
    assert ex.coarse_decoder.keyframes_only and ex.coarse_decoder.threads == ex.decoder.threads
    # rows to files: the pass is one task; a short pass skips the decoder trials
    assert ex.spill_dir == SPILL and not ex.rows_in_memory
    assert ex.chunk_frames(N) == N and ex.chunk_frames(10) == DecodeStep().chunk_frames
    assert ex.tunes(decoder_tuning.MIN_FRAMES) and not ex.tunes(decoder_tuning.MIN_FRAMES - 1)


def test_one_worker_without_a_spill_folder_keeps_rows_in_memory_in_bounded_tasks():
    ex = plan_execution(video(intra=False), spec(), workers=1, scheduler=None, spill_dir=None)
    assert ex.spill_dir is None and ex.rows_in_memory
    assert ex.chunk_frames(N) == IN_MEMORY_TASK_FRAMES
    assert plan_execution(video(intra=False), spec(chunk_frames=2048), spill_dir=None).chunk_frames(N) == 2048


def test_one_worker_on_all_intra_video_splits_the_decoding(two_intra_decoders):
    info = video(intra=True)
    ex = plan_execution(info, spec(), workers=1, scheduler=None, spill_dir=SPILL)
    assert ex.decoder.decoders == 2 and ex.decoder.threads == 1 and ex.decoder.decode_ahead
    assert not ex.tune and not ex.tunes(N)  # the split decoders are single-threaded: nothing to try
    assert not ex.streaming  # all-intra: the coarse pass finds the open end
    assert not ex.coarse.head and not ex.coarse.keyframes_only
    np.testing.assert_array_equal(ex.coarse.indices, np.r_[np.arange(0, N, 30), N - 1])
    # one worker: the whole coarse pass is decoded during the setup (it fits), with FFmpeg's threads
    assert ex.prefetch_depth == ex.coarse.indices.size and ex.prefetch_threads == ONE_WORKER_DECODER_THREADS
    assert ex.coarse_batch == BATCH


def test_one_worker_on_all_intra_video_with_one_core_tunes_its_decoder(monkeypatch):
    monkeypatch.setattr(execution, "INTRA_DECODERS", 1)
    ex = plan_execution(video(intra=True), spec(), workers=1, scheduler=None, spill_dir=SPILL)
    assert ex.decoder.decoders == 1 and ex.tune and ex.decoder.threads == ONE_WORKER_DECODER_THREADS


@pytest.mark.parametrize("scheduler", [None, "threads"])
def test_two_local_workers_decode_single_threaded_in_two_tasks_each(scheduler, two_intra_decoders):
    ex = plan_execution(video(intra=False), spec(), workers=2, scheduler=scheduler, spill_dir=SPILL)
    assert not ex.one_worker and ex.local and not ex.tune
    assert (ex.decoder.threads, ex.decoder.decode_ahead, ex.decoder.decoders) == (1, False, 1)
    assert ex.streaming and ex.coarse.head  # threads of this process share the stop
    assert (ex.prefetch_depth, ex.prefetch_threads) == (2, 1)
    assert ex.spill_dir == SPILL
    assert ex.chunk_frames(N) == N // 4 and ex.chunk_frames(600) == DecodeStep().chunk_frames


def test_two_local_workers_prefetch_a_coarse_pass_only_when_it_fits():
    small = plan_execution(video(intra=True), spec(), workers=2, scheduler=None)
    assert small.prefetch_depth == small.coarse.indices.size
    big = plan_execution(video(intra=True, width=1920, height=1080), spec(), workers=2, scheduler=None)
    assert big.prefetch_depth == 0  # the pass does not fit in PREFETCH_BYTES: the workers share it


def test_a_distributed_scheduler_neither_spills_nor_streams_nor_prefetches():
    ex = plan_execution(video(intra=False), spec(), workers=4, scheduler="tcp://10.0.0.2:8786", spill_dir=SPILL)
    assert not ex.one_worker and not ex.local
    assert ex.spill_dir is None and ex.rows_in_memory  # its workers do not share this machine's disk
    assert not ex.streaming  # tasks in other processes cannot share a stop
    assert not ex.coarse.head and ex.coarse.keyframes_only  # the coarse pass over every seek point
    assert ex.prefetch_depth == 0
    assert ex.chunk_frames(N) == DecodeStep().chunk_frames


def test_local_processes_spill_but_do_not_stream():
    ex = plan_execution(video(intra=False), spec(), workers=2, scheduler="processes", spill_dir=SPILL)
    assert ex.local and ex.spill_dir == SPILL and not ex.streaming and ex.prefetch_depth == 0


@pytest.mark.parametrize("workers", [1, 2])
def test_without_space_time_products_nothing_spills(workers):
    ex = plan_execution(video(intra=False), spec(surface=False, wall_line=False), workers=workers, spill_dir=SPILL)
    assert ex.spill_dir is None and not ex.rows_in_memory
    assert not ex.outputs.keep_surface and not ex.outputs.keep_wall
    if workers == 1:
        assert ex.chunk_frames(N) == N  # nothing held per frame: one task
    one = plan_execution(video(intra=False), spec(surface=False), workers=workers, spill_dir=SPILL)
    assert one.spill_dir == SPILL and not one.outputs.keep_surface and one.outputs.keep_wall


def test_coarse_stride_plans_coarse_to_fine_without_streaming():
    ex = plan_execution(video(intra=True), spec(coarse_stride=10), workers=1, spill_dir=SPILL)
    assert ex.coarse_to_fine and not ex.streaming
    np.testing.assert_array_equal(ex.coarse.indices, np.r_[np.arange(0, N, 10), N - 1])
    inter = plan_execution(video(intra=False), spec(coarse_stride=10), workers=1)
    assert inter.coarse_to_fine and not inter.streaming and inter.coarse.keyframes_only and not inter.coarse.head


def test_no_skip_strategy_is_one_full_rate_pass():
    ex = plan_execution(video(intra=False), spec(skip_before_t0=False, stop_at_open_end=False), workers=1)
    assert ex.coarse is None and not ex.coarse_to_fine and not ex.streaming and ex.prefetch_depth == 0
    streaming = plan_execution(video(intra=False), spec(skip_before_t0=False), workers=1)
    assert streaming.coarse is None and streaming.streaming  # the tasks stop at the open end by themselves


def test_the_plan_is_frozen():
    ex = plan_execution(video(intra=False), spec())
    with pytest.raises(dataclasses.FrozenInstanceError):
        ex.workers = 2  # type: ignore[misc]
    assert replace(ex, workers=2).workers == 2


def test_coarse_prefetch_holds_the_whole_pass_when_it_fits():
    small, big = video(intra=True), video(intra=True, width=1024, height=768)
    cp = passes.CoarsePlan(np.arange(0, 3000, 10), False)
    assert prefetch_depth(small, cp) == 300  # 64x48 frames: all of them
    assert prefetch_depth(big, cp) == PREFETCH_BYTES // int(1.5 * 1024 * 768) == 56
    assert prefetch_depth(big, passes.CoarsePlan(np.arange(10), False)) == 10
    assert prefetch_depth(big, passes.CoarsePlan(np.arange(0, 3000, 30), True, head=True)) == 2
