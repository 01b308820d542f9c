"""Generates tests/fixtures/explore_golden.npz: r̂, m̂, RND and the relabelling in torch.

Run from the repository root: `$MOSAUD_VENV/bin/python crates/mosaud-explore/tests/explore_golden.py`.
The networks follow reference-algorithm.md §4 and SUPE's rm.py / rnd.py: [s || a] (38) ->
3 x Dense with ReLU after every hidden layer (Flax MLP(activate_final=True)) -> Dense(1) for
r̂ and m̂, Dense(F) for the RND predictor f and target g. Small widths keep the fixture small.
Losses (§5.3): r̂ MSE, m̂ BCE with logits, RND mean over batch and features of (f - g)^2;
one torch.optim.Adam step each (lr 1e-3 so a step is well above the tolerance).
Relabelling (§8): offline rewards r̂ + 8 b, masks sigmoid(m̂); online rewards R + 8 b.
Biases are non-zero (unlike the init) so that the test also checks that they are used.
"""
import pathlib

import numpy as np
import torch
import torch.nn.functional as F

torch.manual_seed(0)
S, Z, B = 30, 8, 6
HID, FEAT = 16, 12
LR, COEF = 1e-3, 8.0

w = {}


def dense(name, fan_in, fan_out):
    limit = (6.0 / (fan_in + fan_out)) ** 0.5
    w[f"{name}.weight"] = ((torch.rand(fan_out, fan_in) * 2 - 1) * limit).requires_grad_(True)
    w[f"{name}.bias"] = (torch.randn(fan_out) * 0.1).requires_grad_(True)


def net(name, out):
    dims = [S + Z, HID, HID, HID, out]
    for i in range(4):
        dense(f"{name}.l{i}", dims[i], dims[i + 1])


def apply(name, s, a):
    x = torch.cat([s, a], -1)
    for i in range(4):
        x = x @ w[f"{name}.l{i}.weight"].T + w[f"{name}.l{i}.bias"]
        if i < 3:
            x = torch.relu(x)  # after every hidden layer, the last included
    return x


def params(name):
    return [v for k, v in w.items() if k.startswith(name + ".")]


for name, out in [("reward", 1), ("mask", 1), ("predictor", FEAT), ("target", FEAT)]:
    net(name, out)

obs = torch.randn(B, S)
skills = (torch.rand(B, Z) * 2 - 1) * 0.999
rewards = torch.rand(B) * 3
masks = torch.tensor([1.0, 0.0, 1.0, 1.0, 0.0, 0.7])  # soft target included

out = {f"w.{k}": v.detach().numpy().copy() for k, v in w.items()}
out.update({"io.obs": obs.numpy(), "io.skills": skills.numpy(), "io.rewards": rewards.numpy(), "io.masks": masks.numpy()})

with torch.no_grad():
    r_hat = apply("reward", obs, skills).squeeze(-1)
    m_logit = apply("mask", obs, skills).squeeze(-1)
    f, g = apply("predictor", obs, skills), apply("target", obs, skills)
    novelty = ((f - g) ** 2).mean(-1)
out["io.r_hat"] = r_hat.numpy()
out["io.m_logit"] = m_logit.numpy()
out["io.mask"] = torch.sigmoid(m_logit).numpy()
out["io.novelty"] = novelty.numpy()
out["io.offline_rewards"] = (r_hat + novelty * COEF).numpy()
out["io.offline_rewards_no_rnd"] = r_hat.numpy()
out["io.online_rewards"] = (rewards + novelty * COEF).numpy()

# One step of each model, each with its own Adam.
for name, loss_fn in [
    ("reward", lambda: ((apply("reward", obs, skills).squeeze(-1) - rewards) ** 2).mean()),
    ("mask", lambda: F.binary_cross_entropy_with_logits(apply("mask", obs, skills).squeeze(-1), masks)),
    ("predictor", lambda: ((apply("predictor", obs, skills) - apply("target", obs, skills).detach()) ** 2).mean()),
]:
    opt = torch.optim.Adam(params(name), lr=LR, betas=(0.9, 0.999), eps=1e-8, foreach=False, fused=False)
    opt.zero_grad()
    loss = loss_fn()
    loss.backward()
    opt.step()
    out[f"loss.{name}"] = loss.detach().numpy()
    for k in [k for k in w if k.startswith(name + ".")]:
        out[f"after.{k}"] = w[k].detach().numpy().copy()

with torch.no_grad():
    out["io.r_hat_after"] = apply("reward", obs, skills).squeeze(-1).numpy()
    out["io.novelty_after"] = ((apply("predictor", obs, skills) - apply("target", obs, skills)) ** 2).mean(-1).numpy()

path = pathlib.Path(__file__).parent / "fixtures" / "explore_golden.npz"
np.savez(path, **out)
print(f"wrote {path}")
