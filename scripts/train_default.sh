#!/usr/bin/env bash
# The commands that produced mi_pipeline/svbrdf/weights/unet-rgb{,-nogeom}-lite.safetensors on 2 CPU cores.
set -euo pipefail
PY=${PY:-.venv/bin/python}
DATA=${DATA:-/work/data/ds2}
RUNS=${RUNS:-/work/data/runs4}
mkdir -p "$RUNS"
# 1. Ground-truth dataset: 320 randomized rooms x 8 views at 128^2, 16 spp (22 min).
"$PY" -m mi_pipeline.cli dataset --out "$DATA" --scenes 320 --views-per-scene 8 --res 128 --seed 1 --spp 16
# 2. Both predictors side by side with the paper's loss, one torch thread each (two
#    single-threaded runs use the 2 cores better than one two-threaded run; 1 s per step).
for arch in unet-rgb unet-rgb-nogeom; do
  OMP_NUM_THREADS=1 "$PY" -c "
import torch; torch.set_num_threads(1)
from mi_pipeline.svbrdf.train import TrainConfig, train
train(TrainConfig(data='$DATA', out='$RUNS/$arch-lite', arch='$arch', preset='lite', epochs=100000, max_steps=3600,
                  batch_size=8, crop=128, lr=5e-4, lr_schedule='cosine', seed=0, val_every=2, log_every=50,
                  checkpoint_every=200, device='cpu'))
" > "$RUNS/$arch.log" 2>&1 &
done
wait
# 3. The default unet-rgb: fine-tuned with a (1 - SSIM) roughness term added, both threads (13 min).
OMP_NUM_THREADS=2 "$PY" -c "
import torch; torch.set_num_threads(2)
from mi_pipeline.svbrdf.train import TrainConfig, train
train(TrainConfig(data='$DATA', out='$RUNS/unet-rgb-lite-ssim', arch='unet-rgb', preset='lite', epochs=100000,
                  max_steps=1200, batch_size=8, crop=128, lr=2e-4, lr_schedule='cosine', roughness_ssim=1.0,
                  init='$RUNS/unet-rgb-lite/unet-rgb-lite.safetensors', seed=1, val_every=0, log_every=50,
                  checkpoint_every=200, device='cpu'))
" > "$RUNS/unet-rgb-ssim.log" 2>&1
# 4. Ship the final weights in float16 and check them on the held-out rooms.
"$PY" -c "
from mi_pipeline.svbrdf.modelio import default_weights_path, load_model, save_model
for arch, run in (('unet-rgb', 'unet-rgb-lite-ssim'), ('unet-rgb-nogeom', 'unet-rgb-nogeom-lite')):
    model, _ = load_model(f'$RUNS/{run}/{arch}-lite.safetensors', arch)
    save_model(model, default_weights_path(arch), arch, half=True)
"
"$PY" bench/test_split.py --data "$DATA"
"$PY" bench/test_split.py --data "$DATA" --split val
