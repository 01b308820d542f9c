"""Generates tests/fixtures/dynamics_golden.npz: the skill dynamics model D in torch.

Run from the repository root:
`$MOSAUD_VENV/bin/python crates/mosaud-dynamics/tests/dynamics_golden.py` (MOSAUD_VENV is
`.venv`, set by .cargo/config.toml). The Rust side is dynamics_golden.rs beside this file.

The network follows reference-algorithm.md §4 (row "Dynamics D") and MoSAUD's DynamicsModel:
[s || a] (38) -> Dense -> ReLU -> Dropout -> Dense -> ReLU -> Dropout -> Dense(30) = delta,
prediction s + delta. Small hidden widths (16) keep the fixture small. Dropout is 0 here
(an update golden cannot share torch's dropout mask with tch); predictions run in eval mode
anyway. Loss (§5.4): mean over batch and the 30 dims of (s + delta - s_H)^2; one
torch.optim.AdamW step (lr 1e-3 so a step is well above the tolerance), weight decay 0 as the
reference, and a second model stepped with weight decay 0.1 for the decoupled-decay path.
Biases are non-zero (unlike the init) so that the test also checks that they are used.
"""
import pathlib

import numpy as np
import torch

torch.manual_seed(0)
S, Z, B, HID = 30, 8, 6, 16
LR = 1e-3

w = {}
dims = [S + Z, HID, HID, S]
for i in range(3):
    fan_in, fan_out = dims[i], dims[i + 1]
    w[f"dynamics.l{i}.weight"] = torch.randn(fan_out, fan_in) * fan_in ** -0.5
    w[f"dynamics.l{i}.bias"] = torch.randn(fan_out) * 0.1


def delta(p, s, a):
    x = torch.cat([s, a], -1)
    for i in range(3):
        x = x @ p[f"dynamics.l{i}.weight"].T + p[f"dynamics.l{i}.bias"]
        if i < 2:
            x = torch.relu(x)  # dropout (p = 0) would follow here
    return x


obs = torch.randn(B, S)
skills = (torch.rand(B, Z) * 2 - 1) * 0.999  # tanh space
next_obs = obs + torch.randn(B, S) * 0.3

out = {f"w.{k}": v.numpy().copy() for k, v in w.items()}
out.update({"io.obs": obs.numpy(), "io.skills": skills.numpy(), "io.next_obs": next_obs.numpy()})
with torch.no_grad():
    d = delta(w, obs, skills)
out["io.pred"] = (obs + d).numpy()
out["io.delta_norm"] = d.norm(dim=1).mean().numpy()
out["io.copy_loss"] = ((obs - next_obs) ** 2).mean().numpy()

for tag, wd in [("", 0.0), ("_wd", 0.1)]:
    p = {k: v.clone().requires_grad_(True) for k, v in w.items()}
    opt = torch.optim.AdamW(list(p.values()), lr=LR, betas=(0.9, 0.999), eps=1e-8, weight_decay=wd,
                            foreach=False, fused=False)
    opt.zero_grad()
    loss = ((obs + delta(p, obs, skills) - next_obs) ** 2).mean()
    loss.backward()
    opt.step()
    out[f"loss{tag}"] = loss.detach().numpy()
    for k, v in p.items():
        out[f"after{tag}.{k}"] = v.detach().numpy().copy()
    with torch.no_grad():
        out[f"io.pred_after{tag}"] = (obs + delta(p, obs, skills)).numpy()

path = pathlib.Path(__file__).parent / "fixtures" / "dynamics_golden.npz"
path.parent.mkdir(exist_ok=True)
np.savez(path, **out)
print(f"wrote {path}")
