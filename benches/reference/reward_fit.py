"""The authors' reward model (QPA's or B-Pref's reward_model.py, unchanged) trained on given
labelled pairs, a round at a time, as their training scripts train it after each query; prints
per round the steps taken and the accuracy on held-out pairs. pbrl's side of the same
measurement is `pbrl prefs fit`; both read the JSONL that `pbrl prefs export` writes.

    $PBRL_CACHE/reference-venv/bin/python benches/reference/reward_fit.py \
        --code /path/to/QPA --algo qpa --train a.jsonl --test b.jsonl c.jsonl --seeds 10

The settings are run.py's (the schedule and each method's run-script values):
- qpa (train_QPA.py learn_reward on DMC): `train_reward_iter(ceil(reward_update * labelled /
  128))`, which stops once the accuracy over all crops so far reaches 0.98;
- pebble (train_PEBBLE.py learn_reward): up to `reward_update` calls of `train_reward()` (one
  pass each), stopping once the mean accuracy of a pass exceeds 0.97.
Steps are counted as calls of the reward optimiser's `step`. Accuracy on held-out pairs is,
per member, the share of decided pairs whose preferred segment the member's r̂ sums higher
(ties count for the first segment, as `torch.max` picks), averaged over members.
"""

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from run import ALGOS, CPU_QUICK  # noqa: E402


def settings(algo: str) -> dict:
    return dict(kv.split("=", 1) for kv in CPU_QUICK + ALGOS[algo][1])


def read_pairs(path: Path):
    """(first [N, T, obs+act], second [N, T, obs+act], label [N]: 0 first, 1 second, -1 equal,
    (obs_dim, act_dim))."""
    firsts, seconds, labels, dims = [], [], [], None
    code = {"First": 0, "Second": 1, "Equal": -1}
    for i, line in enumerate(path.read_text().splitlines()):
        if not line.strip():
            continue
        p = json.loads(line)
        for seg, out in ((p["first"], firsts), (p["second"], seconds)):
            dims = dims or (seg["obs_dim"], seg["act_dim"])
            if (seg["obs_dim"], seg["act_dim"]) != dims:
                sys.exit(f"{path} line {i + 1}: segment of obs {seg['obs_dim']} + act {seg['act_dim']}, not {dims}")
            o = np.asarray(seg["obs"], dtype=np.float32).reshape(-1, seg["obs_dim"])
            a = np.asarray(seg["act"], dtype=np.float32).reshape(-1, seg["act_dim"])
            out.append(np.concatenate([o, a], axis=-1))
        if p["label"] not in code:
            sys.exit(f"{path} line {i + 1}: label {p['label']!r} is not First, Second or Equal")
        labels.append(code[p["label"]])
    if not labels:
        sys.exit(f"{path} holds no pairs; write one with `pbrl prefs export RUN --out FILE.jsonl`")
    return np.stack(firsts), np.stack(seconds), np.asarray(labels), dims


