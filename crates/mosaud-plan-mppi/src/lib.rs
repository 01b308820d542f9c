//! # mosaud-plan-mppi
//!
//! A second planner for MoSAUD: MPPI in skill space as TD-MPC2 plans (Hansen et al.,
//! `tdmpc2.py`, `_plan`), implementing [`mosaud_core::Planner`] and
//! [`mosaud_core::state::Checkpointable`] over the core traits only: any
//! [`mosaud_core::SkillDynamics`], [`mosaud_core::OptimisticReward`],
//! [`mosaud_core::SkillPolicy`] and [`mosaud_core::ValueFunction`] plug in. The online loop
//! picks it with `online.planner = "mppi"` and the `[planner.mppi]` table ([`MppiConfig`]).
//!
//! ## Contract and shapes
//! `plan(s [S])` → a skill `[Z]` in tanh space (exploration noise included, within
//! ±`sample_clip`) and `planner/` metrics ([`MppiTrace::metrics`]). The distribution is
//! `[H, Z]` (mean and std); per iteration the N = samples + P candidates are `[H, N, Z]`,
//! rolled out together: per step one reward and one dynamics call on `[N, S]`, then one
//! `policy.sample` and one `value.q_values` (`[E, N]`) at s_H. State across decisions:
//! the warm-start mean `[H, Z]`, dropped by `reset` (episode start) and checkpointed.
//!
//! ## The procedure, per decision from the state s (see [`Mppi`])
//! 1. Roll out P = 24 policy trajectories of H = 5 steps: ã_t ~ π_hi(s_t), s_{t+1} = D(s_t, ã_t).
//! 2. Start from mean 0 (or, with `warm_start`, the previous mean shifted by one step, last
//!    step 0) and std = `max_std`.
//! 3. Repeat 6 times:
//!    1. draw 512 sequences mean + std·N(0, I), clipped to ±0.999, and append the P policy ones;
//!    2. V = Σ_t γ^t r(s_t, ã_t) + γ^H Q̄(s_H, ã′ ~ π_hi(s_H)), γ = 0.99, Q̄ the critics' mean;
//!    3. keep the top K = 64 (every candidate with `elites = 0`), score w ∝ exp(0.5·(V − max V));
//!    4. mean ← Σ w·ã, std ← clip(√(Σ w·(ã − mean)²), 0.05, 2): no momentum.
//! 4. Output: one elite drawn by w, its first step, plus N(0, `std[0]`²), clipped to ±0.999.
//!
//! ## What follows TD-MPC2
//! The per-iteration rule (top-K, exponential weights with an inverse temperature, weighted
//! mean and std replacing the old ones, std clipped to [min_std, max_std]), the counts
//! (6 iterations, 512 samples, 64 elites, 24 policy trajectories, temperature 0.5, std in
//! [0.05, 2], first std = max_std), the discounted return with a policy action at s_H, the
//! warm start from the shifted mean (dropped at episode start, TD-MPC2's `t0`), and the
//! output (an elite drawn by score, its first step, plus `std[0]` noise).
//!
//! ## Where it differs from TD-MPC2
//! - H = 5 (the project's CEM horizon) instead of 3; γ = 0.99 fixed (TD-MPC2 derives it
//!   from the episode length); Z = 8 skills in tanh space, clipped to ±0.999 (TD-MPC2:
//!   actions clipped to ±1; 1 would make atanh infinite).
//! - The P policy trajectories come *on top of* `samples` (TD-MPC2 counts them inside its
//!   512) and are put after the Gaussian samples; the policy rollout is drawn once per
//!   decision (as in TD-MPC2).
//! - Q̄ is the mean of all E critics by default (`terminal = "mean_all"`); TD-MPC2 averages
//!   two random members of its 5; `min_two` takes the minimum of two random members.
//! - No latent model, no termination head, no multitask masks; candidate values are not
//!   passed through `nan_to_num`. The elite is drawn with `multinomial` (TD-MPC2: the
//!   Gumbel trick; the same distribution).
//! - `elites = 0` weights every candidate: with `min_std = max_std` (a fixed std) this is
//!   Williams' MPPI with λ = 1/temperature.
//!
//! ## Where it differs from the CEM (`mosaud-plan`)
//! No momentum (the CEM's reference mean keeps 90 % of the old one), the first std is
//! `max_std` (no `init_std`), the output is always an elite's first step (no `mean_sample`),
//! warm start and γ = 0.99 are on by default, P = 24 instead of 25, and `elites = 0`. No
//! profiles: the defaults are the table in [`config`].
//!
//! ## Randomness
//! All from torch's generator, in the order given in [`mppi`]: two planners with the same
//! state and the same seed return the same skill.

pub mod config;
pub mod mppi;
pub mod trace;

pub use config::{DEFAULT_SKILL_DIM, InvalidMppiConfig, MppiConfig, PlanReward, Terminal};
pub use mppi::Mppi;
pub use trace::{MppiIteration, MppiTrace};
