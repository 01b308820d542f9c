//! The config file of one pretraining, `<out>/configs/<dataset>-pretrain-seed<S>.toml`: the
//! dataset's run config (by `extends`) with `pretrain.seed` and `pretrain.threads`, which
//! `mosaud pretrain` takes from no flag (it has `--dataset`, `--out-dir` and `--steps` only,
//! no `--set`).

use std::path::{Component, Path, PathBuf};

/// The config of one pretraining: the dataset's config with the pretraining seed and
/// threads, which `mosaud pretrain` takes from no flag.
pub(crate) fn overlay_config(overlay: &Path, config: &Path, seed: u64, threads: usize) -> String {
    let base = relative_from(overlay.parent().unwrap_or(Path::new("")), config);
    let base = toml::Value::String(base.display().to_string());
    format!(
        "# Written by `cargo xtask reproduce-figure1`: the pretraining seed and threads of one grid\n\
         # cell over the dataset's run config (`mosaud pretrain` has no flag for them).\n\
         extends = {base}\n\n[pretrain]\nseed = {seed}\nthreads = {threads}\n"
    )
}

/// `target` as written from inside `dir`: relative when both are plain relative paths (of
/// the same working directory), otherwise absolute.
fn relative_from(dir: &Path, target: &Path) -> PathBuf {
    let plain = |p: &Path| p.components().all(|c| matches!(c, Component::Normal(_) | Component::CurDir));
    if target.is_absolute() {
        return target.to_path_buf();
    }
    if plain(dir) && plain(target) {
        let ups = dir.components().filter(|c| matches!(c, Component::Normal(_))).count();
        let mut p: PathBuf = std::iter::repeat_n("..", ups).collect();
        p.push(target);
        return p;
    }
    std::path::absolute(target).unwrap_or_else(|_| target.to_path_buf())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_paths_climb_out_of_the_overlay_folder() {
        let p = relative_from(Path::new("results/figure1/configs"), Path::new("configs/kitchen-mixed.toml"));
        assert_eq!(p, Path::new("../../../configs/kitchen-mixed.toml"));
        assert_eq!(relative_from(Path::new("/tmp/x"), Path::new("/c/a.toml")), Path::new("/c/a.toml"));
        assert!(relative_from(Path::new("/tmp/x"), Path::new("c/a.toml")).is_absolute());
    }
}
