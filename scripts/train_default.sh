#!/usr/bin/env bash
# The commands that produced mi_pipeline/svbrdf/weights/unet-rgb{,-nogeom}-lite.safetensors on 2 CPU cores.
set -euo pipefail
PY=${PY:-.venv/bin/python}
DS1=${DS1:-/work/data/ds1}
DS2=${DS2:-/work/data/ds2}
RUNS=${RUNS:-/work/data/runs4}
mkdir -p "$RUNS"

# One training run on one torch thread (two single-threaded runs side by side use the 2 cores
# better than one two-threaded run): train THREADS DATA OUT ARCH STEPS LR SCHEDULE SSIM SEED [INIT]
train() {
  local init=None
  [ -n "${10:-}" ] && init="'${10}'"
  OMP_NUM_THREADS=$1 "$PY" -c "
import torch; torch.set_num_threads($1)
from mi_pipeline.svbrdf.train import TrainConfig, train
train(TrainConfig(data='$2', out='$3', arch='$4', preset='lite', epochs=100000, max_steps=$5, batch_size=8, crop=128,
                  lr=$6, lr_schedule='$7', roughness_ssim=$8, seed=$9, init=$init,
                  val_every=0, log_every=50, checkpoint_every=200, device='cpu'))
" > "$3.log" 2>&1
}

# 1. Ground-truth datasets of randomized rooms at 128², 16 spp: ds1 64 rooms x 6 views (seed 0,
#    12 min), ds2 320 rooms x 8 views (seed 1, 22 min).
"$PY" -m mi_pipeline.cli dataset --out "$DS1" --scenes 64 --views-per-scene 6 --res 128 128 --seed 0 --spp 16
"$PY" -m mi_pipeline.cli dataset --out "$DS2" --scenes 320 --views-per-scene 8 --res 128 128 --seed 1 --spp 16
# 2. The paper's loss: unet-rgb on ds1 (1554 steps, constant lr, 28 min) and unet-rgb-nogeom on ds2
#    (3600 steps, cosine, 61 min), side by side.
train 1 "$DS1" "$RUNS/unet-rgb-ds1" unet-rgb 1554 5e-4 constant 0 0 &
train 1 "$DS2" "$RUNS/unet-rgb-nogeom-lite" unet-rgb-nogeom 3600 5e-4 cosine 0 0 &
wait
# 3. The default: the ds1 unet-rgb fine-tuned on ds2 with a (1 - SSIM) roughness term added
#    (1200 steps, both threads, 13 min).
train 2 "$DS2" "$RUNS/unet-rgb-lite-ssim-from-ds1" unet-rgb 1200 2e-4 cosine 1.0 1 "$RUNS/unet-rgb-ds1/unet-rgb-lite.safetensors"
# 4. Ship the final weights in float16 and check them on the held-out rooms.
"$PY" -c "
from mi_pipeline.svbrdf.modelio import default_weights_path, load_model, save_model
for arch, run in (('unet-rgb', 'unet-rgb-lite-ssim-from-ds1'), ('unet-rgb-nogeom', 'unet-rgb-nogeom-lite')):
    model, _ = load_model(f'$RUNS/{run}/{arch}-lite.safetensors', arch)
    save_model(model, default_weights_path(arch), arch, half=True)
"
"$PY" bench/test_split.py --data "$DS2"
"$PY" bench/test_split.py --data "$DS2" --split val
