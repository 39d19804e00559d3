#!/usr/bin/env bash
# Makes the venv that runs the authors' reference code (QPA, B-Pref) for side-by-side
# measurements: $PBRL_CACHE/reference-venv, layered on the setup venv (torch 2.11, dm_control
# 1.0.50, MuJoCo 3.17) through a .pth file, plus what the reference code imports. A measurement
# tool, not part of the tests. Run scripts/setup first.
set -euo pipefail
cache="${PBRL_CACHE:-$HOME/.cache/pbrl}"
base="$cache/venv"
venv="$cache/reference-venv"
[[ -x "$base/bin/python" ]] || { echo "no setup venv at $base: run scripts/setup first" >&2; exit 1; }
if [[ ! -x "$venv/bin/python" ]]; then
    "$base/bin/python" -m venv "$venv"
fi
site() { "$1/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])'; }
site "$base" > "$(site "$venv")/pbrl-setup-venv.pth"
# hydra-core 0.11.3 + omegaconf 1.4.1 are the versions the reference configs are written for
# (they run on Python 3.11); gym only for its TimeLimit/Box imports; tensorboard because
# B-Pref's logger imports SummaryWriter; matplotlib for compare.py's plots.
"$venv/bin/pip" install --quiet hydra-core==0.11.3 omegaconf==1.4.1 gym==0.26.2 \
    termcolor scipy scikit-image tqdm tensorboard matplotlib
"$venv/bin/python" -c 'import hydra, gym, dm_control, torch, scipy, skimage; print("reference venv ready:", torch.__version__)'
