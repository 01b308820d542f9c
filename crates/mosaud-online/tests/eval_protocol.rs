//! The evaluation protocol (§12) on the real kitchen with small random networks: thread-count
//! independence, repeatability, seed dependence, one skill per H steps, the decoder copy,
//! the eval env's reward mode, the seeds and the metric names.

use mosaud_core::tanh_space::from_tanh;
use mosaud_env::{KitchenConfig, RewardMode, TaskSetName};
use mosaud_online::eval::{EvalOutcome, eval_env_config, eval_seeds, evaluate_policy, evaluate_prior};
use mosaud_sac::{ActorCopy, FrozenGaussianMlp, SacAgent, SacConfig};
use mosaud_skills::{SkillVae, SkillsConfig};
use std::collections::HashSet;
use std::sync::{Mutex, MutexGuard};
use tch::{Device, Kind, Tensor};

const STEPS: usize = 40;

/// Torch's generator is global and the tests run in parallel: each test seeds and draws
/// while holding this.
static TORCH_RNG: Mutex<()> = Mutex::new(());

fn torch_rng() -> MutexGuard<'static, ()> {
    TORCH_RNG.lock().unwrap_or_else(|p| p.into_inner())
}

fn nets(seed: i64) -> (ActorCopy, SkillVae) {
    let (agent, vae) = agent_and_vae(seed);
    (agent.actor_copy(), vae)
}

fn agent_and_vae(seed: i64) -> (SacAgent, SkillVae) {
    tch::manual_seed(seed);
    let sac = SacConfig {
        obs_dim: 30,
        skill_dim: 8,
        actor_hidden: vec![32, 32],
        critic_hidden: vec![32, 32],
        ..Default::default()
    };
    let skills = SkillsConfig {
        obs_dim: 30,
        action_dim: 9,
        skill_dim: 8,
        horizon: 4,
        encoder_obs_hidden: vec![16, 16],
        gru_hidden: 8,
        prior_hidden: vec![16, 16],
        decoder_hidden: vec![16, 16],
        ..Default::default()
    };
    // A larger head scale than the reference's 0.01, so that the skill visibly moves the
    // decoder's mean in these untrained networks.
    let skills = SkillsConfig { head_init_scale: 1.0, ..skills };
    (SacAgent::new(&sac, Device::Cpu), SkillVae::new(&skills, Device::Cpu))
}

fn run_env() -> KitchenConfig {
    // The run's training env; the evaluation must switch it to online semantics itself.
    KitchenConfig {
        reward_mode: RewardMode::Training,
        max_episode_steps: STEPS,
        ..KitchenConfig::named(TaskSetName::Complete)
    }
}

fn eval(actor: &ActorCopy, vae: &SkillVae, seeds: &[u64], threads: usize) -> EvalOutcome {
    let model = mosaud_env::load_shared_model().expect("kitchen assets installed");
    evaluate_policy(&model, &run_env(), actor, vae, seeds, threads).expect("evaluation runs")
}

#[test]
fn threads_repeats_and_seeds() {
    let _rng = torch_rng();
    let (actor, vae) = nets(0);
    let seeds = eval_seeds(1, 0, 4);
    let serial = eval(&actor, &vae, &seeds, 1);
    assert_eq!(serial.round, 0, "the caller sets the round");
    assert_eq!(serial.episodes.len(), 4);
    assert_eq!(serial.episodes.iter().map(|e| e.seed).collect::<Vec<_>>(), seeds, "results in seed order");
    for e in &serial.episodes {
        assert_eq!(e.steps, STEPS, "random nets complete no task set in {STEPS} steps");
        assert!(e.truncated && !e.terminated);
        assert_eq!(e.final_observation.len(), 30);
    }
    // One skill per H = 4 env steps.
    assert_eq!(serial.skill_decisions, vec![STEPS.div_ceil(4); 4]);

    let parallel = eval(&actor, &vae, &seeds, 2);
    assert_eq!(parallel, serial, "2 threads must equal 1 thread");
    assert_eq!(eval(&actor, &vae, &seeds, 1), serial, "the same seeds twice must give the same episodes");

    let other = eval(&actor, &vae, &eval_seeds(1, 1, 4), 1);
    for (a, b) in serial.episodes.iter().zip(&other.episodes) {
        assert_ne!(a.final_observation, b.final_observation, "different seeds, same final observation");
    }
    // Within one evaluation the episodes differ too.
    assert_ne!(serial.episodes[0].final_observation, serial.episodes[1].final_observation);

    // The weights matter: other networks, same seeds → other episodes.
    let (actor2, vae2) = nets(1);
    assert_ne!(eval(&actor2, &vae2, &seeds, 1).episodes[0].final_observation, serial.episodes[0].final_observation);
}

