#!/usr/bin/env bash
# A shared MLflow tracking server for runs on several machines (a SLURM sweep, DDP over nodes).
#
#   scripts/mlflow_server.sh BACKEND_STORE_URI ARTIFACTS_DIR_OR_URI
#   e.g. scripts/mlflow_server.sh postgresql://mlflow@db/mlflow /shared/mlflow-artifacts
#        scripts/mlflow_server.sh sqlite:///$PWD/outputs/mlflow.db $PWD/outputs/mlartifacts
#
# Then on every machine: export MLFLOW_TRACKING_URI=http://<server host>:<PORT> and train as
# usual; the runs' artifacts are uploaded through the server into ARTIFACTS (proxied: no
# machine needs to see that folder but the server's).
#
# It binds to 127.0.0.1 (this machine only) unless HOST says otherwise. MLflow's server has no
# authentication: only set HOST=<this node's address> (or 0.0.0.0) inside a trusted network,
# and list the names clients use in ALLOWED_HOSTS (MLflow refuses other Host headers).
#   HOST (default 127.0.0.1)  PORT (default 5000)  WORKERS (default 2)
#   ALLOWED_HOSTS (default: MLflow's own, localhost only), e.g. "gpu-login:5000,10.0.0.5:5000"
# SQLite is fine for one machine; for many concurrent writers use PostgreSQL or MySQL: SQLite's
# locking over NFS is unreliable.
set -euo pipefail
if [[ $# -ne 2 ]]; then
  sed -n '2,20p' "$0" >&2
  exit 2
fi
backend=$1
artifacts=$2
if [[ $artifacts != *://* ]]; then
  mkdir -p "$artifacts"
  artifacts=$(cd "$artifacts" && pwd)
fi
args=(
  server
  --backend-store-uri "$backend"
  --artifacts-destination "$artifacts"
  --serve-artifacts
  --host "${HOST:-127.0.0.1}"
  --port "${PORT:-5000}"
  --workers "${WORKERS:-2}"
)
if [[ -n ${ALLOWED_HOSTS:-} ]]; then
  args+=(--allowed-hosts "$ALLOWED_HOSTS")
fi
echo "mlflow ${args[*]}" >&2
exec "${MLFLOW:-mlflow}" "${args[@]}"
