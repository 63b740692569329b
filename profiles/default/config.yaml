# The workflow profile Snakemake reads by default (profiles/default, next to the Snakefile or in the working
# directory); a cluster profile (--profile profiles/slurm) is laid under it.
#
# Scheduling costs CPU that the jobs need on a 2-core machine. Snakemake 9 wakes up once per timespan (and after
# every finished job) and each time stats the input files of every ready job. Unpatched, it also arms one more
# wake-up timer per wake-up, so the wake-ups multiply (ndm/workflow/scheduler_fix.py, which the Snakefile applies:
# one timer at a time, a daemon, so no wait at exit). 10 s: a tenth of the default's wake-ups. The greedy selector
# needs no ILP solve per round.
max-jobs-per-timespan: 1000/10s
scheduler: greedy
