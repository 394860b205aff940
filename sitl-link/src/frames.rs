//! Frames: the sim plane and the MAVLink frames around it, in one place.
//!
//! - Sim plane: x is local North, y is up, m (velocities m/s).
//! - Local NED: North, East, Down. East is always 0 on the plane; down = -up.
//! - Global: home (the sim origin, configurable) plus the north offset along the meridian, on a
//!   sphere of [`EARTH_RADIUS_M`]; altitudes above mean sea level or relative to home.
//! - Attitude: aerospace pitch = -(sim pitch): positive sim pitch tilts the thrust towards
//!   North, which is nose-down.
//! - MAVLink integers ([`int`]): degrees x 1e7, millimetres, cm/s, and LOCAL_NED mission
//!   coordinates in metres x 1e4.
//!
//! Transforms are named by their frames (`ned_from_sim` maps a sim vector into NED), so
//! `velocity_ned = ned_from_sim(velocity_sim)` reads like the geometry it is.

use mavlink::dialects::common::MavFrame;
use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// A position or velocity in the sim plane: (North, up).
pub type SimVector = Vector2<f64>;
/// A position or velocity in local NED: (North, East, Down).
pub type NedVector = Vector3<f64>;

/// Mean Earth radius, m (the spherical model is plenty for offsets of a metre).
pub const EARTH_RADIUS_M: f64 = 6_371_000.0;

/// The NED vector of a sim-plane vector. Built component by component, so a zero stays the
/// same zero (a matrix product would turn `0 * x` into -0.0 or NaN).
pub fn ned_from_sim(sim: SimVector) -> NedVector {
    NedVector::new(sim.x, 0.0, -sim.y)
}

/// The sim-plane vector of a NED vector; East is dropped (callers check it is near 0).
pub fn sim_from_ned(ned: NedVector) -> SimVector {
    SimVector::new(ned.x, -ned.z)
}

/// Aerospace pitch (nose up positive) of a sim pitch, rad; the same map for pitch rates.
pub fn aerospace_pitch_from_sim(sim_pitch_rad: f64) -> f64 {
    -sim_pitch_rad
}

/// A point on Earth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Global {
    pub latitude_deg: f64,
    pub longitude_deg: f64,
    /// Altitude above mean sea level, m.
    pub altitude_amsl_m: f64,
}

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
    /// Home itself as a global point.
    pub fn global(&self) -> Global {
        Global {
            latitude_deg: self.latitude_deg,
            longitude_deg: self.longitude_deg,
            altitude_amsl_m: self.altitude_amsl_m,
        }
    }

    /// The global point of a NED offset from home.
    pub fn global_from_ned(&self, ned: NedVector) -> Global {
        Global {
            latitude_deg: self.latitude_deg + (ned.x / EARTH_RADIUS_M).to_degrees(),
            longitude_deg: self.longitude_deg
                + (ned.y / (EARTH_RADIUS_M * self.latitude_deg.to_radians().cos())).to_degrees(),
            altitude_amsl_m: self.altitude_amsl_m - ned.z,
        }
    }

    /// The NED offset from home of a latitude, longitude and altitude relative to home (what
    /// mission items in the GLOBAL_RELATIVE_ALT frames carry).
    pub fn ned_from_global_relative(
        &self,
        latitude_deg: f64,
        longitude_deg: f64,
        relative_altitude_m: f64,
    ) -> NedVector {
        NedVector::new(
            (latitude_deg - self.latitude_deg).to_radians() * EARTH_RADIUS_M,
            (longitude_deg - self.longitude_deg).to_radians()
                * EARTH_RADIUS_M
                * self.latitude_deg.to_radians().cos(),
            -relative_altitude_m,
        )
    }
}

/// How far east of the plane a point may be and still count as on it, m.
pub const PLANE_TOLERANCE_M: f64 = 0.05;

