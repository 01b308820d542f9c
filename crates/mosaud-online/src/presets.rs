//! `--preset smoke|cpu|paper`: run sizes for `[online]`, each setting the keys it names and
//! leaving the rest of the config as it is.

use crate::config::OnlineConfig;

/// Run sizes. Each sets the keys it names and leaves the rest of the config as it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OnlinePreset {
    /// Every phase and three evaluations (env steps 0, 600, 1,200) in well under a minute,
    /// for tests.
    Smoke,
    /// About 45 minutes of online training on 2 CPU cores.
    Cpu,
    /// The reference: 300,000 env steps, UTD 20 × 4 rounds.
    Paper,
}

impl OnlinePreset {
    pub fn apply(self, c: &mut OnlineConfig) {
        match self {
            OnlinePreset::Smoke => {
                c.max_env_steps = 1_200;
                c.start_training = 200;
                c.rnd_start = 400;
                c.planner_start = 600;
                c.batch_size = 32;
                c.utd_ratio = 2;
                c.updates_per_step = 1;
                c.replay_capacity = 10_000;
                c.eval_interval = 600;
                c.eval_episodes = 2;
                c.checkpoint_every = 70;
                c.log_every = 10;
            }
            OnlinePreset::Cpu => {
                // 15,000 skill steps (a fifth of the reference's env steps) of 4 rounds of one
                // critic step each: the reference's 4 actor and 4 temperature steps per skill
                // step, so α falls from 1.0 on the reference's schedule per env step (with 1
                // round it fell 4× slower and the policy stayed near-uniform for most of the
                // run), and 4 of its 80 critic steps: what 2 cores do in about 45 minutes.
                // Phases, batch size, offline ratio and every network number stay the
                // reference's.
                c.max_env_steps = 60_000;
                c.batch_size = 256;
                c.utd_ratio = 1;
                c.updates_per_step = 4;
                c.eval_interval = 5_000;
                c.eval_episodes = 10;
                c.checkpoint_every = 500;
                c.log_every = 50;
            }
            OnlinePreset::Paper => {
                let d = OnlineConfig::default();
                c.max_env_steps = d.max_env_steps;
                c.start_training = d.start_training;
                c.rnd_start = d.rnd_start;
                c.planner_start = d.planner_start;
                c.batch_size = d.batch_size;
                c.utd_ratio = d.utd_ratio;
                c.updates_per_step = d.updates_per_step;
                c.replay_capacity = d.replay_capacity;
                c.eval_interval = d.eval_interval;
                c.eval_episodes = d.eval_episodes;
            }
        }
    }
}
