//! Evaluating a trained run's current weights outside its schedule (`mosaud eval`): the
//! training evaluation's protocol ([`crate::eval`], [`crate::eval_planner`]) on any number of
//! episode seeds, with the actor or, in a MoSAUD run, the planner, so that the two can be
//! compared on the same agent and the same episodes.

use crate::config::EvalPolicy;
use crate::eval::{EvalOutcome, EvalSetup, evaluate_policy};
use crate::eval_planner::{evaluate_planner, reseed_after_eval};
use crate::run::OnlineRun;
use mosaud_core::EnvError;

impl OnlineRun {
    /// Evaluates the current weights on `seeds` (results in seed order, `round` left 0) with
    /// `policy`: the actor's tanh(mean) on `online.eval_threads` threads, or the planner (its
    /// sampled or its noise-free output), one episode at a time on this thread.
    /// `on_episode(k)` is called after each planned episode (k of `seeds.len()` done), for
    /// progress. A planned episode depends only on its seed and
    /// the weights (torch is seeded per episode), so any split of `seeds` gives the same
    /// episodes; afterwards torch's generator is reseeded as after a planned training
    /// evaluation at the run's env step. Errors: the planner of a run without one, or either
    /// policy of an `online.policy = "prior"` run (it has no actor; its evaluations sample the
    /// prior).
    pub fn evaluate_seeds(
        &mut self,
        seeds: &[u64],
        policy: EvalPolicy,
        on_episode: &mut dyn FnMut(usize),
    ) -> Result<EvalOutcome, EnvError> {
        if !self.cfg.policy.learns() {
            return Err(EnvError::Config(
                "this run has `online.policy = \"prior\"`: it trained no actor and no planner to evaluate".into(),
            ));
        }
        let Some(output) = policy.plan_output() else {
            let threads = self.cfg.eval_threads;
            return evaluate_policy(&self.model, &self.env_config, &self.agent.actor_copy(), &self.vae, seeds, threads);
        };
        let Some(p) = self.planning.as_mut() else {
            return Err(EnvError::Config(
                "this run has no planner (`online.planner = \"none\"`, SUPE): evaluate its actor instead".into(),
            ));
        };
        let models = crate::planning::planning_models(p.dynamics.as_ref(), &self.explore, &self.agent);
        let obs_dim = self.agent.config().obs_dim;
        let (mut episodes, mut decisions) = (Vec::with_capacity(seeds.len()), Vec::with_capacity(seeds.len()));
        for (k, seed) in seeds.iter().enumerate() {
            let one = evaluate_planner(
                &self.model,
                &self.env_config,
                p.planner.as_mut(),
                &models,
                output,
                obs_dim,
                &self.vae,
                std::slice::from_ref(seed),
            )?;
            episodes.extend(one.episodes);
            decisions.extend(one.skill_decisions);
            on_episode(k + 1);
        }
        reseed_after_eval(self.cfg.seed, self.counters.env_step);
        Ok(EvalSetup::new(&self.env_config, &self.vae)?.outcome(episodes, decisions))
    }
}