/// Why a mission position is not a point of the sim plane.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum PlaneError {
    #[error("frame {0:?} unsupported (use 0, 1, 3, 5 or 6)")]
    UnsupportedFrame(MavFrame),
    #[error("altitude is not a number")]
    AltitudeNotANumber,
    #[error("{east_m:.2} m east, off the 2D plane")]
    OffPlane { east_m: f64 },
}

/// The sim-plane point of a mission position in MISSION_ITEM_INT's encoding (`x`, `y`: degrees
/// x 1e7 in the global frames, metres x 1e4 in LOCAL_NED; `z`: metres, up in the global frames,
/// down in LOCAL_NED), for `home`. The frames PX4 takes for a position: 0 and 5 (altitude
/// above mean sea level, through the home's altitude), 3 and 6 (relative to home), 1 (local
/// NED). The autopilot reads uploaded items with it and `trainer eval` the items of a file,
/// so both place a waypoint on the same bits.
#[allow(deprecated, reason = "frame 6 is deprecated but real clients send it")]
pub fn plane_point(
    frame: MavFrame,
    x: i32,
    y: i32,
    z: f32,
    home: &Home,
) -> Result<SimVector, PlaneError> {
    let (latitude_deg, longitude_deg) = (int::degrees_from_e7(x), int::degrees_from_e7(y));
    let ned = match frame {
        MavFrame::MAV_FRAME_LOCAL_NED => {
            NedVector::new(int::local_from_e4(x), int::local_from_e4(y), f64::from(z))
        }
        MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT | MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT => {
            home.ned_from_global_relative(latitude_deg, longitude_deg, f64::from(z))
        }
        MavFrame::MAV_FRAME_GLOBAL | MavFrame::MAV_FRAME_GLOBAL_INT => home
            .ned_from_global_relative(
                latitude_deg,
                longitude_deg,
                f64::from(z) - home.altitude_amsl_m,
            ),
        other => return Err(PlaneError::UnsupportedFrame(other)),
    };
    let sim = sim_from_ned(ned);
    if !sim.y.is_finite() {
        return Err(PlaneError::AltitudeNotANumber);
    }
    if ned.y.abs() > PLANE_TOLERANCE_M {
        return Err(PlaneError::OffPlane { east_m: ned.y });
    }
    Ok(sim)
}

/// MAVLink's integer encodings. `as` saturates and NaN becomes 0, so a garbage value stays a
/// number that validation can refuse.
pub mod int {
    /// Degrees as degrees x 1e7 (lat/lon fields).
    pub fn degrees_e7(degrees: f64) -> i32 {
        (degrees * 1e7).round() as i32
    }

    /// Degrees of a degrees x 1e7 field.
    pub fn degrees_from_e7(value: i32) -> f64 {
        f64::from(value) / 1e7
    }

    /// Metres as millimetres (altitude fields).
    pub fn millimetres(metres: f64) -> i32 {
        (metres * 1000.0).round() as i32
    }

    /// m/s as cm/s (GLOBAL_POSITION_INT velocities).
    pub fn centimetres_per_sec(mps: f64) -> i16 {
        (mps * 100.0).round() as i16
    }

    /// Metres as metres x 1e4 (MISSION_ITEM_INT x/y in LOCAL_NED).
    pub fn local_e4(metres: f64) -> i32 {
        (metres * 1e4).round() as i32
    }

