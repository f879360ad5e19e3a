#!/usr/bin/env bash
# The shipped unet-rgb weights, end to end on a 2-core CPU: render the dataset, fine-tune the
# previous default on it, calibrate it on the val split, score it, ship it when it is better
# there. Every step resumes where it stopped (dataset scenes already written are skipped; training continues
# from its last checkpoint), so the script can be re-run after an interruption.
#
# Usage: bash scripts/train_default.sh        (from the repository root, after `make setup`)
# Env:   DS (dataset folder), RUN (training folder), SCENES, VIEWS, RES, SEED, STEPS, MINUTES (training
#        time cap, counted across resumes; the lr decays over it), CROP, LR, METAL_LOSS, HUE, INIT (weights to start
#        from; default: the shipped ones), HEAD_DATA (further dataset folders, space-separated, whose rooms the part
#        heads are fitted on as well; the shipped metal head's: model card), SHIP_TO (where the result goes; default: the shipped
#        weights file). The candidate is always scored against the shipped weights as they were
#        when the script first ran (copied to $RUN/previous/).
set -euo pipefail
PY=${PY:-.venv/bin/python}
DS=${DS:-data/ds-default}
RUN=${RUN:-runs/train-default}
SCENES=${SCENES:-400}
VIEWS=${VIEWS:-6}
RES=${RES:-256}
SEED=${SEED:-6}
STEPS=${STEPS:-7000}
MINUTES=${MINUTES:-90}
CROP=${CROP:-192}
LR=${LR:-1e-4}
METAL_LOSS=${METAL_LOSS:-l1}
HUE=${HUE:-0.5}
WEIGHTS=mi_pipeline/svbrdf/weights/unet-rgb-lite.safetensors
SHIP_TO=${SHIP_TO:-$WEIGHTS}
mkdir -p "$RUN/previous" "$RUN/candidate"
PREVIOUS=$RUN/previous/unet-rgb-lite.safetensors
[ -f "$PREVIOUS" ] || cp "$WEIGHTS" "$PREVIOUS"
INIT=${INIT:-$PREVIOUS}

# 1. Randomized rooms at 256², 6 random views each, denoised 4 spp (the dataset defaults).
"$PY" -m mi_pipeline.cli dataset --out "$DS" --scenes "$SCENES" --views-per-scene "$VIEWS" --res "$RES" "$RES" --seed "$SEED"

# 2. Fine-tune: the paper's loss (basecolor and roughness L1, metallic L1) plus the (1 - SSIM) and
#    edge terms on roughness; 192² crops (highlights need context), half the samples turned to a random
#    hue (image and basecolor alike: colour alone must not tell roughness or metal), channels-last, one loader worker
#    beside the two torch threads. METAL_LOSS=l2 / logmse replace the metallic L1 by its squared
#    error / the per-crop log of it: both found metal, and lost more metallic PSNR on the views
#    without it than they gained (model card).
"$PY" -m mi_pipeline.cli train --data "$DS" --out "$RUN" --arch unet-rgb --preset lite --init "$INIT" --resume \
  --epochs 1000 --max-steps "$STEPS" --max-minutes "$MINUTES" --batch-size 8 --crop "$CROP" --lr "$LR" --lr-schedule cosine \
  --roughness-ssim 1 --roughness-grad 1 --metal-loss "$METAL_LOSS" --hue "$HUE" --channels-last --num-workers 1 \
  --val-every 0 --log-every 25 --checkpoint-every 100 --device cpu

# 3. Calibrate the candidate's roughness and metallic on the val split: the isotonic curve from the
#    network's output to the mean GT value given it, or for the metallic a dead zone (values below
#    tau called 0), whichever raises the split's mean per-view PSNR most; and the part heads, fitted on
#    the train split's parts (and HEAD_DATA's): the metal head (svbrdf/partmetal.py), its threshold picked on the val
#    split and kept only where it raises that split's metallic, and the roughness head
#    (svbrdf/partroughness.py), kept only where it raises that split's roughness; all stored in the weights.
cp "$RUN/unet-rgb-lite.safetensors" "$RUN/candidate/"
# shellcheck disable=SC2086  # HEAD_DATA: one word per folder
"$PY" -m mi_pipeline.cli calibrate --data "$DS" --split val --weights "$RUN/candidate/unet-rgb-lite.safetensors" \
  ${HEAD_DATA:+--head-data $HEAD_DATA} | tee "$RUN/calibrate.txt"

# 4. Score the candidate against the previous default and the baseline on the held-out rooms.
for split in test val; do
  for w in previous candidate; do
    "$PY" bench/test_split.py --data "$DS" --split "$split" --weights-dir "$RUN/$w" --predictors unet-rgb \
      --json "$RUN/test_split-$split-$w.json" | tee "$RUN/test_split-$split-$w.md"
  done
done
"$PY" bench/test_split.py --data "$DS" --split test --predictors baseline oracle | tee "$RUN/test_split-test-others.md"
"$PY" bench/diagnose.py --data "$DS" --split test --weights-dir "$RUN/candidate" --predictors unet-rgb baseline \
  | tee "$RUN/diagnose-candidate.md"
"$PY" bench/diagnose.py --data "$DS" --split test --weights-dir "$RUN/previous" --predictors unet-rgb \
  | tee "$RUN/diagnose-previous.md"

# 5. Ship the candidate as float16 with its curves only where it is at least as good as the previous
#    default on every map of the val split (step 4's figures), on every per-view map of the rooms written
#    as modelling tools export them and on their relit frames (bench/gate.py says why each).
"$PY" bench/gate.py "$RUN" "$SHIP_TO" | tee "$RUN/gate.md"
echo "scores in $RUN/*.md"
