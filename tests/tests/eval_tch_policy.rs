//! `mosaud_env::evaluate` with a real tch network as the policy, on two threads: each worker
//! owns its own copy of the weights (tensors are `Send`, not `Sync`), and the results equal
//! a serial run's bit for bit.

use mosaud_env::{EpisodePolicy, EvalOptions, KitchenConfig, evaluate, load_shared_model};
use mosaud_nn::{Init, Mlp, MlpConfig};
use tch::nn::{self, ModuleT};
use tch::{Device, Kind, Tensor};

/// A deterministic tanh-MLP policy over the 30-d observation: what an actor's mode is.
struct TchPolicy {
    _vs: nn::VarStore,
    net: Mlp,
}

impl TchPolicy {
    /// A network with the weights of `source` (a deep copy: no storage is shared).
    fn copy_of(source: &nn::VarStore) -> Self {
        let mut vs = nn::VarStore::new(Device::Cpu);
        let net = build(&vs);
        vs.copy(source).expect("same architecture");
        Self { _vs: vs, net }
    }
}

/// The episode needs no state of its own: the action is the network's output.
impl EpisodePolicy for TchPolicy {
    type Episode = ();
    fn begin(&mut self, _seed: u64) {}
    fn act(&mut self, _: &mut (), obs: &[f32]) -> Vec<f32> {
        let x = Tensor::from_slice(obs).unsqueeze(0);
        let a = tch::no_grad(|| self.net.forward_t(&x, false).tanh().squeeze_dim(0));
        Vec::try_from(a.to_kind(Kind::Float)).expect("a float vector")
    }
}

fn build(vs: &nn::VarStore) -> Mlp {
    Mlp::new(&vs.root(), 30, 9, &MlpConfig::relu(&[64, 64]), Init::LecunNormal, Init::LecunNormal)
}

#[test]
fn a_tch_policy_evaluates_on_two_threads_as_on_one() {
    tch::manual_seed(11);
    let source = nn::VarStore::new(Device::Cpu);
    let _ = build(&source);
    let model = load_shared_model().expect("kitchen assets (run `cargo xtask setup`)");
    let config = KitchenConfig { max_episode_steps: 30, ..KitchenConfig::default() };
    let seeds = [42u64, 43, 44, 45];
    let mut workers_made = 0;
    let parallel = evaluate(&model, &config, &seeds, EvalOptions { threads: 2 }, || {
        workers_made += 1;
        TchPolicy::copy_of(&source)
    })
    .unwrap();
    assert_eq!(workers_made, 2, "one worker (one network copy) per thread");
    let serial = evaluate(&model, &config, &seeds, EvalOptions { threads: 1 }, || TchPolicy::copy_of(&source)).unwrap();
    assert_eq!(parallel, serial);
    assert!(parallel.iter().all(|r| r.steps == 30));
    // The network drives the arm: episodes with different noise end in different states.
    assert_ne!(parallel[0].final_observation, parallel[1].final_observation);
}