#[test]
fn evaluation_draws_nothing_from_torch() {
    let _rng = torch_rng();
    let (agent, vae) = agent_and_vae(0);
    let seeds = eval_seeds(1, 0, 2);
    tch::manual_seed(5);
    let _ = eval(&agent.actor_copy(), &vae, &seeds, 2);
    let after = Tensor::randn([4], (Kind::Float, Device::Cpu));
    tch::manual_seed(5);
    assert!(after.equal(&Tensor::randn([4], (Kind::Float, Device::Cpu))));
}

#[test]
fn decoder_copy_equals_the_vae() {
    let _rng = torch_rng();
    let (_, vae) = nets(2);
    let c = vae.config();
    let dec = FrozenGaussianMlp::from_named(&vae.named_tensors(), "decoder.", (c.log_std_min, c.log_std_max)).unwrap();
    let s = Tensor::randn([6, 30], (Kind::Float, Device::Cpu));
    let skill = Tensor::rand([6, 8], (Kind::Float, Device::Cpu)) * 2.0 - 1.0;
    let z = from_tanh(&skill);
    let (m, ls) = tch::no_grad(|| vae.decode(&s, &z));
    let (m2, ls2) = dec.forward(&Tensor::cat(&[&s, &z], -1));
    assert!(m.equal(&m2) && ls.equal(&ls2));
    assert_eq!((dec.input_dim(), dec.output_dim()), (38, 9));
}

#[test]
fn seeds_env_config_and_metrics() {
    let _rng = torch_rng();
    let a = eval_seeds(7, 0, 10);
    assert_eq!(a, eval_seeds(7, 0, 10));
    let mut all = HashSet::new();
    for round in 0..31 {
        all.extend(eval_seeds(7, round, 10));
    }
    assert_eq!(all.len(), 310, "seeds distinct over rounds and episodes");
    assert_ne!(a, eval_seeds(8, 0, 10));

    let env = eval_env_config(&run_env());
    assert_eq!(env.reward_mode, RewardMode::Online);
    assert_eq!(KitchenConfig { reward_mode: RewardMode::Training, ..env.clone() }, run_env());

    let (actor, vae) = nets(0);
    let out = eval(&actor, &vae, &eval_seeds(1, 0, 2), 1);
    let m = out.metrics();
    assert_eq!(m.get("evaluation/return"), Some(out.mean_return));
    assert_eq!(m.get("evaluation/episode_length"), Some(STEPS as f64));
    for name in ["microwave", "kettle", "light_switch", "slide_cabinet"] {
        assert!(m.get(&format!("evaluation/{name}_rate")).is_some(), "missing rate for {name}");
    }
    assert_eq!(out.task_rates.len(), 4);
    assert!(m.iter().all(|(k, _)| k.starts_with("evaluation/") && !k.contains(' ')));

    // The high level follows the skill model's horizon: H = 3 → ⌈40 / 3⌉ decisions.
    let h3 = SkillVae::new(&SkillsConfig { horizon: 3, ..vae.config().clone() }, Device::Cpu);
    assert_eq!(eval(&actor, &h3, &eval_seeds(1, 0, 1), 1).skill_decisions, vec![STEPS.div_ceil(3)]);

    // A shape mismatch is a config error, not a panic.
    let model = mosaud_env::load_shared_model().unwrap();
    let wrong = SkillVae::new(&SkillsConfig { skill_dim: 4, ..vae.config().clone() }, Device::Cpu);
    let e = evaluate_policy(&model, &run_env(), &actor, &wrong, &[1], 1).unwrap_err();
    assert!(e.to_string().contains("skill_dim"), "{e}");
}

/// The no-learning baseline's evaluation: skills sampled from the prior with the episode's own
/// stream, so it is repeatable, thread-count independent, draws nothing from torch, and
/// differs from the actor's evaluation of the same seeds.
#[test]
fn prior_evaluation_is_repeatable_and_leaves_torch_alone() {
    let _rng = torch_rng();
    let (actor, vae) = nets(3);
    let model = mosaud_env::load_shared_model().expect("kitchen assets installed");
    let seeds = eval_seeds(1, 0, 3);
    tch::manual_seed(5);
    let serial = evaluate_prior(&model, &run_env(), &vae, &seeds, 1).expect("evaluation runs");
    let after = Tensor::randn([4], (Kind::Float, Device::Cpu));
    tch::manual_seed(5);
    assert!(after.equal(&Tensor::randn([4], (Kind::Float, Device::Cpu))), "the prior's noise came from torch");
    assert_eq!(serial.skill_decisions, vec![STEPS.div_ceil(4); 3]);
    assert_eq!(evaluate_prior(&model, &run_env(), &vae, &seeds, 2).unwrap(), serial, "2 threads must equal 1");
    let with_actor = eval(&actor, &vae, &seeds, 1);
    assert_ne!(with_actor.episodes[0].final_observation, serial.episodes[0].final_observation);
    assert_ne!(serial.episodes[0].final_observation, serial.episodes[1].final_observation);
}
