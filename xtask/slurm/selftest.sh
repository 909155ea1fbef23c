#!/usr/bin/env bash
# Brings up a one-node Slurm cluster on this machine, runs a 4-shard sweep
# through `sbatch --array`, merges it, checks the result equals the
# single-process sweep byte for byte, and takes the cluster down.
#
# Needs root and Debian's slurm-wlm and munge (installed if missing).
# Run as `cargo xtask slurm`.
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
work="$(mktemp -d /tmp/hertzchain-slurm.XXXXXX)"
host="$(hostname -s)"
grid=(--grains 3..=12 --taper 0:0.1:0.02 --omega 0:0.05:0.01)

if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge
fi
[ -f /etc/munge/munge.key ] || { mungekey -c -f; chown munge:munge /etc/munge/munge.key; }

cargo build --release -q -p hertzchain-cli --manifest-path "$root/Cargo.toml"
bin="$root/target/release/hertzchain"

mkdir -p "$work/state" "$work/spool" /run/munge
chown munge:munge /run/munge
cat > "$work/slurm.conf" <<CONF
ClusterName=hertzchain
SlurmctldHost=$host
SlurmUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
MpiDefault=none
ReturnToService=2
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
NodeName=$host CPUs=$(nproc) State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$work/slurm.conf"

cleanup() {
  [ -f "$work/slurmd.pid" ] && kill "$(cat "$work/slurmd.pid")" 2>/dev/null || true
  [ -f "$work/slurmctld.pid" ] && kill "$(cat "$work/slurmctld.pid")" 2>/dev/null || true
  [ -n "${munge_started:-}" ] && pkill -x munged 2>/dev/null || true
}
trap cleanup EXIT

if ! pgrep -x munged >/dev/null; then
  sudo_munge() { if command -v runuser >/dev/null; then runuser -u munge -- "$@"; else "$@"; fi; }
  sudo_munge munged
  munge_started=1
fi
slurmctld -f "$SLURM_CONF"
slurmd -f "$SLURM_CONF"
for _ in $(seq 1 60); do
  sinfo -h -o %T 2>/dev/null | grep -qE 'idle|mixed' && break
  sleep 1
done
sinfo

cd "$work"
HERTZCHAIN_BIN="$bin" sbatch --wait --array=0-3 "$root/xtask/slurm/sweep.sbatch" "$work/shard" "${grid[@]}"
"$bin" merge "$work"/shard.{0,1,2,3} --out "$work/merged"
"$bin" sweep --quiet "${grid[@]}" --out "$work/single"
if cmp "$work/merged/results.csv" "$work/single/results.csv"; then
  echo "slurm selftest: 4-shard array job merged equals the single-process sweep ($(($(wc -l < "$work/single/results.csv") - 1)) points)"
else
  echo "slurm selftest: merged results differ from the single-process sweep" >&2
  exit 1
fi
