"""The same SAC update pbrl times in `pbrl bench sac-update`, written in PyTorch the way B-Pref
writes it (agent/sac.py: critic, then actor and temperature, then the target critic every 2nd
update), for the ratio. Twin critics are two separate MLPs, as in B-Pref.

usage: sac_update.py HIDDEN BATCH THREADS ITERS OBS ACT    prints JSON {"median_ms": ..., "ms": [...]}
"""
import json
import math
import sys
import time

import torch
import torch.nn.functional as F
from torch import nn


def mlp(i, h, o, depth):
    layers = [nn.Linear(i, h), nn.ReLU()]
    for _ in range(depth - 1):
        layers += [nn.Linear(h, h), nn.ReLU()]
    layers.append(nn.Linear(h, o))
    net = nn.Sequential(*layers)
    for m in net:
        if isinstance(m, nn.Linear):
            nn.init.orthogonal_(m.weight.data)
            m.bias.data.fill_(0.0)
    return net


def main():
    hidden, batch, threads, iters, obs_dim, act_dim = map(int, sys.argv[1:7])
    torch.set_num_threads(threads)
    torch.manual_seed(0)
    depth = 2
    actor = mlp(obs_dim, hidden, 2 * act_dim, depth)
    q1, q2 = mlp(obs_dim + act_dim, hidden, 1, depth), mlp(obs_dim + act_dim, hidden, 1, depth)
    t1, t2 = mlp(obs_dim + act_dim, hidden, 1, depth), mlp(obs_dim + act_dim, hidden, 1, depth)
    t1.load_state_dict(q1.state_dict()), t2.load_state_dict(q2.state_dict())
    log_alpha = torch.tensor(math.log(0.1), requires_grad=True)
    actor_opt = torch.optim.Adam(actor.parameters(), lr=1e-4, betas=(0.9, 0.999))
    critic_opt = torch.optim.Adam(list(q1.parameters()) + list(q2.parameters()), lr=1e-4, betas=(0.9, 0.999))
    alpha_opt = torch.optim.Adam([log_alpha], lr=1e-4, betas=(0.9, 0.999))
    target_entropy = -act_dim

    n = 10_000
    data = [torch.randn(n, obs_dim), torch.rand(n, act_dim) * 2 - 1, torch.randn(n, 1), torch.randn(n, obs_dim), torch.ones(n, 1)]

    def sample(obs):
        mu, log_std = actor(obs).chunk(2, dim=-1)
        log_std = -5 + 0.5 * (2 - -5) * (torch.tanh(log_std) + 1)
        std = log_std.exp()
        eps = torch.randn_like(mu)
        u = mu + std * eps
        log_prob = (-0.5 * eps.pow(2) - log_std - 0.5 * math.log(2 * math.pi)).sum(-1, keepdim=True)
        log_prob = log_prob - (2 * (math.log(2) - u - F.softplus(-2 * u))).sum(-1, keepdim=True)
        return torch.tanh(u), log_prob

    def update(step):
        idx = torch.randint(0, n, (batch,))
        obs, action, reward, next_obs, not_done = (d[idx] for d in data)
        alpha = log_alpha.exp().detach()
        with torch.no_grad():
            next_action, log_prob = sample(next_obs)
            x = torch.cat([next_obs, next_action], 1)
            target_q = reward + not_done * 0.99 * (torch.min(t1(x), t2(x)) - alpha * log_prob)
        x = torch.cat([obs, action], 1)
        critic_loss = F.mse_loss(q1(x), target_q) + F.mse_loss(q2(x), target_q)
        critic_opt.zero_grad()
        critic_loss.backward()
        critic_opt.step()
        a, log_prob = sample(obs)
        x = torch.cat([obs, a], 1)
        actor_loss = (alpha * log_prob - torch.min(q1(x), q2(x))).mean()
        actor_opt.zero_grad()
        actor_loss.backward()
        actor_opt.step()
        alpha_loss = (log_alpha.exp() * (-log_prob - target_entropy).detach()).mean()
        alpha_opt.zero_grad()
        alpha_loss.backward()
        alpha_opt.step()
        if step % 2 == 0:
            with torch.no_grad():
                for net, tgt in ((q1, t1), (q2, t2)):
                    for p, tp in zip(net.parameters(), tgt.parameters()):
                        tp.data.lerp_(p.data, 0.005)
        return critic_loss.item()

    for s in range(5):
        update(s)
    ms = []
    for s in range(iters):
        t0 = time.perf_counter()
        update(s)
        ms.append(1000 * (time.perf_counter() - t0))
    json.dump({"median_ms": sorted(ms)[len(ms) // 2], "ms": ms}, sys.stdout)


if __name__ == "__main__":
    main()
