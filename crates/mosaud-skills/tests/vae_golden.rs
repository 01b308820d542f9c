//! Golden tests: the GRU, encoder, prior, decoder, KL, NLL and gradients against torch.
//!
//! The fixture comes from `vae_golden.py` beside this file (torch 2.15 of the project venv):
//! `$MOSAUD_VENV/bin/python crates/mosaud-skills/tests/vae_golden.py` regenerates it.

use mosaud_skills::{SkillVae, SkillsConfig};
use std::collections::HashMap;
use tch::{Device, Tensor};

fn fixture() -> HashMap<String, Tensor> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/vae_golden.npz");
    Tensor::read_npz(path).unwrap_or_else(|e| panic!("reading {path}: {e}")).into_iter().collect()
}

fn config() -> SkillsConfig {
    SkillsConfig {
        encoder_obs_hidden: vec![16, 16],
        gru_hidden: 12,
        prior_hidden: vec![16, 16],
        decoder_hidden: vec![16, 16],
        ..Default::default()
    }
}

/// The model with the fixture's weights (MLPs by name, the GRU through `load_torch`).
fn model(f: &HashMap<String, Tensor>) -> SkillVae {
    let mut vae = SkillVae::new(&config(), Device::Cpu);
    let gru: Vec<(String, Tensor)> =
        f.iter().filter_map(|(k, v)| k.strip_prefix("gru.").map(|n| (n.to_string(), v.shallow_clone()))).collect();
    vae.gru_mut().load_torch(&gru).unwrap();
    let mut vars = vae.var_store().variables();
    for (name, dst) in vars.iter_mut() {
        if name.starts_with("encoder.gru.") {
            continue;
        }
        let src = f.get(&format!("w.{name}")).unwrap_or_else(|| panic!("fixture lacks w.{name}"));
        tch::no_grad(|| dst.copy_(src));
    }
    vae
}

fn assert_close(what: &str, got: &Tensor, want: &Tensor, tol: f64) {
    assert_eq!(got.size(), want.size(), "{what}: shape");
    let d = (got - want).abs().max().double_value(&[]);
    assert!(d < tol, "{what}: max |Δ| = {d:e} ≥ {tol:e}");
}

#[test]
fn gru_matches_torch_nn_gru() {
    let f = fixture();
    let mut vae = model(&f);
    let out = vae.gru_mut().forward(&f["io.gru_in"]);
    assert_close("GRU output", &out, &f["io.gru_out"], 1e-5);
}

#[test]
fn forward_loss_and_gradients_match_torch() {
    let f = fixture();
    let vae = model(&f);
    let (obs, act, eps) = (&f["io.obs"], &f["io.actions"], &f["io.eps"]);
    let (m, ls) = vae.posterior(obs, act);
    assert_close("posterior mean", &m, &f["io.enc_mean"], 1e-5);
    assert_close("posterior log-std", &ls, &f["io.enc_log_std"], 1e-5);
    let (pm, pls) = vae.prior(&obs.select(1, 0));
    assert_close("prior mean", &pm, &f["io.prior_mean"], 1e-5);
    assert_close("prior log-std", &pls, &f["io.prior_log_std"], 1e-5);
    let z = &m + ls.exp() * eps;
    let (dm, dls) = vae.decode(obs, &z.unsqueeze(1).expand([-1, 4, -1], false));
    assert_close("decoder mean", &dm, &f["io.dec_mean"], 1e-5);
    assert_close("decoder log-std (clipped)", &dls, &f["io.dec_log_std"], 1e-5);

    let l = vae.loss_with_noise(obs, act, eps);
    assert_close("NLL", &l.nll, &f["io.nll"], 1e-5);
    assert_close("KL", &l.kl, &f["io.kl"], 1e-5);
    assert_close("loss", &l.loss, &f["io.loss"], 1e-5);

    l.loss.backward();
    let vars = vae.var_store().variables();
    assert_close("∂loss/∂proj.weight", &vars["encoder.proj.weight"].grad(), &f["grad.encoder.proj.weight"], 1e-5);
    assert_close("∂loss/∂proj.bias", &vars["encoder.proj.bias"].grad(), &f["grad.encoder.proj.bias"], 1e-5);
    assert_close(
        "∂loss/∂weight_hh_l0_reverse",
        &vars["encoder.gru.l0.w_hh"].grad().get(1),
        &f["grad.gru.weight_hh_l0_reverse"],
        1e-5,
    );
    assert_close("∂loss/∂weight_ih_l1", &vars["encoder.gru.l1.w_ih"].grad().get(0), &f["grad.gru.weight_ih_l1"], 1e-5);
}
