//! `mosaud demo`: the short end-to-end job that exercises MuJoCo and tch together.
//!
//! It runs kitchen episodes through [`KitchenEnv`] (D4RL semantics: noisy observations,
//! velocity actions realised by position servos, 40 substeps per step) with smooth random
//! actions, then fits an MLP that predicts the change of the robot's joint positions from
//! (observation, action), and reports the loss before and after. Later issues replace this
//! with `mosaud train`.

use anyhow::{Result, ensure};
use mosaud_core::Env;
use mosaud_core::rng::{RandomStream, Xoshiro256};
use mosaud_core::seed::derive_seed;
use mosaud_core::torch_setup::seed_torch;
use mosaud_env::{KitchenConfig, KitchenEnv};
use mosaud_nn::{Init, Mlp, MlpConfig};
use std::time::Instant;
use tch::nn::{self, ModuleT, OptimizerConfig};
use tch::{Device, Kind, Tensor};

#[derive(clap::Args)]
pub struct DemoArgs {
    /// Episodes to simulate (up to 280 steps each).
    #[arg(long, default_value_t = 2)]
    episodes: usize,
    /// Gradient steps for the network.
    #[arg(long, default_value_t = 400)]
    train_steps: usize,
    /// Master seed (env noise, actions and network initialisation get separate streams).
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

/// Robot joints whose motion the network predicts.
const N_ROBOT: usize = mosaud_core::kitchen_dims::N_ROBOT;

pub fn run(args: &DemoArgs) -> Result<()> {
    ensure!(args.episodes > 0, "--episodes must be at least 1");
    let mut env = KitchenEnv::new(KitchenConfig::default())?;
    tracing::info!(mujoco = mosaud_env::mujoco_version(), "kitchen model loaded");
    let (obs_dim, act_dim) = (env.observation_dim(), env.action_dim());

    // 1. Simulate.
    let mut rng = Xoshiro256::seed_from_u64(derive_seed(args.seed, "demo/actions"));
    let (mut inputs, mut targets): (Vec<f32>, Vec<f32>) = (Vec::new(), Vec::new());
    let (mut steps, mut completed) = (0usize, 0usize);
    let t0 = Instant::now();
    for episode in 0..args.episodes {
        let mut obs = env.reset(derive_seed(args.seed, "env/demo").wrapping_add(episode as u64))?;
        let mut action = vec![0.0f32; act_dim];
        loop {
            for a in action.iter_mut() {
                // Smooth random walk in [-1, 1], so the arm moves rather than jitters.
                *a = (0.9 * *a + 0.3 * rng.next_signed() as f32).clamp(-1.0, 1.0);
            }
            let step = env.step(&action)?;
            inputs.extend(obs.iter().chain(action.iter()));
            targets.extend(step.observation[..N_ROBOT].iter().zip(&obs[..N_ROBOT]).map(|(b, a)| b - a));
            steps += 1;
            obs = step.observation;
            if step.terminated || step.truncated {
                completed += step.info.completion_count();
                break;
            }
        }
    }
    let sim_s = t0.elapsed().as_secs_f64();
    println!(
        "simulated {steps} kitchen env steps in {sim_s:.2} s ({:.0} env steps/s); random actions completed {completed} task(s)",
        steps as f64 / sim_s
    );

    // 2. Fit Δq ≈ f(obs, a).
    seed_torch(derive_seed(args.seed, "torch"));
    let n = steps as i64;
    let width = (obs_dim + act_dim) as i64;
    let x = Tensor::from_slice(&inputs).view([n, width]);
    let y = Tensor::from_slice(&targets).view([n, N_ROBOT as i64]) * 10.0; // a friendlier scale
    let vs = nn::VarStore::new(Device::Cpu);
    let net = Mlp::new(
        &vs.root(),
        width,
        N_ROBOT as i64,
        &MlpConfig::relu(&[128, 128]),
        Init::XAVIER_UNIFORM,
        Init::XAVIER_UNIFORM,
    );
    let mut opt = nn::Adam::default().build(&vs, 1e-3)?;
    let loss = |net: &Mlp| (net.forward_t(&x, false) - &y).square().mean(Kind::Float);
    let before = tch::no_grad(|| loss(&net)).double_value(&[]);
    let t1 = Instant::now();
    for _ in 0..args.train_steps {
        let l = loss(&net);
        opt.backward_step(&l);
    }
    let after = tch::no_grad(|| loss(&net)).double_value(&[]);
    println!(
        "trained a {width}→128→128→{N_ROBOT} MLP for {} Adam steps in {:.2} s: loss {before:.4} → {after:.4} ({:.1}× lower)",
        args.train_steps,
        t1.elapsed().as_secs_f64(),
        before / after.max(1e-12)
    );
    Ok(())
}
