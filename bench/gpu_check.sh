#!/usr/bin/env bash
# The GPU path in one go, on a bare CUDA machine: install the project, run the test suite on
# Mitsuba's cuda_ad_rgb variant, then the benchmarks (views, reprojection, bake, denoise,
# predict, path time, refine when present), all output into one folder. Tests and benchmarks have time
# limits that add up to under 10 minutes; the install before them depends on the network.
#
# Usage: bash bench/gpu_check.sh [OUT_DIR]     (default: runs/gpu_check; run from anywhere)
# Env:   GPU_CHECK_VENV  the virtual environment to create or reuse (default: .venv-gpu)
#        PYTHON          the interpreter that creates it (default: python3)
#        GPU_CHECK_SKIP_INSTALL=1  use GPU_CHECK_VENV as it is (no venv creation, no pip)
# Exits non-zero with one line on stderr when there is no NVIDIA GPU, before installing anything.
set -uo pipefail

# Only shell builtins before the GPU check (it must fail with one line anywhere, even on a bare PATH).
here=${BASH_SOURCE[0]%/*}
[[ "$here" == "${BASH_SOURCE[0]}" ]] && here=.
source "$here/gpu_env.sh"
require_gpu gpu_check
gpu_paths runs/gpu_check "${1:-}"
summary="$out/summary.txt"
: > "$summary"
export MI_PIPELINE_VARIANT=cuda_ad_rgb PYTHONPATH="$repo"
failed=0

# step NAME TIMEOUT_S CMD...: run CMD with a time limit, log to OUT/NAME.log, note rc and seconds.
step() {
  local name=$1 limit=$2
  shift 2
  local t0=$SECONDS
  echo "== $name: $*" | tee -a "$summary"
  timeout "$limit" "$@" > "$out/$name.log" 2>&1
  local rc=$?
  [[ $rc -ne 0 ]] && failed=1
  echo "   rc=$rc after $((SECONDS - t0)) s (log: $name.log)" | tee -a "$summary"
  return 0
}

{
  echo "date: $(date -u +%FT%TZ)"
  echo "commit: $(git rev-parse --short HEAD 2>/dev/null || echo unknown)"
  nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader
} | tee -a "$summary"

# Install: a venv with the project and its test extras (Mitsuba's CUDA variant needs no libLLVM).
if [[ "${GPU_CHECK_SKIP_INSTALL:-0}" != 1 ]]; then
  if [[ ! -x "$py" ]]; then
    step venv 120 "${PYTHON:-python3}" -m venv "$venv"
  fi
  step install 300 bash -c "'$py' -m pip install -q --upgrade pip && '$py' -m pip install -q torch==2.13.0 && '$py' -m pip install -q -e '.[dev]'"
fi
if ! "$py" -c "import drjit as dr, sys; sys.exit(0 if dr.has_backend(dr.JitBackend.CUDA) else 1)" 2>>"$out/install.log"; then
  echo "gpu_check: Dr.Jit finds no CUDA backend (driver or libcuda missing, see $out/install.log)" >&2
  exit 3
fi
"$py" -c "from mi_pipeline import backend; print('variant:', backend.variant())" | tee -a "$summary"

step tests 240 "$py" -m pytest -q -p no:cacheprovider
step bench_views 40 "$py" bench/gbuffers.py --repeats 3
step bench_reproject 40 "$py" bench/reproject.py --runs 5
step bench_bake 50 "$py" bench/bake.py --no-meshlab
step bench_denoise 80 "$py" bench/denoise.py --out "$out/denoise"
step bench_predict 40 "$py" bench/predict.py --device cuda --repeats 3
step bench_pathtime 30 "$py" bench/pathtime.py
if [[ -f bench/refine.py ]]; then
  step bench_refine 80 "$py" bench/refine.py
fi

echo "all output in $out" | tee -a "$summary"
if [[ $failed -ne 0 ]]; then
  echo "gpu_check: some steps failed (rc != 0 in $summary)" >&2
  exit 1
fi