    /// Metres of a metres x 1e4 field.
    pub fn local_from_e4(value: i32) -> f64 {
        f64::from(value) / 1e4
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sim_and_ned_map_into_each_other() {
        let sim = SimVector::new(0.3, -0.2);
        let ned = ned_from_sim(sim);
        assert_eq!(ned, NedVector::new(0.3, 0.0, 0.2));
        assert_eq!(sim_from_ned(ned), sim);
        assert_eq!(aerospace_pitch_from_sim(0.25), -0.25);
    }

    #[test]
    fn north_offsets_round_trip_through_global() {
        let home = Home::default();
        for north in [-0.75, -0.1, 0.0, 0.3312, 0.75] {
            let global = home.global_from_ned(ned_from_sim(SimVector::new(north, 0.2)));
            assert_eq!(global.longitude_deg, home.longitude_deg);
            assert!((global.altitude_amsl_m - (home.altitude_amsl_m + 0.2)).abs() < 1e-12);
            let back =
                home.ned_from_global_relative(global.latitude_deg, global.longitude_deg, 0.2);
            assert!((back.x - north).abs() < 1e-9);
            assert_eq!(back.y, 0.0);
            assert_eq!(back.z, -0.2);
        }
        // 1e-7 degrees (the MAVLink integer resolution) is about 1.1 cm.
        let step = home.ned_from_global_relative(home.latitude_deg + 1e-7, home.longitude_deg, 0.0);
        assert!((step.x - 0.0111).abs() < 1e-4);
    }

    #[test]
    fn east_offsets_follow_the_parallel() {
        let home = Home::default();
        let ned = home.ned_from_global_relative(home.latitude_deg, home.longitude_deg + 1e-6, 0.0);
        let back = home.global_from_ned(ned);
        assert!((back.longitude_deg - (home.longitude_deg + 1e-6)).abs() < 1e-12);
    }

    #[test]
    fn every_position_frame_px4_takes_maps_onto_the_plane() {
        let home = Home::default();
        let lat = int::degrees_e7(
            home.global_from_ned(NedVector::new(0.3, 0.0, 0.0))
                .latitude_deg,
        );
        let lon = int::degrees_e7(home.longitude_deg);
        let point = |frame, x, y, z| plane_point(frame, x, y, z, &home);
        let relative = point(MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT, lat, lon, 0.25).unwrap();
        assert!(
            (relative.x - 0.3).abs() < 0.012 && relative.y == 0.25,
            "{relative:?}"
        );
        #[allow(deprecated)]
        let (relative_int, global_int) = (
            MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            MavFrame::MAV_FRAME_GLOBAL_INT,
        );
        assert_eq!(point(relative_int, lat, lon, 0.25), Ok(relative));
        // Above mean sea level: the home's 488 m off; 488.25 is a power-of-two fraction, exact.
        for frame in [MavFrame::MAV_FRAME_GLOBAL, global_int] {
            assert_eq!(point(frame, lat, lon, 488.25), Ok(relative), "{frame:?}");
        }
        assert_eq!(
            point(MavFrame::MAV_FRAME_LOCAL_NED, 3_000, 0, -0.25),
            Ok(SimVector::new(0.3, 0.25))
        );
        assert_eq!(
            point(MavFrame::MAV_FRAME_MISSION, lat, lon, 0.0),
            Err(PlaneError::UnsupportedFrame(MavFrame::MAV_FRAME_MISSION))
        );
        assert_eq!(
            point(MavFrame::MAV_FRAME_GLOBAL, lat, lon, f32::NAN),
            Err(PlaneError::AltitudeNotANumber)
        );
        let east = point(MavFrame::MAV_FRAME_LOCAL_NED, 0, 501, 0.0).unwrap_err();
        assert_eq!(east.to_string(), "0.05 m east, off the 2D plane");
        assert!(point(MavFrame::MAV_FRAME_LOCAL_NED, 0, 500, 0.0).is_ok());
    }

    #[test]
    fn integer_encodings_round_and_saturate() {
        assert_eq!(int::degrees_e7(47.397742), 473_977_420);
        assert_eq!(int::degrees_from_e7(473_977_420), 47.397742);
        assert_eq!(int::millimetres(488.2), 488_200);
        assert_eq!(int::centimetres_per_sec(-0.126), -13);
        assert_eq!(int::local_e4(0.3), 3000);
        assert_eq!(int::local_from_e4(3000), 0.3);
        assert_eq!(int::local_e4(f64::NAN), 0);
        assert_eq!(int::degrees_e7(1e30), i32::MAX);
    }
}
