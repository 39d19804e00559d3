#!/usr/bin/env bash
# The side-by-side runs of docs/fidelity.md, one reference run at a time (QPA and PEBBLE
# interleaved, seeds 0-2) beside pbrl's sweep (docs/fidelity/sweep.toml, one job): two
# processes on the two cores. Runs already kept in results/ are skipped, so running it again
# continues where the last one stopped. After each finished run: scripts/keep-runs, commit.
#   benches/reference/queue.sh QPA_CHECKOUT BPREF_CHECKOUT
# SEEDS and ALGOS choose other runs, e.g. more QPA seeds:
#   SEEDS="3 4" ALGOS=qpa benches/reference/queue.sh QPA_CHECKOUT BPREF_CHECKOUT
set -uo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
qpa=${1:?checkout of huxiao09/QPA}
bpref=${2:?checkout of rll-research/BPref}
py="${PBRL_CACHE:-$HOME/.cache/pbrl}/reference-venv/bin/python"
mkdir -p runs/reference
# A reference run is finished once run.py wrote its wall time into meta.txt.
finished() { grep -qs '^wall_s = [0-9]' "$1/meta.txt"; }
for seed in ${SEEDS:-0 1 2}; do
    for algo in ${ALGOS:-qpa pebble}; do
        code=$qpa
        [[ $algo == pebble ]] && code=$bpref
        out=runs/reference/walker-walk/$algo/seed$seed
        finished results/reference/walker-walk/$algo/seed$seed || finished "$out" && continue
        rm -rf "$out"
        echo "$(date +%T) start $algo seed $seed" >> runs/reference/queue.log
        "$py" benches/reference/run.py --code "$code" --algo $algo --seed $seed --out "$out" \
            > "runs/reference/$algo-$seed.log" 2>&1
        echo "$(date +%T) end $algo seed $seed rc=$?" >> runs/reference/queue.log
    done
done
