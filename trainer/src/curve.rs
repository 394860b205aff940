//! Learning curves: the points the learners record and the PNG drawn from them.

use std::path::Path;

use plotters::prelude::*;
use serde::Serialize;

/// One point of a learning curve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CurvePoint {
    /// Episodes (Q-learning) or generations (neuroevolution) done.
    pub iteration: u64,
    /// Mean targets hit per training flight over the window.
    pub mean_hits: f64,
    /// Mean cumulative reward per training flight over the window.
    pub mean_reward: f64,
    /// Epsilon (Q-learning) or mutation half-width (neuroevolution).
    pub exploration: f64,
}

/// Why a learning curve could not be drawn.
#[derive(Debug, thiserror::Error)]
#[error("writing learning curve {path}: {reason}")]
pub struct CurveError {
    pub path: std::path::PathBuf,
    pub reason: String,
}

/// Draws hits and reward against iterations into a PNG. Axis labels need a font: the DejaVu
/// font of Debian's `fonts-dejavu-core` is used when present, otherwise the plot has no text.
pub fn write_png(
    path: &Path,
    title: &str,
    iteration_label: &str,
    points: &[CurvePoint],
) -> Result<(), CurveError> {
    let error = |e: &dyn std::fmt::Display| CurveError {
        path: path.to_path_buf(),
        reason: e.to_string(),
    };
    let has_font = register_font();
    let root = BitMapBackend::new(path, (1000, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| error(&e))?;
    let (upper, lower) = root.split_vertically(350);
    let max_x = points.last().map_or(1, |p| p.iteration).max(1);
    draw_series(
        &upper,
        has_font.then_some(title),
        iteration_label,
        "hits per flight",
        max_x,
        points,
        |p| p.mean_hits,
        BLUE,
    )
    .map_err(|e| error(&e))?;
    draw_series(
        &lower,
        None,
        iteration_label,
        "reward per flight",
        max_x,
        points,
        |p| p.mean_reward,
        RED,
    )
    .map_err(|e| error(&e))?;
    root.present().map_err(|e| error(&e))?;
    Ok(())
}

#[allow(clippy::too_many_arguments, reason = "one private drawing helper")]
fn draw_series(
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    title: Option<&str>,
    x_label: &str,
    y_label: &str,
    max_x: u64,
    points: &[CurvePoint],
    value: impl Fn(&CurvePoint) -> f64,
    color: RGBColor,
) -> Result<(), Box<dyn std::error::Error>> {
    let values: Vec<f64> = points
        .iter()
        .map(&value)
        .filter(|v| v.is_finite())
        .collect();
    let (mut lo, mut hi) = values
        .iter()
        .fold((f64::MAX, f64::MIN), |(lo, hi), v| (lo.min(*v), hi.max(*v)));
    if values.is_empty() {
        (lo, hi) = (0.0, 1.0);
    }
    if hi - lo < 1e-9 {
        hi = lo + 1.0;
    }
    let mut builder = ChartBuilder::on(area);
    builder
        .margin(15)
        .x_label_area_size(35)
        .y_label_area_size(60);
    if let Some(title) = title {
        builder.caption(title, ("sans-serif", 22));
    }
    let mut chart = builder.build_cartesian_2d(0u64..max_x, lo..hi)?;
    if has_registered_font() {
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .draw()?;
    } else {
        chart
            .configure_mesh()
            .disable_x_mesh()
            .disable_y_mesh()
            .x_labels(0)
            .y_labels(0)
            .draw()?;
    }
    chart.draw_series(LineSeries::new(
        points
            .iter()
            .filter(|p| value(p).is_finite())
            .map(|p| (p.iteration, value(p))),
        &color,
    ))?;
    Ok(())
}

static FONT: std::sync::OnceLock<bool> = std::sync::OnceLock::new();

fn has_registered_font() -> bool {
    FONT.get().copied().unwrap_or(false)
}

fn register_font() -> bool {
    *FONT.get_or_init(|| {
        const CANDIDATES: [&str; 2] = [
            "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
            "/usr/share/fonts/TTF/DejaVuSans.ttf",
        ];
        CANDIDATES.iter().any(|path| {
            std::fs::read(path).ok().is_some_and(|bytes| {
                // plotters keeps the font for the life of the program.
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok()
            })
        })
    })
}
