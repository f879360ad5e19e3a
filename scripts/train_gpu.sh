#!/usr/bin/env bash
# The GPU recipe: render a dataset (or take one) and train unet-rgb at the `paper` preset on one
# CUDA GPU in about 10 minutes, writing the weights, the log and the test-split scores into OUT.
#
# Usage: bash scripts/train_gpu.sh [OUT]      (default: runs/train-gpu; run from anywhere)
# Env:   DATA         an existing dataset to train on (skips rendering)
#        SCENES       rooms to render when DATA is unset (default 200: ~1600 views at 256²)
#        MINUTES      training time cap (default 6)
#        GPU_CHECK_VENV / GPU_CHECK_SKIP_INSTALL / PYTHON as for bench/gpu_check.sh
# Exits non-zero with one line on stderr when there is no NVIDIA GPU, before installing anything.
set -euo pipefail

# Only shell builtins before the GPU check (it must fail with one line anywhere, even on a bare PATH).
here=${BASH_SOURCE[0]%/*}
[[ "$here" == "${BASH_SOURCE[0]}" ]] && here=.
source "$here/../bench/gpu_env.sh"
require_gpu train_gpu
gpu_paths runs/train-gpu "${1:-}"
if [[ "${GPU_CHECK_SKIP_INSTALL:-0}" != 1 ]]; then
  [[ -x "$py" ]] || "${PYTHON:-python3}" -m venv "$venv"
  "$py" -m pip install -q --upgrade pip && "$py" -m pip install -q torch==2.13.0 && "$py" -m pip install -q -e .
fi
export MI_PIPELINE_VARIANT=cuda_ad_rgb PYTHONPATH="$repo"
t0=$SECONDS
data=${DATA:-$out/data}
if [[ -z "${DATA:-}" ]]; then
  # Four processes share the GPU (OIDN and the G-buffer bookkeeping run on the CPU cores).
  "$py" -m mi_pipeline.cli dataset --out "$data" --scenes "${SCENES:-200}" --views-per-scene 8 --res 256 256 \
    --seed 11 --workers 4 --no-progress 2>&1 | tee "$out/dataset.log"
fi
echo "data ready after $((SECONDS - t0)) s" | tee "$out/timing.txt"
"$py" -m mi_pipeline.cli train --data "$data" --out "$out/run" --arch unet-rgb --preset paper --resume \
  --max-steps 4000 --max-minutes "${MINUTES:-6}" --batch-size 16 --crop 256 --lr 2e-4 --lr-schedule cosine \
  --roughness-ssim 1 --roughness-grad 1 --metal-weight 3 --bf16 --channels-last --num-workers 6 \
  --val-every 0 --log-every 50 --checkpoint-every 500 --device cuda 2>&1 | tail -n 3 | tee "$out/train.log"
echo "trained after $((SECONDS - t0)) s" | tee -a "$out/timing.txt"
"$py" bench/test_split.py --data "$data" --split test --weights "unet-rgb=$out/run/unet-rgb-paper.safetensors" \
  --predictors unet-rgb baseline \
  | tee "$out/test_split.md"
echo "all output in $out after $((SECONDS - t0)) s" | tee -a "$out/timing.txt"
