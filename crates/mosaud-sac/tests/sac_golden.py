"""Generates fixtures/sac_golden.npz: the high-level SAC's pieces computed by plain PyTorch.

Run from the repository root: `.venv/bin/python crates/mosaud-sac/tests/sac_golden.py`.

Ten critics are ten separate `nn.Sequential(Linear, LayerNorm(eps=1e-6), ReLU, ..., Linear(1))`
modules (what the batched ensemble must equal); the actor is a ReLU trunk with mean and
log-std heads and a tanh-Gaussian. For fixed weights, a fixed batch, fixed noise and a fixed
2-of-10 target draw the fixture holds: the ensemble's Q-values and the gradients of a fixed
functional of them, the critic target, the critic loss and the critics after one Adam step,
the target critics after the Polyak update, the tanh-Gaussian log-density, the actor loss
and the actor after one Adam step, the temperature loss and log α after one step.
"""
import math
import pathlib

import numpy as np
import torch
from torch import nn

torch.manual_seed(0)
S, Z, E, B, HID = 30, 8, 10, 16, [16, 16, 16]
GAMMA, TAU, LR, LN_EPS = 0.99, 0.005, 3e-4, 1e-6
LOG_STD = (-20.0, 2.0)
MEMBERS = [3, 7]
out = {}


def critic():
    layers, width = [], S + Z
    for h in HID:
        layers += [nn.Linear(width, h), nn.LayerNorm(h, eps=LN_EPS), nn.ReLU()]
        width = h
    layers.append(nn.Linear(width, 1))
    net = nn.Sequential(*layers)
    with torch.no_grad():  # non-trivial LayerNorm parameters and biases, so all are tested
        for p in net.parameters():
            p.add_(torch.randn_like(p) * 0.1)
    return net


def linears(net):
    return [m for m in net if isinstance(m, nn.Linear)]


def norms(net):
    return [m for m in net if isinstance(m, nn.LayerNorm)]


def store_ensemble(prefix, nets):
    for i in range(len(HID) + 1):
        out[f"{prefix}.l{i}.weight"] = torch.stack([linears(n)[i].weight.detach().t() for n in nets]).numpy()
        out[f"{prefix}.l{i}.bias"] = torch.stack([linears(n)[i].bias.detach()[None] for n in nets]).numpy()
    for i in range(len(HID)):
        out[f"{prefix}.ln{i}.weight"] = torch.stack([norms(n)[i].weight.detach()[None] for n in nets]).numpy()
        out[f"{prefix}.ln{i}.bias"] = torch.stack([norms(n)[i].bias.detach()[None] for n in nets]).numpy()


critics = [critic() for _ in range(E)]
targets = [critic() for _ in range(E)]
trunk = nn.Sequential(nn.Linear(S, HID[0]), nn.ReLU(), nn.Linear(HID[0], HID[1]), nn.ReLU(), nn.Linear(HID[1], HID[2]), nn.ReLU())
mean_head, log_std_head = nn.Linear(HID[2], Z), nn.Linear(HID[2], Z)
log_alpha = torch.tensor(math.log(0.7), requires_grad=True)

store_ensemble("critic", critics)
store_ensemble("target_critic", targets)
for i, lin in enumerate([m for m in trunk if isinstance(m, nn.Linear)]):
    out[f"actor.trunk.l{i}.weight"] = lin.weight.detach().numpy().copy()
    out[f"actor.trunk.l{i}.bias"] = lin.bias.detach().numpy().copy()
for name, lin in [("mean", mean_head), ("log_std", log_std_head)]:
    out[f"actor.{name}.weight"] = lin.weight.detach().numpy().copy()
    out[f"actor.{name}.bias"] = lin.bias.detach().numpy().copy()
out["temperature.log_alpha"] = log_alpha.detach().numpy().copy()

obs, next_obs = torch.randn(B, S), torch.randn(B, S)
skills = torch.rand(B, Z) * 1.8 - 0.9
rewards, masks = torch.rand(B) * 4, (torch.rand(B) > 0.2).float()
next_noise, actor_noise = torch.randn(B, Z), torch.randn(B, Z)
weights_q = torch.randn(E, B)  # the functional Σ w·Q whose gradients are compared
for k, v in dict(obs=obs, next_obs=next_obs, skills=skills, rewards=rewards, masks=masks,
                 next_noise=next_noise, actor_noise=actor_noise, weights_q=weights_q).items():
    out[f"batch.{k}"] = v.numpy()
out["batch.members"] = np.array(MEMBERS, dtype=np.int64)


