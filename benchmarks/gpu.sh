#!/usr/bin/env bash
# The benchmark suite on a GPU machine, one command from a fresh clone:
#   bash benchmarks/gpu.sh
# Installs steerlab (CUDA build of PyTorch from the index the machine has) into .venv-gpu and
# runs benchmarks/run_all.sh with the models on cuda.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m venv .venv-gpu
. .venv-gpu/bin/activate
python -m pip install -q --upgrade pip
pip install -q -e .
python -c "import torch; assert torch.cuda.is_available(), 'no CUDA device visible'; print(torch.cuda.get_device_name(0))"
bash benchmarks/run_all.sh cuda
