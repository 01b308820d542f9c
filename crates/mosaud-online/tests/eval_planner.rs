//! Evaluation with the planner (`online.eval_policy = "planner"`): a planner that returns the
//! actor's tanh(mean) gives exactly the actor's evaluation (same env seeds, same decoder
//! noise), it is called once per decision and reset per episode, a planner that draws from
//! torch gives the same episodes whatever torch's state before, and the noise-free output
//! executes the plan's centre.

use mosaud_core::{Metrics, Optimism, Plan, Planner, PlanningModels, SkillBatch, SkillDynamics};
use mosaud_env::{KitchenConfig, RewardMode, TaskSetName};
use mosaud_explore::{ExploreConfig, RewardMaskModel, Rnd};
use mosaud_online::PlanOutput::{NoiseFree, Sampled};
use mosaud_online::eval::{eval_seeds, evaluate_policy};
use mosaud_online::eval_planner::evaluate_planner;
use mosaud_sac::{SacAgent, SacConfig};
use mosaud_skills::{SkillVae, SkillsConfig};
use std::sync::Mutex;
use tch::{Device, Kind, Tensor};

const STEPS: usize = 40;
static TORCH_RNG: Mutex<()> = Mutex::new(());

struct CopyState;
impl SkillDynamics for CopyState {
    fn predict(&self, s: &Tensor, _: &Tensor) -> Tensor {
        s.copy()
    }
    fn update(&mut self, _: &SkillBatch) -> Metrics {
        Metrics::new()
    }
}

/// Plays the actor's mode, optionally plus torch noise; counts its calls and resets.
struct ModePlanner {
    noise: f64,
    calls: usize,
    resets: usize,
}
impl Planner for ModePlanner {
    fn plan(&mut self, s: &Tensor, m: &PlanningModels<'_>) -> Plan {
        self.calls += 1;
        let mode = m.policy.mode(&s.unsqueeze(0)).squeeze_dim(0);
        let skill = (&mode + Tensor::randn([8], (Kind::Float, Device::Cpu)) * self.noise).clamp(-0.999, 0.999);
        Plan { skill, centre: mode.clamp(-0.999, 0.999), metrics: Metrics::new() }
    }
    fn reset(&mut self) {
        self.resets += 1;
    }
}

fn nets() -> (SacAgent, SkillVae) {
    tch::manual_seed(3);
    let sac = SacConfig { actor_hidden: vec![32, 32], critic_hidden: vec![32, 32], ..Default::default() };
    let skills = SkillsConfig {
        encoder_obs_hidden: vec![16, 16],
        gru_hidden: 8,
        prior_hidden: vec![16, 16],
        decoder_hidden: vec![16, 16],
        head_init_scale: 1.0,
        ..Default::default()
    };
    (SacAgent::new(&sac, Device::Cpu), SkillVae::new(&skills, Device::Cpu))
}

fn run_env() -> KitchenConfig {
    KitchenConfig {
        reward_mode: RewardMode::Training,
        max_episode_steps: STEPS,
        ..KitchenConfig::named(TaskSetName::Complete)
    }
}

#[test]
fn a_planner_playing_the_actor_mode_equals_the_actor_evaluation() {
    let _rng = TORCH_RNG.lock().unwrap_or_else(|p| p.into_inner());
    let (agent, vae) = nets();
    let explore = ExploreConfig::default();
    let reward = Optimism {
        reward: RewardMaskModel::new(&explore, Device::Cpu),
        novelty: Rnd::new(&explore, Device::Cpu),
        bonus_coef: 8.0,
    };
    let models = PlanningModels { dynamics: &CopyState, reward: &reward, policy: &agent, value: &agent };
    let model = mosaud_env::load_shared_model().expect("kitchen assets installed");
    let seeds = eval_seeds(1, 0, 3);

    let actor = evaluate_policy(&model, &run_env(), &agent.actor_copy(), &vae, &seeds, 1).unwrap();
    let mut planner = ModePlanner { noise: 0.0, calls: 0, resets: 0 };
    let planned = evaluate_planner(&model, &run_env(), &mut planner, &models, Sampled, 30, &vae, &seeds).unwrap();
    assert_eq!(planned, actor, "the same skills must give the actor's episodes");
    assert_eq!(planner.calls, 3 * STEPS.div_ceil(4), "one plan per H = 4 env steps");
    assert_eq!(planner.resets, 3 + 1, "a reset per episode, and one after the evaluation");

    // A noisy planner: its own episodes, the same ones whatever torch's state before.
    let mut noisy = ModePlanner { noise: 0.5, calls: 0, resets: 0 };
    tch::manual_seed(11);
    let a = evaluate_planner(&model, &run_env(), &mut noisy, &models, Sampled, 30, &vae, &seeds).unwrap();
    tch::manual_seed(12);
    let _ = Tensor::randn([5], (Kind::Float, Device::Cpu));
    let b = evaluate_planner(&model, &run_env(), &mut noisy, &models, Sampled, 30, &vae, &seeds).unwrap();
    assert_eq!(a, b, "episodes depend on their seeds only");
    assert_ne!(
        a.episodes[0].final_observation, actor.episodes[0].final_observation,
        "the planner's skills must reach the env"
    );

    // Without its output noise the noisy planner plays its centre, the actor's mode.
    let quiet = evaluate_planner(&model, &run_env(), &mut noisy, &models, NoiseFree, 30, &vae, &seeds).unwrap();
    assert_eq!(quiet, actor, "the noise-free output must execute Plan::centre");
}
