//! Target sets: seeded generation and the `x,y` CSV format (header `x,y`, one target a row).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// A point to fly to, in the sim plane, m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Target {
    pub x_m: f64,
    pub y_m: f64,
}

impl Target {
    pub const ORIGIN: Target = Target { x_m: 0.0, y_m: 0.0 };

    pub fn new(x_m: f64, y_m: f64) -> Self {
        Self { x_m, y_m }
    }
}

/// Where generated targets are drawn from: uniform in this rectangle, m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TargetArea {
    /// Half-width of the rectangle around the origin, m. Default 0.65.
    pub half_width_m: f64,
    /// Half-height of the rectangle around the origin, m. Default 0.4.
    pub half_height_m: f64,
}

impl Default for TargetArea {
    fn default() -> Self {
        Self {
            half_width_m: 0.65,
            half_height_m: 0.4,
        }
    }
}

/// `count` targets uniform in `area`, from ChaCha8 seeded with `seed`: the same seed gives the
/// same set on every machine.
pub fn generate(seed: u64, count: usize, area: TargetArea) -> Vec<Target> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    generate_with(&mut rng, count, area)
}

/// `count` targets uniform in `area` from the caller's generator (used by training, which
/// draws many sets from one stream).
pub fn generate_with<R: Rng>(rng: &mut R, count: usize, area: TargetArea) -> Vec<Target> {
    (0..count)
        .map(|_| {
            Target::new(
                rng.random_range(-area.half_width_m..=area.half_width_m),
                rng.random_range(-area.half_height_m..=area.half_height_m),
            )
        })
        .collect()
}

/// Why a target-set text was refused. Lines are 1-based, as an editor shows them.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum TargetSetError {
    #[error("line 1: expected the header `x,y`, found {found:?}")]
    BadHeader { found: String },
    #[error("line {line}: expected two comma-separated numbers `x,y`, found {found:?}")]
    BadRow { line: usize, found: String },
    #[error("line {line}: {field} = {value} is not a finite number")]
    NotFinite {
        line: usize,
        field: &'static str,
        value: f64,
    },
    #[error("the set has no targets (only a header, or nothing)")]
    Empty,
}

/// Parses the `x,y` CSV format. Blank lines are skipped; anything else malformed is refused
/// with its line number.
pub fn parse_csv(text: &str) -> Result<Vec<Target>, TargetSetError> {
    let mut lines = text.lines().enumerate();
    let header = lines.next().map(|(_, l)| l.trim()).unwrap_or("");
    if header.replace(' ', "") != "x,y" {
        return Err(TargetSetError::BadHeader {
            found: header.to_owned(),
        });
    }
    let mut targets = Vec::new();
    for (index, raw) in lines {
        let line = index + 1;
        let row = raw.trim();
        if row.is_empty() {
            continue;
        }
        let bad_row = || TargetSetError::BadRow {
            line,
            found: row.to_owned(),
        };
        let mut fields = row.split(',');
        let (Some(x), Some(y), None) = (fields.next(), fields.next(), fields.next()) else {
            return Err(bad_row());
        };
        let x_m: f64 = x.trim().parse().map_err(|_| bad_row())?;
        let y_m: f64 = y.trim().parse().map_err(|_| bad_row())?;
        for (field, value) in [("x", x_m), ("y", y_m)] {
            if !value.is_finite() {
                return Err(TargetSetError::NotFinite { line, field, value });
            }
        }
        targets.push(Target::new(x_m, y_m));
    }
    if targets.is_empty() {
        return Err(TargetSetError::Empty);
    }
    Ok(targets)
}

/// Writes the `x,y` CSV format; values round-trip exactly through [`parse_csv`].
pub fn to_csv(targets: &[Target]) -> String {
    let mut out = String::from("x,y\n");
    for t in targets {
        // `{}` prints the shortest text that parses back to the same f64.
        out.push_str(&format!("{},{}\n", t.x_m, t.y_m));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generation_is_seeded_and_inside_the_area() {
        let area = TargetArea::default();
        let a = generate(7, 500, area);
        assert_eq!(a, generate(7, 500, area));
        assert_ne!(a, generate(8, 500, area));
        assert!(a.iter().all(|t| t.x_m.abs() <= 0.65 && t.y_m.abs() <= 0.4));
        // Uniform: the sample spreads over most of the area, on both sides of each axis.
        let extremes = |value: fn(&Target) -> f64| {
            let min = a.iter().map(value).fold(f64::MAX, f64::min);
            let max = a.iter().map(value).fold(f64::MIN, f64::max);
            (min, max)
        };
        let (min_x, max_x) = extremes(|t| t.x_m);
        let (min_y, max_y) = extremes(|t| t.y_m);
        assert!(min_x < -0.6 && max_x > 0.6, "x in [{min_x}, {max_x}]");
        assert!(min_y < -0.35 && max_y > 0.35, "y in [{min_y}, {max_y}]");
    }

    #[test]
    fn csv_round_trips_exactly() {
        let set = generate(1, 50, TargetArea::default());
        let parsed = parse_csv(&to_csv(&set)).unwrap();
        assert_eq!(
            parsed.iter().map(|t| t.x_m.to_bits()).collect::<Vec<_>>(),
            set.iter().map(|t| t.x_m.to_bits()).collect::<Vec<_>>()
        );
        assert_eq!(parsed, set);
    }

    proptest::proptest! {
        /// Any text: parsed or refused with a reason, never a panic or a non-finite target.
        #[test]
        fn any_text_parses_or_is_refused(text in "(x,y\\n)?[-0-9.,eEnaNif \\n]{0,200}") {
            if let Ok(targets) = parse_csv(&text) {
                proptest::prop_assert!(targets.iter().all(|t| t.x_m.is_finite() && t.y_m.is_finite()));
            }
        }
    }

    #[test]
    fn malformed_csv_names_the_line() {
        assert_eq!(
            parse_csv("x,y\n0.1,0.2\n0.3\n"),
            Err(TargetSetError::BadRow {
                line: 3,
                found: "0.3".into()
            })
        );
        assert!(matches!(
            parse_csv("x,y\n0.1,NaN\n"),
            Err(TargetSetError::NotFinite {
                line: 2,
                field: "y",
                ..
            })
        ));
        assert_eq!(parse_csv("x,y\n\n"), Err(TargetSetError::Empty));
        assert_eq!(
            parse_csv(""),
            Err(TargetSetError::BadHeader { found: "".into() })
        );
        assert!(matches!(
            parse_csv("x,y\n1,2,3\n"),
            Err(TargetSetError::BadRow { line: 2, .. })
        ));
        assert!(matches!(
            parse_csv("x,y\nabc,2\n"),
            Err(TargetSetError::BadRow { line: 2, .. })
        ));
    }
}
