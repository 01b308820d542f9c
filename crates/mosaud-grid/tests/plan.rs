//! Plan expansion: the steps of each kind, their dependencies, and the exact commands.

use mosaud_grid::{Dataset, DoneWhen, GridSpec, Preset, StepKind, expand};
use std::collections::BTreeMap;

fn counts(spec: &GridSpec) -> BTreeMap<&'static str, usize> {
    let plan = expand(spec).unwrap();
    StepKind::ALL.iter().map(|&k| (k.name(), plan.count(k))).collect()
}

fn grid(methods: &str, share: bool) -> GridSpec {
    let mut g = GridSpec::new("results/figure1");
    g.methods = GridSpec::parse_methods(methods).unwrap();
    g.seeds = vec![1, 2, 3];
    g.share_pretraining = share;
    g
}

#[test]
fn a_three_by_two_by_three_grid_has_one_pretraining_per_dataset_and_seed_or_per_dataset() {
    // kitchen-partial uses kitchen-mixed's pretraining: two pretrained datasets of three.
    let c = counts(&grid("supe,mosaud", false));
    let want = [("data", 3), ("pretrain", 6), ("labels", 6), ("dynamics", 6), ("online", 18)];
    assert_eq!(c, want.into_iter().collect());
    let c = counts(&grid("supe,mosaud", true));
    let want = [("data", 3), ("pretrain", 2), ("labels", 2), ("dynamics", 2), ("online", 18)];
    assert_eq!(c, want.into_iter().collect());
    let mut own = grid("supe,mosaud", false);
    own.partial_uses_mixed_pretraining = false;
    let want = [("data", 3), ("pretrain", 9), ("labels", 9), ("dynamics", 9), ("online", 18)];
    assert_eq!(counts(&own), want.into_iter().collect());
}

#[test]
fn kitchen_partial_runs_on_kitchen_mixed_pretraining_with_its_own_data() {
    let plan = expand(&grid("supe,mosaud", true)).unwrap();
    let s = plan.step("online-kitchen-partial-mosaud-seed2").unwrap();
    assert_eq!(s.deps, ["labels-kitchen-mixed-seed1", "data-kitchen-partial", "dynamics-kitchen-mixed-seed1"]);
    let argv = s.argv.join(" ");
    for set in [
        "--config configs/kitchen-partial.toml",
        "pretrain.dataset=results/figure1/data/kitchen-partial.hdf5",
        "pretrain.out_dir=results/figure1/kitchen-mixed/pretrain-seed1",
        "online.out_dir=results/figure1/kitchen-partial/mosaud-seed2",
    ] {
        assert!(argv.contains(set), "{set} not in {argv}");
    }
    assert!(plan.step("pretrain-kitchen-partial-seed1").is_none());
    // Only with both datasets in the grid.
    let mut alone = grid("supe", true);
    alone.datasets = vec![Dataset::Partial];
    assert!(expand(&alone).unwrap().step("pretrain-kitchen-partial-seed1").is_some());
}

#[test]
fn dynamics_steps_only_when_a_method_plans() {
    assert_eq!(counts(&grid("supe", false))["dynamics"], 0);
    assert_eq!(counts(&grid("supe,mosaud-mppi", false))["dynamics"], 6);
    let plan = expand(&grid("supe,mosaud", false)).unwrap();
    let supe = plan.step("online-kitchen-mixed-supe-seed2").unwrap();
    assert_eq!(supe.deps, ["labels-kitchen-mixed-seed2"]);
    let mosaud = plan.step("online-kitchen-mixed-mosaud-seed2").unwrap();
    assert_eq!(mosaud.deps, ["labels-kitchen-mixed-seed2", "dynamics-kitchen-mixed-seed2"]);
}

#[test]
fn every_dependency_is_an_earlier_step_and_ids_are_unique() {
    let plan = expand(&grid("supe,mosaud,mosaud-tdmpc", true)).unwrap();
    let mut seen = std::collections::HashSet::new();
    for s in &plan.steps {
        for d in &s.deps {
            assert!(seen.contains(d.as_str()), "{} depends on {d}, which is not before it", s.id);
        }
        assert!(seen.insert(s.id.as_str()), "{} twice", s.id);
    }
    let shared = plan.step("online-kitchen-complete-mosaud-tdmpc-seed3").unwrap();
    assert_eq!(shared.deps, ["labels-kitchen-complete-seed1", "dynamics-kitchen-complete-seed1"]);
}

