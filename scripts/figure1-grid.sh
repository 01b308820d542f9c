#!/usr/bin/env bash
# The cpu-preset Figure 1 grid in the order docs/figure1.png is made: every dataset's
# preparation first (the two pretrainings side by side), then every run in one invocation
# (so that no job waits for another invocation's last run): SUPE and MoSAUD on every dataset
# and issue 16's other planner configs on kitchen-complete, kitchen-complete's runs first (issue 16's
# comparison needs all of them), runs interrupted earlier before any. Each invocation skips what is done, resumes what was interrupted and adopts the
# finished runs of the record in docs/figure1-runs (a new machine keeps them). Arguments are
# passed to every invocation, e.g. `--mosaud runs/bin/mosaud`; Ctrl-C stops at the runs' next
# checkpoints, and running the script again continues.
set -u
cd "$(dirname "$0")/.." || exit 1
all=kitchen-complete,kitchen-mixed,kitchen-partial
grid() {
    cargo xtask reproduce-figure1 --preset cpu --seeds 3 --share-pretraining --adopt docs/figure1-runs "$@"
}
grid --datasets "$all" --methods supe,mosaud --prepare-only "$@" || exit $?
grid --datasets "$all" --methods supe,mosaud,mosaud-noise-free@kitchen-complete,mosaud-tdmpc@kitchen-complete,mosaud-mppi@kitchen-complete \
    --first mosaud@kitchen-complete,mosaud-noise-free@kitchen-complete,kitchen-complete "$@" || exit $?
