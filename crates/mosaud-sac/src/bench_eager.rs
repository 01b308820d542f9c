//! The baseline of `mosaud sac bench`: the critic step written the plain way, ten separate
//! tch `nn::Sequential` critics and their targets in a loop, torch's own Adam (issue 15).

use crate::agent::SacAgent;
use crate::config::SacConfig;
use mosaud_core::SkillBatch;
use tch::nn::{self, Module, OptimizerConfig};
use tch::{Device, Kind, Tensor};

/// The plain critic step: ten `nn::Sequential` critics and their targets, one after another.
pub(crate) struct EagerCritics {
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
    pub(crate) fn new(c: &SacConfig, device: Device) -> Self {
        let vs = nn::VarStore::new(device);
        let mut target_vs = nn::VarStore::new(device);
        let nets: Vec<_> = (0..c.num_qs).map(|e| plain_critic(vs.root() / format!("q{e}"), c)).collect();
        let targets: Vec<_> = (0..c.num_qs).map(|e| plain_critic(target_vs.root() / format!("q{e}"), c)).collect();
        target_vs.copy(&vs).expect("same critics");
        let opt = nn::Adam::default().build(&vs, c.critic_adam.lr).expect("torch Adam");
        Self { vs, target_vs, nets, targets, opt, config: c.clone() }
    }

    pub(crate) fn step(&mut self, agent: &SacAgent, b: &SkillBatch) {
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
