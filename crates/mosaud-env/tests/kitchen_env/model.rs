//! The kitchen model loads through mujoco-rs, has the sizes of `kitchen-env.md` §2, and steps.

use mosaud_env::{AssetDir, load_kitchen_model, mujoco_version};

#[test]
fn kitchen_model_counts_match_the_doc_and_it_steps() {
    assert_eq!(mujoco_version(), "3.17.0");
    let assets = AssetDir::locate().expect("run `cargo xtask setup` first");
    let model = load_kitchen_model(&assets).unwrap();
    let m = model.ffi();
    assert_eq!((m.nq, m.nv, m.nu, m.na), (30, 29, 9, 0));
    assert_eq!((m.njnt, m.nbody, m.ngeom, m.nmesh, m.nkey, m.neq), (24, 44, 240, 43, 1, 5));
    assert!((m.opt.timestep - 0.002).abs() < 1e-12);

    let mut data = model.make_data();
    let q0 = data.qpos().to_vec();
    // Drive joint 1's servo target away from its rest position for 40 substeps (one env step).
    data.ctrl_mut()[0] = q0[0] + 0.1;
    for _ in 0..40 {
        data.step();
    }
    let q1 = data.qpos();
    assert!(q1.iter().all(|v| v.is_finite()));
    assert!(q1[0] - q0[0] > 1e-3, "joint 1 did not follow its servo: {} -> {}", q0[0], q1[0]);
    assert!((data.time() - 0.08).abs() < 1e-9);
}
