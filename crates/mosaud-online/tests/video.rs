//! A recorded evaluation episode (`online.video_every`, `mosaud render agent`) is the
//! evaluated one: the same result as in `evaluate_policy` / `evaluate_prior`, one shot per
//! state with the true qpos, and nothing drawn from torch. No rendering here (see
//! `mosaud-render`'s and `mosaud-cli`'s render tests).

use mosaud_env::{KitchenConfig, RewardMode, TaskSetName};
use mosaud_online::eval::{eval_seeds, evaluate_policy, evaluate_prior};
use mosaud_online::video::{record_policy_episode, video_path};
use mosaud_sac::{SacAgent, SacConfig};
use mosaud_skills::{SkillVae, SkillsConfig};
use tch::{Device, Kind, Tensor};

const STEPS: usize = 24;

#[test]
fn a_recorded_episode_is_the_evaluated_one() {
    tch::manual_seed(2);
    let sac = SacConfig { actor_hidden: vec![32, 32], critic_hidden: vec![32, 32], ..Default::default() };
    let skills = SkillsConfig {
        encoder_obs_hidden: vec![16, 16],
        gru_hidden: 8,
        prior_hidden: vec![16, 16],
        decoder_hidden: vec![16, 16],
        head_init_scale: 1.0,
        ..Default::default()
    };
    let (agent, vae) = (SacAgent::new(&sac, Device::Cpu), SkillVae::new(&skills, Device::Cpu));
    let run_env = KitchenConfig {
        reward_mode: RewardMode::Training,
        max_episode_steps: STEPS,
        ..KitchenConfig::named(TaskSetName::Complete)
    };
    let model = mosaud_env::load_shared_model().expect("kitchen assets installed");
    let seeds = eval_seeds(1, 3, 2);
    let actor = agent.actor_copy();
    let evaluated = evaluate_policy(&model, &run_env, &actor, &vae, &seeds, 2).unwrap();
    tch::manual_seed(9);
    let recorded = record_policy_episode(&model, &run_env, Some(&actor), &vae, seeds[1]).unwrap();
    let after = Tensor::randn([3], (Kind::Float, Device::Cpu));
    tch::manual_seed(9);
    assert_eq!(after, Tensor::randn([3], (Kind::Float, Device::Cpu)), "recording drew from torch");
    assert_eq!(recorded.result, evaluated.episodes[1]);
    assert_eq!(recorded.shots.len(), STEPS + 1);
    let c = &recorded.shots[STEPS].caption;
    assert_eq!(
        (c.step, c.skill, c.title.as_str()),
        (STEPS, Some((STEPS - 1) / 4), format!("eval seed {}", seeds[1]).as_str())
    );
    assert_eq!(c.tasks.len(), 4, "the four kitchen-complete targets are listed");
    assert!(recorded.shots.iter().all(|s| s.qpos.len() == 30));
    assert_ne!(recorded.shots[0].qpos, recorded.shots[STEPS].qpos, "the arm moved");

    let prior = evaluate_prior(&model, &run_env, &vae, &seeds[..1], 1).unwrap();
    assert_eq!(record_policy_episode(&model, &run_env, None, &vae, seeds[0]).unwrap().result, prior.episodes[0]);
    assert!(video_path("runs/x".as_ref(), 600).ends_with("videos/eval-000000600.gif"));
}
