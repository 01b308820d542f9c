//! What a grid is made of: the run size ([`Preset`]), the datasets, the methods and the seeds
//! ([`GridSpec`]), each parsed from the names the command line uses; unknown names are
//! refused with the flag and the valid names.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::PathBuf;

/// A name on the command line that is not one of the valid ones.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{flag} `{value}` is not known: use {}", .valid.join(", "))]
pub struct UnknownName {
    /// The flag the name was given to, e.g. `--methods`.
    pub flag: &'static str,
    /// The name as given.
    pub value: String,
    /// Every valid name.
    pub valid: Vec<String>,
}

/// Run size of every step of the grid: `mosaud train --preset smoke|cpu|paper` and its
/// `mosaud pretrain --preset smoke|cpu|reference` counterpart.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// Seconds per run: tiny data (20 episodes), 30 pretraining steps, 1,200 env steps.
    Smoke,
    /// The CPU size: 25,000 pretraining steps, 60,000 env steps (about 45 minutes on 2 cores).
    Cpu,
    /// The paper's size: 1,000,000 pretraining steps, 300,000 env steps.
    Paper,
}

impl Preset {
    /// Every preset, in the order `--help` lists them.
    pub const ALL: [Preset; 3] = [Preset::Smoke, Preset::Cpu, Preset::Paper];

    /// The name of `--preset` of `cargo xtask reproduce-figure1`, `mosaud train` and
    /// `mosaud dynamics pretrain`.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Smoke => "smoke",
            Preset::Cpu => "cpu",
            Preset::Paper => "paper",
        }
    }

    /// The name of the same size for `mosaud pretrain --preset` (`paper` is `reference` there).
    pub fn pretrain_name(self) -> &'static str {
        match self {
            Preset::Smoke => "smoke",
            Preset::Cpu => "cpu",
            Preset::Paper => "reference",
        }
    }

    /// Skill pretraining steps of the preset (`mosaud_skills::Preset::apply`); a skill
    /// checkpoint with fewer is pretrained further by every command that needs it.
    pub fn pretrain_steps(self) -> u64 {
        match self {
            Preset::Smoke => 30,
            Preset::Cpu => 25_000,
            Preset::Paper => 1_000_000,
        }
    }

    /// `online.max_env_steps` of the preset (`mosaud_online::OnlinePreset::apply`); a run
    /// is finished once its env step exceeds it (`OnlineRun::finished`).
    pub fn max_env_steps(self) -> u64 {
        match self {
            Preset::Smoke => 1_200,
            Preset::Cpu => 60_000,
            Preset::Paper => 300_000,
        }
    }

    /// Episodes per generated dataset: the smoke preset's tiny data, else the generator's
    /// defaults (19 for complete, 613 for partial and mixed).
    pub fn data_episodes(self) -> Option<usize> {
        match self {
            Preset::Smoke => Some(20),
            Preset::Cpu | Preset::Paper => None,
        }
    }

    /// Parses a `--preset` name.
    pub fn parse(name: &str) -> Result<Self, UnknownName> {
        Self::ALL.into_iter().find(|p| p.name() == name).ok_or_else(|| UnknownName {
            flag: "--preset",
            value: name.into(),
            valid: Self::ALL.iter().map(|p| p.name().to_string()).collect(),
        })
    }
}

impl fmt::Display for Preset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One of the three kitchen datasets of Figure 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Dataset {
    #[serde(rename = "kitchen-complete")]
    Complete,
    #[serde(rename = "kitchen-partial")]
    Partial,
    #[serde(rename = "kitchen-mixed")]
    Mixed,
}

impl Dataset {
    /// Every dataset, in Figure 1's panel order of this project (complete, partial, mixed).
    pub const ALL: [Dataset; 3] = [Dataset::Complete, Dataset::Partial, Dataset::Mixed];

    /// `kitchen-complete`, `kitchen-partial` or `kitchen-mixed`: the name of
    /// `mosaud data generate --dataset` and of the run config `configs/<name>.toml`.
    pub fn name(self) -> &'static str {
        match self {
            Dataset::Complete => "kitchen-complete",
            Dataset::Partial => "kitchen-partial",
            Dataset::Mixed => "kitchen-mixed",
        }
    }

    /// Parses a `--datasets` entry.
    pub fn parse(name: &str) -> Result<Self, UnknownName> {
        Self::ALL.into_iter().find(|d| d.name() == name).ok_or_else(|| UnknownName {
            flag: "--datasets",
            value: name.into(),
            valid: Self::ALL.iter().map(|d| d.name().to_string()).collect(),
        })
    }
}

