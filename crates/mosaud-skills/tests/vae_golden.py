"""Generates tests/fixtures/vae_golden.npz: the skill VAE's forward pass and loss in torch.

Run from the repository root: `$MOSAUD_VENV/bin/python crates/mosaud-skills/tests/vae_golden.py`.
Small widths keep the fixture small; the architecture is the one of reference-algorithm.md
§3.2 (observation MLP with ReLU after each layer, [mlp(s_t) || a_t] into a 2-layer
bidirectional GRU, flatten, one Dense to mean || log-variance; prior and decoder: MLP trunk
with ReLU after each layer and Dense mean / log_std heads, log_std clipped to [-20, 2]).
The GRU is torch.nn.GRU(num_layers=2, bidirectional=True) with non-zero biases, so the test
also checks the folding of torch's b_hr, b_hz into the input biases.
"""
import pathlib

import numpy as np
import torch

torch.manual_seed(0)
S, A, H, Z = 30, 9, 4, 8
OBS_H, GRU_H, HID = 16, 12, 16
B = 5
LOG_STD_MIN, LOG_STD_MAX, KL_COEF = -20.0, 2.0, 0.1

w = {}


def dense(name, fan_in, fan_out, bias_shift=0.0):
    w[f"{name}.weight"] = torch.randn(fan_out, fan_in) * (1.0 / fan_in**0.5)
    w[f"{name}.bias"] = torch.randn(fan_out) * 0.1 + bias_shift
    for k in ("weight", "bias"):
        w[f"{name}.{k}"].requires_grad_(True)


def apply(name, x):
    return x @ w[f"{name}.weight"].T + w[f"{name}.bias"]


dense("encoder.obs_mlp.l0", S, OBS_H)
dense("encoder.obs_mlp.l1", OBS_H, OBS_H)
dense("encoder.proj", H * 2 * GRU_H, 2 * Z)
for net, inp, out in [("prior", S, Z), ("decoder", S + Z, A)]:
    dense(f"{net}.trunk.l0", inp, HID)
    dense(f"{net}.trunk.l1", HID, HID)
    dense(f"{net}.mean", HID, out)
    # A large bias pushes some log-stds past the upper clip, so clipping is exercised.
    dense(f"{net}.log_std", HID, out, bias_shift=1.8)

gru = torch.nn.GRU(OBS_H + A, GRU_H, num_layers=2, bidirectional=True, batch_first=True)
with torch.no_grad():
    for p in gru.parameters():
        p.copy_(torch.randn_like(p) * 0.3)

obs = torch.randn(B, H, S)
actions = torch.rand(B, H, A) * 2 - 1
eps = torch.randn(B, Z)


def mlp2(prefix, x):
    x = torch.relu(apply(f"{prefix}.l0", x))
    return torch.relu(apply(f"{prefix}.l1", x))


def gaussian_head(net, x):
    h = mlp2(f"{net}.trunk", x)
    return apply(f"{net}.mean", h), apply(f"{net}.log_std", h).clamp(LOG_STD_MIN, LOG_STD_MAX)


def log_prob(x, mean, log_std):
    return (-0.5 * ((x - mean) / log_std.exp()) ** 2 - log_std - 0.5 * np.log(2 * np.pi)).sum(-1)


gru_in = torch.cat([mlp2("encoder.obs_mlp", obs), actions], dim=2)
gru_out, _ = gru(gru_in)
out = apply("encoder.proj", gru_out.reshape(B, -1))
enc_mean, enc_log_std = out[:, :Z], 0.5 * out[:, Z:]
z = enc_mean + enc_log_std.exp() * eps
prior_mean, prior_log_std = gaussian_head("prior", obs[:, 0])
dec_mean, dec_log_std = gaussian_head("decoder", torch.cat([obs, z[:, None, :].expand(B, H, Z)], dim=2))
nll = -log_prob(actions, dec_mean, dec_log_std).mean()
q = torch.distributions.Normal(enc_mean, enc_log_std.exp())
p = torch.distributions.Normal(prior_mean, prior_log_std.exp())
kl = torch.distributions.kl_divergence(q, p).sum(-1).mean()
loss = nll + KL_COEF * kl
loss.backward()
assert (dec_log_std == LOG_STD_MAX).any(), "clip not exercised"

res = {f"w.{k}": v.detach().numpy() for k, v in w.items()}
res.update({f"gru.{k}": v.detach().numpy() for k, v in gru.state_dict().items()})
res.update({f"grad.{k}": v.grad.numpy() for k, v in w.items() if k.startswith("encoder.proj")})
res["grad.gru.weight_hh_l0_reverse"] = gru.weight_hh_l0_reverse.grad.numpy()
res["grad.gru.weight_ih_l1"] = gru.weight_ih_l1.grad.numpy()
for k, v in dict(obs=obs, actions=actions, eps=eps, gru_in=gru_in, gru_out=gru_out, enc_mean=enc_mean,
                 enc_log_std=enc_log_std, prior_mean=prior_mean, prior_log_std=prior_log_std, dec_mean=dec_mean,
                 dec_log_std=dec_log_std, nll=nll, kl=kl, loss=loss).items():
    res[f"io.{k}"] = v.detach().numpy()
path = pathlib.Path(__file__).parent / "fixtures" / "vae_golden.npz"
np.savez(path, **res)
print(f"wrote {path}")