#[test]
fn an_online_step_runs_train_with_its_folders_seeds_threads_and_method() {
    let mut g = grid("supe,mosaud-tdmpc", false);
    g.threads_per_job = 2;
    g.preset = Preset::Paper;
    let plan = expand(&g).unwrap();
    let s = plan.step("online-kitchen-complete-mosaud-tdmpc-seed3").unwrap();
    let mut want: Vec<String> =
        ["train", "--config", "configs/kitchen-complete.toml", "--preset", "paper"].map(String::from).to_vec();
    for set in [
        "pretrain.dataset=results/figure1/data/kitchen-complete.hdf5",
        "pretrain.out_dir=results/figure1/kitchen-complete/pretrain-seed3",
        "pretrain.seed=3",
        "pretrain.threads=2",
        "dynamics.pretrain.seed=3",
        "online.out_dir=results/figure1/kitchen-complete/mosaud-tdmpc-seed3",
        "online.seed=3",
        "online.threads=2",
        "online.eval_threads=2",
        "online.planner=cem",
        "planner.cem.profile=tdmpc",
    ] {
        want.extend(["--set".into(), set.into()]);
    }
    assert_eq!(s.argv, want);
    assert!(s.env.contains(&("OMP_NUM_THREADS".into(), "2".into())), "{:?}", s.env);
    let DoneWhen::OnlineRun { max_env_steps, ref run_dir } = s.done_when else { panic!("{:?}", s.done_when) };
    assert_eq!(
        (max_env_steps, run_dir.to_str().unwrap()),
        (300_000, "results/figure1/kitchen-complete/mosaud-tdmpc-seed3")
    );
}

#[test]
fn data_pretrain_labels_and_dynamics_commands() {
    let mut g = grid("mosaud", true);
    g.preset = Preset::Smoke;
    g.datasets = vec![Dataset::Mixed];
    let plan = expand(&g).unwrap();
    let argv = |id: &str| plan.step(id).unwrap().argv.join(" ");
    assert_eq!(
        argv("data-kitchen-mixed"),
        "data generate --dataset kitchen-mixed --out results/figure1/data/kitchen-mixed.hdf5 --episodes 20"
    );
    assert_eq!(
        argv("pretrain-kitchen-mixed-seed1"),
        "pretrain --config results/figure1/configs/kitchen-mixed-pretrain-seed1.toml --preset smoke \
         --dataset results/figure1/data/kitchen-mixed.hdf5 --out-dir results/figure1/kitchen-mixed/pretrain-seed1"
    );
    assert_eq!(
        argv("labels-kitchen-mixed-seed1"),
        "skills label --checkpoint results/figure1/kitchen-mixed/pretrain-seed1/checkpoint \
         --dataset results/figure1/data/kitchen-mixed.hdf5"
    );
    assert!(argv("dynamics-kitchen-mixed-seed1").starts_with(
        "dynamics pretrain --config configs/kitchen-mixed.toml --preset smoke --set pretrain.dataset=results/figure1/data/kitchen-mixed.hdf5"
    ));
    // The pretraining seed and threads go through a generated config over the dataset's.
    let pre = plan.step("pretrain-kitchen-mixed-seed1").unwrap();
    let overlay = &pre.inputs[0];
    assert_eq!(overlay.path.to_str().unwrap(), "results/figure1/configs/kitchen-mixed-pretrain-seed1.toml");
    assert!(overlay.contents.contains("extends = \"../../../configs/kitchen-mixed.toml\""), "{}", overlay.contents);
    assert!(overlay.contents.contains("[pretrain]\nseed = 1\nthreads = 1\n"), "{}", overlay.contents);
    let online = plan.steps.iter().filter(|s| s.kind == StepKind::Online).count();
    assert_eq!(online, 3, "one method, three seeds");
}

