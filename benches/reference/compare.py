"""pbrl against the authors' code on the same schedule: per seed and mean ± std of the final
evaluation return, Welch's t-test on the finals and over all evaluations, and one plot per method
with both codes' mean ± std curves.

    $PBRL_CACHE/reference-venv/bin/python benches/reference/compare.py \
        --pbrl results/fidelity/walker-walk --reference results/reference/walker-walk \
        --algos qpa pebble --img docs/img

Each method folder holds seed*/eval.csv with pbrl's columns (`step`, `true_episode_reward`).
"Over all evaluations" pools every evaluation from 5k steps to the final one, of every seed, as one
sample per code (evaluations of one seed are not independent, so read it as a description, not a test).
Beside each test on the finals: the smallest difference of means it would detect at 80 % power
with these seed counts and spreads (a p above 0.05 says no more than that no difference of that
size is there).
"""

import argparse
import csv
import math
from pathlib import Path

import numpy as np
from scipy import stats


def curves(folder: Path) -> dict:
    """{seed name: {step: true return}} of every seed*/eval.csv under folder."""
    out = {}
    def seed_number(f: Path):
        tail = f.parent.name[len("seed"):]
        return (0, int(tail), "") if tail.isdigit() else (1, 0, tail)

    for f in sorted(folder.glob("seed*/eval.csv"), key=seed_number):
        with f.open() as fh:
            rows = list(csv.DictReader(fh))
        if rows:
            out[f.parent.name] = {int(r["step"]): float(r["true_episode_reward"]) for r in rows}
    return out


def welch(a, b) -> float:
    if len(a) < 2 or len(b) < 2:
        return math.nan
    return float(stats.ttest_ind(a, b, equal_var=False).pvalue)


def detectable(a, b, power=0.8, alpha=0.05) -> float:
    """The smallest true difference of means that Welch's two-sided test at `alpha` finds with
    probability `power`, given these samples' sizes and spreads: (t_{1−α/2} + t_power) · SE on
    the Welch–Satterthwaite degrees of freedom. NaN below 2 values a side."""
    if len(a) < 2 or len(b) < 2:
        return math.nan
    va, vb = np.var(a, ddof=1) / len(a), np.var(b, ddof=1) / len(b)
    df = (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))
    return float((stats.t.ppf(1 - alpha / 2, df) + stats.t.ppf(power, df)) * math.sqrt(va + vb))


def mean_std(x) -> str:
    if not x:
        return "-"
    sd = np.std(x, ddof=1) if len(x) > 1 else math.nan
    return f"{np.mean(x):.1f} ± {sd:.1f}"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--pbrl", type=Path, required=True)
    p.add_argument("--reference", type=Path, required=True)
    p.add_argument("--algos", nargs="+", default=["qpa", "pebble"])
    p.add_argument("--img", type=Path, help="write STEM-ALGO.png and .svg here")
    p.add_argument("--final", type=int, default=40000, help="the step whose return is the final one")
    p.add_argument("--schedule", default="cpu-quick", help="the schedule's name, for the plot's title")
    p.add_argument("--stem", default="fidelity", help="image files are STEM-ALGO.png and .svg")
    p.add_argument("--feedback-end", type=int, help="draw a dashed line where the feedback is spent")
    a = p.parse_args()
    for algo in a.algos:
        codes = {"pbrl": curves(a.pbrl / algo), "reference": curves(a.reference / algo)}
        print(f"## {algo}")
        finals = {}
        for name, runs in codes.items():
            done = {s: c[a.final] for s, c in runs.items() if a.final in c}
            finals[name] = list(done.values())
            per_seed = ", ".join(f"{s} {v:.1f}" for s, v in done.items()) or "none finished"
            print(f"{name:9s} final at {a.final}: {mean_std(finals[name])} (n={len(done)}): {per_seed}")
        print(
            f"Welch p on the finals: {welch(finals['pbrl'], finals['reference']):.3f}; the smallest "
            f"difference of means it detects at 80 % power: {detectable(finals['pbrl'], finals['reference']):.1f}"
        )
        pooled = {
            name: [v for c in runs.values() for s, v in c.items() if 5000 <= s <= a.final]
            for name, runs in codes.items()
        }
        print(
            f"over all evaluations: pbrl {mean_std(pooled['pbrl'])}, reference "
            f"{mean_std(pooled['reference'])}, Welch p {welch(pooled['pbrl'], pooled['reference']):.3f}"
        )
        if a.img:
            import matplotlib

            matplotlib.use("Agg")
            import matplotlib.pyplot as plt

            fig, ax = plt.subplots(figsize=(6, 3.6))
            for (name, runs), colour in zip(codes.items(), ["#0072B2", "#E69F00"]):
                steps = sorted({s for c in runs.values() for s in c})
                if not steps:
                    continue
                m = [np.mean([c[s] for c in runs.values() if s in c]) for s in steps]
                sd = [
                    np.std([c[s] for c in runs.values() if s in c], ddof=1)
                    if sum(s in c for c in runs.values()) > 1
                    else 0.0
                    for s in steps
                ]
                label = f"{name} ({len(runs)} seed{'s' if len(runs) != 1 else ''})"
                ax.plot(steps, m, color=colour, label=label)
                ax.fill_between(steps, np.subtract(m, sd), np.add(m, sd), color=colour, alpha=0.2)
            ax.set_xlabel("environment steps")
            ax.set_ylabel("true return (evaluation)")
            if a.feedback_end:
                ax.axvline(a.feedback_end, color="grey", linestyle="--", linewidth=1,
                           label="all feedback spent")
            ax.set_title(f"{algo} on walker-walk, {a.schedule}: pbrl and the authors' code")
            ax.xaxis.set_major_formatter(
                matplotlib.ticker.FuncFormatter(lambda x, _: f"{int(x / 1000)}k")
            )
            ax.grid(alpha=0.3)
            ax.legend()
            fig.tight_layout()
            a.img.mkdir(parents=True, exist_ok=True)
            for ext in ("png", "svg"):
                fig.savefig(a.img / f"{a.stem}-{algo}.{ext}", dpi=120)
            plt.close(fig)


if __name__ == "__main__":
    main()
