//! The caption drawn into a frame's top-left corner: the title, `step N · skill K`, and one
//! line per listed task with a box that turns green (with the step) once it is completed.
//! Text comes from the embedded DejaVu Sans of `mosaud-plot` ([`mosaud_plot::font`]), so no
//! system font is needed.

use crate::error::RenderError;
use crate::frame::Frame;
use crate::shots::Caption;
use mosaud_plot::font::{draw_text, text_width};
use plotters::prelude::*;

/// Colours of the caption (also reserved in every GIF palette).
pub const TEXT: RGBColor = RGBColor(255, 255, 255);
pub const DONE: RGBColor = RGBColor(80, 220, 100);
pub const PENDING: RGBColor = RGBColor(170, 170, 170);
pub const BACKDROP: RGBColor = RGBColor(0, 0, 0);

/// The lines of a caption, each with the task state of its box (`None`: no box).
pub fn caption_lines(c: &Caption) -> Vec<(String, Option<bool>)> {
    let mut lines = Vec::new();
    if !c.title.is_empty() {
        lines.push((c.title.clone(), None));
    }
    let skill = c.skill.map_or(String::new(), |k| format!("  ·  skill {k}"));
    lines.push((format!("step {}{skill}", c.step), None));
    for (task, done) in &c.tasks {
        let text = match done {
            Some(at) => format!("{}  ({at})", task.name()),
            None => task.name().to_string(),
        };
        lines.push((text, Some(done.is_some())));
    }
    lines
}

/// Writes `caption` into `frame` (text about 1/24 of the frame height, at least 9 px).
pub fn draw_caption(frame: &mut Frame, caption: &Caption) -> Result<(), RenderError> {
    let (w, h) = (frame.width, frame.height);
    let size = (f64::from(h) / 24.0).max(9.0);
    let line = (size * 1.25).round() as i32;
    let pad = (size * 0.4).round() as i32;
    let lines = caption_lines(caption);
    let boxed = (size * 0.7).round() as i32;
    let text_x = |has_box: bool| pad + if has_box { boxed + pad } else { 0 };
    let width = lines.iter().map(|(s, b)| text_x(b.is_some()) + text_width(s, size)).max().unwrap_or(0) + pad;
    let height = line * lines.len() as i32 + pad;
    let fail = |e: String| RenderError::Renderer(format!("drawing the caption: {e}"));
    let area = BitMapBackend::with_buffer(&mut frame.rgb, (w, h)).into_drawing_area();
    area.draw(&Rectangle::new([(0, 0), (width, height)], BACKDROP.mix(0.55).filled()))
        .map_err(|e| fail(e.to_string()))?;
    for (i, (text, state)) in lines.iter().enumerate() {
        let y = pad / 2 + line * i as i32 + (line - size.round() as i32) / 2;
        if let Some(done) = state {
            let (x0, y0) = (pad, y + (size.round() as i32 - boxed) / 2);
            let corners = [(x0, y0), (x0 + boxed, y0 + boxed)];
            let style = if *done { DONE.filled() } else { PENDING.stroke_width(1) };
            area.draw(&Rectangle::new(corners, style)).map_err(|e| fail(e.to_string()))?;
        }
        let color = match state {
            Some(true) => DONE,
            Some(false) => PENDING,
            None => TEXT,
        };
        draw_text(&area, text_x(state.is_some()), y, text, color, size).map_err(|e| fail(e.to_string()))?;
    }
    area.present().map_err(|e| fail(e.to_string()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use mosaud_env::KitchenTask;

    #[test]
    fn the_caption_is_drawn_top_left_and_green_once_done() {
        let caption = |done: Option<usize>| Caption {
            title: "demo".into(),
            step: 12,
            skill: Some(2),
            tasks: vec![(KitchenTask::Microwave, done), (KitchenTask::Kettle, None)],
        };
        let lines = caption_lines(&caption(Some(9)));
        assert_eq!(lines[1].0, "step 12  ·  skill 2");
        assert_eq!(lines[2], ("microwave  (9)".to_string(), Some(true)));
        let grey = Frame::filled(240, 180, [128, 128, 128]);
        let (mut pending, mut done) = (grey.clone(), grey.clone());
        draw_caption(&mut pending, &caption(None)).unwrap();
        draw_caption(&mut done, &caption(Some(9))).unwrap();
        // Drawn into the top-left quarter only.
        let right = crate::frame::Rect { x: 120, y: 0, w: 120, h: 180 };
        assert_eq!(pending.mean_abs_diff(&grey, right), 0.0);
        let bottom = crate::frame::Rect { x: 0, y: 120, w: 240, h: 60 };
        assert_eq!(pending.mean_abs_diff(&grey, bottom), 0.0);
        assert!(pending.mean_abs_diff(&grey, pending.full()) > 1.0);
        let greenish = |f: &Frame| f.rgb.chunks(3).filter(|p| p[1] > 180 && p[0] < 120).count();
        assert_eq!(greenish(&pending), 0);
        assert!(greenish(&done) > 20, "{}", greenish(&done));
    }
}
