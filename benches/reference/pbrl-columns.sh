#!/usr/bin/env bash
# The pbrl column of docs/fidelity.md: the resolved settings (`pbrl train --print-config`, the
# run's config.toml without running) of each method on walker-walk, cheetah-run,
# quadruped-walk and door-open at the `paper` preset (add e.g. `--preset cpu-quick` to see a CPU
# preset). Usage: benches/reference/pbrl-columns.sh [extra pbrl train arguments]
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
pbrl=${PBRL:-target/release/pbrl}
keys='^(steps|seed_steps|unsup_steps|eval_every|eval_episodes|knn_k|replay_capacity)
|^sac\.(hidden|depth|batch|actor_lr|critic_lr|alpha_lr|init_temperature|gamma|tau|target_every|actor_every|log_std_min|log_std_max)
|^feedback\.(max_feedback|query_every|batch|segment|candidate_episodes|method|reward_epochs|accuracy_stop|reset_updates)
|^reward\.(members|hidden|depth|lr|batch)
|^qpa\.(policy_aligned|hybrid_replay|augment|episodes|omega|tau|crop_min|crop_max|accuracy_stop|reward_update)
|^ppe\.|^surf\.|^rune\.|^teacher\.(beta|gamma|eps_)'
keys=$(tr -d '\n' <<<"$keys")
flatten() {  # TOML → dotted key = value lines
    awk '/^\[/{gsub(/[\[\]]/,""); sec=$0"."; next} /=/{sub(/ = /,"="); print sec $0}' | sed 's/^\.//'
}
for algo in sac pebble surf rune qpa ppe; do
    for task in walker-walk cheetah-run quadruped-walk door-open; do
        echo "## $algo $task"
        "$pbrl" train --task "$task" --algo "$algo" --teacher oracle --print-config "$@" \
            | flatten | grep -E "$keys" | tr '\n' ' '
        echo
    done
done
