//! What a dataset file says about itself besides the rows: its layout and provenance.

/// How a file stores its episodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileLayout {
    /// Written by this crate: D4RL's flat layout plus explicit `episode_ends` and provenance.
    Mosaud,
    /// A D4RL file (flat rows, no explicit boundaries: derived from `terminals`/`timeouts`).
    D4rl,
    /// Minari's `episode_N/…` groups (N + 1 observations per episode).
    Minari,
}

/// Provenance of a generated dataset, stored as root attributes and per-episode fields.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct FileMeta {
    /// Dataset id, e.g. `kitchen-complete`.
    pub dataset_name: String,
    /// Generator and its version, e.g. `mosaud-scripted 0.1.0`.
    pub generator: String,
    /// Master seed of the generation run, when there was one.
    pub seed: Option<u64>,
    /// The ordered subtask plan of every episode (e.g. `microwave,kettle,light switch,slide cabinet`);
    /// empty when the file does not record plans.
    pub episode_plans: Vec<String>,
    /// Per episode, the seed its recording env was given through `KitchenEnv::reset(seed)`
    /// (`mosaud_base::Env::reset`): that seed alone fixes the env's observation-noise stream,
    /// so resetting a `KitchenEnv` configured like the generator's with it and stepping the
    /// episode's recorded actions reproduces its recorded observations (`kitchen-env.md`
    /// §14.7; the generator's config is `mosaud_scripted::episode::generator_env_config`).
    /// Stored as the u64 dataset `episode_noise_seeds` [E]; empty when the file records none
    /// (D4RL, Minari, and files written before the field existed).
    pub episode_noise_seeds: Vec<u64>,
}

/// Knobs of the writer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WriteOptions {
    /// Write a `timeouts` field. The D4RL kitchen script writes none, and a reader that finds
    /// none treats every row as not timed out; chunking code treats the two differently
    /// (`reference-algorithm.md` §3.1), so this is a choice, not a default of the format.
    pub write_timeouts: bool,
    /// gzip level 0–9 for the row fields (D4RL compresses with gzip); `None` stores them raw.
    pub gzip_level: Option<u32>,
}

impl Default for WriteOptions {
    fn default() -> Self {
        Self { write_timeouts: false, gzip_level: Some(4) }
    }
}

/// How a file's values were produced: what its rewards and observation noise mean.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Semantics {
    /// D4RL's kitchen (`kitchen-env.md` §4, §8): rewards on the noisy 60-d observation,
    /// observation noise ±0.01 on the robot. Our files, D4RL's, and flat Minari files.
    #[default]
    D4rl,
    /// gymnasium-robotics FrankaKitchen-v1 (`kitchen-env.md` §10), as in Minari's
    /// D4RL/kitchen v2 files: rewards on the **true** qpos (each task paid once by default),
    /// much smaller observation noise (robot ±0.001, objects ≤ 5e-5); the file's observations
    /// were mapped to the 60-d layout (robot qpos, object qpos, goal block from `desired_goal`).
    GymnasiumRobotics,
}

impl Semantics {
    /// One line for reports.
    pub fn describe(self) -> &'static str {
        match self {
            Self::D4rl => "D4RL kitchen semantics (rewards on the noisy observation)",
            Self::GymnasiumRobotics => {
                "gymnasium-robotics FrankaKitchen-v1 semantics (Minari dict observations): rewards were computed on the true qpos, observation noise is smaller than D4RL's (robot ±0.001, objects ≤ 5e-5); rows were mapped to the 60-d layout (robot qpos, object qpos, goal block from `desired_goal`)"
            }
        }
    }
}