impl fmt::Display for Dataset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A method of the comparison: a name and the `--set` overrides it adds to `mosaud train`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Method {
    /// The name on the command line and in run folder names (`<method>-seed<S>`).
    pub name: String,
    /// `KEY=VALUE` overrides given to `mosaud train` as `--set KEY=VALUE`.
    pub sets: Vec<String>,
    /// The datasets it runs on (`--methods NAME@DATASET+DATASET`); empty: every dataset of
    /// the grid. Absent in older manifests.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub only_on: Vec<Dataset>,
}

/// The built-in methods: name and `--set` overrides.
const BUILTIN: [(&str, &[&str]); 5] = [
    ("supe", &["online.planner=none"]),
    ("mosaud", &["online.planner=cem"]),
    ("mosaud-noise-free", &["online.planner=cem", "planner.cem.output_noise_scale=0.0"]),
    ("mosaud-tdmpc", &["online.planner=cem", "planner.cem.profile=tdmpc"]),
    ("mosaud-mppi", &["online.planner=mppi"]),
];

impl Method {
    /// The names of the built-in methods.
    pub fn builtin_names() -> Vec<&'static str> {
        BUILTIN.iter().map(|(n, _)| *n).collect()
    }

    /// A built-in method by name: `supe` (no planner), `mosaud` (CEM, the reference
    /// profile), `mosaud-noise-free` (the same, executing the plan without its output noise),
    /// `mosaud-tdmpc` (CEM, TD-MPC's profile) or `mosaud-mppi` (MPPI).
    pub fn builtin(name: &str) -> Result<Self, UnknownName> {
        BUILTIN
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(n, sets)| Method {
                name: n.to_string(),
                sets: sets.iter().map(|s| s.to_string()).collect(),
                only_on: Vec::new(),
            })
            .ok_or_else(|| UnknownName {
                flag: "--methods",
                value: name.into(),
                valid: Self::builtin_names().into_iter().map(String::from).collect(),
            })
    }

    /// A built-in method, on every dataset (`mosaud`) or on some (`mosaud-mppi@kitchen-complete`,
    /// `mosaud@kitchen-mixed+kitchen-partial`).
    pub fn parse(item: &str) -> Result<Self, UnknownName> {
        let (name, scope) = match item.split_once('@') {
            Some((name, scope)) => (name, Some(scope)),
            None => (item, None),
        };
        let mut method = Self::builtin(name.trim())?;
        if let Some(scope) = scope {
            let datasets = scope.split('+').map(|d| Dataset::parse(d.trim()));
            method.only_on = datasets.collect::<Result<_, _>>().map_err(|e| UnknownName { flag: "--methods", ..e })?;
        }
        Ok(method)
    }

    /// As `--methods` takes it: `mosaud`, or `mosaud-mppi@kitchen-complete`.
    pub fn label(&self) -> String {
        let scope: Vec<&str> = self.only_on.iter().map(|d| d.name()).collect();
        if scope.is_empty() { self.name.clone() } else { format!("{}@{}", self.name, scope.join("+")) }
    }

    /// Whether the grid runs the method on `dataset`.
    pub fn runs_on(&self, dataset: Dataset) -> bool {
        self.only_on.is_empty() || self.only_on.contains(&dataset)
    }

    /// Whether the method plans with the skill dynamics model (every `online.planner` but
    /// `none`), so that its runs need the offline dynamics checkpoint.
    pub fn plans(&self) -> bool {
        let planner = self.sets.iter().rev().find_map(|s| s.strip_prefix("online.planner="));
        planner.is_some_and(|p| p.trim().trim_matches('"') != "none")
    }
}

/// The whole grid: datasets × methods × seeds at one preset, in one output folder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GridSpec {
    pub preset: Preset,
    pub datasets: Vec<Dataset>,
    pub methods: Vec<Method>,
    /// Seeds of the online runs (`online.seed`); also the pretraining seeds unless
    /// `share_pretraining`.
    pub seeds: Vec<u64>,
    /// Output folder of everything (data, pretraining, runs, logs, manifest).
    pub out: PathBuf,
    /// One pretraining (skills, labels, dynamics) per dataset, with the first seed, for the
    /// runs of every seed; otherwise one per dataset and seed.
    pub share_pretraining: bool,
    /// Threads of each step (torch intra-op, evaluation, data generation).
    pub threads_per_job: usize,
    /// Folder of the run configs `<name>.toml` (`configs`), as the commands see it.
    pub config_dir: PathBuf,
    /// When the grid has both kitchen-partial and kitchen-mixed, kitchen-partial's runs use
    /// kitchen-mixed's pretraining (skills, labels, dynamics) and it has none of its own:
    /// the two datasets hold the same episodes (observations, actions) with other tasks
    /// rewarded, so pretraining on either gives the same model (`mosaud train` checks this
    /// through the skills' training-inputs fingerprint). Absent in older manifests: off.
    #[serde(default)]
    pub partial_uses_mixed_pretraining: bool,
}

