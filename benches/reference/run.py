"""Runs the authors' reference code (QPA's train_QPA.py, B-Pref's train_PEBBLE.py) from a checkout,
unchanged, at a schedule written out for both codes, and logs its evaluations as pbrl does.

    $PBRL_CACHE/reference-venv/bin/python benches/reference/run.py \
        --code /path/to/QPA --algo qpa --seed 0 --out runs/reference/qpa/seed0

What the glue changes, and nothing else:
- imports resolve to shims/ for dmc2gym (a wrapper over PyPI dm_control, see its docstring),
  wandb (no-op) and metaworld (empty task tables);
- torch uses one intra-op thread, as pbrl does by default;
- B-Pref's reward_model.py module-level `device = 'cuda'` is set to 'cpu';
- Workspace.evaluate is wrapped: after each evaluation its mean true return is appended to
  OUT/eval.csv with pbrl's columns (B-Pref's own logger also writes its CSVs, in OUT/exp/...);
- the run is given one step more than the schedule (40 001 for 40 000, 500 001 for 500 000) so
  that the reference, which evaluates only at episode ends with step % eval_frequency == 0
  before the step's update, evaluates at the last step as pbrl does. The extra step changes
  nothing before it. `--schedule paper-cpu` writes out pbrl's paper-cpu preset instead of
  cpu-quick. Each evaluation is appended to eval.csv as it happens, so a run cut short keeps
  its curve so far.
OUT/meta.txt records the code's git revision, the overrides, the CPU and the wall time.
"""

import argparse
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

SHIMS = Path(__file__).resolve().parent / "shims"

# The cpu-quick schedule (pbrl's `--preset cpu-quick` on walker-walk), written out for the
# reference code's hydra keys.
CPU_QUICK = [
    "env=walker_walk",
    "device=cpu",
    "num_seed_steps=1000",
    "num_unsup_steps=9000",
    "num_train_steps=40001",
    "max_feedback=100",
    "reward_batch=10",
    "num_interact=3000",
    "eval_frequency=5000",
    "num_eval_episodes=10",
    "gradient_update=1",
    "activation=tanh",
    "segment=50",
    "agent.params.actor_lr=0.0005",
    "agent.params.critic_lr=0.0005",
    "agent.params.batch_size=256",
    "diag_gaussian_actor.params.hidden_dim=256",
    "double_q_critic.params.hidden_dim=256",
    "teacher_beta=-1",
    "teacher_gamma=1",
    "teacher_eps_mistake=0",
    "teacher_eps_skip=0",
    "teacher_eps_equal=0",
]

# The paper-cpu schedule (pbrl's `--preset paper-cpu` on walker-walk: Table 10's 500k steps, 100
# labels in queries of 10 every 20k steps, evaluation every 10k steps with 10 episodes) with the
# same CPU-sized SAC, written out for the reference code's hydra keys.
PAPER_CPU = [
    kv for kv in CPU_QUICK
    if kv.split("=")[0] not in ("num_train_steps", "num_interact", "eval_frequency")
] + ["num_train_steps=500001", "num_interact=20000", "eval_frequency=10000"]

SCHEDULES = {"cpu-quick": CPU_QUICK, "paper-cpu": PAPER_CPU}

# Each method's own run-script values (QPA run_QPA.sh walker_walk; B-Pref
# scripts/walker_walk/*/oracle/run_PEBBLE.sh with feed_type 1, disagreement).
ALGOS = {
    "qpa": (
        "train_QPA.py",
        [
            "reward_update=2000",
            "max_reward_buffer_size=10",
            "data_aug_ratio=20",
            "ensemble_size=1",
            "explore=false",
            "her_ratio=0.5",
            "wandb=false",
        ],
    ),
    "pebble": (
        "train_PEBBLE.py",
        [
            "reward_update=50",
            "feed_type=1",
            "ensemble_size=3",
            "large_batch=10",
            "log_save_tb=false",
            "save_video=false",
        ],
    ),
}


