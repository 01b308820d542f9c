//! §7.2 steps 5 and 6 of the online loop: the SAC rounds on interleaved offline/online
//! batches and the reward model's steps on the last round's bonus-free online half.

use crate::batches::{gather, interleave, minibatches, step_sampler, uniform_indices};
use crate::diagnostics::q_diagnostics;
use crate::run::OnlineRun;
use mosaud_core::{Metrics, RewardModel, SkillBatch};
use mosaud_explore::{add_bonus_online, relabel_offline_with_metrics};
use mosaud_sac::update::update_round;

impl OnlineRun {
    /// §7.2 step 5: `updates_per_step` rounds; returns their metrics, the last round's
    /// online half without the bonus (for the RM) and its whole batch (for the dynamics).
    pub(crate) fn sac_rounds(&mut self) -> (Metrics, SkillBatch, SkillBatch) {
        let c = &self.cfg;
        let (n_off, n_on) = c.round_rows();
        let mut rng = step_sampler(c.seed, self.counters.skill_step);
        let mut metrics = Metrics::new();
        let (mut last_online, mut last_combined) = (None, None);
        let xc = self.explore.reward.config().clone();
        for _ in 0..c.updates_per_step {
            let online = self.replay.gather(&uniform_indices(&mut rng, self.replay.len(), n_on));
            let online_sac = add_bonus_online(&online, &self.explore, &xc);
            let (batch, relabel_metrics) = if n_off == 0 {
                (online_sac, Metrics::new())
            } else {
                let offline = gather(&self.offline, &uniform_indices(&mut rng, self.offline.len(), n_off));
                let (offline, m) = relabel_offline_with_metrics(&offline, &self.explore, &xc);
                (interleave(&offline, &online_sac), m)
            };
            let batches = minibatches(&batch, c.utd_ratio);
            metrics = update_round(&mut self.agent, &batches);
            metrics.extend(relabel_metrics);
            if n_off > 0 {
                metrics.extend(q_diagnostics(&self.agent, batches.last().expect("utd_ratio ≥ 1")));
            }
            last_online = Some(online);
            last_combined = Some(batch);
        }
        (metrics, last_online.expect("updates_per_step ≥ 1"), last_combined.expect("updates_per_step ≥ 1"))
    }

    /// §7.2 step 6: one r̂ and one m̂ step per minibatch-sized slice of `online` (20 × 128 in
    /// the reference), on R itself: `online` never had the bonus added.
    pub(crate) fn reward_model_update(&mut self, online: &SkillBatch) -> Metrics {
        let mut metrics = Metrics::new();
        for slice in minibatches(online, self.cfg.utd_ratio) {
            metrics.extend(RewardModel::update(&mut self.explore.reward, &slice));
        }
        metrics
    }
}
