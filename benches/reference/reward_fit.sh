#!/usr/bin/env bash
# r̂ of both codes on identical labels (docs/fidelity.md, "The reward model on the same labels"):
# the labelled pairs of three pbrl runs, exported with `pbrl prefs export`; each in turn is the
# training set (a round of 10 at a time, in labelling order) and the other two the held-out set;
# QPA's and PEBBLE's reward training, 5 seeds each, in pbrl (`pbrl prefs fit`) and in the
# authors' reward_model.py (reward_fit.py). Then benches/reference/fit_compare.py OUT.
#   benches/reference/reward_fit.sh QPA_CHECKOUT BPREF_CHECKOUT OUT RUN_A RUN_B RUN_C
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
qpa=${1:?checkout of huxiao09/QPA}
bpref=${2:?checkout of rll-research/BPref}
out=${3:?folder for the results}
shift 3
(($# == 3)) || { echo "give three run folders whose labels to use" >&2; exit 2; }
pbrl=${PBRL:-target/release/pbrl}
py="${PBRL_CACHE:-$HOME/.cache/pbrl}/reference-venv/bin/python"
mkdir -p "$out"
labels=()
for i in 0 1 2; do
    run=${*:i+1:1}
    labels+=("$out/labels-$i.jsonl")
    [[ -f ${labels[i]} ]] || "$pbrl" prefs export "$run" --out "${labels[i]}"
done
# The method's settings come from a run of it (its config.toml): pbrl's own fidelity runs.
for algo in qpa pebble; do
    code=$qpa
    [[ $algo == pebble ]] && code=$bpref
    like=$(ls -d results/fidelity/walker-walk/$algo/seed* | head -1)
    for i in 0 1 2; do
        test=()
        for j in 0 1 2; do [[ $j != "$i" ]] && test+=("${labels[j]}"); done
        [[ -f $out/pbrl-$algo-$i.csv ]] || "$pbrl" prefs fit --like "$like" --train "${labels[i]}" \
            --test "${test[@]}" --seeds 5 --out "$out/pbrl-$algo-$i.csv"
        [[ -f $out/ref-$algo-$i.csv ]] || "$py" benches/reference/reward_fit.py --code "$code" \
            --algo $algo --train "${labels[i]}" --test "${test[@]}" --seeds 5 --out "$out/ref-$algo-$i.csv"
    done
done
"$py" benches/reference/fit_compare.py "$out"
