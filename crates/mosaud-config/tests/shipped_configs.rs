//! The shipped `configs/`: each loads and validates; each per-dataset file holds only the keys
//! that differ from `base.toml`; and each gives exactly the config that its old, full file
//! (every key written out, `tests/fixtures/kitchen-complete-full.toml`) gave.

use mosaud_base::config::parse_toml;
use mosaud_config::MosaudConfig;
use std::path::{Path, PathBuf};

const DATASETS: [&str; 3] = ["kitchen-complete", "kitchen-partial", "kitchen-mixed"];
/// The full kitchen-complete.toml as it was before `base.toml`; the other two differed from it
/// only in the dataset name.
const FULL_COMPLETE: &str = include_str!("fixtures/kitchen-complete-full.toml");

fn configs_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs")
}

#[test]
fn the_shipped_configs_load_and_validate() {
    for name in DATASETS.iter().copied().chain(["base"]) {
        let p = configs_dir().join(format!("{name}.toml"));
        let c = MosaudConfig::load(&p).unwrap_or_else(|e| panic!("{e}"));
        c.skills.validate().unwrap();
        c.pretrain.validate().unwrap();
        assert_eq!(c.pretrain.lr_schedule, Default::default(), "{name}: the reference's constant rate");
        assert_eq!(c.pretrain.ema_decay, 0.0, "{name}: the reference hands on the last weights");
    }
}

#[test]
fn the_base_holds_the_reference_defaults() {
    let base = MosaudConfig::load(&configs_dir().join("base.toml")).unwrap();
    assert_eq!(base, MosaudConfig::default());
}

#[test]
fn each_dataset_file_equals_its_old_full_file() {
    for name in DATASETS {
        let p = configs_dir().join(format!("{name}.toml"));
        let now = MosaudConfig::load(&p).unwrap_or_else(|e| panic!("{e}"));
        let full = FULL_COMPLETE.replace("kitchen-complete", name);
        let mut before: MosaudConfig = parse_toml(Path::new("kitchen-complete-full.toml"), &full).unwrap();
        // The online sections came later; their only per-dataset key is the run folder.
        before.online.out_dir = format!("runs/{name}/online").into();
        assert_eq!(now, before, "{name}");
        assert_eq!(now.pretrain.dataset, Path::new(&format!("data/{name}.hdf5")));
    }
}

#[test]
fn dataset_files_hold_only_what_differs() {
    for name in DATASETS {
        let text = std::fs::read_to_string(configs_dir().join(format!("{name}.toml"))).unwrap();
        let table: toml::Table = toml::from_str(&text).unwrap();
        let mut keys: Vec<String> = Vec::new();
        for (k, v) in &table {
            match v {
                toml::Value::Table(t) => keys.extend(t.keys().map(|f| format!("{k}.{f}"))),
                _ => keys.push(k.clone()),
            }
        }
        keys.sort();
        assert_eq!(keys, ["env.tasks", "extends", "online.out_dir", "pretrain.dataset", "pretrain.out_dir"], "{name}");
        assert_eq!(table["extends"].as_str(), Some("base.toml"), "{name}");
    }
}
