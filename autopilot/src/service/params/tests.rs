use super::*;

fn wire_value(message: &MavMessage) -> (f32, MavParamType, u16, u16) {
    let MavMessage::PARAM_VALUE(v) = message else {
        panic!("a PARAM_VALUE")
    };
    (v.param_value, v.param_type, v.param_index, v.param_count)
}

#[test]
fn names_fit_and_are_unique_and_defaults_are_in_range() {
    let config = AutopilotConfig::default();
    for (i, p) in PARAMS.iter().enumerate() {
        assert!(p.name.len() <= 16, "{}", p.name);
        assert_eq!(find(p.name), Some(i), "{} twice", p.name);
        let value = (p.get)(&config);
        assert!((p.min..=p.max).contains(&value), "{} = {value}", p.name);
    }
    assert!(
        find("SYS_AUTOSTART").is_some(),
        "QGroundControl looks for it"
    );
}

#[test]
fn integers_travel_bytewise_and_reals_as_floats() {
    let config = AutopilotConfig::default();
    let (wire, kind, index, count) =
        wire_value(&value_message(&config, find("L2F_TLM_INT_MS").unwrap()));
    assert_eq!(kind, MavParamType::MAV_PARAM_TYPE_INT32);
    assert_eq!(wire.to_bits(), 100, "the bytes of 100, not 100.0");
    assert_eq!(
        (index as usize, count as usize),
        (find("L2F_TLM_INT_MS").unwrap(), PARAMS.len())
    );
    let (wire, kind, ..) = wire_value(&value_message(&config, find("NAV_ACC_RAD").unwrap()));
    assert_eq!((wire, kind), (0.1, MavParamType::MAV_PARAM_TYPE_REAL32));
}

#[test]
fn a_good_set_changes_the_config_field_itself() {
    let mut config = AutopilotConfig::default();
    let out = set(
        &mut config,
        "NAV_ACC_RAD",
        0.25,
        MavParamType::MAV_PARAM_TYPE_REAL32,
    );
    assert_eq!(out.refusal, None);
    assert_eq!(config.mission.default_acceptance_radius_m, 0.25f32 as f64);
    assert_eq!(wire_value(out.answer.as_ref().unwrap()).0, 0.25);
    let hold = f32::from_bits(1);
    let out = set(
        &mut config,
        "NAV_DLL_ACT",
        hold,
        MavParamType::MAV_PARAM_TYPE_INT32,
    );
    assert_eq!(out.refusal, None);
    assert_eq!(config.failsafe.gcs_lost_action, GcsLostAction::Hold);
}

#[test]
fn bad_sets_change_nothing_and_say_why() {
    let before = AutopilotConfig::default();
    let real = MavParamType::MAV_PARAM_TYPE_REAL32;
    let int = MavParamType::MAV_PARAM_TYPE_INT32;
    for (name, wire, kind, why) in [
        ("NO_SUCH_PARAM", 1.0, real, "unknown"),
        ("NAV_ACC_RAD", 0.2, int, "type"),
        ("NAV_ACC_RAD", f32::NAN, real, "not a number"),
        ("NAV_ACC_RAD", 7.0, real, "outside"),
        ("COM_DL_LOSS_T", -1.0, real, "outside"),
        ("NAV_DLL_ACT", f32::from_bits(2), int, "outside"),
        ("L2F_TLM_INT_MS", f32::from_bits(50), int, "at start"),
        ("SYS_AUTOSTART", f32::from_bits(10016), int, "constant"),
    ] {
        let mut config = before.clone();
        let out = set(&mut config, name, wire, kind);
        assert_eq!(config, before, "{name}: nothing changes");
        let (_, text) = out.refusal.expect("a reason");
        assert!(text.contains(why), "{name}: {text}");
        if name != "NO_SUCH_PARAM" {
            let answer = out.answer.expect("the current value");
            let index = find(name).unwrap();
            assert_eq!(answer, value_message(&before, index));
        }
    }
}
