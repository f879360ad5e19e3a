#!/usr/bin/env bash
# The commands that produced mi_pipeline/svbrdf/weights/unet-rgb-lite.safetensors (2 shared CPU cores).
set -euo pipefail
PY=${PY:-python}
DATA=${DATA:-/work/data/ds1}
RUNS=${RUNS:-/work/data/runs}
# 1. Ground-truth dataset: 64 randomized rooms x 6 views at 128^2, 16 spp.
PYTHONPATH=. "$PY" -c "from mi_pipeline.dataset.generate import generate_dataset; generate_dataset('$DATA', scenes=64, views_per_scene=6, res=128, seed=0, spp=16)"
# 2. unet-rgb lite: crops of 128, batch 8, Adam 1e-4, 250 steps on the CPU (~22 min on 2 shared cores;
#    the shipped run stopped at the step-150 checkpoint and this same command resumed it).
PYTHONPATH=. "$PY" -c "from mi_pipeline.svbrdf.train import TrainConfig, train; train(TrainConfig(data='$DATA', out='$RUNS/unet-rgb-lite', arch='unet-rgb', preset='lite', epochs=1000, max_steps=250, batch_size=8, crop=128, lr=1e-4, seed=0, val_every=3, log_every=10, checkpoint_every=50, device='cpu'))"
mkdir -p mi_pipeline/svbrdf/weights
cp "$RUNS/unet-rgb-lite/unet-rgb-lite.safetensors" mi_pipeline/svbrdf/weights/unet-rgb-lite.safetensors
