//! The crate's contracts: the bonus never reaches the RM targets, the RND target stays
//! frozen, checkpoints round-trip exactly (identical outputs and identical next updates), and
//! bad batch sizes and configs are named.

use mosaud_core::state::{Checkpointable, StateReader, read_state, write_state};
use mosaud_core::{NoveltyBonus, OptimisticReward, RewardModel, SkillBatch};
use mosaud_explore::{Explore, ExploreConfig, RelabelType, add_bonus_online, build, relabel_offline};
use tch::{Device, Kind, Tensor};

fn small() -> ExploreConfig {
    ExploreConfig {
        reward_hidden: vec![32; 3],
        mask_hidden: vec![32; 3],
        rnd_hidden: vec![32; 3],
        rm_slices: 4,
        rm_slice_size: 8,
        ..Default::default()
    }
}

fn state(c: &dyn Checkpointable) -> Vec<(String, Tensor)> {
    let mut v: Vec<(String, Tensor)> = c.state_tensors().into_iter().map(|(n, t)| (n, t.detach().copy())).collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    v
}

fn assert_same_state(a: &dyn Checkpointable, b: &dyn Checkpointable, what: &str) {
    let (a, b) = (state(a), state(b));
    assert_eq!(a.len(), b.len(), "{what}: tensor count");
    for ((na, ta), (nb, tb)) in a.iter().zip(&b) {
        assert_eq!(na, nb, "{what}: names");
        assert!(ta.equal(tb), "{what}: `{na}` differs");
    }
}

#[test]
fn the_bonus_never_reaches_the_rm_targets() {
    let c = small();
    let mut ex: Explore = build(&c, Device::Cpu).unwrap();
    let online = SkillBatch::random(c.rm_batch_size(), c.obs_dim, c.skill_dim, Device::Cpu);
    let rewards_before = online.rewards.copy();
    let with_bonus = add_bonus_online(&online, &ex, &c);
    // The SAC batch got the bonus, the sampled batch kept R.
    let bonus = ex.novelty.novelty(&online.obs, &online.skills) * c.bonus_coef;
    assert!(bonus.min().double_value(&[]) > 0.0, "an untrained RND gives a positive bonus");
    assert!(with_bonus.rewards.allclose(&(&rewards_before + &bonus), 0.0, 0.0, false));
    assert!(online.rewards.equal(&rewards_before), "add_bonus_online changed its input");

    // The RM update on the sampled batch: slice by slice, the reported loss is the MSE to R,
    // not to R + 8b. A twin model stepped by hand on the same slices ends with the same weights.
    let mut twin = build(&c, Device::Cpu).unwrap();
    mosaud_core::state::copy_state(&ex.reward, &mut twin.reward).unwrap();
    let last = c.rm_slices - 1;
    let last_slice = online.slice(last * c.rm_slice_size, c.rm_slice_size);
    for i in 0..last {
        twin.reward.update(&online.slice(i * c.rm_slice_size, c.rm_slice_size));
    }
    let want = twin.reward.losses(&last_slice).reward.double_value(&[]);
    let r_hat = twin.reward.reward(&last_slice.obs, &last_slice.skills);
    let last_bonus = bonus.narrow(0, (last * c.rm_slice_size) as i64, c.rm_slice_size as i64);
    let with_bonus_loss = (&r_hat - (&last_slice.rewards + last_bonus)).square().mean(Kind::Float).double_value(&[]);
    twin.reward.update(&last_slice);

    let m = ex.reward.update_round(&online).unwrap();
    assert_eq!(m.get("training/reward_loss"), Some(want));
    assert!((want - with_bonus_loss).abs() > 1e-3, "the test must tell the two targets apart");
    assert_same_state(&ex.reward, &twin.reward, "RM after the round");
    assert_eq!(ex.reward.step_counts(), (c.rm_slices as u64, c.rm_slices as u64));

    // r̂ itself carries no bonus: offline relabelling without RND is exactly r̂.
    let off = SkillBatch::random(16, c.obs_dim, c.skill_dim, Device::Cpu);
    let no_rnd = ExploreConfig { use_rnd_offline: false, ..c.clone() };
    let plain = relabel_offline(&off, &ex, &no_rnd);
    assert!(plain.rewards.equal(&ex.reward.reward(&off.obs, &off.skills)));
    let optimistic = relabel_offline(&off, &ex, &c);
    assert!(optimistic.rewards.allclose(&ex.optimistic(&off.obs, &off.skills), 1e-6, 1e-6, false));
}

#[test]
fn relabelled_masks_are_soft_and_gt_keeps_the_chunks_labels() {
    let c = small();
    let ex = build(&c, Device::Cpu).unwrap();
    let off = SkillBatch::random(64, c.obs_dim, c.skill_dim, Device::Cpu);
    let r = relabel_offline(&off, &ex, &c);
    let (lo, hi) = (r.masks.min().double_value(&[]), r.masks.max().double_value(&[]));
    assert!(lo > 0.0 && hi < 1.0 && hi > lo, "soft sigmoid masks, got [{lo}, {hi}]");
    assert!(!r.rewards.requires_grad() && !r.masks.requires_grad());
    let gt = ExploreConfig { offline_relabel_type: RelabelType::Gt, use_rnd_offline: false, ..c.clone() };
    let g = relabel_offline(&off, &ex, &gt);
    assert!(g.rewards.equal(&off.rewards) && g.masks.equal(&off.masks));
    let no_online = ExploreConfig { use_rnd_online: false, ..c };
    assert!(add_bonus_online(&off, &ex, &no_online).rewards.equal(&off.rewards));
}

