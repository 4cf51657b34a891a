"""PyTorch CPU reference for `rl-bench`: the same SAC update (CleanRL's
sac_continuous_action.py structure: twin critics + targets, tanh-Gaussian
actor with log_std clamped to [-20, 2], auto-tuned alpha) and one PPO epoch
(128x128 tanh policy and value, minibatch 128, clipped surrogate), timed on
random data. Prints one JSON object on stdout.

Usage: python sac_torch.py --threads 1 --batches 64,128,256 --seconds 3
"""

import argparse
import json
import math
import time

import torch
import torch.nn as nn
import torch.nn.functional as F

OBS, ACT = 39, 4


def mlp(i, o, hidden, act=nn.ReLU):
    layers, d = [], i
    for h in hidden:
        layers += [nn.Linear(d, h), act()]
        d = h
    layers.append(nn.Linear(d, o))
    return nn.Sequential(*layers)


class Actor(nn.Module):
    def __init__(self, hidden):
        super().__init__()
        self.trunk = mlp(OBS, 2 * ACT, hidden)

    def get_action(self, x):
        out = self.trunk(x)
        mean, log_std = out[:, :ACT], out[:, ACT:].clamp(-20, 2)
        std = log_std.exp()
        normal = torch.distributions.Normal(mean, std)
        u = normal.rsample()
        a = torch.tanh(u)
        log_prob = normal.log_prob(u) - 2 * (math.log(2) - u - F.softplus(-2 * u))
        return a, log_prob.sum(1, keepdim=True), torch.tanh(mean)


class Q(nn.Module):
    def __init__(self, hidden):
        super().__init__()
        self.net = mlp(OBS + ACT, 1, hidden)

    def forward(self, x, a):
        return self.net(torch.cat([x, a], 1))


def bench_sac(batch, hidden, seconds, n_buf=10_000):
    actor, qf1, qf2 = Actor(hidden), Q(hidden), Q(hidden)
    qf1_t, qf2_t = Q(hidden), Q(hidden)
    qf1_t.load_state_dict(qf1.state_dict())
    qf2_t.load_state_dict(qf2.state_dict())
    q_opt = torch.optim.Adam(list(qf1.parameters()) + list(qf2.parameters()), lr=3e-4)
    a_opt = torch.optim.Adam(actor.parameters(), lr=3e-4)
    log_alpha = torch.zeros(1, requires_grad=True)
    al_opt = torch.optim.Adam([log_alpha], lr=3e-4)
    target_entropy, gamma, tau = -4.0, 0.99, 5e-3
    obs_b = torch.randn(n_buf, OBS)
    act_b = torch.rand(n_buf, ACT) * 2 - 1
    rew_b = torch.randn(n_buf, 1)
    nobs_b = torch.randn(n_buf, OBS)
    done_b = torch.zeros(n_buf, 1)

    def update():
        idx = torch.randint(0, n_buf, (batch,))
        o, a, r, no, d = obs_b[idx], act_b[idx], rew_b[idx], nobs_b[idx], done_b[idx]
        alpha = log_alpha.exp().item()
        with torch.no_grad():
            na, nlp, _ = actor.get_action(no)
            tq = torch.min(qf1_t(no, na), qf2_t(no, na)) - alpha * nlp
            y = r + (1 - d) * gamma * tq
        q1, q2 = qf1(o, a), qf2(o, a)
        qf_loss = F.mse_loss(q1, y) + F.mse_loss(q2, y)
        q_opt.zero_grad()
        qf_loss.backward()
        q_opt.step()
        pi, lp, _ = actor.get_action(o)
        actor_loss = (alpha * lp - torch.min(qf1(o, pi), qf2(o, pi))).mean()
        a_opt.zero_grad()
        actor_loss.backward()
        a_opt.step()
        alpha_loss = (-log_alpha * (lp.detach() + target_entropy)).mean()
        al_opt.zero_grad()
        alpha_loss.backward()
        al_opt.step()
        with torch.no_grad():
            for net, tgt in ((qf1, qf1_t), (qf2, qf2_t)):
                for p, tp in zip(net.parameters(), tgt.parameters()):
                    tp.mul_(1 - tau).add_(tau * p)

    for _ in range(20):
        update()
    # Best 1-second window, as rl-bench measures its side.
    best, t0 = 0.0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        n, w = 0, time.perf_counter()
        while time.perf_counter() - w < 1.0:
            update()
            n += 1
        best = max(best, n / (time.perf_counter() - w))
    return best


def bench_actor_b1(hidden, iters=20_000):
    actor = Actor(hidden)
    x = torch.randn(1, OBS)
    with torch.no_grad():
        for _ in range(200):
            actor.trunk(x)
        t0 = time.perf_counter()
        for _ in range(iters):
            torch.tanh(actor.trunk(x)[:, :ACT])
    return (time.perf_counter() - t0) / iters * 1e6  # mean over iters


def bench_ppo_epoch(n=15_000, mb=128, hidden=(128, 128)):
    pi = mlp(OBS, ACT, hidden, nn.Tanh)
    vf = mlp(OBS, 1, hidden, nn.Tanh)
    log_std = nn.Parameter(torch.zeros(ACT))
    p_opt = torch.optim.Adam(list(pi.parameters()) + [log_std], lr=5e-4)
    v_opt = torch.optim.Adam(vf.parameters(), lr=5e-4)
    obs, act = torch.randn(n, OBS), torch.randn(n, ACT)
    old_lp, adv, ret = torch.randn(n) - 5, torch.randn(n), torch.randn(n)

    def epoch():
        perm = torch.randperm(n)
        for s in range(0, n, mb):
            i = perm[s:s + mb]
            o, a = obs[i], act[i]
            ad = adv[i]
            ad = (ad - ad.mean()) / (ad.std() + 1e-8)
            lp = torch.distributions.Normal(pi(o), log_std.exp()).log_prob(a).sum(1)
            ratio = (lp - old_lp[i]).exp()
            pg = torch.max(-ad * ratio, -ad * ratio.clamp(0.8, 1.2)).mean()
            p_opt.zero_grad()
            pg.backward()
            nn.utils.clip_grad_norm_(list(pi.parameters()) + [log_std], 0.5)
            p_opt.step()
            vl = 0.5 * ((vf(o).squeeze(1) - ret[i]) ** 2).mean()
            v_opt.zero_grad()
            (0.5 * vl).backward()
            nn.utils.clip_grad_norm_(vf.parameters(), 0.5)
            v_opt.step()

    epoch()
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        epoch()
        best = min(best, time.perf_counter() - t0)
    return best


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--batches", default="64,128,256")
    ap.add_argument("--hidden", default="256,256")
    ap.add_argument("--seconds", type=float, default=3.0)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    hidden = tuple(int(h) for h in args.hidden.split(","))
    out = {
        "torch": torch.__version__,
        "threads": torch.get_num_threads(),
        "sac_updates_per_sec": {b: bench_sac(int(b), hidden, args.seconds) for b in args.batches.split(",")},
        "actor_b1_us": bench_actor_b1(hidden),
        "ppo_epoch_secs": bench_ppo_epoch(),
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
