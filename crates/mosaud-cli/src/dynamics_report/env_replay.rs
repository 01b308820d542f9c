//! The `env` columns: the held-out episodes replayed from their noise seeds to recreate the
//! simulator state of each row, and the labelled skills executed from it with the decoder.

use super::*;

/// The executed states per window (`[m, S]`, m ≤ the window's length), or why there are none.
pub(super) enum EnvColumns {
    Absent(String),
    Present { targets: Vec<Tensor>, windows: usize, failed: usize, every: usize },
}

pub(super) fn bits_differ(a: &[f32], b: &[f32]) -> Option<usize> {
    a.iter().zip(b).position(|(x, y)| x.to_bits() != y.to_bits())
}

pub(super) struct Held<'a> {
    pub(super) prepared: &'a PreparedSkills,
    pub(super) starts: &'a [usize],
    pub(super) episodes: &'a [usize],
    pub(super) ranges: &'a [Range<usize>],
    pub(super) chains: &'a [Vec<usize>],
}

pub(super) fn env_columns(args: &ReportArgs, data: &Path, held: &Held, roll: &Rollout) -> Result<EnvColumns> {
    let (vae, ds, h) = (&held.prepared.vae, &held.prepared.dataset, held.prepared.vae.horizon());
    if args.no_env {
        return Ok(EnvColumns::Absent("--no-env".into()));
    }
    if vae.observation_dim() != AGENT_OBS_DIM {
        return Ok(EnvColumns::Absent(format!(
            "the skills read {}-d observations, not the kitchen's {AGENT_OBS_DIM}",
            vae.observation_dim()
        )));
    }
    let seeds = mosaud_data::read_dataset(data)?.meta.episode_noise_seeds;
    if seeds.len() != ds.episodes().len() {
        return Ok(EnvColumns::Absent(format!(
            "{} stores neither the simulator state (no file stores qvel) nor per-episode env noise seeds to recreate it by replay (D4RL and Minari files have none; `mosaud data generate` writes them)",
            data.display()
        )));
    }
    let every = args.env_every.unwrap_or(h).max(1);
    let row_of = |w: usize| held.starts[held.chains[roll.windows[w].chain][roll.windows[w].start]];
    let offset = |r: usize| r - held.ranges[held.ranges.partition_point(|x| x.end <= r)].start;
    let chosen: Vec<usize> = (0..roll.windows.len()).filter(|&w| offset(row_of(w)) % every == 0).collect();
    let mut states: HashMap<usize, (Vec<f64>, Vec<f64>)> =
        chosen.iter().map(|&w| (row_of(w), Default::default())).collect();
    // The recorded episodes, replayed from their noise seeds: the full state of every row.
    let longest = held.ranges.iter().map(|r| r.len()).max().unwrap_or(0);
    let setup = "loading the kitchen model for the env columns (run `cargo xtask setup`, or pass --no-env)";
    let mut env = KitchenEnv::new(mosaud_scripted::episode::generator_env_config(longest + 1)).context(setup)?;
    for (&e, r) in held.episodes.iter().zip(held.ranges) {
        let mut obs = env.reset(seeds[e])?;
        for t in r.clone() {
            if let Some(i) = bits_differ(&obs, &ds.observation(t)[..obs.len()]) {
                return Ok(EnvColumns::Absent(format!(
                    "replaying episode {e} of {} from its noise seed does not reproduce row {t} (entry {i}: {} vs {} recorded), so its simulator states are unknown (recorded by another env build?)",
                    data.display(),
                    obs[i],
                    ds.observation(t)[i]
                )));
            }
            if let Some(s) = states.get_mut(&t) {
                *s = (env.data().qpos().to_vec(), env.data().qvel().to_vec());
            }
            if t + 1 < r.end {
                obs = env.step(ds.action(t))?.observation;
            }
        }
    }
    let mut exec = KitchenEnv::new(mosaud_scripted::episode::generator_env_config(args.max_k * h + 1))?;
    let bar = ProgressBar::new(chosen.len() as u64).with_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise} < {eta_precise}] {wide_bar} {pos}/{len} executed windows",
        )
        .expect("static template"),
    );
    let skills = &held.prepared.offline.skills;
    let mut targets: Vec<Tensor> = roll
        .windows
        .iter()
        .map(|_| Tensor::zeros([0, AGENT_OBS_DIM as i64], (tch::Kind::Float, Device::Cpu)))
        .collect();
    let mut failed = 0;
    for &w in &chosen {
        let win = roll.windows[w];
        let (qpos, qvel) = &states[&row_of(w)];
        exec.reset(mosaud_core::seed::derive_seed(args.seed, &format!("dynamics/report/env/{w}")))?;
        let mut obs = exec.set_state(qpos, qvel)?;
        let mut reached = Vec::new();
        for d in 0..win.len {
            let skill = skills.get(held.chains[win.chain][win.start + d] as i64);
            let z = from_tanh(&skill.unsqueeze(0));
            let act = |o: &[f32], _: &[f32]| {
                let a = vae.act_latent(&Tensor::from_slice(o).unsqueeze(0), &z, true);
                Vec::<f32>::try_from(a.squeeze_dim(0)).expect("f32 action")
            };
            match execute_skill(&mut exec, &obs, &Vec::<f32>::try_from(&skill)?, h, 1.0, act) {
                Ok(out) if out.steps.len() == h => {
                    obs = out.transition.next_observation;
                    reached.push(Tensor::from_slice(&obs));
                }
                _ => {
                    failed += 1;
                    break;
                }
            }
        }
        if !reached.is_empty() {
            targets[w] = Tensor::stack(&reached, 0);
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(EnvColumns::Present { targets, windows: chosen.len(), failed, every })
}
