//! Frames per second of headless software rendering (docs/render.md): one scripted
//! kitchen-complete demo drawn at 480×360 from the `tasks` camera, in three stages: the scene
//! alone, with the caption, and with the caption into an in-memory GIF; then a few frames at
//! the MJCF's full quality.
//!
//! The stages are interleaved in rounds of `BLOCK` frames, so that a changing machine load
//! hits them alike; each line gives the median and the best round (wall frames/s) and the
//! process CPU time per frame (llvmpipe renders on every core).
//!
//! `cargo run -p mosaud-render --example render_fps [-- ROUNDS]` (default 6 rounds).

use mosaud_env::{TaskSetName, load_shared_model};
use mosaud_render::clip::draw_shot;
use mosaud_render::gif_out::GifWriter;
use mosaud_render::{KitchenRenderer, RenderError, RenderOptions, Shot, dataset_states, shots_from_states};
use std::time::Instant;

const BLOCK: usize = 30;

/// User + system CPU seconds of this process.
fn cpu_seconds() -> f64 {
    // SAFETY: `getrusage` fills the zeroed struct it is given.
    let u = unsafe {
        let mut u: libc::rusage = std::mem::zeroed();
        libc::getrusage(libc::RUSAGE_SELF, &mut u);
        u
    };
    let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    secs(u.ru_utime) + secs(u.ru_stime)
}

/// Per stage: (wall seconds, CPU seconds) of each round.
type Rounds = Vec<(f64, f64)>;

fn stage(r: &mut KitchenRenderer, shots: &[Shot], kind: usize) -> Result<(f64, f64), RenderError> {
    let (t, c) = (Instant::now(), cpu_seconds());
    let o = r.options().clone();
    let mut gif = GifWriter::new(Vec::new(), o.width, o.height, 8)?;
    for (i, s) in shots.iter().enumerate() {
        match kind {
            0 => drop(r.render(&s.qpos, i)?),
            1 => drop(draw_shot(r, s, i)?),
            _ => gif.push(&draw_shot(r, s, i)?)?,
        }
    }
    if kind == 2 {
        gif.finish()?;
    }
    Ok((t.elapsed().as_secs_f64(), cpu_seconds() - c))
}

fn report(what: &str, rounds: &Rounds) {
    let mut fps: Vec<f64> = rounds.iter().map(|(w, _)| BLOCK as f64 / w).collect();
    fps.sort_by(f64::total_cmp);
    let cpu_ms = rounds.iter().map(|(_, c)| c).sum::<f64>() * 1e3 / (BLOCK * rounds.len()) as f64;
    println!(
        "{what:<30} median {:>5.1} frames/s, best {:>5.1}, CPU {cpu_ms:>5.1} ms/frame ({} × {BLOCK} frames)",
        fps[fps.len() / 2],
        fps[fps.len() - 1],
        rounds.len()
    );
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let rounds: usize = std::env::args().nth(1).map_or(Ok(6), |a| a.parse())?;
    let spec = mosaud_scripted::generate::GenerateSpec {
        episodes: Some(1),
        ..mosaud_scripted::generate::GenerateSpec::new(TaskSetName::Complete, 3)
    };
    let ds = mosaud_scripted::generate::generate(&spec, load_shared_model()?, &|| {})?.0;
    let shots = shots_from_states("demo", &dataset_states(&ds, 0)?, Some(4));

    let t = Instant::now();
    let mut r = KitchenRenderer::new(&RenderOptions::default())?;
    println!("renderer set-up (EGL context, render model): {:.2} s", t.elapsed().as_secs_f64());
    r.render(&shots[0].qpos, 0)?; // warm-up: textures and meshes are uploaded on first use
    let mut stages: [Rounds; 3] = Default::default();
    for k in 0..rounds {
        let start = (k * BLOCK) % shots.len().saturating_sub(BLOCK).max(1);
        for (kind, s) in stages.iter_mut().enumerate() {
            s.push(stage(&mut r, &shots[start..start + BLOCK], kind)?);
        }
    }
    report("480x360 scene", &stages[0]);
    report("480x360 scene + caption", &stages[1]);
    report("480x360 scene + caption + GIF", &stages[2]);
    drop(r);

    let mut r = KitchenRenderer::new(&RenderOptions { full_quality: true, ..RenderOptions::default() })?;
    r.render(&shots[0].qpos, 0)?;
    let (w, c) = stage(&mut r, &shots[..10], 0)?;
    println!("480x360 scene, --full-quality  {:>5.2} frames/s, CPU {:>6.1} ms/frame (10 frames)", 10.0 / w, c * 100.0);
    Ok(())
}
