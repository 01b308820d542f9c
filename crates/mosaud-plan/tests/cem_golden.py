"""Generates tests/fixtures/cem_golden.npz: the CEM planner of reference-algorithm.md §9 in torch.

Run from the repository root: `$MOSAUD_VENV/bin/python crates/mosaud-plan/tests/cem_golden.py`
(torch 2.15 of the project venv: the libtorch the Rust side links, so the same seed and the
same sequence of randn / randperm / multinomial calls give the same numbers).

A transcription of §9.2 with the §10 / §10.1 switches, written from the document:
  1. P policy trajectories: P copies of s; for t < H: a_t ~ pi(s_t), s <- D(s, a_t).
  2. mean = 0 (tdmpc: previous mean shifted by one step, last step 0), std = init_std.
  3. per iteration: samples = clip(mean + std * randn(H, n, Z)); candidates = samples ++ policy;
     V = sum_t g^t r(s_t, a_t) + g^H Qbar(s_H, a' ~ pi(s_H)); top K; w = exp(temp (V - max)) / sum;
     new mean / std = weighted elite mean / std; mean momentum; std clipped.
  4. output: one elite drawn by w (its first step) or mean[0], plus std[0] * randn(Z), clipped.
RNG order: the H policy samples; per iteration randn(H, n, Z), the policy sample at s_H,
randperm(E) for the min of two critics; then multinomial(w, 1) and randn(Z).

Toy models (implemented again in cem_golden.rs behind the mosaud-core traits), S = 4, Z = 2,
E = 3: dynamics s' = s + a W; reward r = s.v - 2 |a|^2; bonus b = mean((a - c)^2) with
coefficient 0.5; critics Q_e = A_e.s + B_e.a + bias_e; policy tanh(s Wp + bp + 0.3 randn).
Small counts: horizon 3, 40 samples, 5 policy trajectories, 8 elites, 3 iterations. Each
profile plans twice in a row (from s0, then s1) after torch.manual_seed(SEEDS[profile]).
"""
import pathlib

import numpy as np
import torch

S, Z, E = 4, 2, 3
COUNTS = dict(horizon=3, samples=40, policy_trajectories=5, elites=8, iterations=3)
BONUS_COEF = 0.5
POLICY_NOISE = 0.3

# The profiles as reference-algorithm.md §9.1, §10 and §10.1 give them.
REFERENCE = dict(temperature=0.5, init_std=2.0, min_std=0.05, max_std=2.0, sample_clip=0.999, momentum=0.1,
                 momentum_on="old", discount=1.0, terminal="mean_all", reward="model", warm_start=False,
                 output="elite_first_step")
PROFILES = {
    "reference": REFERENCE,
    "tdmpc": dict(REFERENCE, momentum_on="new", discount=0.99, terminal="min_two", reward="optimistic",
                  warm_start=True),
    "paper": dict(REFERENCE, init_std=1.0, output="mean_sample"),
}
SEEDS = {"reference": 11, "tdmpc": 12, "paper": 13}

torch.manual_seed(0)
w = {
    "dyn.W": torch.randn(Z, S) * 0.5,
    "rew.v": torch.randn(S) * 2,
    "bonus.c": torch.rand(Z) * 2 - 1,
    "q.A": torch.randn(E, S) * 0.5,
    "q.B": torch.randn(E, Z),
    "q.bias": torch.randn(E),
    "pi.W": torch.randn(S, Z) * 0.2,
    "pi.b": torch.randn(Z) * 0.1,
}
states = [torch.randn(S), torch.randn(S)]


def dynamics(s, a):
    return s + a @ w["dyn.W"]


def reward(s, a):
    return s @ w["rew.v"] - 2.0 * (a ** 2).sum(-1)


def bonus(s, a):
    return ((a - w["bonus.c"]) ** 2).mean(-1)


def critics(s, a):  # [E, N]
    return w["q.A"] @ s.T + w["q.B"] @ a.T + w["q.bias"][:, None]


