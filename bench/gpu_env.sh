# Sourced by bench/gpu_check.sh and scripts/train_gpu.sh.
# require_gpu NAME: exit 2 with one line on stderr when there is no NVIDIA GPU; only shell
#   builtins and nvidia-smi run, so it fails fast anywhere, before anything is installed.
# gpu_paths DEFAULT_OUT [OUT]: cd to the repository and set repo, out (created; relative to the
#   repository), venv ($GPU_CHECK_VENV, default .venv-gpu) and py.
require_gpu() {
  if ! command -v nvidia-smi >/dev/null 2>&1; then
    echo "$1: no NVIDIA GPU here (nvidia-smi not found); run this on a CUDA machine" >&2
    exit 2
  fi
  if ! gpus=$(nvidia-smi -L 2>/dev/null) || [[ "$gpus" != *GPU* ]]; then
    echo "$1: no NVIDIA GPU here (nvidia-smi lists none); run this on a CUDA machine" >&2
    exit 2
  fi
}

gpu_paths() {
  repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
  cd "$repo"
  out=$(mkdir -p "${2:-$1}" && cd "${2:-$1}" && pwd)
  venv=${GPU_CHECK_VENV:-.venv-gpu}
  py="$venv/bin/python"
}
