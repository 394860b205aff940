//! `render_mode="rgb_array"`: the world drawn in pixels (screen, targets, drone, thrusts),
//! enough to make a video of an episode. Plain rasterisation, no drawing library.

use trainer::env::WaypointEnv;

type Rgb = [u8; 3];
const BACKGROUND: Rgb = [250, 250, 250];
const OFF_SCREEN: Rgb = [225, 225, 230];
const TARGET: Rgb = [220, 40, 40];
const UPCOMING: Rgb = [240, 160, 160];
const BODY: Rgb = [30, 60, 150];
const THRUST: Rgb = [255, 150, 0];
/// Half the drone's drawn width, m (the seed draws it about 0.15 m wide).
const HALF_SPAN_M: f64 = 0.075;
/// Drawn length of a full-thrust flame, m.
const FULL_THRUST_M: f64 = 0.1;

struct Canvas {
    width: usize,
    height: usize,
    pixels: Vec<u8>,
    scale_px_per_m: f64,
    x_min_m: f64,
    y_max_m: f64,
}

impl Canvas {
    fn to_px(&self, x_m: f64, y_m: f64) -> (f64, f64) {
        (
            (x_m - self.x_min_m) * self.scale_px_per_m,
            (self.y_max_m - y_m) * self.scale_px_per_m,
        )
    }

    fn put(&mut self, x: i64, y: i64, colour: Rgb) {
        if (0..self.width as i64).contains(&x) && (0..self.height as i64).contains(&y) {
            let at = (y as usize * self.width + x as usize) * 3;
            self.pixels[at..at + 3].copy_from_slice(&colour);
        }
    }

    /// A disc (or, with `ring_px`, a ring that wide) around a point in metres.
    fn disc(&mut self, x_m: f64, y_m: f64, radius_px: f64, ring_px: Option<f64>, colour: Rgb) {
        let (cx, cy) = self.to_px(x_m, y_m);
        let r = radius_px.ceil() as i64 + 1;
        for dy in -r..=r {
            for dx in -r..=r {
                let (px, py) = (cx.floor() as i64 + dx, cy.floor() as i64 + dy);
                let d = ((px as f64 + 0.5 - cx).powi(2) + (py as f64 + 0.5 - cy).powi(2)).sqrt();
                let inside = match ring_px {
                    None => d <= radius_px,
                    Some(w) => d <= radius_px && d >= radius_px - w,
                };
                if inside {
                    self.put(px, py, colour);
                }
            }
        }
    }

    fn line(&mut self, from: (f64, f64), to: (f64, f64), width_px: f64, colour: Rgb) {
        let (a, b) = (self.to_px(from.0, from.1), self.to_px(to.0, to.1));
        let length = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
        let samples = (length * 2.0).ceil().max(1.0) as usize;
        for i in 0..=samples {
            let f = i as f64 / samples as f64;
            let x = from.0 + (to.0 - from.0) * f;
            let y = from.1 + (to.1 - from.1) * f;
            self.disc(x, y, width_px / 2.0, None, colour);
        }
    }
}

/// RGB pixels, row-major, `height * width * 3`.
pub fn draw(env: &WaypointEnv, width: usize, height: usize) -> Vec<u8> {
    let world = env.sim().world;
    let margin_m = 0.1;
    let span_x = world.x_max_m - world.x_min_m + 2.0 * margin_m;
    let span_y = world.y_max_m - world.y_min_m + 2.0 * margin_m;
    let scale = (width as f64 / span_x).min(height as f64 / span_y);
    let mut canvas = Canvas {
        width,
        height,
        pixels: vec![0; width * height * 3],
        scale_px_per_m: scale,
        x_min_m: world.x_min_m - margin_m - (width as f64 / scale - span_x) / 2.0,
        y_max_m: world.y_max_m + margin_m + (height as f64 / scale - span_y) / 2.0,
    };
    for py in 0..height {
        for px in 0..width {
            let x_m = canvas.x_min_m + (px as f64 + 0.5) / scale;
            let y_m = canvas.y_max_m - (py as f64 + 0.5) / scale;
            let colour = if world.contains(x_m, y_m) {
                BACKGROUND
            } else {
                OFF_SCREEN
            };
            canvas.put(px as i64, py as i64, colour);
        }
    }
    let radius_px = world.hit_radius_m * scale;
    for t in env.upcoming_targets().iter().take(3).rev() {
        canvas.disc(t.x_m, t.y_m, radius_px, Some(2.0), UPCOMING);
    }
    let target = env.target();
    canvas.disc(target.x_m, target.y_m, radius_px, None, TARGET);
    let s = env.state();
    let (sin, cos) = s.pitch_rad.sin_cos();
    // Positive pitch tilts the thrust towards +x: thrust along (sin, cos), the arm across it.
    let arm = (cos * HALF_SPAN_M, -sin * HALF_SPAN_M);
    let left = (s.x_m - arm.0, s.y_m - arm.1);
    let right = (s.x_m + arm.0, s.y_m + arm.1);
    let thrusts = env.last_thrusts();
    for ((x, y), thrust) in [(left, thrusts[0]), (right, thrusts[1])] {
        let length = f64::from(thrust) * FULL_THRUST_M;
        canvas.line((x, y), (x - sin * length, y - cos * length), 4.0, THRUST);
    }
    canvas.line(left, right, 5.0, BODY);
    canvas.disc(s.x_m, s.y_m, 4.0, None, BODY);
    canvas.pixels
}
