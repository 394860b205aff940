//! The parameter protocol (PARAM_REQUEST_LIST, PARAM_REQUEST_READ, PARAM_SET, PARAM_VALUE) over
//! the autopilot's configuration. A parameter is a view of one config field, not a copy: reading
//! it reads the config, setting it writes the config, and the parts that use the field read it
//! when they need it (the acceptance radius of the waypoint flown next, the failsafe at its next
//! check). Parameters that only take effect at start are read-only here; set them in the
//! `--config` file. A few are constants that QGroundControl and MAVSDK look for to be content
//! (they describe a simulated vehicle with calibrated sensors).
//!
//! Integer parameters travel in PARAM_VALUE's float field bytewise (MAVLink's
//! PARAM_ENCODE_BYTEWISE, as PX4 does), not converted.

use mavlink::dialects::common::{MavParamType, MavSeverity, PARAM_VALUE_DATA};
use sitl_link::MavMessage;

use super::config::{AutopilotConfig, GcsLostAction};

/// How a parameter is typed on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Real32,
    Int32,
}

impl Kind {
    fn mav(self) -> MavParamType {
        match self {
            Kind::Real32 => MavParamType::MAV_PARAM_TYPE_REAL32,
            Kind::Int32 => MavParamType::MAV_PARAM_TYPE_INT32,
        }
    }
}

/// When a set value takes effect.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Applies {
    /// In flight, from the next time the value is used.
    Live,
    /// At start only: read-only over MAVLink (set it in the config file).
    AtStart,
    /// A constant clients look for.
    Fixed,
}

/// One parameter: its name (at most 16 characters), type, unit, range, when it applies, and
/// the config field it views.
#[derive(Debug, Clone, Copy)]
pub struct Param {
    pub name: &'static str,
    pub kind: Kind,
    pub unit: &'static str,
    pub min: f64,
    pub max: f64,
    pub applies: Applies,
    /// What it is, for the parameter table (docs/sitl.md) and for messages.
    pub what: &'static str,
    get: fn(&AutopilotConfig) -> f64,
    set: fn(&mut AutopilotConfig, f64),
}

fn fixed(_: &mut AutopilotConfig, _: f64) {}

