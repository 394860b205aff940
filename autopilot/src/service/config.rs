//! The autopilot service's TOML configuration; every field defaults to PX4-SITL-like values.
//!
//! ```toml
//! [home]        # latitude_deg = 47.397742, longitude_deg = 8.545594, altitude_amsl_m = 488.0
//! [geofence]    # the world: x_min_m = -0.75 ... hit_radius_m = 0.1 (the seed's screen)
//! [heuristic]   # gains of `--policy heuristic`
//! [mavlink]
//! system_id = 1                       # our MAVLink system id (--sysid, --instance N: N+1)
//! [mission]
//! default_acceptance_radius_m = 0.1   # waypoints without their own radius (param2)
//! takeoff_altitude_m = 0.2            # MAV_CMD_NAV_TAKEOFF without an altitude: up from home
//! [link]
//! telemetry_interval_ms = 100   # ATTITUDE, LOCAL_POSITION_NED, GLOBAL_POSITION_INT (wall clock)
//! status_interval_ms = 1000     # SYS_STATUS, EXTENDED_SYS_STATE, MISSION_CURRENT, HOME_POSITION
//! sim_retry_ms = 20             # re-send the last actuator message after this much silence
//! sim_lost_ms = 2000            # report the sim link lost after this much silence
//! [failsafe]
//! gcs_lost_secs = 5.0           # no GCS HEARTBEAT for this long (wall clock): GCS lost
//! gcs_lost_action = "continue"  # or "hold": pause the mission and hold position
//! [sensors]     # the sensors' noise the estimator assumes, as [disturbances.sensors]; all 0
//!               # (the default): no estimator, the sim's state is flown as it comes
//! ```

use serde::{Deserialize, Serialize};
use vehicle_sim::World;

use policy::HeuristicGains;
use sitl_link::frames::Home;

/// Who we are on MAVLink.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MavlinkConfig {
    /// Our system id, 1-254. Default 1; `--sysid` wins, then `--instance N` (N+1). Parameter
    /// MAV_SYS_ID (read at start).
    pub system_id: u8,
}

impl Default for MavlinkConfig {
    fn default() -> Self {
        Self { system_id: 1 }
    }
}

/// How missions are flown.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MissionConfig {
    /// Acceptance radius of waypoints whose param2 is 0 or NaN, m. Default 0.1 (the seed's
    /// target size). Parameter NAV_ACC_RAD; a change applies to the waypoint flown next.
    pub default_acceptance_radius_m: f64,
    /// Height a MAV_CMD_NAV_TAKEOFF without its own altitude climbs to, m above home (the
    /// vehicle is already in the air: take-off means "go to that height and hold"). Default
    /// 0.2. Parameter MIS_TAKEOFF_ALT (what MAVSDK's `action.takeoff()` reads).
    pub takeoff_altitude_m: f64,
}

impl Default for MissionConfig {
    fn default() -> Self {
        Self {
            default_acceptance_radius_m: crate::mission::DEFAULT_ACCEPTANCE_RADIUS_M,
            takeoff_altitude_m: 0.2,
        }
    }
}

/// Timings of the links.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LinkTimings {
    /// Interval of the fast telemetry, ms of wall time. Default 100 (10 Hz).
    pub telemetry_interval_ms: u64,
    /// Interval of the status messages, ms. Default 1000.
    pub status_interval_ms: u64,
    /// Lockstep recovery: re-send the last actuator message after this silence, ms. Default 20.
    pub sim_retry_ms: u64,
    /// Silence after which the sim link is reported lost, ms. Default 2000.
    pub sim_lost_ms: u64,
}

impl Default for LinkTimings {
    fn default() -> Self {
        Self {
            telemetry_interval_ms: 100,
            status_interval_ms: 1000,
            sim_retry_ms: 20,
            sim_lost_ms: 2000,
        }
    }
}

/// What to do when no GCS has sent a HEARTBEAT for a while.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GcsLostAction {
    /// Keep flying the mission (the default: missions are meant to run unattended).
    #[default]
    Continue,
    /// Pause the mission and hold position (AUTO.LOITER).
    Hold,
}

/// Failsafes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Failsafe {
    /// Silence of every GCS after which the GCS counts as lost, s of wall time. Default 5.
    /// Only armed once a GCS HEARTBEAT has been heard.
    pub gcs_lost_secs: f64,
    /// `continue` (default) or `hold`.
    pub gcs_lost_action: GcsLostAction,
}

impl Default for Failsafe {
    fn default() -> Self {
        Self {
            gcs_lost_secs: 5.0,
            gcs_lost_action: GcsLostAction::Continue,
        }
    }
}

