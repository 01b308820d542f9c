//! `mosaud sac bench`: the critic step of the batched ensemble against the same step written
//! the plain way (ten separate tch critics in a loop, torch's own Adam), interleaved step by
//! step in one process so machine noise hits both alike; and one whole update round.

use crate::agent::SacAgent;
use crate::config::SacConfig;
use crate::update::{critic_step, update_round};
use mosaud_core::SkillBatch;
use std::time::Instant;
use tch::nn::{self, Module, OptimizerConfig};
use tch::{Device, Kind, Tensor};

/// What to time.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    pub batch: usize,
    /// Timed steps (and rounds).
    pub steps: usize,
    pub warmup: usize,
    /// Critic steps per round (the reference's UTD ratio, 20).
    pub utd: usize,
    pub device: Device,
}

/// Milliseconds per call: minimum and median.
#[derive(Debug, Clone, Copy)]
pub struct Timing {
    pub min_ms: f64,
    pub median_ms: f64,
}

impl Timing {
    fn of(mut ms: Vec<f64>) -> Self {
        ms.sort_by(f64::total_cmp);
        Self { min_ms: ms[0], median_ms: ms[ms.len() / 2] }
    }
}

/// The measurements.
#[derive(Debug, Clone)]
pub struct BenchReport {
    pub critic_step: Timing,
    pub eager_critic_step: Timing,
    pub round: Timing,
    /// Analytic FLOPs of one critic step (forward of the drawn target critics, the critics and
    /// the actor at s′; backward of the critics).
    pub critic_step_flops: f64,
}

/// Σ in·out over the layers of an MLP with these widths.
fn macs(widths: &[i64]) -> f64 {
    widths.windows(2).map(|w| (w[0] * w[1]) as f64).sum()
}

/// Analytic FLOPs of one critic step (2 per multiply-add; elementwise work left out).
pub fn critic_step_flops(c: &SacConfig, batch: usize) -> f64 {
    let (s, z) = (c.obs_dim as i64, c.skill_dim as i64);
    let critic: Vec<i64> = [s + z].into_iter().chain(c.critic_hidden.iter().copied()).chain([1]).collect();
    let actor: Vec<i64> = [s].into_iter().chain(c.actor_hidden.iter().copied()).chain([2 * z]).collect();
    let f = macs(&critic);
    // Backward: weight gradients (f) and input gradients (f minus the first layer's).
    let backward = 2.0 * f - ((s + z) * critic[1]) as f64;
    // The target uses only the `num_min_qs` members it draws.
    let (e, k) = (c.num_qs as f64, c.num_min_qs as f64);
    2.0 * batch as f64 * (e * (f + backward) + k * f + macs(&actor))
}

/// The plain critic step: ten `nn::Sequential` critics and their targets, one after another.
struct EagerCritics {
    vs: nn::VarStore,
    target_vs: nn::VarStore,
    nets: Vec<nn::Sequential>,
    targets: Vec<nn::Sequential>,
    opt: nn::Optimizer,
    config: SacConfig,
}

fn plain_critic(p: nn::Path, c: &SacConfig) -> nn::Sequential {
    let mut seq = nn::seq();
    let mut width = (c.obs_dim + c.skill_dim) as i64;
    for (i, &h) in c.critic_hidden.iter().enumerate() {
        let ln = nn::LayerNormConfig { eps: c.layer_norm_eps, ..Default::default() };
        seq = seq
            .add(nn::linear(&p / format!("l{i}"), width, h, Default::default()))
            .add(nn::layer_norm(&p / format!("ln{i}"), vec![h], ln))
            .add_fn(|x| x.relu());
        width = h;
    }
    seq.add(nn::linear(&p / "out", width, 1, Default::default()))
}

impl EagerCritics {
    fn new(c: &SacConfig, device: Device) -> Self {
        let vs = nn::VarStore::new(device);
        let mut target_vs = nn::VarStore::new(device);
        let nets: Vec<_> = (0..c.num_qs).map(|e| plain_critic(vs.root() / format!("q{e}"), c)).collect();
        let targets: Vec<_> = (0..c.num_qs).map(|e| plain_critic(target_vs.root() / format!("q{e}"), c)).collect();
        target_vs.copy(&vs).expect("same critics");
        let opt = nn::Adam::default().build(&vs, c.critic_adam.lr).expect("torch Adam");
        Self { vs, target_vs, nets, targets, opt, config: c.clone() }
    }

    fn step(&mut self, agent: &SacAgent, b: &SkillBatch) {
        let c = &self.config;
        let members = Tensor::randperm(c.num_qs as i64, (Kind::Int64, Device::Cpu)).narrow(0, 0, c.num_min_qs as i64);
        let y = tch::no_grad(|| {
            let (next_skill, _) = agent.actor().dist(&b.next_obs).sample();
            let x = Tensor::cat(&[&b.next_obs, &next_skill], 1);
            let q: Vec<Tensor> = self.targets.iter().map(|n| n.forward(&x).squeeze_dim(-1)).collect();
            let q = Tensor::stack(&q, 0).index_select(0, &members.to_device(x.device())).amin(0, false);
            &b.rewards + &b.masks * c.gamma * q
        });
        let x = Tensor::cat(&[&b.obs, &b.skills], 1);
        let q: Vec<Tensor> = self.nets.iter().map(|n| n.forward(&x).squeeze_dim(-1)).collect();
        let loss = (Tensor::stack(&q, 0) - y.unsqueeze(0)).square().mean(Kind::Float);
        self.opt.backward_step(&loss);
        mosaud_nn::polyak_update(&self.target_vs, &self.vs, 1.0 - c.tau);
    }
}

fn time(f: impl FnOnce()) -> f64 {
    let t = Instant::now();
    f();
    t.elapsed().as_secs_f64() * 1e3
}

/// Runs the benchmark with the reference architecture of `config`.
pub fn run_bench(config: &SacConfig, opts: &BenchOptions) -> BenchReport {
    let mut agent = SacAgent::new(config, opts.device);
    let mut eager = EagerCritics::new(config, opts.device);
    let batches: Vec<SkillBatch> = (0..opts.utd.max(1))
        .map(|_| SkillBatch::random(opts.batch, config.obs_dim, config.skill_dim, opts.device))
        .collect();
    for _ in 0..opts.warmup {
        critic_step(&mut agent, &batches[0]);
        eager.step(&agent, &batches[0]);
    }
    let (mut fused, mut plain) = (Vec::new(), Vec::new());
    for i in 0..opts.steps.max(1) {
        let b = &batches[i % batches.len()];
        fused.push(time(|| drop(critic_step(&mut agent, b))));
        plain.push(time(|| eager.step(&agent, b)));
    }
    let rounds: Vec<f64> =
        (0..opts.steps.clamp(1, 10)).map(|_| time(|| drop(update_round(&mut agent, &batches)))).collect();
    BenchReport {
        critic_step: Timing::of(fused),
        eager_critic_step: Timing::of(plain),
        round: Timing::of(rounds),
        critic_step_flops: critic_step_flops(config, opts.batch),
    }
}
