"""Baseline for `mosaud plan bench`: one CEM plan call (reference-algorithm.md §9.2, the
`reference` profile) in torch eager (torch 2.15), with the run's model sizes.

Run: `.venv/bin/python crates/mosaud-plan/benches/torch_eager_plan.py [threads]`.
Models as the Rust ones: ten critics 3 x (256 -> LayerNorm(1e-6) -> ReLU) -> 1 as one batched
ensemble (baddbmm per layer), the tanh-Gaussian actor 3 x 256, D = s + MLP 2 x 256 (eval
mode), r-hat 3 x 256; S = 30, Z = 8, H = 5, 512 samples + 25 policy trajectories, 64 elites,
6 iterations. Prints the median and the minimum of 20 timed calls after 3 warm-up calls.
"""
import sys
import time

import torch

torch.set_num_threads(int(sys.argv[1]) if len(sys.argv) > 1 else 2)
torch.manual_seed(0)
S, Z, E, H, NS, NP, K, ITERS = 30, 8, 10, 5, 512, 25, 64, 6


def mlp(widths):
    layers = []
    for i, (a, b) in enumerate(zip(widths[:-1], widths[1:])):
        layers.append(torch.nn.Linear(a, b))
        if i + 2 < len(widths):
            layers.append(torch.nn.ReLU())
    return torch.nn.Sequential(*layers)


actor = mlp([S, 256, 256, 256, 2 * Z])
dyn = mlp([S + Z, 256, 256, S])
rew = mlp([S + Z, 256, 256, 256, 1])
widths = [S + Z, 256, 256, 256, 1]
cw = [torch.randn(E, a, b) * (2 / (a + b)) ** 0.5 for a, b in zip(widths[:-1], widths[1:])]
cb = [torch.zeros(E, 1, b) for b in widths[1:]]
ln = [(torch.ones(E, 1, 256), torch.zeros(E, 1, 256)) for _ in range(3)]


def critics(s, a):  # [E, N]
    h = torch.cat([s, a], 1).unsqueeze(0).expand(E, -1, -1)
    for i, (w, b) in enumerate(zip(cw, cb)):
        h = torch.baddbmm(b, h, w)
        if i < 3:
            h = torch.relu(torch.addcmul(ln[i][1], torch.layer_norm(h, [256], eps=1e-6), ln[i][0]))
    return h.squeeze(-1)


def policy(s):
    out = actor(s)
    mean, log_std = out[:, :Z], out[:, Z:].clamp(-20, 2)
    return torch.tanh(mean + log_std.exp() * torch.randn_like(mean))


def step(s, a):
    return s + dyn(torch.cat([s, a], 1))


def reward(s, a):
    return rew(torch.cat([s, a], 1)).squeeze(-1)


@torch.no_grad()
def plan(s):
    state = s.unsqueeze(0).repeat(NP, 1)
    pol = []
    for t in range(H):
        a = policy(state)
        if t + 1 < H:
            state = step(state, a)
        pol.append(a)
    pol = torch.stack(pol, 0)
    mean, std = torch.zeros(H, Z), torch.full((H, Z), 2.0)
    for _ in range(ITERS):
        cand = torch.cat([(mean[:, None] + std[:, None] * torch.randn(H, NS, Z)).clamp(-0.999, 0.999), pol], 1)
        state, value = s.unsqueeze(0).repeat(NS + NP, 1), torch.zeros(NS + NP)
        for t in range(H):
            value = value + reward(state, cand[t])
            state = step(state, cand[t])
        value = value + critics(state, policy(state)).mean(0)
        ev, ei = torch.topk(value, K)
        elites = cand[:, ei]
        w = torch.exp(0.5 * (ev - ev.max()))
        w = (w / w.sum())[None, :, None]
        new_mean = (w * elites).sum(1)
        std = torch.sqrt((w * (elites - new_mean[:, None]) ** 2).sum(1)).clamp(0.05, 2.0)
        mean = new_mean * 0.1 + mean * 0.9
    j = torch.multinomial(w.flatten(), 1)
    return (elites[0, j[0]] + std[0] * torch.randn(Z)).clamp(-0.999, 0.999)


s = torch.randn(S)
for _ in range(3):
    plan(s)
ts = []
for _ in range(20):
    t = time.perf_counter()
    plan(s).sum().item()
    ts.append((time.perf_counter() - t) * 1e3)
ts.sort()
print(f"torch eager plan call ({torch.get_num_threads()} threads): median {ts[len(ts) // 2]:.1f} ms, min {ts[0]:.1f} ms")