impl GridSpec {
    /// A spec with the defaults of `cargo xtask reproduce-figure1`: the cpu preset, all three
    /// datasets, SUPE and MoSAUD, seeds 1 to 3, one thread per job, configs in `configs/`.
    pub fn new(out: impl Into<PathBuf>) -> Self {
        Self {
            preset: Preset::Cpu,
            datasets: Dataset::ALL.to_vec(),
            methods: vec![Method::builtin("supe").expect("built in"), Method::builtin("mosaud").expect("built in")],
            seeds: vec![1, 2, 3],
            out: out.into(),
            share_pretraining: false,
            threads_per_job: 1,
            config_dir: PathBuf::from("configs"),
            partial_uses_mixed_pretraining: true,
        }
    }

    /// The dataset whose pretraining `dataset`'s runs use: kitchen-mixed's for
    /// kitchen-partial when [`GridSpec::partial_uses_mixed_pretraining`] applies, else its own.
    pub fn pretraining_dataset(&self, dataset: Dataset) -> Dataset {
        let both = self.datasets.contains(&Dataset::Partial) && self.datasets.contains(&Dataset::Mixed);
        if dataset == Dataset::Partial && both && self.partial_uses_mixed_pretraining {
            Dataset::Mixed
        } else {
            dataset
        }
    }

    /// Parses a comma-separated `--datasets` list.
    pub fn parse_datasets(list: &str) -> Result<Vec<Dataset>, UnknownName> {
        split_list(list).map(Dataset::parse).collect()
    }

    /// Parses a comma-separated `--methods` list of built-in methods, each on every dataset
    /// or on the ones after its `@` ([`Method::parse`]).
    pub fn parse_methods(list: &str) -> Result<Vec<Method>, UnknownName> {
        split_list(list).map(Method::parse).collect()
    }

    /// The pretraining seed of the runs of `seed`: the seed itself, or the first seed when
    /// the pretraining is shared.
    pub fn pretrain_seed(&self, seed: u64) -> u64 {
        if self.share_pretraining { self.seeds.first().copied().unwrap_or(seed) } else { seed }
    }

    /// The distinct pretraining seeds, in order.
    pub fn pretrain_seeds(&self) -> Vec<u64> {
        let mut out: Vec<u64> = Vec::new();
        for &s in &self.seeds {
            let p = self.pretrain_seed(s);
            if !out.contains(&p) {
                out.push(p);
            }
        }
        out
    }
}

fn split_list(list: &str) -> impl Iterator<Item = &str> {
    list.split(',').map(str::trim).filter(|s| !s.is_empty())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_unknown_ones_are_refused_with_the_valid_ones() {
        for p in Preset::ALL {
            assert_eq!(Preset::parse(p.name()).unwrap(), p);
        }
        let e = GridSpec::parse_methods("supe,cme").unwrap_err().to_string();
        assert!(e.contains("--methods") && e.contains("cme") && e.contains("mosaud-mppi"), "{e}");
        let e = GridSpec::parse_datasets("kitchen-mixed,kitchen").unwrap_err().to_string();
        assert!(e.contains("--datasets") && e.contains("kitchen-partial"), "{e}");
        assert_eq!(GridSpec::parse_datasets(" kitchen-mixed ,kitchen-complete").unwrap().len(), 2);
        let planning: Vec<bool> = GridSpec::parse_methods("supe,mosaud,mosaud-noise-free,mosaud-tdmpc,mosaud-mppi")
            .unwrap()
            .iter()
            .map(Method::plans)
            .collect();
        assert_eq!(planning, [false, true, true, true, true]);
    }

    #[test]
    fn shared_pretraining_uses_the_first_seed() {
        let mut g = GridSpec::new("out");
        g.seeds = vec![4, 5, 6];
        assert_eq!(g.pretrain_seeds(), [4, 5, 6]);
        g.share_pretraining = true;
        assert_eq!((g.pretrain_seed(6), g.pretrain_seeds()), (4, vec![4]));
    }
}