#[test]
fn the_rnd_target_stays_frozen_and_the_predictor_learns() {
    let c = small();
    let mut ex = build(&c, Device::Cpu).unwrap();
    let target0: Vec<Tensor> = ex.novelty.target_parameters().into_iter().map(|(_, t)| t.copy()).collect();
    let pred0: Vec<Tensor> = ex.novelty.predictor_parameters().into_iter().map(|(_, t)| t.copy()).collect();
    assert!(ex.novelty.target_parameters().iter().all(|(_, t)| !t.requires_grad()));
    let newest = SkillBatch::random(1, c.obs_dim, c.skill_dim, Device::Cpu);
    let b0 = ex.novelty.novelty(&newest.obs, &newest.skills).double_value(&[0]);
    // Enough steps at the reference's rate (3e-4) that the fall does not depend on the draw of
    // the networks and the point (torch's RNG is shared with the tests running beside this).
    for _ in 0..300 {
        ex.novelty.update(&newest);
    }
    let b1 = ex.novelty.novelty(&newest.obs, &newest.skills).double_value(&[0]);
    assert!(b1 < 0.5 * b0, "novelty of a trained point falls: {b0} → {b1}");
    for ((n, t), t0) in ex.novelty.target_parameters().iter().zip(&target0) {
        assert!(t.equal(t0), "target `{n}` moved");
    }
    let moved = ex.novelty.predictor_parameters().iter().zip(&pred0).all(|((_, t), t0)| !t.equal(t0));
    assert!(moved, "every predictor tensor moved");
    assert_eq!(ex.novelty.step_count(), 300);
}

#[test]
fn checkpoints_round_trip_exactly() {
    tch::manual_seed(7);
    let c = ExploreConfig::default();
    let mut a = build(&c, Device::Cpu).unwrap();
    a.reward.update_round(&SkillBatch::random(c.rm_batch_size(), c.obs_dim, c.skill_dim, Device::Cpu)).unwrap();
    a.novelty.update(&SkillBatch::random(1, c.obs_dim, c.skill_dim, Device::Cpu));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("explore.safetensors");
    write_state(&path, &[("rm.", &a.reward), ("rnd.", &a.novelty)], vec![]).unwrap();

    let mut b = build(&c, Device::Cpu).unwrap(); // other random weights
    let mut r = StateReader::open(&path).unwrap();
    read_state(&mut r, &mut [("rm.", &mut b.reward), ("rnd.", &mut b.novelty)]).unwrap();
    assert_same_state(&a.reward, &b.reward, "RM after load");
    assert_same_state(&a.novelty, &b.novelty, "RND after load");
    let q = SkillBatch::random(32, c.obs_dim, c.skill_dim, Device::Cpu);
    assert!(a.optimistic(&q.obs, &q.skills).equal(&b.optimistic(&q.obs, &q.skills)));
    assert!(a.reward.mask(&q.obs, &q.skills).equal(&b.reward.mask(&q.obs, &q.skills)));

    // The next updates are identical too (the Adam moments and step counts came along).
    let online = SkillBatch::random(c.rm_batch_size(), c.obs_dim, c.skill_dim, Device::Cpu);
    let newest = SkillBatch::random(1, c.obs_dim, c.skill_dim, Device::Cpu);
    assert_eq!(a.reward.update_round(&online).unwrap(), b.reward.update_round(&online).unwrap());
    assert_eq!(a.novelty.update(&newest), b.novelty.update(&newest));
    assert_same_state(&a.reward, &b.reward, "RM after the next round");
    assert_same_state(&a.novelty, &b.novelty, "RND after the next step");
}

#[test]
fn a_bad_checkpoint_is_named_and_changes_nothing() {
    let c = small();
    let a = build(&c, Device::Cpu).unwrap();
    let mut b = build(&c, Device::Cpu).unwrap();
    let before = state(&b.novelty);
    // Everything but the RND target's last bias: the load must fail before copying anything.
    let partial: Vec<(String, Tensor)> =
        a.novelty.state_tensors().into_iter().filter(|(n, _)| n != "target.l3.bias").collect();
    let mut r = StateReader::new(std::path::Path::new("run/ckpt.safetensors"), partial);
    let e = b.novelty.load_state(&mut r).unwrap_err().to_string();
    assert!(e.contains("run/ckpt.safetensors") && e.contains("target.l3.bias"), "{e}");
    for ((n, t), (_, t0)) in state(&b.novelty).iter().zip(&before) {
        assert!(t.equal(t0), "`{n}` changed by a failed load");
    }
    // A model of another width: the shape error names the tensor.
    let wide = build(&ExploreConfig { mask_hidden: vec![64; 3], ..c.clone() }, Device::Cpu).unwrap();
    let mut r = StateReader::new(std::path::Path::new("x.safetensors"), wide.reward.state_tensors());
    let e = b.reward.load_state(&mut r).unwrap_err().to_string();
    assert!(e.contains("mask.l0.bias") && e.contains("[64]") && e.contains("[32]"), "{e}");
}

#[test]
fn bad_batch_sizes_and_configs_are_named() {
    let c = small();
    let mut ex = build(&c, Device::Cpu).unwrap();
    let e =
        ex.reward.update_round(&SkillBatch::random(31, c.obs_dim, c.skill_dim, Device::Cpu)).unwrap_err().to_string();
    assert!(e.contains("31 rows") && e.contains("explore.rm_slices") && e.contains("explore.rm_slice_size"), "{e}");
    let e = build(&ExploreConfig { rnd_feature_dim: 0, ..c }, Device::Cpu).err().unwrap().to_string();
    assert!(e.contains("`explore.rnd_feature_dim` = 0"), "{e}");
}
