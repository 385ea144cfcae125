"""Local threads run a pass's tasks in frame order (`schedule._run_in_order`).

The stop bound a task finds can only skip the tasks after it, and the decoder
trials must run before the tasks that use their choice: so the order matters
for speed (never for the results, which `merge` puts in frame order).
"""

from __future__ import annotations

import threading
from types import SimpleNamespace

import numpy as np
import pytest

from heaparchive.pipeline import schedule


def _jobs(n: int) -> list:
    return [SimpleNamespace(k=k, n_out=10, indices=np.arange(10 * k, 10 * k + 10)) for k in range(n)]


@pytest.fixture
def started(monkeypatch):
    order: list[int] = []
    lock = threading.Lock()

    def fake_run_chunk(job, ahead=None, on_frames=None):
        with lock:
            order.append(job.k)
        if getattr(job, "fail", False):
            raise ValueError(f"task {job.k} failed")
        if on_frames is not None:  # a task tells its progress half way
            on_frames(job.n_out // 2)
        return {"k": job.k}

    monkeypatch.setattr(schedule, "run_chunk", fake_run_chunk)
    return order


@pytest.mark.parametrize("workers,scheduler", [(1, None), (1, "sync"), (2, None), (2, "threads"), (3, "threads")])
def test_tasks_start_in_frame_order_and_come_back_in_it(started, workers, scheduler):
    jobs = _jobs(12)
    ticks: list[tuple[int, int]] = []
    parts = schedule.run_job_parts(jobs, workers=workers, scheduler=scheduler,
                                   progress=lambda done, total: ticks.append((done, total)))
    # threads take the tasks from a queue in frame order (which of two just taken
    # gets to record itself first is a race)
    assert sorted(started) == list(range(12))
    assert all(abs(k - i) < workers for i, k in enumerate(started)), started
    assert [p["k"] for p in parts] == list(range(12))
    assert ticks[-1] == (120, 120) and [d for d, _ in ticks] == sorted(d for d, _ in ticks)
    if workers == 1:  # one worker: the progress within each task too
        assert [d for d, _ in ticks] == [d for k in range(12) for d in (10 * k + 5, 10 * k + 10)]


def test_a_failing_task_stops_the_pass_and_is_raised(started):
    jobs = _jobs(6)
    jobs[2].fail = True
    with pytest.raises(ValueError, match="task 2 failed"):
        schedule.run_job_parts(jobs, workers=1)
    assert started == [0, 1, 2]  # one worker: nothing after the failure starts
    started.clear()
    with pytest.raises(ValueError, match="task 2 failed"):
        schedule.run_job_parts(jobs, workers=2, scheduler="threads")
    assert 2 in started
