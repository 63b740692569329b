"""The Snakemake rescheduling-timer workaround: one daemon timer at a time, still one pass per timespan."""

from __future__ import annotations

import threading
import time
from types import SimpleNamespace

from snakemake.scheduling.job_scheduler import JobScheduler

from ndm.workflow.scheduler_fix import coalesce_rescheduling_timers


def _wakeups(semaphore: threading.Semaphore) -> int:
    count = 0
    while semaphore.acquire(blocking=False):
        count += 1
    return count


def test_many_passes_arm_one_daemon_timer_and_the_next_pass_arms_again():
    assert coalesce_rescheduling_timers() and coalesce_rescheduling_timers()  # idempotent
    scheduler = SimpleNamespace(_open_jobs=threading.Semaphore(0))
    for _ in range(50):  # 50 scheduling passes within one timespan
        JobScheduler._schedule_reevalutation(scheduler, 0.05)
    timer = scheduler._ndm_timer
    assert timer.daemon
    time.sleep(0.3)
    assert _wakeups(scheduler._open_jobs) == 1  # unpatched Snakemake: 50, each re-arming its own chain
    assert scheduler._ndm_timer is None
    JobScheduler._schedule_reevalutation(scheduler, 0.05)  # the pass that woke up arms the next timer
    time.sleep(0.3)
    assert _wakeups(scheduler._open_jobs) == 1
