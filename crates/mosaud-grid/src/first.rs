//! `--first`: the online runs to start before the others, in the order given. Each entry is
//! a dataset (`kitchen-complete`: its every run), a method (`mosaud`: on every dataset) or a
//! method on one dataset (`mosaud-noise-free@kitchen-complete`). A run takes the rank of the
//! first entry it matches; runs that match none come after every ranked one.

use crate::grid::{Dataset, GridSpec, Method};
use crate::plan::Step;

/// One `--first` entry.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FirstPick {
    /// Every run on the dataset.
    Dataset(Dataset),
    /// The method's runs, on `on` only when given.
    Method { name: String, on: Option<Dataset> },
}

impl FirstPick {
    fn matches(&self, step: &Step) -> bool {
        match self {
            FirstPick::Dataset(d) => step.dataset == *d,
            FirstPick::Method { name, on } => {
                step.method.as_deref() == Some(name.as_str()) && on.is_none_or(|d| step.dataset == d)
            }
        }
    }
}

/// The parsed `--first` list (empty: no run goes first).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct FirstRuns(pub Vec<FirstPick>);

/// A `--first` entry that is not in the grid; the message names the flag and what would do.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("--first `{entry}`: {why}")]
pub struct InvalidFirst {
    pub entry: String,
    pub why: String,
}

impl FirstRuns {
    /// Parses a comma-separated `--first` against the grid: every dataset must be one of
    /// `--datasets` and every method one of `--methods`.
    pub fn parse(list: &str, spec: &GridSpec) -> Result<Self, InvalidFirst> {
        let datasets = || spec.datasets.iter().map(|d| d.name()).collect::<Vec<_>>().join(",");
        let methods = || spec.methods.iter().map(|m| m.name.as_str()).collect::<Vec<_>>().join(",");
        let dataset = |entry: &str, name: &str| {
            let d = Dataset::parse(name).map_err(|_| InvalidFirst {
                entry: entry.into(),
                why: format!("neither a dataset ({}) nor a method ({})", datasets(), methods()),
            })?;
            if !spec.datasets.contains(&d) {
                let why = format!("{name} is not one of the grid's --datasets ({})", datasets());
                return Err(InvalidFirst { entry: entry.into(), why });
            }
            Ok(d)
        };
        let mut picks = Vec::new();
        for entry in list.split(',').map(str::trim).filter(|e| !e.is_empty()) {
            let (name, on) = match entry.split_once('@') {
                Some((name, on)) => (name.trim(), Some(on.trim())),
                None => (entry, None),
            };
            let is_method = Method::builtin_names().contains(&name);
            picks.push(if is_method {
                let Some(method) = spec.methods.iter().find(|m| m.name == name) else {
                    let why = format!("{name} is not one of the grid's --methods ({})", methods());
                    return Err(InvalidFirst { entry: entry.into(), why });
                };
                let on = on.map(|d| dataset(entry, d)).transpose()?;
                if let Some(d) = on.filter(|d| !method.runs_on(*d)) {
                    let scope: Vec<&str> = method.only_on.iter().map(|d| d.name()).collect();
                    let why =
                        format!("{name} runs only on {} (--methods {}), not on {d}", scope.join(", "), method.label());
                    return Err(InvalidFirst { entry: entry.into(), why });
                }
                FirstPick::Method { name: name.into(), on }
            } else if on.is_some() {
                let why = format!("{name} is not a method (the form is METHOD@DATASET); methods: {}", methods());
                return Err(InvalidFirst { entry: entry.into(), why });
            } else {
                FirstPick::Dataset(dataset(entry, name)?)
            });
        }
        Ok(FirstRuns(picks))
    }

    /// The rank of `step`: the position of the first entry it matches, else the entry count.
    pub fn rank(&self, step: &Step) -> usize {
        self.0.iter().position(|p| p.matches(step)).unwrap_or(self.0.len())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> GridSpec {
        let mut spec = GridSpec::new("out");
        spec.datasets = GridSpec::parse_datasets("kitchen-complete,kitchen-mixed").unwrap();
        spec.methods = GridSpec::parse_methods("supe,mosaud,mosaud-noise-free@kitchen-complete").unwrap();
        spec
    }

    #[test]
    fn datasets_methods_and_scoped_methods_parse_in_order() {
        let first = FirstRuns::parse("mosaud@kitchen-complete, mosaud-noise-free,kitchen-mixed", &spec()).unwrap();
        assert_eq!(
            first.0,
            [
                FirstPick::Method { name: "mosaud".into(), on: Some(Dataset::Complete) },
                FirstPick::Method { name: "mosaud-noise-free".into(), on: None },
                FirstPick::Dataset(Dataset::Mixed),
            ]
        );
        assert_eq!(FirstRuns::parse("", &spec()).unwrap(), FirstRuns::default());
    }

    #[test]
    fn entries_outside_the_grid_are_refused_with_the_flag_and_the_valid_ones() {
        let e = |list: &str| FirstRuns::parse(list, &spec()).unwrap_err().to_string();
        assert_eq!(
            e("kitchen-partial"),
            "--first `kitchen-partial`: kitchen-partial is not one of the grid's --datasets (kitchen-complete,kitchen-mixed)"
        );
        assert_eq!(
            e("kitchen-all"),
            "--first `kitchen-all`: neither a dataset (kitchen-complete,kitchen-mixed) nor a method (supe,mosaud,mosaud-noise-free)"
        );
        assert_eq!(
            e("mosaud-mppi"),
            "--first `mosaud-mppi`: mosaud-mppi is not one of the grid's --methods (supe,mosaud,mosaud-noise-free)"
        );
        assert!(e("mosaud@kitchen-partial").contains("not one of the grid's --datasets"));
        assert!(e("cem@kitchen-complete").contains("cem is not a method (the form is METHOD@DATASET)"));
        assert_eq!(
            e("mosaud-noise-free@kitchen-mixed"),
            "--first `mosaud-noise-free@kitchen-mixed`: mosaud-noise-free runs only on kitchen-complete (--methods mosaud-noise-free@kitchen-complete), not on kitchen-mixed"
        );
    }
}
