use super::*;
use crate::mission::test_support::local_item;

/// A folder for a state directory that does not exist yet (`StateDir::open` makes it), inside
/// one removed when the guard drops.
fn temp_dir(name: &str) -> (tempfile::TempDir, PathBuf) {
    let parent = tempfile::Builder::new()
        .prefix(&format!("autopilot-state-{name}-"))
        .tempdir()
        .unwrap();
    let dir = parent.path().join("state");
    (parent, dir)
}

fn mission(config: &AutopilotConfig, points: &[(f64, f64)]) -> Mission {
    let items = points
        .iter()
        .enumerate()
        .map(|(i, &(x, y))| {
            let item = local_item(i as u16, x, y);
            let waypoint = mission::interpret(&item, &config.home, &config.geofence).unwrap();
            StoredItem { item, waypoint }
        })
        .collect();
    Mission { items }
}

#[test]
fn parameters_and_the_mission_come_back_after_a_restart() {
    let (_parent, dir) = temp_dir("round-trip");
    let state = StateDir::open(&dir).unwrap();
    let mut config = AutopilotConfig::default();
    config.mission.default_acceptance_radius_m = 0.3;
    config.failsafe.gcs_lost_action = super::super::config::GcsLostAction::Hold;
    state.save_params(&config).unwrap();
    let mut saved = mission(&config, &[(0.2, 0.1), (-0.4, -0.2)]);
    saved.items[1].item.param4 = f32::NAN;
    state.save_mission(&saved).unwrap();

    let mut restarted = AutopilotConfig::default();
    let loaded = StateDir::open(&dir).unwrap().load(&mut restarted);
    assert!(loaded.refusals.is_empty(), "{:?}", loaded.refusals);
    assert_eq!(restarted, config);
    let mission = loaded.mission.unwrap();
    assert_eq!(mission.len(), 2);
    for (a, b) in mission.items.iter().zip(&saved.items) {
        assert_eq!(
            (a.item.x, a.item.z, a.item.seq),
            (b.item.x, b.item.z, b.item.seq)
        );
        assert_eq!(a.waypoint, b.waypoint);
    }
    assert!(
        !dir.join(".params.toml.tmp").exists(),
        "no temporary left behind"
    );
}

#[test]
fn damaged_files_are_refused_moved_aside_and_defaults_kept() {
    let (_parent, dir) = temp_dir("damaged");
    let state = StateDir::open(&dir).unwrap();
    std::fs::write(dir.join("params.toml"), "NAV_ACC_RAD = \"wide\"\n").unwrap();
    std::fs::write(
        dir.join("mission.json"),
        "{\"format_version\": 1, \"items\": [",
    )
    .unwrap();
    let mut config = AutopilotConfig::default();
    let loaded = state.load(&mut config);
    assert_eq!(config, AutopilotConfig::default());
    assert!(loaded.mission.is_none());
    assert_eq!(loaded.refusals.len(), 2, "{:?}", loaded.refusals);
    assert!(
        loaded.refusals[0].contains("params.toml") && loaded.refusals[0].contains("not a number")
    );
    assert!(!dir.join("params.toml").exists() && !dir.join("mission.json").exists());
    let aside = std::fs::read_dir(&dir).unwrap().filter(|e| {
        e.as_ref()
            .unwrap()
            .file_name()
            .to_string_lossy()
            .contains(".refused-")
    });
    assert_eq!(aside.count(), 2);
    // Out of range or unknown parameters are refused too, and nothing of the file applies.
    for text in [
        "NAV_ACC_RAD = 9.0\n",
        "COM_DL_LOSS_T = 2.0\nNO_SUCH = 1\n",
        "L2F_TLM_INT_MS = 10\n",
    ] {
        std::fs::write(dir.join("params.toml"), text).unwrap();
        let mut config = AutopilotConfig::default();
        let loaded = state.load(&mut config);
        assert_eq!(config, AutopilotConfig::default(), "{text}");
        assert_eq!(loaded.refusals.len(), 1, "{text}");
    }
}

#[test]
fn a_mission_outside_the_geofence_of_now_is_refused() {
    let (_parent, dir) = temp_dir("fence");
    let state = StateDir::open(&dir).unwrap();
    let wide = AutopilotConfig {
        geofence: vehicle_sim::World {
            x_max_m: 3.0,
            ..Default::default()
        },
        ..Default::default()
    };
    state.save_mission(&mission(&wide, &[(2.0, 0.1)])).unwrap();
    let loaded = state.load(&mut AutopilotConfig::default());
    assert!(loaded.mission.is_none());
    assert!(
        loaded.refusals[0].contains("geofence"),
        "{:?}",
        loaded.refusals
    );
}
