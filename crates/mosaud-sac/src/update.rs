//! The SAC updates, each a function of the agent and a batch that returns its metrics
//! (jaxrl/RLPD style; `reference-algorithm.md` §5.1, §5.2, §7.2 step 5).
//!
//! Randomness (the target policy's noise, the 2-of-10 target draw, the actor's noise) comes
//! from torch's RNG; the `*_with` variants take it as arguments, for golden tests.

use crate::agent::{SacAgent, scalar};
use crate::ensemble::mean_over_members;
use mosaud_core::{Metrics, SkillBatch};
use mosaud_nn::polyak_update;
use tch::{Kind, Tensor};

/// One critic step on `batch` with fresh randomness, then the target update.
pub fn critic_step(agent: &mut SacAgent, batch: &SkillBatch) -> Metrics {
    let (noise, members) = target_draws(agent, batch);
    critic_step_with(agent, batch, &noise, &members)
}

/// A critic step's draws from torch's RNG, in their order: the target policy's noise `[B, Z]`,
/// then the 2-of-10 target members.
fn target_draws(agent: &SacAgent, batch: &SkillBatch) -> (Tensor, Tensor) {
    let c = &agent.config;
    let noise = Tensor::randn([batch.len() as i64, c.skill_dim as i64], (Kind::Float, batch.obs.device()));
    let members =
        Tensor::randperm(c.num_qs as i64, (Kind::Int64, batch.obs.device())).narrow(0, 0, c.num_min_qs as i64);
    (noise, members)
}

/// The backup `y = r + γ·m·min_{j∈members} Q̄_j(s′, ã′)` with `ã′ = tanh(μ + σ·noise)` at s′
/// (minus `γ·m·α·log π(ã′|s′)` only with `backup_entropy`), without gradients. `[B]`.
pub fn critic_target(agent: &SacAgent, batch: &SkillBatch, next_noise: &Tensor, members: &Tensor) -> Tensor {
    let next = next_actions(agent, &batch.next_obs, next_noise);
    backup(agent, batch, &next, members)
}

/// ã′ = tanh(μ + σ·noise) at s′ and its log-density, without gradients.
fn next_actions(agent: &SacAgent, next_obs: &Tensor, noise: &Tensor) -> (Tensor, Tensor) {
    tch::no_grad(|| agent.actor.dist(next_obs).sample_with_noise(noise))
}

/// The backup of [`critic_target`] from the next actions `(ã′, log π(ã′|s′))`.
fn backup(
    agent: &SacAgent,
    batch: &SkillBatch,
    (next_skill, next_log_prob): &(Tensor, Tensor),
    members: &Tensor,
) -> Tensor {
    tch::no_grad(|| {
        let next_input = Tensor::cat(&[&batch.next_obs, next_skill], 1);
        let next_q = agent.target.forward_members(&next_input, members).amin(0, false);
        let discount = &batch.masks * agent.config.gamma;
        let mut y = &batch.rewards + &discount * next_q;
        if agent.config.backup_entropy {
            y -= discount * agent.log_alpha.exp() * next_log_prob;
        }
        y
    })
}

/// One critic step with the given target noise `[B, Z]` and target members (int64 indices),
/// then the Polyak update of the targets.
pub fn critic_step_with(agent: &mut SacAgent, batch: &SkillBatch, next_noise: &Tensor, members: &Tensor) -> Metrics {
    let next = next_actions(agent, &batch.next_obs, next_noise);
    critic_step_from(agent, batch, &next, members)
}

/// [`critic_step_with`] from the next actions `(ã′, log π(ã′|s′))`.
fn critic_step_from(agent: &mut SacAgent, batch: &SkillBatch, next: &(Tensor, Tensor), members: &Tensor) -> Metrics {
    let y = backup(agent, batch, next, members);
    let (loss, q) = if agent.critic.trains_fused() {
        // bf16 on the CPU: the same loss and gradient by the hand-written backward (which
        // sets the gradients, so no zero_grad).
        let out = agent.critic.mse_backward(&Tensor::cat(&[&batch.obs, &batch.skills], 1), &y);
        agent.critic_opt.step();
        out
    } else {
        let q = agent.critic.q(&batch.obs, &batch.skills);
        let loss = (&q - y.unsqueeze(0)).square().mean(Kind::Float);
        agent.critic_opt.backward_step(&loss);
        (loss, q)
    };
    polyak_update(&agent.target_vs, &agent.critic_vs, 1.0 - agent.config.tau);
    agent.critic_steps += 1;
    let mut m = Metrics::new();
    m.insert("training/critic_loss", scalar(&loss));
    m.insert("training/q", scalar(&q.mean(Kind::Float)));
    m
}

