//! The state directory: what survives a restart, per instance, as PX4 SITL keeps its parameter
//! file and dataman in its per-instance rootfs.
//!
//! - `params.toml`: the settable parameters (`NAME = value`), written after every accepted
//!   PARAM_SET. At start they override the `--config` file: they are the newer decision, made
//!   through a ground station; delete the file (or set them back) to return to the config's.
//! - `mission.json`: the last accepted mission, as uploaded, written after every commit or
//!   clear. At start it is judged again against the current home and geofence.
//!
//! Files are written atomically (a temporary file, fsync, rename, fsync of the directory), so a
//! half-written file can never be loaded. A file that does not parse or does not validate is
//! refused with its path and the reason, moved aside (`NAME.refused-UNIXSECS`), and the
//! autopilot starts on defaults for that part.

#![allow(
    deprecated,
    reason = "mission items in frame 6 are deprecated but real clients send them"
)]

use std::io::Write;
use std::path::{Path, PathBuf};

use mavlink::dialects::common::{MISSION_ITEM_INT_DATA, MavCmd, MavFrame, MavMissionType};
use num_traits::FromPrimitive;
use serde::{Deserialize, Serialize};

use super::config::AutopilotConfig;
use super::params;
use crate::mission::{self, Mission, StoredItem};

const PARAMS_FILE: &str = "params.toml";
const MISSION_FILE: &str = "mission.json";

/// Why the state directory could not be used at all.
#[derive(Debug, thiserror::Error)]
#[error("state directory {path}: {source}")]
pub struct StateDirError {
    pub path: PathBuf,
    #[source]
    pub source: std::io::Error,
}

/// What loading found.
#[derive(Debug, Default)]
pub struct Loaded {
    /// The saved mission, if there was a valid one.
    pub mission: Option<Mission>,
    /// Parameters taken from the state directory.
    pub params: Vec<&'static str>,
    /// Files refused (with where they were moved), for STATUSTEXT and the log.
    pub refusals: Vec<String>,
}

/// One instance's state directory.
#[derive(Debug, Clone)]
pub struct StateDir {
    dir: PathBuf,
}

/// A mission item as stored: MISSION_ITEM_INT's fields that make the item (NaN, common in
/// unused params, as JSON null).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SavedItem {
    command: u16,
    frame: u8,
    x: i32,
    y: i32,
    #[serde(with = "nan_as_null")]
    z: f32,
    #[serde(with = "nan_as_null")]
    param1: f32,
    #[serde(with = "nan_as_null")]
    param2: f32,
    #[serde(with = "nan_as_null")]
    param3: f32,
    #[serde(with = "nan_as_null")]
    param4: f32,
    autocontinue: u8,
}