/// Every parameter, in index order.
pub const PARAMS: &[Param] = &[
    Param {
        name: "NAV_ACC_RAD",
        kind: Kind::Real32,
        unit: "m",
        min: 0.01,
        max: 1.5,
        applies: Applies::Live,
        what: "acceptance radius of waypoints without their own (param2 0 or NaN): [mission] default_acceptance_radius_m",
        get: |c| c.mission.default_acceptance_radius_m,
        set: |c, v| c.mission.default_acceptance_radius_m = v,
    },
    Param {
        name: "MIS_TAKEOFF_ALT",
        kind: Kind::Real32,
        unit: "m",
        min: -0.5,
        max: 0.5,
        applies: Applies::Live,
        what: "height MAV_CMD_NAV_TAKEOFF climbs to without its own altitude, above home: [mission] takeoff_altitude_m",
        get: |c| c.mission.takeoff_altitude_m,
        set: |c, v| c.mission.takeoff_altitude_m = v,
    },
    Param {
        name: "COM_DL_LOSS_T",
        kind: Kind::Real32,
        unit: "s",
        min: 0.1,
        max: 3600.0,
        applies: Applies::Live,
        what: "GCS silence (no HEARTBEAT) after which the GCS counts as lost: [failsafe] gcs_lost_secs",
        get: |c| c.failsafe.gcs_lost_secs,
        set: |c, v| c.failsafe.gcs_lost_secs = v,
    },
    Param {
        name: "NAV_DLL_ACT",
        kind: Kind::Int32,
        unit: "",
        min: 0.0,
        max: 1.0,
        applies: Applies::Live,
        what: "GCS-lost action: 0 continue the mission, 1 hold (PX4's 0 disabled, 1 hold): [failsafe] gcs_lost_action",
        get: |c| match c.failsafe.gcs_lost_action {
            GcsLostAction::Continue => 0.0,
            GcsLostAction::Hold => 1.0,
        },
        set: |c, v| {
            c.failsafe.gcs_lost_action = if v >= 1.0 {
                GcsLostAction::Hold
            } else {
                GcsLostAction::Continue
            }
        },
    },
    Param {
        name: "MAV_SYS_ID",
        kind: Kind::Int32,
        unit: "",
        min: 1.0,
        max: 254.0,
        applies: Applies::AtStart,
        what: "our MAVLink system id: [mavlink] system_id (--sysid, --instance N: N+1)",
        get: |c| f64::from(c.mavlink.system_id),
        set: |c, v| c.mavlink.system_id = v as u8,
    },
    Param {
        name: "L2F_TLM_INT_MS",
        kind: Kind::Int32,
        unit: "ms",
        min: 1.0,
        max: 60_000.0,
        applies: Applies::AtStart,
        what: "interval of ATTITUDE, LOCAL_POSITION_NED, GLOBAL_POSITION_INT: [link] telemetry_interval_ms",
        get: |c| c.link.telemetry_interval_ms as f64,
        set: |c, v| c.link.telemetry_interval_ms = v as u64,
    },
    Param {
        name: "L2F_STAT_INT_MS",
        kind: Kind::Int32,
        unit: "ms",
        min: 1.0,
        max: 60_000.0,
        applies: Applies::AtStart,
        what: "interval of SYS_STATUS, EXTENDED_SYS_STATE, MISSION_CURRENT, HOME_POSITION: [link] status_interval_ms",
        get: |c| c.link.status_interval_ms as f64,
        set: |c, v| c.link.status_interval_ms = v as u64,
    },
    Param {
        name: "L2F_SIM_RETRY_MS",
        kind: Kind::Int32,
        unit: "ms",
        min: 1.0,
        max: 60_000.0,
        applies: Applies::AtStart,
        what: "lockstep recovery: re-send the last command after this silence: [link] sim_retry_ms",
        get: |c| c.link.sim_retry_ms as f64,
        set: |c, v| c.link.sim_retry_ms = v as u64,
    },
    Param {
        name: "L2F_SIM_LOST_MS",
        kind: Kind::Int32,
        unit: "ms",
        min: 1.0,
        max: 600_000.0,
        applies: Applies::AtStart,
        what: "sim silence after which the sim link is reported lost: [link] sim_lost_ms",
        get: |c| c.link.sim_lost_ms as f64,
        set: |c, v| c.link.sim_lost_ms = v as u64,
    },
    Param {
        name: "L2F_HEUR_KY",
        kind: Kind::Real32,
        unit: "",
        min: 0.0,
        max: 100.0,
        applies: Applies::AtStart,
        what: "the heuristic's vertical gain (`--policy heuristic`): [heuristic] ky",
        get: |c| c.heuristic.ky,
        set: |c, v| c.heuristic.ky = v,
    },
    Param {
        name: "L2F_HEUR_KX",
        kind: Kind::Real32,
        unit: "",
        min: 0.0,
        max: 100.0,
        applies: Applies::AtStart,
        what: "the heuristic's horizontal gain: [heuristic] kx",
        get: |c| c.heuristic.kx,
        set: |c, v| c.heuristic.kx = v,
    },
    Param {
        name: "SYS_AUTOSTART",
        kind: Kind::Int32,
        unit: "",
        min: 0.0,
        max: 0.0,
        applies: Applies::Fixed,
        what: "PX4's airframe id; QGroundControl's PX4 plugin looks for it (0: none)",
        get: |_| 0.0,
        set: fixed,
    },
    Param {
        name: "SYS_HITL",
        kind: Kind::Int32,
        unit: "",
        min: 0.0,
        max: 0.0,
        applies: Applies::Fixed,
        what: "hardware in the loop: 0, this is software in the loop",
        get: |_| 0.0,
        set: fixed,
    },
    Param {
        name: "CAL_ACC0_ID",
        kind: Kind::Int32,
        unit: "",
        min: 1.0,
        max: 1.0,
        applies: Applies::Fixed,
        what: "id of the calibrated accelerometer (non-zero: calibrated; the simulated IMU is exact)",
        get: |_| 1.0,
        set: fixed,
    },
    Param {
        name: "CAL_GYRO0_ID",
        kind: Kind::Int32,
        unit: "",
        min: 1.0,
        max: 1.0,
        applies: Applies::Fixed,
        what: "id of the calibrated gyroscope",
        get: |_| 1.0,
        set: fixed,
    },
    Param {
        name: "CAL_MAG0_ID",
        kind: Kind::Int32,
        unit: "",
        min: 1.0,
        max: 1.0,
        applies: Applies::Fixed,
        what: "id of the calibrated magnetometer",
        get: |_| 1.0,
        set: fixed,
    },
];

