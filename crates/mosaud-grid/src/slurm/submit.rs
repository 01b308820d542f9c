//! `submit.sh`: submits the stage scripts in order, each with
//! `--dependency=afterok:<job id of the stage before>`, and records the job ids.

use super::{Emitted, Paths};
use crate::shell::quote_path;
use std::fmt::Write;

/// The file `submit.sh` writes the job ids of a submission to: `<stage> <job id>` lines.
pub const JOBS_FILE: &str = "jobs.txt";

pub(crate) fn submit_script(emitted: &Emitted, paths: &Paths, steps: usize) -> String {
    let mut s = String::from("#!/bin/bash\n");
    let _ = writeln!(
        s,
        "# Submits the Figure 1 grid ({steps} steps in {} stages, then collect) to Slurm: each stage is one\n\
         # job array (collect one job), started once every task of the stage before it succeeded.",
        emitted.stages.len() - 1
    );
    s.push_str(
        r#"# Written by `cargo xtask reproduce-figure1 --emit slurm`; docs/slurm.md.
#
# Usage: submit.sh [SBATCH OPTION...]
#   The options go to every sbatch call, after the scripts' own #SBATCH lines (which they
#   override), e.g. `submit.sh --partition=cpu --account=myproject`.
#
# Submitting again is how a grid is resumed: a task whose step is done exits 0 at once, an
# interrupted one resumes from its checkpoint. The script refuses while jobs of the last
# submission are still queued or running (MOSAUD_SUBMIT_FORCE=1 submits anyway): two tasks of
# one step would write the same run folder.
#
# Why afterok and not aftercorr: aftercorr starts task i of a stage when task i of the stage
# before ended, but the tasks of two stages are not paired by index (arrays of other sizes; an
# online run needs the labels and the dynamics model of its own dataset and seed). afterok on
# the whole array keeps the stage order of the plan. --kill-on-invalid-dep=yes cancels the
# later stages when a task failed, instead of leaving them pending with
# DependencyNeverSatisfied; fix the cause (logs/<step>.log) and submit again.
set -eu
"#,
    );
    let _ = writeln!(s, "DIR={}", quote_path(&paths.dir));
    let _ = writeln!(s, "OUT={}", quote_path(&paths.out));
    s.push_str(
        r#"JOBS="$DIR/jobs.txt"
EXTRA=("$@")

if [ -s "$JOBS" ] && [ "${MOSAUD_SUBMIT_FORCE:-}" != 1 ]; then
    ids=$(awk '{ print $2 }' "$JOBS" | paste -sd, -)
    active=$(squeue -h -o '%i %T' -j "$ids" 2>/dev/null || true)
    if [ -n "$active" ]; then
        echo "jobs of the last submission ($ids) are still queued or running:" >&2
        echo "$active" >&2
        echo "wait for them, or cancel them (scancel $ids), or set MOSAUD_SUBMIT_FORCE=1" >&2
        exit 1
    fi
fi
mkdir -p "$OUT/logs/slurm" "$OUT/states"
: >"$JOBS"
prev=""
submit() { # stage script what
    local dep=() id
    [ -z "$prev" ] || dep=("--dependency=afterok:$prev" --kill-on-invalid-dep=yes)
    id=$(sbatch --parsable ${dep[@]+"${dep[@]}"} ${EXTRA[@]+"${EXTRA[@]}"} "$2")
    id=${id%%;*}
    echo "$1 $id" >>"$JOBS"
    echo "$1: job $id ($3)${prev:+, after job $prev}"
    prev=$id
}
"#,
    );
    for st in &emitted.stages {
        let what = match st.stage {
            super::Stage::Step(_) => format!("{} array tasks", st.steps.len()),
            super::Stage::Collect => "mosaud figure".into(),
        };
        let _ = writeln!(s, "submit {} {} '{what}'", st.stage.name(), quote_path(&st.script));
    }
    s.push_str(
        r#"echo "job ids in $JOBS; watch them with: squeue -j $(awk '{ print $2 }' "$JOBS" | paste -sd, -)"
echo "step logs: $OUT/logs/<step>.log; states: $OUT/states/<step>.json"
"#,
    );
    s
}
