//! What each stage's array tasks ask Slurm for: wall time and memory per preset, in one
//! table with the measurement each number comes from. CPUs are the step's threads
//! (`--threads`), not in this table.
//!
//! The measurements are from this project's 2-vCPU machines (docs/benchmarks.md,
//! docs/skills.md, docs/planning.md, docs/reproduce.md); the requests add a margin of 2–4×
//! for slower cores and one thread per step. A task that runs out of time is not lost: the
//! next submission resumes it (pretraining from its last checkpoint, an online run exactly).

use super::Stage;
use crate::grid::Preset;
use crate::plan::StepKind;

/// One array task's request.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Request {
    /// `--time`, in minutes.
    pub minutes: u64,
    /// `--mem`, in MiB.
    pub mem_mb: u64,
}

impl Request {
    /// `--time` as Slurm writes it: `D-HH:MM:SS`.
    pub fn time(&self) -> String {
        let (d, h, m) = (self.minutes / 1440, self.minutes / 60 % 24, self.minutes % 60);
        format!("{d}-{h:02}:{m:02}:00")
    }

    /// `--mem`: `2G` for whole GiB, else `1536M`.
    pub fn mem(&self) -> String {
        if self.mem_mb.is_multiple_of(1024) { format!("{}G", self.mem_mb / 1024) } else { format!("{}M", self.mem_mb) }
    }
}

const fn req(hours: u64, minutes: u64, mem_gb: u64) -> Request {
    Request { minutes: hours * 60 + minutes, mem_mb: mem_gb * 1024 }
}

/// Seconds before its time limit an online task's batch shell gets SIGINT
/// (`--signal=B:INT@…`) and forwards it to `mosaud train`, which stops at its next episode
/// end with a checkpoint (an episode is at most 280 env steps: seconds at the cpu preset,
/// under a minute at the paper preset's 1.85 s per skill step). The other commands have no
/// signal handler, so their tasks get no early signal.
pub const ONLINE_SIGNAL_LEAD_S: u64 = 300;

/// The request of every task of `stage` at `preset`.
pub fn request(preset: Preset, stage: Stage) -> Request {
    use Preset::*;
    use StepKind::*;
    match (preset, stage) {
        // Smoke: the whole chain of one dataset and seed (data, pretraining, labels, dynamics,
        // SUPE and MoSAUD) took 77 s on 2 busy cores (docs/reproduce.md, "Tests"); every step
        // is seconds to a minute. 20 minutes leaves room for a machine shared with long runs.
        // Memory: a 10,000-transition replay and 20-episode datasets (well under 1 GiB).
        (Smoke, Stage::Step(_)) => req(0, 20, 2),
        (Smoke, Stage::Collect) => req(0, 15, 2),

        // Data (cpu and paper alike: the generator's default episode counts): kitchen-partial,
        // 613 episodes, took 883 s on 2 threads of a loaded machine (docs/benchmarks.md,
        // "Datasets"), about 30 minutes on one thread. 157,091 rows of float observations and
        // actions are tens of MB.
        (Cpu | Paper, Stage::Step(Data)) => req(2, 0, 2),
        // Skill pretraining, 25,000 steps: 21:14 on an idle machine and 26:01 for
        // kitchen-mixed, 33-37 minutes on slower VMs; peak RSS 0.26 GB (complete) and 0.87 GB
        // (partial, mixed) (docs/skills.md, "Numbers").
        (Cpu, Stage::Step(Pretrain)) => req(3, 0, 3),
        // 1,000,000 steps: about 14 hours on the idle 2-vCPU machine (docs/skills.md); the
        // memory is that of the cpu preset (same model and batch).
        (Paper, Stage::Step(Pretrain)) => req(48, 0, 3),
        // Labels: one encoder pass over every chunk of the dataset (not timed on its own; part
        // of the 77 s smoke chain, and of the first minute of a cpu online run).
        (Cpu | Paper, Stage::Step(Labels)) => req(1, 0, 3),
        // Dynamics: 20,000 Adam steps of a 256 x 256 MLP on the labelled chunks
        // (docs/planning.md; not timed on its own).
        (Cpu, Stage::Step(Dynamics)) => req(2, 0, 3),
        (Paper, Stage::Step(Dynamics)) => req(4, 0, 3),
        // Online, cpu preset: 15,000 skill steps; 1.05 s per skill step with the planner and
        // 0.76 s without, one thread beside another run (docs/planning.md, "Numbers"): 4.4 h
        // and 3.2 h. RSS about 0.6 GB at env step 38,000 (a running cpu run, 2026-12-16); the
        // replay holds at most 15,000 skill transitions.
        (Cpu, Stage::Step(Online)) => req(8, 0, 4),
        // Paper preset: 75,001 skill steps at 1.85 s on 2 threads, about 38.5 h
        // (docs/benchmarks.md, "Online skill steps"). 72 h is more than many clusters allow:
        // the run resumes exactly where a time limit stopped it, so lower it to the limit
        // (`submit.sh --time=…`) and submit again until done.
        (Paper, Stage::Step(Online)) => req(72, 0, 6),
        // The figure reads the eval CSVs of every run: seconds.
        (Cpu | Paper, Stage::Collect) => req(0, 30, 2),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slurm_formats() {
        assert_eq!(req(72, 0, 6).time(), "3-00:00:00");
        assert_eq!(req(0, 20, 2).time(), "0-00:20:00");
        assert_eq!(req(25, 30, 2).time(), "1-01:30:00");
        assert_eq!(req(0, 20, 2).mem(), "2G");
        assert_eq!(Request { minutes: 1, mem_mb: 1536 }.mem(), "1536M");
    }
}
