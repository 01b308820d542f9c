//! A fake `mosaud`: a shell script that writes the files each command would write, logs its
//! start and end (with nanosecond times) and sleeps 0.1 s in between.

#![allow(dead_code)]

use mosaud_grid::{Dataset, GridSpec, Preset};
use std::path::{Path, PathBuf};

/// Writes the fake into `dir`; it fails (exit 3) for commands whose `<cmd>:<dataset file>`
/// matches the shell pattern `fail`, and with `trap_train` a `train` traps SIGINT (exit 130)
/// while it sleeps for a while.
pub fn fake_mosaud(dir: &Path, fail: &str, trap_train: bool) -> PathBuf {
    let log = dir.join("fake.log");
    let train_wait = if trap_train {
        "trap 'echo \"sigint $$\" >> \"$LOG\"; kill $sp 2>/dev/null; exit 130' INT\n      echo \"start $(date +%s%N) $OMP_NUM_THREADS $*\" >> \"$LOG\"\n      sleep 30 & sp=$!\n      wait $sp\n"
    } else {
        "echo \"start $(date +%s%N) $OMP_NUM_THREADS $*\" >> \"$LOG\"\n      sleep 0.1\n"
    };
    let script = format!(
        r#"#!/bin/sh
LOG="{log}"
prev=""
for a in "$@"; do
  case "$prev" in
    --out) out="$a" ;;
    --dataset) dataset="$a" ;;
    --out-dir) outdir="$a" ;;
    --checkpoint) ckpt="$a" ;;
    --set)
      case "$a" in
        pretrain.out_dir=*) outdir="${{a#pretrain.out_dir=}}" ;;
        pretrain.dataset=*) dataset="${{a#pretrain.dataset=}}" ;;
        online.out_dir=*) run="${{a#online.out_dir=}}" ;;
      esac ;;
  esac
  prev="$a"
done
echo "fake mosaud $*"
case "$1" in
  train)
      {train_wait} ;;
  *)
      echo "start $(date +%s%N) $OMP_NUM_THREADS $*" >> "$LOG"
      sleep 0.1 ;;
esac
case "$1:$dataset" in
  {fail}) echo "fake failure" >&2; echo "end $(date +%s%N) $OMP_NUM_THREADS $*" >> "$LOG"; exit 3 ;;
esac
case "$1" in
  data) mkdir -p "$(dirname "$out")"; echo data > "$out" ;;
  pretrain) mkdir -p "$outdir/checkpoint"
    echo '{{"format": "mosaud-skills/1", "step": 30, "weights_sha256": "w"}}' > "$outdir/checkpoint/checkpoint.json" ;;
  skills) mkdir -p "$ckpt/labels"; echo labels > "$ckpt/labels/labels-0123.safetensors" ;;
  dynamics) mkdir -p "$outdir/dynamics"; echo '{{"skills_fingerprint": "w"}}' > "$outdir/dynamics/dynamics.json" ;;
  train) mkdir -p "$run/checkpoint"
    echo '{{"env_step": 1201, "online": {{"max_env_steps": 1200}}}}' > "$run/checkpoint/checkpoint.json" ;;
  figure) mkdir -p "$(dirname "$out")"; echo png > "$out" ;;
  *) echo "unknown command $1" >&2; exit 2 ;;
esac
echo "end $(date +%s%N) $OMP_NUM_THREADS $*" >> "$LOG"
"#,
        log = log.display()
    );
    let path = dir.join("mosaud");
    std::fs::write(&path, script).unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).unwrap();
    path
}

/// One line of the fake's log: `start|end`, time in ns, threads, the arguments.
#[derive(Debug, Clone)]
pub struct Event {
    pub start: bool,
    pub ns: u128,
    pub threads: String,
    pub args: String,
}

pub fn events(dir: &Path) -> Vec<Event> {
    let text = std::fs::read_to_string(dir.join("fake.log")).unwrap_or_default();
    text.lines()
        .filter(|l| l.starts_with("start ") || l.starts_with("end "))
        .map(|l| {
            let mut p = l.splitn(4, ' ');
            let kind = p.next().unwrap();
            let ns = p.next().unwrap().parse().unwrap();
            let threads = p.next().unwrap().to_string();
            Event { start: kind == "start", ns, threads, args: p.next().unwrap_or("").to_string() }
        })
        .collect()
}

/// A smoke grid under `dir` with run configs in `dir/configs`.
pub fn smoke_grid(dir: &Path, datasets: &[Dataset], methods: &str, seeds: &[u64]) -> GridSpec {
    let configs = dir.join("configs");
    std::fs::create_dir_all(&configs).unwrap();
    std::fs::write(configs.join("base.toml"), "[online]\nseed = 1\n").unwrap();
    for d in Dataset::ALL {
        std::fs::write(configs.join(format!("{}.toml", d.name())), "extends = \"base.toml\"\n").unwrap();
    }
    let mut g = GridSpec::new(dir.join("out"));
    g.preset = Preset::Smoke;
    g.datasets = datasets.to_vec();
    g.methods = GridSpec::parse_methods(methods).unwrap();
    g.seeds = seeds.to_vec();
    g.config_dir = configs;
    g
}
