//! The crate graph's promise: the environment, data and scripted-data crates (and the
//! tensor-free base under everything) build without libtorch, so they link and test without
//! it; only the model crates depend on tch.

use std::process::Command;

fn dependencies(packages: &[&str]) -> String {
    let mut cmd = Command::new(env!("CARGO"));
    cmd.args(["tree", "--offline", "--edges", "normal,build", "--prefix", "none"]);
    for p in packages {
        cmd.args(["-p", p]);
    }
    let out = cmd.current_dir(mosaud_tests::repo_root()).output().expect("cargo runs");
    assert!(out.status.success(), "cargo tree failed: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).expect("utf-8")
}

fn names(tree: &str) -> Vec<&str> {
    tree.lines().filter_map(|l| l.split_whitespace().next()).collect()
}

#[test]
fn env_data_and_scripted_do_not_link_libtorch() {
    let tree = dependencies(&["mosaud-base", "mosaud-assets", "mosaud-env", "mosaud-data", "mosaud-scripted"]);
    let deps = names(&tree);
    assert!(deps.contains(&"mosaud-base") && deps.contains(&"mujoco-rs"), "unexpected tree:\n{tree}");
    for torch in ["tch", "torch-sys", "mosaud-core", "mosaud-nn"] {
        assert!(!deps.contains(&torch), "`{torch}` is in the tensor-free crates' dependencies:\n{tree}");
    }
}

#[test]
fn the_base_links_neither_libtorch_nor_mujoco() {
    let tree = dependencies(&["mosaud-base"]);
    for heavy in ["tch", "torch-sys", "mujoco-rs"] {
        assert!(!names(&tree).contains(&heavy), "`{heavy}` is under mosaud-base:\n{tree}");
    }
}

#[test]
fn the_model_crates_share_the_traits_of_mosaud_core() {
    let deps = dependencies(&["mosaud-skills"]);
    assert!(names(&deps).contains(&"mosaud-core") && names(&deps).contains(&"tch"));
}

/// A planner is chosen by one config line: the online loop knows planners and dynamics models
/// only through the traits, and the planner knows the models only through them too.
#[test]
fn the_loop_and_the_planner_see_only_traits() {
    let online = dependencies(&["mosaud-online"]);
    for concrete in ["mosaud-plan", "mosaud-plan-mppi", "mosaud-dynamics"] {
        assert!(!names(&online).contains(&concrete), "mosaud-online depends on {concrete}:\n{online}");
    }
    let plan = dependencies(&["mosaud-plan"]);
    for model in ["mosaud-sac", "mosaud-explore", "mosaud-dynamics", "mosaud-skills", "mosaud-online"] {
        assert!(!names(&plan).contains(&model), "mosaud-plan depends on {model}:\n{plan}");
    }
    assert!(names(&plan).contains(&"mosaud-core"));
    // The MPPI planner: the only mosaud crates under it are the trait crates (no model, no
    // loop, not the CEM crate).
    let mppi = dependencies(&["mosaud-plan-mppi"]);
    for dep in names(&mppi).into_iter().filter(|d| d.starts_with("mosaud-") && *d != "mosaud-plan-mppi") {
        assert!(["mosaud-core", "mosaud-base"].contains(&dep), "mosaud-plan-mppi depends on {dep}:\n{mppi}");
    }
    assert!(names(&mppi).contains(&"mosaud-core"));
}
