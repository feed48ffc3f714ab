#!/usr/bin/env bash
# Installs Stable-Baselines3 into the project's venv ($DDT_TOOLS/venv, made by scripts/setup.sh)
# for ddt.sb3, the Atari A2C runner (shared/python/python/ddt/atari_rl.py), their tests and the outside
# check of the CartPole RL results (shared/python/examples/sb3_cartpole.py). `./ddt test` runs
# it, so those tests run in the test command; `./ddt demo` does not. SB3 pulls in torch; PyPI's
# Linux wheel is the CUDA build (about 5 GB installed: 2.8 GB downloaded). Idempotent: does
# nothing when the pinned versions are there.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
source "$repo/scripts/env.sh"
SB3_VERSION="2.9.2"
TORCH_VERSION="2.15.0"
# SB3's AtariWrapper resizes frames with OpenCV (shared/python/python/ddt/atari_rl.py); 4.12 would
# downgrade numpy.
OPENCV_VERSION="4.14.0.94"
# atari_rl.py caps numpy's BLAS threads with it (--threads).
THREADPOOLCTL_VERSION="3.8.0"
# The RLHF loop's MuJoCo case (python -m ddt.rlhf, Hopper-v5 of gymnasium 1.4; gymnasium's
# MuJoCo environments also import imageio).
MUJOCO_VERSION="3.17.0"
IMAGEIO_VERSION="2.38.2"
# numpy stays at setup.sh's pin: a different numpy makes setup.sh rebuild the venv, and with it
# remove what this script installed.
NUMPY_VERSION="$(sed -n 's/^NUMPY_VERSION="\(.*\)"$/\1/p' "$repo/scripts/setup.sh")"
venv="$DDT_TOOLS/venv"
[ -x "$venv/bin/python" ] || bash "$repo/scripts/setup.sh"
if "$venv/bin/python" -c "
import sys
from importlib.metadata import version
sys.exit(version('stable-baselines3') != '$SB3_VERSION' or version('torch') != '$TORCH_VERSION'
         or version('opencv-python-headless') != '$OPENCV_VERSION'
         or version('threadpoolctl') != '$THREADPOOLCTL_VERSION'
         or version('mujoco') != '$MUJOCO_VERSION' or version('imageio') != '$IMAGEIO_VERSION')" 2>/dev/null; then
  exit 0
fi
echo "setup-sb3: installing stable-baselines3 $SB3_VERSION, torch $TORCH_VERSION, opencv-python-headless $OPENCV_VERSION, threadpoolctl $THREADPOOLCTL_VERSION, mujoco $MUJOCO_VERSION and imageio $IMAGEIO_VERSION into $venv (about 5 GB)" >&2
"$venv/bin/python" -m pip install -q --disable-pip-version-check \
  "stable-baselines3==$SB3_VERSION" "torch==$TORCH_VERSION" \
  "opencv-python-headless==$OPENCV_VERSION" "threadpoolctl==$THREADPOOLCTL_VERSION" \
  "mujoco==$MUJOCO_VERSION" "imageio==$IMAGEIO_VERSION" \
  "numpy==$NUMPY_VERSION" >&2 || {
  echo "setup-sb3: pip install failed; it needs PyPI (or a mirror configured for pip)" >&2
  exit 1
}
