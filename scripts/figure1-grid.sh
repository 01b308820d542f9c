#!/usr/bin/env bash
# The cpu-preset Figure 1 grid as docs/figure1.png is made, in one invocation so that no job
# waits for another invocation's last step: SUPE and MoSAUD on every dataset, and issue 16's
# other planner configurations on kitchen-complete. The scheduler starts preparation (data,
# pretraining, labels, dynamics) before any run, so the datasets' pretrainings run side by
# side and a dataset's runs start once its own preparation is done; runs interrupted earlier
# go before fresh ones; then the --first runs, in that order: kitchen-complete's, MoSAUD's
# seed left and the noise-free planner's first (the configurations that decide issue 16).
# A rerun skips what is done, resumes what was interrupted and adopts the finished runs of
# the record in docs/figure1-runs (a new machine keeps them). checkpoints/figure1 carries the
# unfinished work (pretrainings, dynamics, runs in flight) to the next machine: restored at the
# start, saved every 10 minutes and when the invocation ends; commit it then. Arguments are passed on, e.g.
# `--mosaud runs/bin/mosaud`, or `--save-carry` to save only; Ctrl-C stops at the steps' next
# checkpoints, and running the script again continues.
set -u
cd "$(dirname "$0")/.." || exit 1
exec cargo xtask reproduce-figure1 --preset cpu --seeds 3 --share-pretraining --adopt docs/figure1-runs \
    --carry checkpoints/figure1 \
    --datasets kitchen-complete,kitchen-mixed,kitchen-partial \
    --methods supe,mosaud,mosaud-noise-free@kitchen-complete,mosaud-tdmpc@kitchen-complete,mosaud-mppi@kitchen-complete \
    --first mosaud@kitchen-complete,mosaud-noise-free@kitchen-complete,kitchen-complete "$@"
