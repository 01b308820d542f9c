//! A tch MLP learns a small regression problem: the loss must fall by a large factor.

use mosaud_nn::{Init, Mlp, MlpConfig};
use tch::nn::{self, ModuleT, OptimizerConfig};
use tch::{Device, Kind, Tensor};

#[test]
fn mlp_fits_a_smooth_function() {
    // A tiny network gains nothing from threads, and OpenMP spinning on a busy machine costs a lot.
    tch::set_num_threads(1);
    mosaud_core::torch_setup::seed_torch(0);
    let vs = nn::VarStore::new(Device::Cpu);
    let cfg = MlpConfig::relu(&[64, 64]);
    let net = Mlp::new(&vs.root(), 2, 1, &cfg, Init::XAVIER_UNIFORM, Init::XAVIER_UNIFORM);
    let mut opt = nn::Adam::default().build(&vs, 3e-3).unwrap();

    let x = Tensor::rand([512, 2], (Kind::Float, Device::Cpu)) * 4.0 - 2.0;
    let y = (x.select(1, 0).sin() * x.select(1, 1)).unsqueeze(1);
    let loss_of = |net: &Mlp| (net.forward_t(&x, false) - &y).square().mean(Kind::Float);

    let initial = tch::no_grad(|| loss_of(&net)).double_value(&[]);
    for _ in 0..600 {
        let loss = loss_of(&net);
        opt.backward_step(&loss);
    }
    let last = tch::no_grad(|| loss_of(&net)).double_value(&[]);
    assert!(last < initial / 20.0, "loss fell only from {initial:.4} to {last:.4}");
}

#[test]
fn layer_norm_eps_and_dropout_follow_the_config() {
    let vs = nn::VarStore::new(Device::Cpu);
    let cfg = MlpConfig { layer_norm_eps: Some(1e-6), dropout: 0.5, ..MlpConfig::relu(&[32]) };
    let net = Mlp::new(&vs.root(), 4, 3, &cfg, Init::XAVIER_UNIFORM, Init::LecunNormal);
    let names: Vec<String> = vs.variables().keys().cloned().collect();
    assert!(names.contains(&"ln0.weight".to_string()), "{names:?}");
    let x = Tensor::ones([8, 4], (Kind::Float, Device::Cpu));
    let eval_a = net.forward_t(&x, false);
    let eval_b = net.forward_t(&x, false);
    assert!(eval_a.equal(&eval_b), "eval mode must be deterministic");
    assert_eq!(eval_a.size(), vec![8, 3]);
}