/// One actor step on `batch` with fresh noise. Returns `training/actor_loss`,
/// `training/entropy` (−mean log π, what the temperature step needs).
pub fn actor_step(agent: &mut SacAgent, batch: &SkillBatch) -> Metrics {
    let noise = Tensor::randn([batch.len() as i64, agent.config.skill_dim as i64], (Kind::Float, batch.obs.device()));
    actor_step_with(agent, batch, &noise)
}

/// One actor step with the given noise `[B, Z]`: loss = mean(α·log π(ã|s) − mean_e Q_e(s, ã)),
/// α held fixed, the critics' weights not trained by it.
pub fn actor_step_with(agent: &mut SacAgent, batch: &SkillBatch, noise: &Tensor) -> Metrics {
    let alpha = agent.log_alpha.exp().detach();
    let (skill, log_prob) = agent.actor.dist(&batch.obs).sample_with_noise(noise);
    // The gradient flows through the critics to ã only: their weights sit this step out.
    agent.critic_vs.freeze();
    let q = mean_over_members(&agent.critic.q(&batch.obs, &skill));
    let loss = (alpha * &log_prob - q).mean(Kind::Float);
    agent.actor_opt.backward_step(&loss);
    agent.critic_vs.unfreeze();
    let mut m = Metrics::new();
    m.insert("training/actor_loss", scalar(&loss));
    m.insert("training/entropy", -scalar(&log_prob.mean(Kind::Float)));
    m
}

/// One temperature step: loss = α·(entropy − target entropy).
pub fn temperature_step(agent: &mut SacAgent, entropy: f64) -> Metrics {
    let target = agent.config.target_entropy();
    let loss = agent.log_alpha.exp() * (entropy - target);
    agent.temp_opt.backward_step(&loss);
    let mut m = Metrics::new();
    m.insert("training/temperature_loss", scalar(&loss));
    m.insert("training/temperature", agent.alpha());
    m
}

/// One round (§7.2 step 5): a critic step (and target update) per minibatch in order, then
/// one actor and one temperature step on the last minibatch. Metrics: the critic terms
/// averaged over the round, the actor and temperature terms of its last steps.
pub fn update_round(agent: &mut SacAgent, minibatches: &[SkillBatch]) -> Metrics {
    let last = minibatches.last().expect("update_round: at least one minibatch");
    let (mut loss, mut q) = (0.0, 0.0);
    let mut add = |m: Metrics| {
        loss += m.get("training/critic_loss").unwrap_or(f64::NAN);
        q += m.get("training/q").unwrap_or(f64::NAN);
    };
    if agent.critic.trains_fused() && minibatches.len() > 1 {
        // bf16: the actor is fixed during the round's critic steps, so its next actions for
        // every minibatch come from one call; the draws are the per-step ones, in their order
        // (nothing else in a critic step draws from torch's RNG). fp32 keeps the per-step
        // calls, the op sequence of its earlier runs.
        let draws: Vec<(Tensor, Tensor)> = minibatches.iter().map(|b| target_draws(agent, b)).collect();
        let obs: Vec<&Tensor> = minibatches.iter().map(|b| &b.next_obs).collect();
        let noise: Vec<&Tensor> = draws.iter().map(|(n, _)| n).collect();
        let (skill, log_prob) = next_actions(agent, &Tensor::cat(&obs, 0), &Tensor::cat(&noise, 0));
        let sizes: Vec<i64> = minibatches.iter().map(|b| b.len() as i64).collect();
        let next = skill.split_with_sizes(&sizes, 0).into_iter().zip(log_prob.split_with_sizes(&sizes, 0));
        for ((b, (_, members)), next) in minibatches.iter().zip(&draws).zip(next) {
            add(critic_step_from(agent, b, &next, members));
        }
    } else {
        for b in minibatches {
            add(critic_step(agent, b));
        }
    }
    let n = minibatches.len() as f64;
    let mut out = Metrics::new();
    out.insert("training/critic_loss", loss / n);
    out.insert("training/q", q / n);
    let actor = actor_step(agent, last);
    let entropy = actor.get("training/entropy").expect("actor_step reports the entropy");
    out.extend(actor);
    out.extend(temperature_step(agent, entropy));
    out
}