/// JSON has no NaN: a NaN float is written as null and read back from it.
mod nan_as_null {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(value: &f32, serializer: S) -> Result<S::Ok, S::Error> {
        if value.is_nan() {
            serializer.serialize_none()
        } else {
            serializer.serialize_f32(*value)
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(deserializer: D) -> Result<f32, D::Error> {
        Ok(Option::<f32>::deserialize(deserializer)?.unwrap_or(f32::NAN))
    }
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SavedMission {
    format_version: u32,
    items: Vec<SavedItem>,
}

impl StateDir {
    /// Opens (making it if need be) the directory.
    pub fn open(dir: &Path) -> Result<Self, StateDirError> {
        std::fs::create_dir_all(dir).map_err(|source| StateDirError {
            path: dir.to_path_buf(),
            source,
        })?;
        Ok(Self {
            dir: dir.to_path_buf(),
        })
    }

    pub fn path(&self) -> &Path {
        &self.dir
    }

    /// Loads what is saved into `config` (parameters) and returns the mission; refuses and moves
    /// aside what is damaged.
    pub fn load(&self, config: &mut AutopilotConfig) -> Loaded {
        let mut loaded = Loaded::default();
        let path = self.dir.join(PARAMS_FILE);
        if let Some(text) = self.read(&path, &mut loaded) {
            let mut candidate = config.clone();
            match load_params(&text, &mut candidate) {
                Ok(names) => {
                    *config = candidate;
                    loaded.params = names;
                }
                Err(reason) => self.refuse(&path, &reason, &mut loaded),
            }
        }
        let path = self.dir.join(MISSION_FILE);
        if let Some(text) = self.read(&path, &mut loaded) {
            match load_mission(&text, config) {
                Ok(mission) => loaded.mission = Some(mission),
                Err(reason) => self.refuse(&path, &reason, &mut loaded),
            }
        }
        loaded
    }

    /// Keeps the parameters (after an accepted PARAM_SET): the warning to announce when they
    /// could not be written.
    pub fn keep_params(&self, config: &AutopilotConfig) -> Option<String> {
        let error = self.save_params(config).err()?;
        Some(format!(
            "Parameters not saved to the state directory: {error}"
        ))
    }

    /// Keeps the mission (after a commit or a clear): the warning to announce when it could
    /// not be written.
    pub fn keep_mission(&self, mission: &Mission) -> Option<String> {
        let error = self.save_mission(mission).err()?;
        Some(format!("Mission not saved to the state directory: {error}"))
    }

    /// Saves the settable parameters of `config`.
    pub fn save_params(&self, config: &AutopilotConfig) -> std::io::Result<()> {
        let mut text =
            String::from("# Parameters set through MAVLink; they override the --config file.\n");
        for (name, value) in params::settable(config) {
            text.push_str(&format!("{name} = {value:?}\n"));
        }
        write_atomically(&self.dir, PARAMS_FILE, text.as_bytes())
    }

    /// Saves `mission` (as uploaded).
    pub fn save_mission(&self, mission: &Mission) -> std::io::Result<()> {
        let saved = SavedMission {
            format_version: 1,
            items: mission
                .items
                .iter()
                .map(|stored| {
                    let i = &stored.item;
                    SavedItem {
                        command: i.command as u16,
                        frame: i.frame as u8,
                        x: i.x,
                        y: i.y,
                        z: i.z,
                        param1: i.param1,
                        param2: i.param2,
                        param3: i.param3,
                        param4: i.param4,
                        autocontinue: i.autocontinue,
                    }
                })
                .collect(),
        };
        let mut text = serde_json::to_string_pretty(&saved).map_err(std::io::Error::other)?;
        text.push('\n');
        write_atomically(&self.dir, MISSION_FILE, text.as_bytes())
    }

    fn read(&self, path: &Path, loaded: &mut Loaded) -> Option<String> {
        match std::fs::read_to_string(path) {
            Ok(text) => Some(text),
            Err(error) if error.kind() == std::io::ErrorKind::NotFound => None,
            Err(error) => {
                self.refuse(path, &error.to_string(), loaded);
                None
            }
        }
    }

    fn refuse(&self, path: &Path, reason: &str, loaded: &mut Loaded) {
        let unix_secs = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        let aside = path.with_extension(format!(
            "{}.refused-{unix_secs}",
            path.extension().and_then(|e| e.to_str()).unwrap_or("")
        ));
        let moved = match std::fs::rename(path, &aside) {
            Ok(()) => format!("moved to {}", aside.display()),
            Err(error) => format!("could not be moved aside: {error}"),
        };
        loaded.refusals.push(format!(
            "State file {} refused ({reason}); {moved}; starting on defaults",
            path.display()
        ));
    }
}

fn load_params(text: &str, config: &mut AutopilotConfig) -> Result<Vec<&'static str>, String> {
    let table: toml::Table = toml::from_str(text).map_err(|e| e.message().to_owned())?;
    let mut names = Vec::new();
    for (name, value) in &table {
        let index = params::find(name).ok_or_else(|| format!("unknown parameter {name}"))?;
        let value = value
            .as_float()
            .or_else(|| value.as_integer().map(|i| i as f64))
            .ok_or_else(|| format!("{name}: not a number"))?;
        params::apply(config, index, value).map_err(|reason| format!("{name}: {reason}"))?;
        names.push(params::PARAMS[index].name);
    }
    Ok(names)
}

fn load_mission(text: &str, config: &AutopilotConfig) -> Result<Mission, String> {
    let saved: SavedMission = serde_json::from_str(text).map_err(|e| e.to_string())?;
    if saved.format_version != 1 {
        return Err(format!(
            "format_version {}: this build reads 1",
            saved.format_version
        ));
    }
    if saved.items.len() > usize::from(mission::MAX_MISSION_ITEMS) {
        return Err(format!(
            "{} items, limit {}",
            saved.items.len(),
            mission::MAX_MISSION_ITEMS
        ));
    }
    let mut items = Vec::with_capacity(saved.items.len());
    for (seq, s) in saved.items.into_iter().enumerate() {
        let item = MISSION_ITEM_INT_DATA {
            param1: s.param1,
            param2: s.param2,
            param3: s.param3,
            param4: s.param4,
            x: s.x,
            y: s.y,
            z: s.z,
            seq: seq as u16,
            command: MavCmd::from_u16(s.command)
                .ok_or_else(|| format!("item {seq}: command {}", s.command))?,
            target_system: 0,
            target_component: 0,
            frame: MavFrame::from_u8(s.frame)
                .ok_or_else(|| format!("item {seq}: frame {}", s.frame))?,
            current: 0,
            autocontinue: s.autocontinue,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        };
        let waypoint = mission::interpret(&item, &config.home, &config.geofence)
            .map_err(|refusal| refusal.reason)?;
        items.push(StoredItem { item, waypoint });
    }
    Ok(Mission { items })
}

/// Writes `bytes` to `dir/name` so that the file is either the old one or the new one whole.
fn write_atomically(dir: &Path, name: &str, bytes: &[u8]) -> std::io::Result<()> {
    let temporary = dir.join(format!(".{name}.tmp"));
    let mut file = std::fs::File::create(&temporary)?;
    file.write_all(bytes)?;
    file.sync_all()?;
    drop(file);
    std::fs::rename(&temporary, dir.join(name))?;
    // The rename itself is durable once the directory is synced.
    std::fs::File::open(dir)?.sync_all()
}

#[cfg(test)]
mod tests;
