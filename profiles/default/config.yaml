# The workflow profile Snakemake reads by default (profiles/default, next to the Snakefile or in the working
# directory); a cluster profile (--profile profiles/slurm) is laid under it.
#
# Scheduling costs CPU that the jobs need on a 2-core machine. With Snakemake's defaults the scheduler wakes up
# every second (max-jobs-per-timespan 100/1s) and, each time, stats the input files of every ready job before it
# sees that no core is free: in the default run that kept the main process at 20-25 % of a core (12 CPU minutes
# in a one-hour run; py-spy: JobScheduler.update_input_sizes). It still wakes whenever a job finishes, and every
# timespan below (10 s: a tenth of the default's rounds). The timespan is also how long Snakemake waits at the end of
# a run for its last wake-up timer (1m cost 61 s after the last job), so keep it short. The greedy selector needs no
# ILP solve per round.
max-jobs-per-timespan: 1000/10s
scheduler: greedy