def held_out_accuracy(model, torch, first, second, label) -> float:
    keep = label >= 0
    first, second, label = first[keep], second[keep], label[keep]
    accs = []
    with torch.no_grad():
        for m in range(model.de):
            r1 = model.r_hat_member(first, member=m).sum(axis=1)
            r2 = model.r_hat_member(second, member=m).sum(axis=1)
            _, predicted = torch.max(torch.cat([r1, r2], axis=-1), 1)
            accs.append((predicted.numpy() == label).mean())
    return float(np.mean(accs))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--code", required=True, type=Path, help="checkout of huxiao09/QPA or rll-research/BPref")
    p.add_argument("--algo", required=True, choices=sorted(ALGOS))
    p.add_argument("--train", required=True, type=Path)
    p.add_argument("--test", required=True, type=Path, nargs="+")
    p.add_argument("--round", type=int, default=None, help="pairs per round (default: reward_batch)")
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--out", type=Path, help="also write the rows as CSV")
    a = p.parse_args()

    s = settings(a.algo)
    round_size = a.round or int(s["reward_batch"])
    if round_size < 1 or a.seeds < 1:
        sys.exit(f"--round and --seeds must be at least 1 (got {round_size} and {a.seeds})")
    code = a.code.resolve()
    if not (code / "reward_model.py").exists():
        sys.exit(f"{code} has no reward_model.py: --code must be a checkout of the {a.algo} repository")

    import torch

    torch.set_num_threads(1)
    sys.path.insert(0, str(code))
    import reward_model

    if getattr(reward_model, "device", None) == "cuda":  # B-Pref's module-level device
        reward_model.device = "cpu"

    f1, f2, fl, (obs_dim, act_dim) = read_pairs(a.train)
    tests = [read_pairs(t) for t in a.test]
    if any(t[3] != (obs_dim, act_dim) for t in tests):
        sys.exit("--test pairs differ in shape from --train; give pairs of one task")
    t1 = np.concatenate([t[0] for t in tests])
    t2 = np.concatenate([t[1] for t in tests])
    tl = np.concatenate([t[2] for t in tests])
    n, seg, dim = f1.shape
    ensemble = int(s["ensemble_size"])
    print(
        f"reference reward_fit: {a.algo} ({code.name}, members {ensemble}), {n} training pairs "
        f"in rounds of {round_size}, {int((tl >= 0).sum())} held-out pairs, {a.seeds} seed(s)"
    )
    rows = ["seed,labelled,steps,train_accuracy,test_accuracy"]
    by_round = {}
    for seed in range(a.seeds):
        torch.manual_seed(seed)
        np.random.seed(seed)
        kwargs = dict(
            ensemble_size=ensemble,
            size_segment=seg,
            activation=s["activation"],
            lr=3e-4,
            mb_size=round_size,
            large_batch=int(s.get("large_batch", 1)),
            capacity=2 * n + 10,
        )
        if a.algo == "qpa":
            model = reward_model.RewardModel(
                obs_dim, act_dim, device="cpu", data_aug_ratio=int(s["data_aug_ratio"]), **kwargs
            )
        else:
            model = reward_model.RewardModel(obs_dim, act_dim, **kwargs)
        steps = [0]
        step = model.opt.step

        def counted(*args, _step=step, **kw):
            steps[0] += 1
            return _step(*args, **kw)

        model.opt.step = counted
        for k, start in enumerate(range(0, n, round_size)):
            end = min(start + round_size, n)
            model.put_queries(f1[start:end], f2[start:end], fl[start:end, None].astype(np.float32))
            before = steps[0]
            if a.algo == "qpa":
                iters = int(math.ceil(int(s["reward_update"]) * end / model.train_batch_size))
                acc, _ = model.train_reward_iter(iters)
                train_acc = float(np.mean(acc))
            else:
                for _ in range(int(s["reward_update"])):
                    train_acc = float(np.mean(model.train_reward()))
                    if train_acc > 0.97:
                        break
            test_acc = held_out_accuracy(model, torch, t1, t2, tl)
            rows.append(f"{seed},{end},{steps[0] - before},{train_acc:.4f},{test_acc:.4f}")
            by_round.setdefault(k, []).append((steps[0] - before, test_acc))
    print("labelled  steps (mean ± std over seeds)  held-out accuracy (mean ± std)")
    for k, vals in sorted(by_round.items()):
        st = np.array([v[0] for v in vals], dtype=float)
        ac = np.array([v[1] for v in vals])
        print(f"{min((k + 1) * round_size, n):>8}  {st.mean():>8.1f} ± {st.std():<8.1f}  {ac.mean():.4f} ± {ac.std():.4f}")
    text = "\n".join(rows) + "\n"
    if a.out:
        a.out.write_text(text)
        print(f"rows in {a.out}")
    else:
        print(text, end="")


if __name__ == "__main__":
    main()
