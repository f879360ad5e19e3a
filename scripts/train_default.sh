#!/usr/bin/env bash
# The commands that produced mi_pipeline/svbrdf/weights/unet-rgb{,-nogeom}-lite.safetensors on 2 CPU cores.
set -euo pipefail
PY=${PY:-.venv/bin/python}
DATA=${DATA:-/work/data/ds1}
RUNS=${RUNS:-/work/data/runs3}
# 1. Ground-truth dataset: 64 randomized rooms x 6 views at 128^2, 16 spp.
"$PY" -m mi_pipeline.cli dataset --out "$DATA" --scenes 64 --views-per-scene 6 --res 128 --seed 0 --spp 16
# 2. Both predictors side by side, one torch thread each (two single-threaded runs use the
#    2 cores better than one two-threaded run); the shipped runs were stopped at steps 1554 / 1443.
for arch in unet-rgb unet-rgb-nogeom; do
  OMP_NUM_THREADS=1 "$PY" -c "
import torch; torch.set_num_threads(1)
from mi_pipeline.svbrdf.train import TrainConfig, train
train(TrainConfig(data='$DATA', out='$RUNS/$arch-lite', arch='$arch', preset='lite', epochs=100000, max_steps=4000,
                  batch_size=8, crop=128, lr=5e-4, seed=0, val_every=8, log_every=50, checkpoint_every=100, device='cpu'))
" &
done
wait
# 3. Ship the latest checkpoints and check them on the held-out rooms.
mkdir -p mi_pipeline/svbrdf/weights
for arch in unet-rgb unet-rgb-nogeom; do
  cp "$(ls "$RUNS/$arch-lite/checkpoints/"*.safetensors | tail -n 1)" "mi_pipeline/svbrdf/weights/$arch-lite.safetensors"
done
"$PY" bench/test_split.py --data "$DATA"
