//! [`RenderError`]: what can go wrong between a state and a video file, each with its fix.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// A system library of headless rendering cannot be loaded ([`crate::egl::check_libraries`]).
    #[error(
        "headless rendering needs {library} ({purpose}), which cannot be loaded: {detail}. Fix (Debian/Ubuntu): {install}"
    )]
    MissingLibrary { library: String, purpose: &'static str, detail: String, install: &'static str },
    /// The libraries load, but no EGL device gives an OpenGL context.
    #[error(
        "no EGL device could open an offscreen OpenGL context ({detail}). Mesa's software renderer provides one \
         without a display or GPU; fix (Debian/Ubuntu): {install}"
    )]
    NoContext { detail: String, install: &'static str },
    #[error("no camera `{name}` in the kitchen model; cameras: {available}")]
    UnknownCamera { name: String, available: String },
    #[error("render size {width}x{height}: {why}")]
    Size { width: u32, height: u32, why: String },
    /// A state vector of the wrong length (or with NaN/inf entries).
    #[error("state {index}: {detail}")]
    State { index: usize, detail: String },
    #[error("episode {episode}: the dataset `{name}` has {count} episodes (numbered from 0)")]
    NoEpisode { episode: usize, name: String, count: usize },
    #[error("kitchen model: {0}")]
    Env(#[from] mosaud_base::EnvError),
    #[error("MuJoCo renderer: {0}")]
    Renderer(String),
    #[error("nothing to encode: the video has no frames")]
    NoFrames,
    #[error("writing {path}: {detail}")]
    Write { path: PathBuf, detail: String },
    #[error(
        "{path}: MP4 output needs `ffmpeg` on PATH ({detail}). Fix: install it (Debian: apt-get install -y ffmpeg) or write a .gif"
    )]
    NoFfmpeg { path: PathBuf, detail: String },
    #[error("{path}: unknown video format (write a .gif, or a .mp4 with ffmpeg on PATH)")]
    Format { path: PathBuf },
}

impl RenderError {
    pub(crate) fn write(path: &std::path::Path, e: impl std::fmt::Display) -> Self {
        Self::Write { path: path.to_path_buf(), detail: e.to_string() }
    }
}
