//! What the critic and the actor think of the two halves of a SAC minibatch, to see where
//! learning stalls: the Q of the stored skills and of the actor's own skill, on the offline
//! (even) and online (odd) rows of an interleaved minibatch (`batches::interleave`).
//!
//! Pure reads (no gradients, no random numbers), so logging them leaves the run unchanged.

use mosaud_core::{Metrics, SkillBatch};
use mosaud_sac::SacAgent;
use mosaud_sac::ensemble::mean_over_members;
use tch::{Kind, Tensor};

/// `training/q_offline`, `training/q_online` (mean over the ten critics of Q(s, ã) at the
/// stored skills), `training/q_policy_offline`, `training/q_policy_online` (at the actor's
/// tanh(mean)), `training/online_reward` (R + bonus as SAC sees it; the offline side is the
/// relabelling's `training/offline_reward`) and `training/actor_label_distance`
/// (mean Euclidean distance in tanh space between the actor's skill and the offline label).
///
/// `minibatch` must be interleaved: offline rows at even indices, online rows at odd ones.
pub fn q_diagnostics(agent: &SacAgent, minibatch: &SkillBatch) -> Metrics {
    tch::no_grad(|| {
        let n = minibatch.len() as i64;
        let device = minibatch.obs.device();
        let offline = Tensor::arange_start_step(0, n, 2, (Kind::Int64, device));
        let online = Tensor::arange_start_step(1, n, 2, (Kind::Int64, device));
        let mean = |t: &Tensor| t.mean(Kind::Float).double_value(&[]);
        let q = mean_over_members(&agent.critic().q(&minibatch.obs, &minibatch.skills));
        let policy_skill = agent.actor().dist(&minibatch.obs).mode();
        let q_policy = mean_over_members(&agent.critic().q(&minibatch.obs, &policy_skill));
        let mut m = Metrics::new();
        m.insert("training/q_offline", mean(&q.index_select(0, &offline)));
        m.insert("training/q_online", mean(&q.index_select(0, &online)));
        m.insert("training/q_policy_offline", mean(&q_policy.index_select(0, &offline)));
        m.insert("training/q_policy_online", mean(&q_policy.index_select(0, &online)));
        m.insert("training/online_reward", mean(&minibatch.rewards.index_select(0, &online)));
        let gap = (policy_skill.index_select(0, &offline) - minibatch.skills.index_select(0, &offline))
            .square()
            .sum_dim_intlist(1, false, Kind::Float)
            .sqrt();
        m.insert("training/actor_label_distance", mean(&gap));
        m
    })
}
