//! Frames: the sim plane and the MAVLink frames around it.
//!
//! Sim x is local North, sim y is up (NED z = -y), East is always 0. Aerospace pitch is
//! -(sim pitch): positive sim pitch tilts the thrust towards +x, which is nose-down in NED.
//! Home (the sim origin) has a configurable latitude, longitude and altitude; global positions
//! are home plus the north offset along the meridian.

use serde::{Deserialize, Serialize};

/// Mean Earth radius, m (the spherical model is plenty for offsets of a metre).
pub const EARTH_RADIUS_M: f64 = 6_371_000.0;

/// Where the sim origin is on Earth. Defaults are PX4 SITL's home (Zurich).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Home {
    /// Latitude of the sim origin, degrees. Default 47.397742.
    pub latitude_deg: f64,
    /// Longitude of the sim origin, degrees. Default 8.545594.
    pub longitude_deg: f64,
    /// Altitude of the sim origin above mean sea level, m. Default 488.0.
    pub altitude_amsl_m: f64,
}

impl Default for Home {
    fn default() -> Self {
        Self {
            latitude_deg: 47.397742,
            longitude_deg: 8.545594,
            altitude_amsl_m: 488.0,
        }
    }
}

impl Home {
    /// North offset of a latitude from home, m.
    pub fn north_m(&self, latitude_deg: f64) -> f64 {
        (latitude_deg - self.latitude_deg).to_radians() * EARTH_RADIUS_M
    }

    /// East offset of a longitude from home, m.
    pub fn east_m(&self, longitude_deg: f64) -> f64 {
        (longitude_deg - self.longitude_deg).to_radians()
            * EARTH_RADIUS_M
            * self.latitude_deg.to_radians().cos()
    }

    /// Latitude of a point `north_m` north of home, degrees.
    pub fn latitude_deg_at(&self, north_m: f64) -> f64 {
        self.latitude_deg + (north_m / EARTH_RADIUS_M).to_degrees()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn north_offsets_round_trip() {
        let home = Home::default();
        for north in [-0.75, -0.1, 0.0, 0.3312, 0.75] {
            assert!((home.north_m(home.latitude_deg_at(north)) - north).abs() < 1e-9);
        }
        // 1e-7 degrees (the MAVLink integer resolution) is about 1.1 cm.
        assert!((home.north_m(home.latitude_deg + 1e-7) - 0.0111).abs() < 1e-4);
        assert_eq!(home.east_m(home.longitude_deg), 0.0);
    }
}
