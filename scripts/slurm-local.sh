#!/usr/bin/env bash
# A real SLURM run of this workflow on this machine: a one-node cluster (slurmctld + slurmd on loopback) and
# `snakemake --executor slurm --profile profiles/slurm` on the tiny test config (or CONFIG).
#
#   scripts/slurm-local.sh [-w WORKDIR] [-t TIMEOUT_S] [CONFIG [TARGET...]] [-- SNAKEMAKE_ARGS...]
#
# Without CONFIG: the tiny config of tests/conftest.py (4 synthetic subjects, a small network, qc.render off)
# and the target results/synthetic/eval/ndm/metrics.csv (17 jobs: synthesis, preparation, two training
# stages, inference, evaluation). With CONFIG and no TARGET: `atlas`.
# SLURM is installed from the OS packages when sbatch is absent (needs root and apt-get: Debian/Ubuntu).
# The daemons get their own slurm.conf, state, spool, logs and munge socket in a temporary folder (removed
# afterwards unless SLURM_LOCAL_KEEP=1) and are stopped, by process id, on exit.
# GPU requests of the profile (train_stage: gpu=1) are zeroed for this CPU node by an overlay profile written
# to the temporary folder (see `overlay` below); nothing else of profiles/slurm is changed.
#
# Exit codes: 0 the workflow ran and finished; 1 snakemake failed; 2 usage; 3 SLURM not installable here;
#             4 the local cluster did not come up; 124 the run hit TIMEOUT_S (default 900).
set -uo pipefail

usage() { sed -n '2,18p' "$0" | sed 's/^# \{0,1\}//'; }

REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
WORKDIR=""
TIMEOUT_S="${SLURM_LOCAL_TIMEOUT:-900}"
while getopts ":w:t:h" opt; do
    case "$opt" in
        w) WORKDIR="$OPTARG" ;;
        t) TIMEOUT_S="$OPTARG" ;;
        h) usage; exit 0 ;;
        *) usage >&2; exit 2 ;;
    esac
