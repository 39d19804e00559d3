"""The reward-ensemble step pbrl times in `pbrl bench reward-update`, written in PyTorch as B-Pref
writes it (reward_model.py: 3 separate 3x256 LeakyReLU/tanh MLPs, one Adam over all of them,
Bradley-Terry cross-entropy per member on its own minibatch, losses summed, one backward).

usage: reward_update.py PAIRS SEGMENT THREADS ITERS OBS ACT   prints JSON {"median_ms": ...}
"""
import json
import sys
import time

import torch
from torch import nn


def member(d):
    return nn.Sequential(nn.Linear(d, 256), nn.LeakyReLU(), nn.Linear(256, 256), nn.LeakyReLU(),
                         nn.Linear(256, 256), nn.LeakyReLU(), nn.Linear(256, 1), nn.Tanh())


def main():
    pairs, seg, threads, iters, obs, act = map(int, sys.argv[1:7])
    torch.set_num_threads(threads)
    torch.manual_seed(0)
    d = obs + act
    members = [member(d) for _ in range(3)]
    opt = torch.optim.Adam([p for m in members for p in m.parameters()], lr=3e-4)
    n = 1000
    data1, data2 = torch.randn(n, seg, d), torch.randn(n, seg, d)
    labels = torch.randint(0, 2, (n,))
    ce = nn.CrossEntropyLoss()

    def step():
        loss = 0.0
        for m in members:
            idx = torch.randint(0, n, (pairs,))
            r1 = m(data1[idx]).sum(axis=1)
            r2 = m(data2[idx]).sum(axis=1)
            loss = loss + ce(torch.cat([r1, r2], axis=-1), labels[idx])
        opt.zero_grad()
        loss.backward()
        opt.step()

    for _ in range(3):
        step()
    ms = []
    for _ in range(iters):
        t0 = time.perf_counter()
        step()
        ms.append(1000 * (time.perf_counter() - t0))
    json.dump({"median_ms": sorted(ms)[len(ms) // 2], "ms": ms}, sys.stdout)


if __name__ == "__main__":
    main()