def policy(s):
    return torch.tanh(s @ w["pi.W"] + w["pi.b"] + POLICY_NOISE * torch.randn(s.shape[0], Z))


def imagined_return(cfg, s, cand):
    h, n = cand.shape[0], cand.shape[1]
    state = s.unsqueeze(0).repeat(n, 1)
    value = torch.zeros(n)
    g = 1.0
    for t in range(h):
        a = cand[t]
        r = reward(state, a)
        if cfg["reward"] == "optimistic":
            r = r + bonus(state, a) * BONUS_COEF
        value = value + r * g
        state = dynamics(state, a)
        g *= cfg["discount"]
    q = critics(state, policy(state))
    if cfg["terminal"] == "mean_all":
        terminal = q.mean(0)
    else:
        pair = torch.randperm(q.shape[0])[:2]
        terminal = q[pair].min(0).values
    return value + terminal * g


def plan(cfg, s, prev_mean, out, tag):
    h, n_s, n_p, k = COUNTS["horizon"], COUNTS["samples"], COUNTS["policy_trajectories"], COUNTS["elites"]
    clip, m = cfg["sample_clip"], cfg["momentum"]
    # 1. policy trajectories
    state = s.unsqueeze(0).repeat(n_p, 1)
    pol = []
    for t in range(h):
        a = policy(state)
        if t + 1 < h:
            state = dynamics(state, a)
        pol.append(a)
    pol = torch.stack(pol, 0)
    # 2. initial distribution
    mean = torch.zeros(h, Z)
    if cfg["warm_start"] and prev_mean is not None:
        mean[:-1] = prev_mean[1:]
    std = torch.full((h, Z), cfg["init_std"])
    out[f"{tag}.policy_skills"] = pol
    out[f"{tag}.init_mean"] = mean.clone()
    # 3. iterations
    for i in range(COUNTS["iterations"]):
        samples = (mean[:, None] + std[:, None] * torch.randn(h, n_s, Z)).clamp(-clip, clip)
        cand = torch.cat([samples, pol], 1)
        values = imagined_return(cfg, s, cand)
        elite_values, elite_idx = torch.topk(values, k, 0, largest=True, sorted=True)
        elites = cand[:, elite_idx]
        score = torch.exp(cfg["temperature"] * (elite_values - elite_values.max()))
        weights = score / score.sum()
        wv = weights[None, :, None]
        new_mean = (wv * elites).sum(1)
        new_std = torch.sqrt((wv * (elites - new_mean[:, None]) ** 2).sum(1))
        if cfg["momentum_on"] == "old":
            mean = new_mean * m + mean * (1 - m)
        else:
            mean = mean * m + new_mean * (1 - m)
        std = new_std.clamp(cfg["min_std"], cfg["max_std"])
        for key, val in [("values", values), ("elite_indices", elite_idx), ("weights", weights), ("mean", mean),
                         ("std", std)]:
            out[f"{tag}.it{i}.{key}"] = val
    # 4. output
    if cfg["output"] == "elite_first_step":
        j = torch.multinomial(weights, 1)
        centre = elites[0, j[0]]
        out[f"{tag}.chosen"] = j
    else:
        centre = mean[0]
    skill = (centre + std[0] * torch.randn(Z)).clamp(-clip, clip)
    out[f"{tag}.centre"] = centre
    out[f"{tag}.skill"] = skill
    return mean


out = {f"w.{k}": v for k, v in w.items()}
out["io.s0"], out["io.s1"] = states
for name, cfg in PROFILES.items():
    torch.manual_seed(SEEDS[name])
    prev = None
    for call, s in enumerate(states):
        prev = plan(cfg, s, prev, out, f"{name}.{call}")

path = pathlib.Path(__file__).parent / "fixtures" / "cem_golden.npz"
path.parent.mkdir(exist_ok=True)
np.savez(path, **{k: v.numpy() for k, v in out.items()})
print(f"wrote {path} ({len(out)} arrays)")
