//! Run folders as the plot and the table see them: `DIR[=LABEL]` specs (the label defaults
//! to the folder's name), each folder's `eval.csv`, and groups of the runs that share a
//! label (e.g. three seeds of one method), in the order their labels first appear.

use crate::summary::GroupSummary;
use crate::{EvalPoint, Group, PlotError, read_eval_csv};
use std::path::{Path, PathBuf};
use std::str::FromStr;

/// The file of a run folder that holds its evaluations (as `mosaud-online` names it).
pub const EVAL_FILE: &str = "eval.csv";

/// One `--run DIR[=LABEL]`.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSpec {
    pub dir: PathBuf,
    pub label: String,
}

impl RunSpec {
    /// A run labelled with its folder's name (of the absolute path for `.` or `..`).
    pub fn unlabelled(dir: impl Into<PathBuf>) -> Self {
        let dir = dir.into();
        let name = |p: &Path| p.file_name().map(|n| n.to_string_lossy().into_owned());
        let label = name(&dir)
            .or_else(|| dir.canonicalize().ok().as_deref().and_then(name))
            .unwrap_or_else(|| dir.display().to_string());
        Self { dir, label }
    }
}

/// `DIR` or `DIR=LABEL`, split at the last `=` unless the whole text is an existing folder.
impl FromStr for RunSpec {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        if Path::new(s).is_dir() {
            return Ok(Self::unlabelled(s));
        }
        match s.rsplit_once('=') {
            None => Ok(Self::unlabelled(s)),
            Some((dir, label)) if !dir.is_empty() && !label.trim().is_empty() => {
                Ok(Self { dir: dir.into(), label: label.trim().to_string() })
            }
            Some(_) => Err(format!("`{s}` is not DIR or DIR=LABEL (e.g. runs/mixed-seed0/online=SUPE)")),
        }
    }
}

/// The evaluations of the run in `dir`, sorted by env step. A folder without `eval.csv`, or
/// whose `eval.csv` has only its header, is [`PlotError::NotEvaluated`].
pub fn load_run(dir: &Path) -> Result<Vec<EvalPoint>, PlotError> {
    if !dir.is_dir() {
        return Err(PlotError::NoRunDir { dir: dir.to_path_buf() });
    }
    let path = dir.join(EVAL_FILE);
    if !path.is_file() {
        let what = if dir.join("online").join(EVAL_FILE).is_file() {
            "no eval.csv (but its `online` subfolder has one: pass that folder instead)"
        } else {
            "no eval.csv"
        };
        return Err(PlotError::NotEvaluated { dir: dir.to_path_buf(), what });
    }
    let points = read_eval_csv(&path)?;
    if points.is_empty() {
        return Err(PlotError::NotEvaluated { dir: dir.to_path_buf(), what: "an eval.csv without rows" });
    }
    Ok(points)
}

/// The runs under one label.
#[derive(Clone, Debug, PartialEq)]
pub struct RunGroup {
    pub label: String,
    /// Each run's folder and evaluations (never empty).
    pub runs: Vec<(PathBuf, Vec<EvalPoint>)>,
}

impl RunGroup {
    /// The group as curves: (env step, return) per run.
    pub fn curves(&self) -> Group {
        let runs = self.runs.iter().map(|(_, p)| p.iter().map(|p| (p.env_step as f64, p.ret)).collect()).collect();
        Group { label: self.label.clone(), runs }
    }

    /// The group's row of the results table (`None` only for a group without evaluations).
    pub fn summary(&self) -> Option<GroupSummary> {
        let runs: Vec<Vec<EvalPoint>> = self.runs.iter().map(|(_, p)| p.clone()).collect();
        GroupSummary::of(&self.label, &runs)
    }
}

/// Loads every run and groups them by label, in the order labels first appear; the first
/// folder that cannot be read stops it with its error.
pub fn load_groups(specs: &[RunSpec]) -> Result<Vec<RunGroup>, PlotError> {
    let mut groups: Vec<RunGroup> = Vec::new();
    for spec in specs {
        let run = (spec.dir.clone(), load_run(&spec.dir)?);
        match groups.iter_mut().find(|g| g.label == spec.label) {
            Some(g) => g.runs.push(run),
            None => groups.push(RunGroup { label: spec.label.clone(), runs: vec![run] }),
        }
    }
    Ok(groups)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_split_at_the_last_equals_sign() {
        assert_eq!(
            "runs/a/online=SUPE".parse::<RunSpec>().unwrap(),
            RunSpec { dir: "runs/a/online".into(), label: "SUPE".into() }
        );
        assert_eq!("runs/seed0".parse::<RunSpec>().unwrap().label, "seed0");
        assert_eq!("runs/seed0/".parse::<RunSpec>().unwrap().label, "seed0");
        assert_eq!("a=b=c".parse::<RunSpec>().unwrap(), RunSpec { dir: "a=b".into(), label: "c".into() });
        assert!("runs/a=".parse::<RunSpec>().is_err());
        assert!("=x".parse::<RunSpec>().is_err());
        assert!(!".".parse::<RunSpec>().unwrap().label.is_empty());
    }
}
