//! Evaluation with the planner picking the skills (`online.eval_policy = "planner"`), a
//! MoSAUD option; the reference evaluates the actor only (§12).
//!
//! The protocol is [`crate::eval`]'s — the D4RL eval env, the same episode seeds, the sampled
//! decoder with its noise from the episode's `"eval/decoder"` stream — except for the high
//! level: every H env steps the planner's [`Plan::skill`](mosaud_core::Plan) is executed as
//! it is in training, its output noise included ([`PlanOutput::Sampled`]), or its
//! [`Plan::centre`](mosaud_core::Plan), the same decision without that noise
//! ([`PlanOutput::NoiseFree`], TD-MPC2's evaluation).
//!
//! Randomness: the planner draws from torch's generator, so each episode seeds it with
//! `derive_seed(episode_seed, "eval/planner")` first (an episode depends only on its seed and
//! the weights), and [`reseed_after_eval`] gives the training run a fresh stream afterwards,
//! derived from the run seed and the env step, so that training does not depend on how many
//! draws the evaluation made. The episodes run serially on the calling thread: the planner and
//! the models are the training run's own, not copies.

use crate::config::PlanOutput;
use crate::eval::{EvalOutcome, EvalSetup, decoder_action, row};
use mosaud_base::EnvError;
use mosaud_base::rng::Xoshiro256;
use mosaud_base::seed::derive_seed;
use mosaud_core::tanh_space::from_tanh;
use mosaud_core::torch_setup::seed_torch;
use mosaud_core::{Plan, Planner, PlanningModels};
use mosaud_env::eval::run_episode;
use mosaud_env::{KitchenConfig, KitchenEnv};
use mosaud_skills::SkillVae;
use mujoco_rs::prelude::MjModel;
use std::sync::Arc;
use tch::Tensor;

/// The latent the decoder runs for `plan`: `[1, Z]`, out of tanh space.
pub fn executed_latent(plan: &Plan, output: PlanOutput) -> Tensor {
    let skill = match output {
        PlanOutput::Sampled => &plan.skill,
        PlanOutput::NoiseFree => &plan.centre,
    };
    from_tanh(&skill.unsqueeze(0))
}

/// One evaluation with `planner` choosing every skill from `obs[..high_obs]` and `output` of
/// each plan executed; results in seed order (`round` left 0).
#[allow(clippy::too_many_arguments)] // the run's pieces, borrowed apart (the planner mutably)
pub fn evaluate_planner(
    model: &Arc<MjModel>,
    run_env: &KitchenConfig,
    planner: &mut dyn Planner,
    models: &PlanningModels<'_>,
    output: PlanOutput,
    high_obs: usize,
    vae: &SkillVae,
    seeds: &[u64],
) -> Result<EvalOutcome, EnvError> {
    let setup = EvalSetup::new(run_env, vae)?;
    let mut env = KitchenEnv::with_model(model.clone(), setup.env.clone())?;
    let (mut episodes, mut decisions) = (Vec::with_capacity(seeds.len()), Vec::with_capacity(seeds.len()));
    for &seed in seeds {
        seed_torch(derive_seed(seed, "eval/planner"));
        planner.reset();
        let mut rng = Xoshiro256::seed_from_u64(derive_seed(seed, "eval/decoder"));
        let (mut t, mut latent, mut decided) = (0usize, Tensor::new(), 0usize);
        let episode = run_episode(&mut env, seed, |obs| {
            tch::no_grad(|| {
                if t.is_multiple_of(setup.horizon) {
                    let plan = planner.plan(&row(obs, high_obs).squeeze_dim(0), models);
                    latent = executed_latent(&plan, output);
                    decided += 1;
                }
                t += 1;
                decoder_action(&setup.decoder, row(obs, setup.decoder_obs), &latent, &mut rng)
            })
        })?;
        episodes.push(episode);
        decisions.push(decided);
    }
    // The next training episode starts afresh with its own seed; this only matters mid-episode.
    planner.reset();
    Ok(setup.outcome(episodes, decisions))
}

/// Seeds torch's generator for the rest of the training episode after a planner evaluation
/// at env step `env_step`.
pub fn reseed_after_eval(run_seed: u64, env_step: u64) {
    seed_torch(derive_seed(run_seed, "online/torch/after-eval") ^ env_step);
}
