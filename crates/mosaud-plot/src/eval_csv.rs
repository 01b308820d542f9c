//! Reads a run's `eval.csv`, the learning curve that `mosaud train` writes
//! (`mosaud-online`'s `log.rs`): a header `env_step,skill_step,return,<one column per
//! kitchen task>` and one row per evaluation, task columns empty for tasks that are not
//! targets. Only `env_step`, `skill_step` and `return` are read, found by name, so a column
//! added later does not break old plots; every row must have as many fields as the header
//! (a shorter one is a truncated write, not data).

use crate::PlotError;
use std::path::Path;

/// One evaluation of a run: the mean return of its episodes, at the env and skill step it
/// was taken.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EvalPoint {
    pub env_step: u64,
    pub skill_step: u64,
    pub ret: f64,
}

/// The evaluations in `path`, sorted by env step (stable: rows of one step keep their
/// order). A header with no rows gives an empty list. Errors name the file and, for its
/// content, the 1-based line.
pub fn read_eval_csv(path: &Path) -> Result<Vec<EvalPoint>, PlotError> {
    let text = std::fs::read_to_string(path).map_err(|source| PlotError::Read { path: path.to_path_buf(), source })?;
    parse_eval_csv(path, &text)
}

/// [`read_eval_csv`] on text already read; `path` only names the file in errors.
pub fn parse_eval_csv(path: &Path, text: &str) -> Result<Vec<EvalPoint>, PlotError> {
    let err = |line: usize, detail: String| PlotError::Format { path: path.to_path_buf(), line, detail };
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l.trim_end_matches('\r')));
    let Some((_, header)) = lines.next().filter(|(_, h)| !h.trim().is_empty()) else {
        return Err(err(1, "the file is empty; expected the header `env_step,skill_step,return,...`".into()));
    };
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let column = |name: &str| {
        names.iter().position(|n| *n == name).ok_or_else(|| {
            err(
                1,
                format!("the header has no `{name}` column (it has: {}); is this a mosaud eval.csv?", names.join(", ")),
            )
        })
    };
    let (env_col, skill_col, ret_col) = (column("env_step")?, column("skill_step")?, column("return")?);

    let mut points = Vec::new();
    for (line, row) in lines {
        if row.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = row.split(',').map(str::trim).collect();
        if fields.len() != names.len() {
            return Err(err(
                line,
                format!(
                    "the row has {} fields, the header has {} (a truncated write?): `{row}`",
                    fields.len(),
                    names.len()
                ),
            ));
        }
        let int = |col: usize| {
            fields[col]
                .parse::<u64>()
                .map_err(|_| err(line, format!("`{}` is not a whole number (column `{}`)", fields[col], names[col])))
        };
        let ret = fields[ret_col]
            .parse::<f64>()
            .ok()
            .filter(|r| r.is_finite())
            .ok_or_else(|| err(line, format!("`{}` is not a finite number (column `return`)", fields[ret_col])))?;
        points.push(EvalPoint { env_step: int(env_col)?, skill_step: int(skill_col)?, ret });
    }
    points.sort_by_key(|p| p.env_step);
    Ok(points)
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEADER: &str = "env_step,skill_step,return,microwave,kettle";

    fn parse(text: &str) -> Result<Vec<EvalPoint>, PlotError> {
        parse_eval_csv(Path::new("run/eval.csv"), text)
    }

    #[test]
    fn rows_are_read_sorted_with_empty_task_columns() {
        let text = format!("{HEADER}\n2000,20,1.5,0.5,\n1000,10,0.25,,1\n\n");
        let p = parse(&text).unwrap();
        assert_eq!(
            p,
            vec![
                EvalPoint { env_step: 1000, skill_step: 10, ret: 0.25 },
                EvalPoint { env_step: 2000, skill_step: 20, ret: 1.5 }
            ]
        );
        assert!(parse(&format!("{HEADER}\n")).unwrap().is_empty());
    }

    #[test]
    fn errors_name_the_file_the_line_and_the_field() {
        let e = parse("env_step,skill_step,score\n1,2,3\n").unwrap_err().to_string();
        assert!(e.contains("run/eval.csv") && e.contains("line 1") && e.contains("`return`"), "{e}");
        let e = parse(&format!("{HEADER}\n1000,10,1,,\n2000,20,abc,,\n")).unwrap_err().to_string();
        assert!(e.contains("run/eval.csv, line 3") && e.contains("`abc`"), "{e}");
        let e = parse(&format!("{HEADER}\n1000,10,NaN,,\n")).unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("finite"), "{e}");
        let e = parse(&format!("{HEADER}\n-5,10,1,,\n")).unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("`env_step`"), "{e}");
        let e = parse(&format!("{HEADER}\n1000,10,1\n")).unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("3 fields"), "{e}");
        let e = parse("").unwrap_err().to_string();
        assert!(e.contains("empty"), "{e}");
    }
}
