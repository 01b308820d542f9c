"""Generates tests/fixtures/adam_golden.npz: torch.optim.Adam / AdamW trajectories.

Run from the repository root: `$MOSAUD_VENV/bin/python crates/mosaud-nn/tests/adam_golden.py`.
Three parameters get five fixed gradients each; the fixture holds the initial values, the
gradients and the parameters after every step, for Adam (wd 0) and AdamW (wd 0.1).
"""
import pathlib

import numpy as np
import torch

torch.manual_seed(0)
shapes = {"a": (4, 3), "b": (7,), "c": (2, 2, 2)}
steps = 5
init = {k: torch.randn(s) for k, s in shapes.items()}
# Gradients of mixed scale (one tiny) so bias correction and eps both matter.
grads = {k: [torch.randn(s) * (1e-6 if k == "b" and t == 0 else 1.0) for t in range(steps)] for k, s in shapes.items()}
out = {}
for k in shapes:
    out[f"init.{k}"] = init[k].numpy()
    for t in range(steps):
        out[f"grad.{t}.{k}"] = grads[k][t].numpy()
for label, cls, wd in [("adam", torch.optim.Adam, 0.0), ("adamw", torch.optim.AdamW, 0.1)]:
    params = {k: init[k].clone().requires_grad_(True) for k in shapes}
    opt = cls(params.values(), lr=1e-2, betas=(0.9, 0.999), eps=1e-8, weight_decay=wd, foreach=False, fused=False)
    for t in range(steps):
        for k, p in params.items():
            p.grad = grads[k][t].clone()
        opt.step()
        for k, p in params.items():
            out[f"{label}.{t}.{k}"] = p.detach().numpy().copy()
path = pathlib.Path(__file__).parent / "fixtures" / "adam_golden.npz"
np.savez(path, **out)
print(f"wrote {path}")
