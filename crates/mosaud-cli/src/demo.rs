//! `mosaud demo`: the short end-to-end job that exercises MuJoCo and tch together.
//!
//! It runs kitchen episodes with smooth random joint-velocity actions (D4RL's mapping:
//! servo target = qpos + 2·a·0.08, 40 substeps per step), then fits an MLP that predicts the
//! change of the robot's joint positions from (qpos, action), and reports the loss before and
//! after. Later issues replace this with `mosaud train`.

use anyhow::{ensure, Result};
use mosaud_core::seed::{derive_seed, seed_torch, splitmix64};
use mosaud_nn::{Init, Mlp, MlpConfig};
use std::time::Instant;
use tch::nn::{self, ModuleT, OptimizerConfig};
use tch::{Device, Kind, Tensor};

#[derive(clap::Args)]
pub struct DemoArgs {
    /// Episodes to simulate (280 steps each).
    #[arg(long, default_value_t = 2)]
    episodes: usize,
    /// Gradient steps for the network.
    #[arg(long, default_value_t = 400)]
    train_steps: usize,
    /// Master seed (actions and network initialisation).
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

const STEPS: usize = 280;
const SUBSTEPS: usize = 40;

fn uniform(state: &mut u64) -> f64 {
    *state = splitmix64(*state);
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

pub fn run(args: &DemoArgs) -> Result<()> {
    ensure!(args.episodes > 0, "--episodes must be at least 1");
    let assets = mosaud_env::AssetDir::locate()?;
    let model = mosaud_env::load_kitchen_model(&assets)?;
    tracing::info!(mujoco = mosaud_env::mujoco_version(), "kitchen model loaded");

    // 1. Simulate.
    let mut rng = derive_seed(args.seed, "demo/actions");
    let (mut inputs, mut targets) = (Vec::new(), Vec::new());
    let t0 = Instant::now();
    for _ in 0..args.episodes {
        let mut data = model.make_data();
        let mut action = [0.0f64; 9];
        for _ in 0..STEPS {
            let q: Vec<f64> = data.qpos()[..9].to_vec();
            for a in action.iter_mut() {
                // Smooth random walk in [-1, 1], so the arm moves rather than jitters.
                *a = (0.9 * *a + 0.3 * (2.0 * uniform(&mut rng) - 1.0)).clamp(-1.0, 1.0);
            }
            for j in 0..9 {
                data.ctrl_mut()[j] = q[j] + 2.0 * action[j] * 0.08;
            }
            for _ in 0..SUBSTEPS {
                data.step();
            }
            let q2 = &data.qpos()[..9];
            ensure!(q2.iter().all(|v| v.is_finite()), "simulation diverged");
            inputs.extend(q.iter().chain(action.iter()).map(|&v| v as f32));
            targets.extend(q2.iter().zip(&q).map(|(b, a)| (b - a) as f32));
        }
    }
    let sim_s = t0.elapsed().as_secs_f64();
    let n = (args.episodes * STEPS) as i64;
    println!("simulated {n} env steps ({} substeps) in {sim_s:.2} s: {:.0} env steps/s", n as usize * SUBSTEPS, n as f64 / sim_s);

    // 2. Fit Δq ≈ f(q, a).
    seed_torch(derive_seed(args.seed, "torch"));
    let x = Tensor::from_slice(&inputs).view([n, 18]);
    let y = Tensor::from_slice(&targets).view([n, 9]) * 10.0; // decimetres: a friendlier scale
    let vs = nn::VarStore::new(Device::Cpu);
    let net = Mlp::new(&vs.root(), 18, 9, &MlpConfig::relu(&[128, 128]), Init::XAVIER_UNIFORM, Init::XAVIER_UNIFORM);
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
        "trained a 18→128→128→9 MLP for {} Adam steps in {:.2} s: loss {before:.4} → {after:.4} ({:.1}× lower)",
        args.train_steps,
        t1.elapsed().as_secs_f64(),
        before / after.max(1e-12)
    );
    Ok(())
}