done
shift $((OPTIND - 1))
CONFIG=""
TARGETS=()
EXTRA=()
if [[ $# -gt 0 && "$1" != "--" ]]; then CONFIG="$1"; shift; fi
while [[ $# -gt 0 && "$1" != "--" ]]; do TARGETS+=("$1"); shift; done
if [[ $# -gt 0 ]]; then shift; EXTRA=("$@"); fi
[[ "$TIMEOUT_S" =~ ^[0-9]+$ ]] || { echo "slurm-local: TIMEOUT_S must be whole seconds, got '$TIMEOUT_S'" >&2; exit 2; }
if [[ -n "$CONFIG" && ! -f "$CONFIG" ]]; then echo "slurm-local: config $CONFIG not found" >&2; exit 2; fi

# The project's interpreter: .venv when present, else whatever python3 has ndm and snakemake.
PYTHON="${PYTHON:-$REPO/.venv/bin/python}"
[[ -x "$PYTHON" ]] || PYTHON="$(command -v python3)"
BIN="$(dirname "$PYTHON")"
export PATH="$BIN:$PATH" MPLBACKEND=Agg
"$PYTHON" -c "import snakemake_executor_plugin_slurm" 2>/dev/null || {
    echo "slurm-local: snakemake-executor-plugin-slurm is not installed for $PYTHON (make install)" >&2; exit 3; }

log() { echo "slurm-local: $*" >&2; }

# 1. SLURM from the OS packages.
if ! command -v sbatch >/dev/null || ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null \
        || ! command -v munged >/dev/null; then
    if [[ $(id -u) -ne 0 ]] || ! command -v apt-get >/dev/null; then
        log "sbatch/slurmctld/slurmd/munged absent and cannot install them (needs root and apt-get)"; exit 3
    fi
    log "installing slurmctld slurmd slurm-client munge"
    export DEBIAN_FRONTEND=noninteractive
    if ! timeout 300 apt-get install -y -q slurmctld slurmd slurm-client munge >/dev/null 2>&1; then
        timeout 300 apt-get update -q >/dev/null 2>&1
        timeout 300 apt-get install -y -q slurmctld slurmd slurm-client munge >/dev/null 2>&1 \
            || { log "apt-get install of SLURM failed"; exit 3; }
    fi
fi
if [[ $(id -u) -ne 0 ]]; then log "starting slurmd needs root"; exit 3; fi
SLURMD="$(command -v slurmd || echo /usr/sbin/slurmd)"
SLURMCTLD="$(command -v slurmctld || echo /usr/sbin/slurmctld)"
MUNGED="$(command -v munged || echo /usr/sbin/munged)"
[[ -r /etc/munge/munge.key ]] || { log "no /etc/munge/munge.key (reinstall munge: its package creates it)"; exit 3; }

# 2. A one-node cluster in a temporary folder, stopped by process id on exit.
TMP="$(mktemp -d "${TMPDIR:-/tmp}/slurm-local.XXXXXX")"
chmod 755 "$TMP"
PIDS=()
cleanup() {
    local rc=$?
    if [[ -n "${SLURM_CONF:-}" ]] && [[ ${#PIDS[@]} -ge 2 ]]; then  # no job of this private cluster outlives it
        timeout 10 squeue -h -o %i 2>/dev/null | xargs -r timeout 10 scancel 2>/dev/null
    fi
    for pid in "${PIDS[@]}"; do kill "$pid" 2>/dev/null; done
    for pid in "${PIDS[@]}"; do
        for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
        kill -9 "$pid" 2>/dev/null
    done
    if [[ "${SLURM_LOCAL_KEEP:-0}" == 1 || $rc -ne 0 ]]; then log "daemon logs kept in $TMP"; else rm -rf "$TMP"; fi
    exit $rc
}
trap cleanup EXIT
trap 'exit 130' INT TERM

mkdir -p "$TMP/munge" "$TMP/state" "$TMP/spool"
chown munge:munge "$TMP/munge" && chmod 755 "$TMP/munge"  # root's clients reach the socket
setpriv --reuid=munge --regid=munge --init-groups "$MUNGED" -F --socket="$TMP/munge/munge.socket" \
    --pid-file="$TMP/munge/munged.pid" --log-file="$TMP/munge/munged.log" --seed-file="$TMP/munge/seed" \
    2>"$TMP/munged.err" &
PIDS+=($!)

read -r CTLD_PORT SLURMD_PORT < <("$PYTHON" - <<'EOF'
import socket
socks = [socket.socket() for _ in range(2)]
for s in socks:
    s.bind(("127.0.0.1", 0))
print(*[s.getsockname()[1] for s in socks])
EOF
)
# This machine's CPUs and memory as slurmd sees them (a node configured larger than it is gets drained).
HW="$("$SLURMD" -C | head -1 | tr ' ' '\n' | grep -E '^(CPUs|Boards|SocketsPerBoard|CoresPerSocket|ThreadsPerCore|RealMemory)=' | tr '\n' ' ')"
export SLURM_CONF="$TMP/slurm.conf"
cat > "$SLURM_CONF" <<EOF
# One-node cluster written by scripts/slurm-local.sh
ClusterName=ndmlocal
SlurmctldHost=localhost
SlurmctldPort=$CTLD_PORT
SlurmdPort=$SLURMD_PORT
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$TMP/munge/munge.socket
StateSaveLocation=$TMP/state
SlurmdSpoolDir=$TMP/spool
SlurmctldPidFile=$TMP/slurmctld.pid
SlurmdPidFile=$TMP/slurmd.pid
SlurmctldLogFile=$TMP/slurmctld.log
SlurmdLogFile=$TMP/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
SchedulerType=sched/backfill
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
MpiDefault=none
ReturnToService=2
MinJobAge=300
KillWait=5
InactiveLimit=0
NodeName=localhost NodeAddr=127.0.0.1 $HW State=UNKNOWN
PartitionName=local Nodes=localhost Default=YES MaxTime=INFINITE State=UP
EOF
# The jobstep plugin strips SLURM_* (SLURM_CONF included) before its `srun` inside each job; this wrapper, first
# on the jobs' PATH (sbatch exports the environment), points srun back at this cluster's slurm.conf.
mkdir -p "$TMP/bin"
printf '#!/bin/sh\nSLURM_CONF=%s exec %s "$@"\n' "$SLURM_CONF" "$(command -v srun)" > "$TMP/bin/srun"
chmod 755 "$TMP/bin/srun"
export PATH="$TMP/bin:$PATH"
for _ in $(seq 50); do [[ -S "$TMP/munge/munge.socket" ]] && break; sleep 0.1; done
[[ -S "$TMP/munge/munge.socket" ]] || { log "munged did not start: $(cat "$TMP/munged.err" "$TMP/munge/munged.log" 2>/dev/null | tail -3)"; exit 4; }
"$SLURMCTLD" -D -f "$SLURM_CONF" >"$TMP/slurmctld.out" 2>&1 &
PIDS+=($!)
"$SLURMD" -D -N localhost -f "$SLURM_CONF" >"$TMP/slurmd.out" 2>&1 &
PIDS+=($!)
STARTED=$SECONDS
state=""
for _ in $(seq 150); do
    state="$(sinfo -h -N -n localhost -o %T 2>/dev/null | head -1)"
    [[ "$state" == idle* ]] && break
    sleep 0.2
done
if [[ "$state" != idle* ]]; then
    log "the node did not become idle (state '${state}'); logs in $TMP:"
    tail -5 "$TMP/slurmctld.log" "$TMP/slurmd.log" >&2 2>/dev/null
    exit 4
fi
log "one-node cluster up in $((SECONDS - STARTED)) s: $(sinfo -h -o '%P %D %c CPUs %m MB %T' | head -1)"

# 3. The workflow through the SLURM executor.
if [[ -z "$WORKDIR" ]]; then WORKDIR="$(mktemp -d "${TMPDIR:-/tmp}/ndm-slurm-run.XXXXXX")"; fi
mkdir -p "$WORKDIR"
WORKDIR="$(cd "$WORKDIR" && pwd)"
if [[ -z "$CONFIG" ]]; then
    CONFIG="$WORKDIR/config.yaml"
    "$PYTHON" - "$REPO/tests" "$CONFIG" <<'EOF' || exit 1
import sys
from pathlib import Path
sys.path.insert(0, sys.argv[1])
from conftest import tiny_config  # the CI config: 4 synthetic subjects, small network, 2 short stages
import yaml
config = tiny_config(4)
config["qc"]["render"] = False
Path(sys.argv[2]).write_text(yaml.safe_dump(config, sort_keys=False))
EOF
    [[ ${#TARGETS[@]} -gt 0 ]] || TARGETS=(results/synthetic/eval/ndm/metrics.csv)
else
    CONFIG="$(cd "$(dirname "$CONFIG")" && pwd)/$(basename "$CONFIG")"
    [[ ${#TARGETS[@]} -gt 0 ]] || TARGETS=(atlas)
fi
# Overlay profile for this CPU node: no GPUs, no account, the local partition, short status-check interval
# (MinJobAge=300 above >= 3 x 1 s, so the plugin keeps squeue as status command).
mkdir -p "$TMP/overlay"
"$PYTHON" - "$REPO/profiles/slurm/config.yaml" "$TMP/overlay/config.yaml" <<'EOF' || exit 1
import sys
from pathlib import Path
import yaml
profile = yaml.safe_load(Path(sys.argv[1]).read_text())
resources = profile.get("set-resources", {})
for rule, values in resources.items():
    if "gpu" in values:
        values["gpu"] = 0
    values.pop("gres", None)
    values.pop("gpu_model", None)
overlay = {"set-resources": resources, "jobs": 4, "slurm-no-account": True, "slurm-status-command": "squeue",
           "slurm-init-seconds-before-status-checks": 1, "latency-wait": 10,
           "default-resources": {**profile.get("default-resources", {}), "slurm_partition": "local"}}
Path(sys.argv[2]).write_text(yaml.safe_dump(overlay, sort_keys=False))
EOF
log "workdir $WORKDIR, config $CONFIG, targets ${TARGETS[*]}, timeout ${TIMEOUT_S} s"
RUN_STARTED=$SECONDS
timeout -k 20 "$TIMEOUT_S" "$BIN/snakemake" --snakefile "$REPO/workflow/Snakefile" --directory "$WORKDIR" \
    --configfile "$CONFIG" --executor slurm --profile "$REPO/profiles/slurm" --profile "$TMP/overlay" \
    ${EXTRA[@]+"${EXTRA[@]}"} "${TARGETS[@]}"
rc=$?
WALL=$((SECONDS - RUN_STARTED))
if [[ $rc -eq 124 || $rc -eq 137 ]]; then
    log "TIMEOUT after ${TIMEOUT_S} s; cancelling this run's jobs"
    squeue -h -o %i 2>/dev/null | xargs -r scancel 2>/dev/null
    exit 124
fi
if [[ $rc -ne 0 ]]; then log "snakemake failed (exit $rc) after $WALL s"; exit 1; fi
log "SLURM run finished in $WALL s (workdir $WORKDIR)"
echo "slurm-local: wall_s=$WALL"
exit 0