/// The autopilot's configuration file.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AutopilotConfig {
    pub home: Home,
    /// Mission items outside this are refused; its hit radius is not used (items carry theirs).
    pub geofence: World,
    pub heuristic: HeuristicGains,
    pub mavlink: MavlinkConfig,
    pub mission: MissionConfig,
    pub link: LinkTimings,
    pub failsafe: Failsafe,
    /// The sensors the vehicle has: with any noise, the estimator runs between their readings
    /// and the policy (`vehicle_sim::estimator`). Default perfect (no estimator).
    pub sensors: vehicle_sim::disturbance::SensorSettings,
}

/// Why a configuration was refused.
#[derive(Debug, thiserror::Error)]
pub enum AutopilotConfigError {
    // Transparent: the parser's message is printed once in an error chain.
    #[error(transparent)]
    Toml(#[from] toml::de::Error),
    #[error("{0}")]
    Invalid(String),
}

impl AutopilotConfig {
    pub fn from_toml_str(text: &str) -> Result<Self, AutopilotConfigError> {
        let config: Self = toml::from_str(text)?;
        config.geofence.validate().map_err(|e| {
            AutopilotConfigError::Invalid(e.to_string().replace("world.", "geofence."))
        })?;
        vehicle_sim::Disturbances {
            sensors: config.sensors,
            ..vehicle_sim::Disturbances::CALM
        }
        .validate()
        .map_err(|e| {
            AutopilotConfigError::Invalid(
                e.to_string().replace("disturbances.sensors.", "sensors."),
            )
        })?;
        config
            .heuristic
            .validate()
            .map_err(|e| AutopilotConfigError::Invalid(e.to_string()))?;
        let h = &config.home;
        if !(-90.0..=90.0).contains(&h.latitude_deg) || !(-180.0..=180.0).contains(&h.longitude_deg)
        {
            return Err(AutopilotConfigError::Invalid(format!(
                "field `home`: latitude {} / longitude {} out of range",
                h.latitude_deg, h.longitude_deg
            )));
        }
        let l = &config.link;
        for (field, value) in [
            ("link.telemetry_interval_ms", l.telemetry_interval_ms),
            ("link.status_interval_ms", l.status_interval_ms),
            ("link.sim_retry_ms", l.sim_retry_ms),
            ("link.sim_lost_ms", l.sim_lost_ms),
        ] {
            if value == 0 {
                return Err(AutopilotConfigError::Invalid(format!(
                    "field `{field}` = 0: must be >= 1"
                )));
            }
        }
        if !(1..=254).contains(&config.mavlink.system_id) {
            return Err(AutopilotConfigError::Invalid(format!(
                "field `mavlink.system_id` = {}: must be in 1-254",
                config.mavlink.system_id
            )));
        }
        let radius = config.mission.default_acceptance_radius_m;
        if !(radius.is_finite() && radius > 0.0) {
            return Err(AutopilotConfigError::Invalid(format!(
                "field `mission.default_acceptance_radius_m` = {radius}: must be > 0"
            )));
        }
        let lost = config.failsafe.gcs_lost_secs;
        if !(lost.is_finite() && lost > 0.0) {
            return Err(AutopilotConfigError::Invalid(format!(
                "field `failsafe.gcs_lost_secs` = {lost}: must be > 0"
            )));
        }
        Ok(config)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_and_errors() {
        assert_eq!(
            AutopilotConfig::from_toml_str("").unwrap(),
            AutopilotConfig::default()
        );
        let err = AutopilotConfig::from_toml_str("[link]\nsim_retry_ms = 0\n").unwrap_err();
        assert!(err.to_string().contains("link.sim_retry_ms"), "{err}");
        let err = AutopilotConfig::from_toml_str("[geofence]\nx_min_m = 1.0\n").unwrap_err();
        assert!(err.to_string().contains("geofence.x_min_m"), "{err}");
        let err = AutopilotConfig::from_toml_str("[mavlink]\nsystem_id = 0\n").unwrap_err();
        assert!(err.to_string().contains("mavlink.system_id"), "{err}");
        let err = AutopilotConfig::from_toml_str("[mission]\ndefault_acceptance_radius_m = -1\n")
            .unwrap_err();
        assert!(
            err.to_string().contains("default_acceptance_radius_m"),
            "{err}"
        );
        let err = AutopilotConfig::from_toml_str("[home]\nlat = 1.0\n").unwrap_err();
        assert!(err.to_string().contains("lat"), "{err}");
    }
}
