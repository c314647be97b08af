#!/bin/sh
# The nightly run: the sweep database, then the validation against measured
# vehicles. One definition for both schedulers: the Slurm scrontab entry
# (pipelines/slurm/nightly.scrontab) and the Kubernetes CronJob
# (pipelines/k8s/nightly-cronjob.yaml) run this script from the repository
# root (or the image's /opt/ptverify).
#
#   pipelines/nightly.sh            # = the two commands below, into out/nightly/
#
#   ptverify sweep --pipeline pipelines/thesis.toml --out out/nightly/database
#   ptverify validate pipelines/fleet_validation.toml --out out/nightly/validation
#
# Each stage skips what is up to date, so a night with no change to the
# pipelines, data or binary costs seconds; a change reruns what it touches.
# Environment (all optional):
#   PTVERIFY_BIN                 the binary (default target/release/ptverify,
#                                else ptverify on PATH)
#   PTVERIFY_OUT                 output folder (default out/nightly)
#   PTVERIFY_NIGHTLY_DATABASE    pipeline of the database (default pipelines/thesis.toml)
#   PTVERIFY_NIGHTLY_VALIDATION  pipeline of the validation (default pipelines/fleet_validation.toml)
#   PTVERIFY_JOBS                simulation threads (default: SLURM_CPUS_PER_TASK,
#                                else every core)
set -eu

BIN=${PTVERIFY_BIN:-}
if [ -z "$BIN" ]; then
    if [ -x target/release/ptverify ]; then BIN=target/release/ptverify; else BIN=ptverify; fi
fi
OUT=${PTVERIFY_OUT:-out/nightly}
DATABASE=${PTVERIFY_NIGHTLY_DATABASE:-pipelines/thesis.toml}
VALIDATION=${PTVERIFY_NIGHTLY_VALIDATION:-pipelines/fleet_validation.toml}
JOBS=${PTVERIFY_JOBS:-${SLURM_CPUS_PER_TASK:-}}

set --
[ -n "$JOBS" ] && set -- --jobs "$JOBS"

echo "nightly: $(date -u +%Y-%m-%dT%H:%M:%SZ) on $(hostname): database $DATABASE, validation $VALIDATION, into $OUT"
"$BIN" sweep --pipeline "$DATABASE" --out "$OUT/database" "$@"
"$BIN" validate "$VALIDATION" --out "$OUT/validation" "$@"
echo "nightly: done $(date -u +%Y-%m-%dT%H:%M:%SZ)"