def policy(s, eps):
    h = trunk(s)
    mean, log_std = mean_head(h), log_std_head(h).clamp(*LOG_STD)
    u = mean + log_std.exp() * eps
    skill = torch.tanh(u)
    gauss = torch.distributions.Normal(mean, log_std.exp()).log_prob(u).sum(-1)
    log_prob = gauss - (2 * (math.log(2) - u - nn.functional.softplus(-2 * u))).sum(-1)
    # Cross-check the closed form against torch's own tanh-transformed distribution.
    ref = torch.distributions.TransformedDistribution(
        torch.distributions.Normal(mean, log_std.exp()), [torch.distributions.TanhTransform(cache_size=1)])
    assert torch.allclose(ref.log_prob(skill).sum(-1), log_prob, atol=1e-3), "tanh-Gaussian log-prob"
    return skill, log_prob, mean


def q_all(nets, s, a):
    x = torch.cat([s, a], 1)
    return torch.stack([n(x).squeeze(-1) for n in nets])


# 1. Forward and gradients of the ensemble.
q = q_all(critics, obs, skills)
out["q"] = q.detach().numpy().copy()
(q * weights_q).sum().backward()
for i in range(len(HID) + 1):
    out[f"grad.l{i}.weight"] = torch.stack([linears(n)[i].weight.grad.t() for n in critics]).numpy()
    out[f"grad.l{i}.bias"] = torch.stack([linears(n)[i].bias.grad[None] for n in critics]).numpy()
for i in range(len(HID)):
    out[f"grad.ln{i}.weight"] = torch.stack([norms(n)[i].weight.grad[None] for n in critics]).numpy()
    out[f"grad.ln{i}.bias"] = torch.stack([norms(n)[i].bias.grad[None] for n in critics]).numpy()
for n in critics:
    n.zero_grad()

# 2. Critic target and step, then Polyak.
with torch.no_grad():
    next_skill, next_log_prob, _ = policy(next_obs, next_noise)
    next_q = q_all(targets, next_obs, next_skill)[MEMBERS].min(0).values
    y = rewards + GAMMA * masks * next_q
out["critic_target"] = y.numpy()
critic_params = [p for n in critics for p in n.parameters()]
opt = torch.optim.Adam(critic_params, lr=LR, foreach=False)
loss = ((q_all(critics, obs, skills) - y[None]) ** 2).mean()
out["critic_loss"] = loss.detach().numpy().copy()
opt.zero_grad()
loss.backward()
opt.step()
store_ensemble("after_critic_step.critic", critics)
with torch.no_grad():
    for t, c in zip(targets, critics):
        for pt, pc in zip(t.parameters(), c.parameters()):
            pt.mul_(1 - TAU).add_(pc, alpha=TAU)
store_ensemble("after_critic_step.target_critic", targets)

# 3. Actor step (critics as updated above), α fixed.
actor_params = list(trunk.parameters()) + list(mean_head.parameters()) + list(log_std_head.parameters())
opt = torch.optim.Adam(actor_params, lr=LR, foreach=False)
skill, log_prob, _ = policy(obs, actor_noise)
out["actor_skill"], out["actor_log_prob"] = skill.detach().numpy().copy(), log_prob.detach().numpy().copy()
q_mean = q_all(critics, obs, skill).mean(0)
actor_loss = (log_alpha.exp().detach() * log_prob - q_mean).mean()
out["actor_loss"] = actor_loss.detach().numpy().copy()
entropy = -log_prob.mean().item()
out["entropy"] = np.array(entropy, dtype=np.float64)
opt.zero_grad()
actor_loss.backward()
opt.step()
for i, lin in enumerate([m for m in trunk if isinstance(m, nn.Linear)]):
    out[f"after_actor_step.actor.trunk.l{i}.weight"] = lin.weight.detach().numpy().copy()
    out[f"after_actor_step.actor.trunk.l{i}.bias"] = lin.bias.detach().numpy().copy()
for name, lin in [("mean", mean_head), ("log_std", log_std_head)]:
    out[f"after_actor_step.actor.{name}.weight"] = lin.weight.detach().numpy().copy()
    out[f"after_actor_step.actor.{name}.bias"] = lin.bias.detach().numpy().copy()

# 4. Temperature step on that entropy, target −Z/2.
opt = torch.optim.Adam([log_alpha], lr=LR, foreach=False)
temp_loss = log_alpha.exp() * (entropy - (-Z / 2))
out["temperature_loss"] = temp_loss.detach().numpy().copy()
opt.zero_grad()
temp_loss.backward()
opt.step()
out["after_temperature_step.log_alpha"] = log_alpha.detach().numpy().copy()

path = pathlib.Path(__file__).parent / "fixtures" / "sac_golden.npz"
np.savez(path, **{k: np.asarray(v, dtype=np.float32) if np.asarray(v).dtype == np.float64 else v for k, v in out.items()})
print(f"wrote {path} ({len(out)} arrays)")