/// The index of the parameter named `name`.
pub fn find(name: &str) -> Option<usize> {
    PARAMS.iter().position(|p| p.name == name)
}

/// PARAM_VALUE of parameter `index` as it is in `config`.
pub fn value_message(config: &AutopilotConfig, index: usize) -> MavMessage {
    let param = &PARAMS[index];
    let value = (param.get)(config);
    MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
        param_value: encode(param.kind, value),
        param_count: PARAMS.len() as u16,
        param_index: index as u16,
        param_id: param.name.into(),
        param_type: param.kind.mav(),
    })
}

/// A value in PARAM_VALUE's float field: itself, or an integer's bytes.
fn encode(kind: Kind, value: f64) -> f32 {
    match kind {
        Kind::Real32 => value as f32,
        Kind::Int32 => f32::from_bits(value as i32 as u32),
    }
}

/// The value a PARAM_SET's float field carries for `kind`.
fn decode(kind: Kind, wire: f32) -> f64 {
    match kind {
        Kind::Real32 => f64::from(wire),
        Kind::Int32 => f64::from(wire.to_bits() as i32),
    }
}

/// What a PARAM_SET did: the PARAM_VALUE to answer with (the current value, changed or not),
/// and, when refused, why.
#[derive(Debug, Clone, PartialEq)]
pub struct SetOutcome {
    pub answer: Option<MavMessage>,
    pub refusal: Option<(MavSeverity, String)>,
}

/// PARAM_SET of `name` to `wire` typed `param_type`: changes `config` only if the name is
/// known, the type matches, the parameter is settable, and the value is a number in range.
pub fn set(
    config: &mut AutopilotConfig,
    name: &str,
    wire: f32,
    param_type: MavParamType,
) -> SetOutcome {
    let Some(index) = find(name) else {
        return SetOutcome {
            answer: None,
            refusal: Some((
                MavSeverity::MAV_SEVERITY_WARNING,
                format!("Parameter {name:?} unknown; nothing set"),
            )),
        };
    };
    let param = &PARAMS[index];
    let refuse = |config: &AutopilotConfig, reason: String| SetOutcome {
        answer: Some(value_message(config, index)),
        refusal: Some((
            MavSeverity::MAV_SEVERITY_WARNING,
            format!("{} not set: {reason}", param.name),
        )),
    };
    if param_type != param.kind.mav() {
        return refuse(
            config,
            format!("type {param_type:?}, it is {:?}", param.kind.mav()),
        );
    }
    let value = decode(param.kind, wire);
    if let Err(reason) = apply(config, index, value) {
        return refuse(config, reason);
    }
    SetOutcome {
        answer: Some(value_message(config, index)),
        refusal: None,
    }
}

/// Sets parameter `index` to `value` if it is settable and `value` is a number in range.
pub fn apply(config: &mut AutopilotConfig, index: usize, value: f64) -> Result<(), String> {
    let param = &PARAMS[index];
    match param.applies {
        Applies::Fixed => return Err("a constant".into()),
        Applies::AtStart => return Err("read at start only; set it in the --config file".into()),
        Applies::Live => {}
    }
    if !value.is_finite() {
        return Err("not a number".into());
    }
    if !(param.min..=param.max).contains(&value) {
        return Err(format!(
            "{value} outside [{}, {}] {}",
            param.min, param.max, param.unit
        ));
    }
    (param.set)(config, value);
    Ok(())
}

/// The settable parameters and their values in `config` (what the state directory keeps).
pub fn settable(config: &AutopilotConfig) -> Vec<(&'static str, f64)> {
    PARAMS
        .iter()
        .filter(|p| p.applies == Applies::Live)
        .map(|p| (p.name, (p.get)(config)))
        .collect()
}

#[cfg(test)]
mod tests;
