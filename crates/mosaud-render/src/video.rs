//! Video files: a `.gif` through [`GifWriter`], a `.mp4` through `ffmpeg` on PATH (H.264,
//! frames piped in raw), both at the kitchen's control rate (12.5 frames per second, one
//! frame per env step) unless frames are skipped.

use crate::error::RenderError;
use crate::frame::Frame;
use crate::gif_out::GifWriter;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};

/// Seconds per env step: 40 MuJoCo steps of 2 ms.
pub const STEP_SECONDS: f64 = 0.08;

/// An open video file.
pub enum VideoOut {
    Gif { path: PathBuf, writer: GifWriter<BufWriter<File>> },
    Mp4 { path: PathBuf, child: Child, stdin: Option<ChildStdin>, size: (u32, u32), frames: usize },
}

/// What was written.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct VideoSummary {
    pub path: PathBuf,
    pub frames: usize,
    pub bytes: u64,
}

impl VideoOut {
    /// Opens `path` for `width`×`height` frames that are each shown for `stride` env steps
    /// (1: real time at 12.5 frames/s). The extension picks the format: `.gif` or `.mp4`.
    pub fn create(path: &Path, width: u32, height: u32, stride: usize) -> Result<Self, RenderError> {
        let seconds = STEP_SECONDS * stride.max(1) as f64;
        let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| RenderError::write(dir, e))?;
        }
        match ext.as_deref() {
            Some("gif") => {
                let file = File::create(path).map_err(|e| RenderError::write(path, e))?;
                let delay = (seconds * 100.0).round().clamp(1.0, f64::from(u16::MAX)) as u16;
                let writer = GifWriter::new(BufWriter::new(file), width, height, delay)?;
                Ok(Self::Gif { path: path.to_path_buf(), writer })
            }
            Some("mp4") => {
                let no_ffmpeg = |detail: String| RenderError::NoFfmpeg { path: path.to_path_buf(), detail };
                let probe = Command::new("ffmpeg").arg("-version").stdout(Stdio::null()).stderr(Stdio::null()).status();
                match probe {
                    Ok(s) if s.success() => {}
                    Ok(s) => return Err(no_ffmpeg(format!("`ffmpeg -version` exited with {s}"))),
                    Err(e) => return Err(no_ffmpeg(e.to_string())),
                }
                let mut child = Command::new("ffmpeg")
                    .args(["-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24"])
                    .args(["-s", &format!("{width}x{height}"), "-r", &format!("{}", 1.0 / seconds), "-i", "-"])
                    // H.264 in yuv420p needs even sides.
                    .args(["-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-pix_fmt", "yuv420p", "-movflags", "+faststart"])
                    .arg(path)
                    .stdin(Stdio::piped())
                    .stdout(Stdio::null())
                    .spawn()
                    .map_err(|e| no_ffmpeg(e.to_string()))?;
                let stdin = child.stdin.take();
                Ok(Self::Mp4 { path: path.to_path_buf(), child, stdin, size: (width, height), frames: 0 })
            }
            _ => Err(RenderError::Format { path: path.to_path_buf() }),
        }
    }

    /// Appends one frame.
    pub fn push(&mut self, frame: &Frame) -> Result<(), RenderError> {
        match self {
            Self::Gif { writer, .. } => writer.push(frame),
            Self::Mp4 { path, stdin, size, frames, .. } => {
                if (frame.width, frame.height) != *size {
                    let why = format!("this video's frames are {}x{}", size.0, size.1);
                    return Err(RenderError::Size { width: frame.width, height: frame.height, why });
                }
                let pipe = stdin.as_mut().expect("open until finish");
                pipe.write_all(&frame.rgb).map_err(|e| RenderError::write(path, format!("piping to ffmpeg: {e}")))?;
                *frames += 1;
                Ok(())
            }
        }
    }

    /// Closes the file (waits for ffmpeg).
    pub fn finish(self) -> Result<VideoSummary, RenderError> {
        let (path, frames) = match self {
            Self::Gif { path, writer } => {
                let frames = writer.frames();
                let mut out = writer.finish()?;
                out.flush().map_err(|e| RenderError::write(&path, e))?;
                (path, frames)
            }
            Self::Mp4 { path, mut child, stdin, frames, .. } => {
                drop(stdin);
                let status = child.wait().map_err(|e| RenderError::write(&path, e))?;
                if !status.success() {
                    return Err(RenderError::write(&path, format!("ffmpeg exited with {status}")));
                }
                if frames == 0 {
                    return Err(RenderError::NoFrames);
                }
                (path, frames)
            }
        };
        let bytes = std::fs::metadata(&path).map_err(|e| RenderError::write(&path, e))?.len();
        Ok(VideoSummary { path, frames, bytes })
    }
}
