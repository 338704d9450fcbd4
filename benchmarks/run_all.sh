#!/usr/bin/env bash
# The whole benchmark suite, one command (from the repository root, in steerlab's environment):
#   bash benchmarks/run_all.sh [DEVICE]      DEVICE: cpu (default) or cuda
# Prints every figure as a ratio measured side by side, with the absolute numbers and the
# machine. Not part of the tests. Run it on an otherwise idle machine.
set -euo pipefail
cd "$(dirname "$0")/.."
DEVICE="${1:-cpu}"
echo "== machine"; nproc; python -c "import torch; print('torch', torch.__version__, 'threads', torch.get_num_threads())"
echo "== 1, 2, 8: model throughput and the speed options ($DEVICE)"
python benchmarks/model_speed.py --device "$DEVICE" --only 1,2,8
# deployment latency in a process of its own, as a deployed model runs (after heavy training
# in the same process the batch-1 step reads slower and the batched recompute faster)
echo "== 5: deployment latency ($DEVICE)"
python benchmarks/model_speed.py --device "$DEVICE" --only 5
echo "== 3, 7: data pipeline and cost growth"
python benchmarks/data_pipeline.py --work "${STEERLAB_BENCH_DIR:-outputs/bench}"
echo "== 4: memory per cached frame"
python benchmarks/cache_memory.py "${STEERLAB_BENCH_DIR:-outputs/bench}"/cache*
echo "== 6: simulator rendering"
python benchmarks/sim_render.py
