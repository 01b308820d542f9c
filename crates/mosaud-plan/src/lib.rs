//! # mosaud-plan
//!
//! MoSAUD's CEM planner in skill space (`reference-algorithm.md` §9), implementing
//! [`mosaud_core::Planner`] over the core traits only: any [`mosaud_core::SkillDynamics`],
//! [`mosaud_core::OptimisticReward`], [`mosaud_core::SkillPolicy`] and
//! [`mosaud_core::ValueFunction`] plug in. Skills are in tanh space throughout.
//!
//! ## The procedure, per decision from the state s (see [`Cem`])
//! 1. Roll out P = 25 policy trajectories of H = 5 steps: ã_t ~ π_hi(s_t), s_{t+1} = D(s_t, ã_t).
//! 2. Start from mean 0 (or, with `warm_start`, the previous mean shifted by one step) and std σ⁰.
//! 3. Repeat 6 times:
//!    1. draw 512 sequences mean + std·N(0, I), clipped to ±0.999, and append the P policy ones;
//!    2. V = Σ_t γ^t r(s_t, ã_t) + γ^H Q̄(s_H, ã′ ~ π_hi), all candidates batched per step;
//!    3. keep the top 64, weight them w ∝ exp(0.5·(V − max V));
//!    4. mean ← momentum update of the weighted elite mean; std ← clip(weighted elite std, 0.05, 2).
//! 4. Output one elite's first step (drawn by w) or `mean[0]`, plus N(0, `std[0]`²), clipped to ±0.999.
//!
//! ## Profiles ([`config`] has the full table)
//! - `reference`: the code as it runs — mean ← 0.1·new + 0.9·old (`momentum_on = "old"`:
//!   the sampling mean keeps 90 % of the old one), no discount, mean of all critics, r̂
//!   only, no warm start, σ⁰ = 2, elite-first-step output.
//! - `paper`: `reference` with σ⁰ = 1 and the output sampled from N(`mean[0]`, `std[0]`²).
//! - `tdmpc`: TD-MPC's CEM — mean ← 0.1·old + 0.9·new (`momentum_on = "new"`), γ = 0.99, min of two random
//!   critics, warm start, optimistic reward r̂ + coef·b.
//!
//! [`bench`] times a plan call of any planner beside the model calls it is made of.
//!
//! When the planner acts (from env step 20,000 in the reference) is the online loop's choice.
//!
//! ## Randomness
//! All from torch's generator, in this order per call: the policy rollout's H
//! `policy.sample` calls; per iteration `randn [H, samples, Z]`, `policy.sample` at s_H,
//! `randperm(E)` (`min_two` only); then `multinomial(w, 1)` (`elite_first_step` only) and
//! `randn [Z]`. The reference's JAX key reuse (one key for all actor samples of a decision,
//! the last sampling key for the elite choice) is not reproduced: see [`cem`].

pub mod bench;
pub mod cem;
pub mod config;
pub mod section;
pub mod trace;

pub use cem::Cem;
pub use config::{CemConfig, InvalidCemConfig, MomentumOn, Output, PlanReward, Profile, Terminal};
pub use section::CemSection;
pub use trace::{CemIteration, CemTrace};