#[test]
fn empty_and_duplicate_lists_are_refused() {
    let mut g = grid("supe", false);
    g.seeds = vec![1, 1];
    assert!(expand(&g).unwrap_err().to_string().contains("--seeds"));
    g.seeds.clear();
    assert!(expand(&g).unwrap_err().to_string().contains("--seeds"));
    let mut g = grid("supe", false);
    g.threads_per_job = 0;
    assert!(expand(&g).unwrap_err().to_string().contains("--threads"));
}

#[test]
fn the_preparation_alone_keeps_every_step_but_the_online_runs() {
    let plan = expand(&grid("supe,mosaud", true)).unwrap();
    let prep = plan.clone().preparation_only();
    assert_eq!(prep.count(StepKind::Online), 0);
    assert_eq!(prep.steps.len(), plan.steps.len() - plan.count(StepKind::Online));
    for s in &prep.steps {
        assert!(s.deps.iter().all(|d| prep.step(d).is_some()), "{} depends on a dropped step", s.id);
    }
}

#[test]
fn a_method_after_an_at_sign_runs_on_those_datasets_only() {
    // Figure 1's grid with issue 16's other planners on kitchen-complete: one invocation.
    let g = grid("supe,mosaud,mosaud-tdmpc@kitchen-complete,mosaud-mppi@kitchen-complete", true);
    let plan = expand(&g).unwrap();
    assert_eq!(plan.count(StepKind::Online), 3 * 2 * 3 + 2 * 3);
    assert!(plan.step("online-kitchen-complete-mosaud-mppi-seed3").is_some());
    assert!(plan.step("online-kitchen-mixed-mosaud-mppi-seed1").is_none());
    assert_eq!(g.methods[3].label(), "mosaud-mppi@kitchen-complete");
    assert_eq!(
        GridSpec::parse_methods("mosaud@kitchen-mixed+kitchen-partial").unwrap()[0].label(),
        "mosaud@kitchen-mixed+kitchen-partial"
    );
    // The runs of a scoped method are the same steps as in a grid of that dataset alone.
    let mut alone = grid("mosaud-tdmpc", true);
    alone.datasets = vec![Dataset::Complete];
    let tdmpc = |p: &mosaud_grid::Plan| p.step("online-kitchen-complete-mosaud-tdmpc-seed2").unwrap().argv.clone();
    assert_eq!(tdmpc(&plan), tdmpc(&expand(&alone).unwrap()));

    // Dynamics only for the pretrainings a planning method's runs use: kitchen-partial's
    // runs use kitchen-mixed's.
    let only = |methods: &str| counts(&grid(methods, true))["dynamics"];
    assert_eq!(only("supe,mosaud@kitchen-complete"), 1);
    assert_eq!(only("supe,mosaud@kitchen-partial"), 1);
    let plan = expand(&grid("supe,mosaud@kitchen-partial", true)).unwrap();
    assert!(plan.step("dynamics-kitchen-mixed-seed1").is_some());
    assert!(plan.step("online-kitchen-mixed-mosaud-seed1").is_none());
    assert_eq!(only("supe,mosaud@kitchen-complete+kitchen-mixed"), 2);
}

#[test]
fn a_scoped_method_outside_the_grid_or_twice_and_a_bad_name_are_refused() {
    let mut g = grid("supe,mosaud@kitchen-mixed", true);
    g.datasets = vec![Dataset::Complete];
    let e = expand(&g).unwrap_err().to_string();
    assert_eq!(
        e,
        "--methods mosaud@kitchen-mixed: kitchen-mixed is not one of the grid's --datasets; add it there or drop it here"
    );
    let twice = expand(&grid("mosaud@kitchen-mixed+kitchen-mixed", true)).unwrap_err().to_string();
    assert!(twice.contains("--methods names `mosaud@kitchen-mixed` twice"), "{twice}");
    let bad = GridSpec::parse_methods("supe,mosaud@kitchen-all").unwrap_err().to_string();
    assert!(bad.starts_with("--methods `kitchen-all` is not known: use kitchen-complete"), "{bad}");
    let bad = GridSpec::parse_methods("mosaud-x@kitchen-mixed").unwrap_err().to_string();
    assert!(bad.starts_with("--methods `mosaud-x` is not known"), "{bad}");
}
