#!/usr/bin/env bash
# Profile a training run: where its time goes, by phase and by function.
#   bash benchmarks/profile_training.sh [OVERRIDES...]     e.g. trainer.precision=32-true
# Runs `python -m steerlab.train trainer.profiler=simple OVERRIDES` under py-spy (sampling,
# 50 Hz, the data-loader worker included; `pip install -e ".[bench]"` installs py-spy), prints
# Lightning's per-hook table at the end of the run, then the py-spy summary. Files go to
# ${STEERLAB_BENCH_DIR:-outputs/bench}/profile/.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${STEERLAB_BENCH_DIR:-outputs/bench}/profile"
mkdir -p "$OUT"
command -v py-spy >/dev/null || { echo "py-spy is missing: pip install -e '.[bench]'" >&2; exit 1; }
py-spy record --subprocesses --rate 50 --format raw -o "$OUT/pyspy.txt" -- \
  python -m steerlab.train trainer.profiler=simple "$@" 2>&1 | tee "$OUT/train.log" |
  grep -v -E "Epoch|simulating|caching|Validation|Testing" || true
python benchmarks/pyspy_summary.py "$OUT/pyspy.txt"