def git_revision(code: Path) -> str:
    try:
        out = subprocess.run(
            ["git", "-C", str(code), "rev-parse", "HEAD"], capture_output=True, text=True
        )
        return out.stdout.strip() or "unknown"
    except OSError:
        return "unknown"


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--code", required=True, type=Path, help="checkout of huxiao09/QPA or rll-research/BPref")
    p.add_argument("--algo", required=True, choices=sorted(ALGOS))
    p.add_argument("--seed", required=True, type=int)
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--schedule", choices=sorted(SCHEDULES), default="cpu-quick",
                   help="pbrl's preset written out for the reference (default cpu-quick)")
    p.add_argument("overrides", nargs="*", help="more hydra key=value settings, applied last")
    a = p.parse_args()

    script, own = ALGOS[a.algo]
    code = a.code.resolve()
    train_path = code / script
    if not train_path.exists():
        sys.exit(f"{train_path} does not exist: --code must be a checkout of the {a.algo} repository")
    out = a.out.resolve()
    if (out / "eval.csv").exists():
        sys.exit(f"{out} already holds a run; pick another --out")
    out.mkdir(parents=True, exist_ok=True)
    overrides = SCHEDULES[a.schedule] + own + [f"seed={a.seed}"] + a.overrides

    import torch

    torch.set_num_threads(1)
    sys.path[:0] = [str(code), str(SHIMS)]
    os.chdir(out)  # hydra makes its run folder (exp/...) under here
    import importlib

    module = importlib.import_module(script[:-3])
    # B-Pref's reward_model.py puts its tensors on a module-level `device = 'cuda'`; this
    # machine has no GPU, so that global is pointed at the CPU (nothing else in it changes).
    reward_model = sys.modules.get("reward_model")
    if getattr(reward_model, "device", None) == "cuda":
        reward_model.device = "cpu"

    eval_csv = out / "eval.csv"
    eval_csv.write_text("episode,episode_reward,true_episode_reward,step\n")
    evaluate = module.Workspace.evaluate

    def logged_evaluate(self, *args, **kwargs):
        seen = {}
        logger = getattr(self, "logger", None)
        if logger is not None:  # B-Pref logs the evaluation instead of returning it
            log = logger.log

            def capture(key, value, step, *la, **lk):
                seen[key] = float(value)
                return log(key, value, step, *la, **lk)

            logger.log = capture
        try:
            result = evaluate(self, *args, **kwargs)
        finally:
            if logger is not None:
                logger.log = log
        if isinstance(result, tuple):  # QPA: (true return, learned return, success)
            true_ret, ret = float(result[0]), float(result[1])
        else:
            true_ret = seen["eval/true_episode_reward"]
            ret = seen.get("eval/episode_reward", float("nan"))
        with eval_csv.open("a") as f:
            f.write(f"{self.step // 1000},{ret},{true_ret},{self.step}\n")
        return result

    module.Workspace.evaluate = logged_evaluate
    sys.argv = [str(train_path)] + overrides
    started = time.time()
    meta = (
        f"code = {code}\nrevision = {git_revision(code)}\nalgo = {a.algo}\nseed = {a.seed}\n"
        f"cpu = {cpu_model()}\ntorch_threads = 1\n"
    )
    # Written again at the end with the wall time; a run that is cut keeps this one, whose
    # started_unix and eval.csv's last row say how far it got.
    (out / "meta.txt").write_text(
        meta + f"started_unix = {started:.0f}\nwall_s = unfinished\noverrides = {' '.join(overrides)}\n"
    )
    # hydra 0.11 finds config_path next to the file of the frame that calls main(): run that
    # call as if from the reference script itself.
    exec(compile("main()", str(train_path), "exec"), {"__file__": str(train_path), "__name__": "__main__", "main": module.main})
    wall = time.time() - started
    (out / "meta.txt").write_text(meta + f"wall_s = {wall:.1f}\noverrides = {' '.join(overrides)}\n")
    print(f"wall time {wall:.1f} s; evaluations in {eval_csv}")


if __name__ == "__main__":
    main()
