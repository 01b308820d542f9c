//! `mosaud sac bench --profile`: where a critic step's time goes in each precision. The step
//! of [`crate::update::critic_step_with`] cut into its phases (each timed alone, the
//! precisions taking turns; the critics' loss and gradient both by autograd and by the
//! hand-written pass that the bf16 step runs), and the single ops at the step's shapes (casts, the batched
//! matmuls, LayerNorm, the elementwise passes), forward only.

use crate::bench::{BenchOptions, Timing, agents, time};
use crate::config::SacConfig;
use crate::update::critic_target;
use mosaud_nn::precision::cast;
use mosaud_nn::{norm_relu, polyak_update};
use tch::{Kind, Tensor};

/// One row: what was timed, and its timing in each precision of the options.
#[derive(Debug, Clone)]
pub struct ProfileRow {
    pub name: String,
    pub timings: Vec<Timing>,
}

/// The phases of a critic step, then the ops of one critics' forward.
pub fn profile(config: &SacConfig, opts: &BenchOptions) -> Vec<ProfileRow> {
    let (mut agents, batches) = agents(config, opts);
    let names = [
        "target (actor at s′ + drawn target critics)",
        "critics forward + loss (autograd)",
        "backward (autograd)",
        "forward + loss + backward by hand (bf16 step)",
        "Adam step",
        "Polyak",
    ];
    let mut ms = vec![vec![Vec::new(); agents.len()]; names.len()];
    for i in 0..(opts.warmup + opts.steps.max(1)) {
        let b = &batches[i % batches.len()];
        for (k, a) in agents.iter_mut().enumerate() {
            let c = a.config.clone();
            let noise = Tensor::randn([b.len() as i64, c.skill_dim as i64], (Kind::Float, opts.device));
            let members =
                Tensor::randperm(c.num_qs as i64, (Kind::Int64, opts.device)).narrow(0, 0, c.num_min_qs as i64);
            let mut y = None;
            let t_target = time(|| y = Some(critic_target(a, b, &noise, &members)));
            let y = y.expect("timed");
            let mut loss = None;
            let t_forward = time(|| {
                let q = a.critic.q(&b.obs, &b.skills);
                loss = Some((&q - y.unsqueeze(0)).square().mean(Kind::Float));
            });
            let loss = loss.expect("timed");
            let t_backward = time(|| {
                a.critic_opt.zero_grad();
                loss.backward();
            });
            // The hand-written pass (`CriticEnsemble::mse_backward`), which the bf16 step runs; in
            // fp32 too, for comparison. Its gradient replaces autograd's for the Adam step.
            let input = Tensor::cat(&[&b.obs, &b.skills], 1);
            let t_by_hand =
                if a.critic.can_train_fused() { time(|| drop(a.critic.mse_backward(&input, &y))) } else { f64::NAN };
            let t_adam = time(|| a.critic_opt.step());
            let t_polyak = time(|| polyak_update(&a.target_vs, &a.critic_vs, 1.0 - c.tau));
            if i >= opts.warmup {
                for (row, t) in ms.iter_mut().zip([t_target, t_forward, t_backward, t_by_hand, t_adam, t_polyak]) {
                    row[k].push(t);
                }
            }
        }
    }
    let mut rows: Vec<ProfileRow> = names
        .iter()
        .zip(ms)
        .map(|(n, m)| ProfileRow { name: n.to_string(), timings: m.into_iter().map(Timing::of).collect() })
        .collect();
    let params = [&agents[0].critic_vs, &agents[0].actor_vs].map(|vs| vs.variables().into_values().collect());
    let kinds: Vec<Kind> = agents.iter().map(|a| a.precision().kind()).collect();
    rows.extend(op_rows(config, opts, &params, &kinds));
    rows
}

/// The ops of one forward of the ten critics at batch B, over all layers of their kind, on
/// inputs already in each precision; and the per-forward casts of the critic and actor
/// parameters (`params`), one op per tensor as in the forward.
fn op_rows(config: &SacConfig, opts: &BenchOptions, params: &[Vec<Tensor>; 2], kinds: &[Kind]) -> Vec<ProfileRow> {
    let (e, b) = (config.num_qs as i64, opts.batch as i64);
    let w = *config.critic_hidden.first().expect("validated");
    let (hidden, square) = (config.critic_hidden.len(), config.critic_hidden.len() - 1);
    let f32 = (Kind::Float, opts.device);
    let (x, weight, row) =
        (Tensor::randn([e, b, w], f32), Tensor::randn([e, w, w], f32), Tensor::randn([e, 1, w], f32));
    let inputs: Vec<[Tensor; 3]> = kinds.iter().map(|&k| [cast(&x, k), cast(&weight, k), cast(&row, k)]).collect();
    // Its own copies: the fused pass writes its input.
    let fused: Vec<Tensor> = inputs.iter().map(|[x, ..]| x.copy()).collect();
    type Op<'a> = Box<dyn Fn(usize) + 'a>;
    let ops: Vec<(String, Op)> = vec![
        (casts("critic", &params[0]), Box::new(|k| params[0].iter().for_each(|t| drop(cast(t, kinds[k]))))),
        (casts("actor", &params[1]), Box::new(|k| params[1].iter().for_each(|t| drop(cast(t, kinds[k]))))),
        (format!("op: cast activations [{e},{b},{w}] (fp32: none)"), Box::new(|k| drop(cast(&x, kinds[k])))),
        (
            format!("op: baddbmm [{e},{b},{w}]×[{e},{w},{w}] ×{square}"),
            Box::new(|k| {
                let [x, w, r] = &inputs[k];
                (0..square).for_each(|_| drop(r.baddbmm(x, w, 1.0, 1.0)));
            }),
        ),
        (
            format!("op: LayerNorm [{e},{b},{w}] ×{hidden}"),
            Box::new(|k| {
                (0..hidden)
                    .for_each(|_| drop(inputs[k][0].layer_norm([w], None::<Tensor>, None::<Tensor>, 1e-6, false)))
            }),
        ),
        (
            format!("op: affine + ReLU [{e},{b},{w}] ×{hidden}"),
            Box::new(|k| {
                let [x, _, r] = &inputs[k];
                (0..hidden).for_each(|_| drop(r.addcmul(x, r).relu_()));
            }),
        ),
        (
            format!("op: fused LayerNorm + affine + ReLU, in place, no grad [{e},{b},{w}] ×{hidden}"),
            Box::new(|k| {
                tch::no_grad(|| {
                    (0..hidden).for_each(|_| norm_relu::norm_scale_shift_relu_(&fused[k], &row, &row, 1e-6))
                })
            }),
        ),
    ];
    ops.iter()
        .map(|(name, op)| {
            let mut ms = vec![Vec::new(); kinds.len()];
            for i in 0..(opts.warmup + opts.steps.max(1)) {
                for (k, m) in ms.iter_mut().enumerate() {
                    let t = time(|| op(k));
                    if i >= opts.warmup {
                        m.push(t);
                    }
                }
            }
            ProfileRow { name: name.clone(), timings: ms.into_iter().map(Timing::of).collect() }
        })
        .collect()
}

fn casts(net: &str, params: &[Tensor]) -> String {
    let values: i64 = params.iter().map(|t| t.numel() as i64).sum();
    format!("op: cast the {net} parameters ({} tensors, {values})", params.len())
}
