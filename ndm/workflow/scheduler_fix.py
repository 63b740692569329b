"""A workaround for Snakemake 9's rescheduling timers, applied by ``workflow/Snakefile``.

Snakemake's job scheduler (``snakemake.scheduling.job_scheduler.JobScheduler``, 9.x) arms a new
``threading.Timer(timespan)`` on every scheduling pass that leaves jobs waiting, and every timer that fires runs
one more pass. A pass started by a finished job therefore starts a chain of passes that lives until nothing is
waiting: after n finished jobs, n chains each run a pass every ``timespan`` seconds. Each pass stats the input
files of every ready job. In the default run (460 jobs, ``max-jobs-per-timespan: 1000/10s``) the Snakemake
process was busy 94 % of the time (py-spy: ``update_input_sizes``) by the time the models trained, on a
2-core machine. The timers are also non-daemon threads, so the process waits one timespan after its last job
before it exits.

:func:`coalesce_rescheduling_timers` keeps one pending timer per scheduler, as a daemon thread. A pass still runs
after every finished job and once per timespan while jobs wait, as before; what goes are the redundant passes and
the wait at exit.
"""

from __future__ import annotations

import threading
import warnings

_PATCHED = "_ndm_coalesced"


def coalesce_rescheduling_timers() -> bool:
    """Patch ``JobScheduler._schedule_reevalutation`` (Snakemake's spelling) to keep one daemon timer at a time.

    Returns whether the patch is in place; a Snakemake without that method (another version) is left as it is,
    with a warning.
    """
    try:
        from snakemake.scheduling.job_scheduler import JobScheduler
    except ImportError:
        return False
    original = getattr(JobScheduler, "_schedule_reevalutation", None)
    if original is None:
        warnings.warn("ndm: this Snakemake has no JobScheduler._schedule_reevalutation; its rescheduling timers "
                      "are left as they are (see ndm/workflow/scheduler_fix.py)", stacklevel=2)
        return False
    if getattr(original, _PATCHED, False):
        return True

    def schedule_once(self, delay: float) -> None:
        if getattr(self, "_ndm_timer", None) is not None:
            return  # a pass is already due; it arms the next timer

        def fire() -> None:
            self._ndm_timer = None  # before the release: the pass it starts may arm the next one
            self._open_jobs.release()

        timer = threading.Timer(delay, fire)
        timer.daemon = True
        self._ndm_timer = timer
        timer.start()

    setattr(schedule_once, _PATCHED, True)
    JobScheduler._schedule_reevalutation = schedule_once
    return True
