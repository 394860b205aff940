use super::*;

fn ms(ms: u64) -> Duration {
    Duration::from_millis(ms)
}

#[test]
fn streams_fire_at_their_intervals() {
    let t0 = Instant::now();
    let mut streams = Streams::new(ms(100), ms(1000), t0);
    assert_eq!(streams.due(t0).len(), 7, "everything at once at start");
    assert!(streams.due(t0 + ms(99)).is_empty());
    assert_eq!(streams.due(t0 + ms(100)), POSITION_STREAMS.to_vec());
    let mut count = 0;
    for step in 1..=100 {
        count += streams.due(t0 + ms(100) + ms(10 * step)).len();
    }
    // 1 s more: 10 more of each fast stream, one of each status stream.
    assert_eq!(count, 3 * 10 + 4);
}

#[test]
fn set_message_interval_changes_stops_and_restores() {
    let t0 = Instant::now();
    let mut streams = Streams::new(ms(100), ms(1000), t0);
    streams.due(t0);
    let attitude = ids::ATTITUDE as f32;
    assert_eq!(
        streams.set_interval(attitude, 20_000.0, t0 + ms(1)),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(streams.due(t0 + ms(1)), vec![ids::ATTITUDE], "due at once");
    assert_eq!(streams.due(t0 + ms(21)), vec![ids::ATTITUDE]);
    streams.set_interval(attitude, -1.0, t0 + ms(22));
    assert!(!streams.due(t0 + ms(500)).contains(&ids::ATTITUDE));
    streams.set_interval(attitude, 0.0, t0 + ms(600));
    assert!(streams.due(t0 + ms(600)).contains(&ids::ATTITUDE));
    assert!(!streams.due(t0 + ms(699)).contains(&ids::ATTITUDE));
    assert!(streams.due(t0 + ms(700)).contains(&ids::ATTITUDE));
    // 1 µs is clamped to the fastest interval.
    streams.set_interval(attitude, 1.0, t0 + ms(800));
    streams.due(t0 + ms(800));
    assert!(
        !streams
            .due(t0 + ms(800) + Duration::from_micros(999))
            .contains(&ids::ATTITUDE)
    );
    assert_eq!(
        streams.set_interval(attitude, f32::NAN, t0),
        MavResult::MAV_RESULT_DENIED
    );
    assert_eq!(
        streams.set_interval(ids::HEARTBEAT as f32, 1000.0, t0),
        MavResult::MAV_RESULT_UNSUPPORTED
    );
}

#[test]
fn positions_in_ned_and_global() {
    let state = State {
        x_m: 0.3,
        y_m: 0.2,
        velocity_x_mps: 0.5,
        velocity_y_mps: -0.25,
        pitch_rad: 0.1,
        pitch_velocity_radps: -0.2,
    };
    let run = MissionRun::default();
    let home = Home::default();
    let snapshot = Snapshot {
        state: &state,
        sim_time_usec: 1_234_567,
        mode: FlightMode::Hold,
        armed: true,
        run: &run,
        home: &home,
        geofence: &World::default(),
        errors_comm: 3,
    };
    let [attitude, local, global] = snapshot.position();
    let MavMessage::ATTITUDE(a) = attitude else {
        panic!()
    };
    assert_eq!((a.time_boot_ms, a.pitch, a.pitchspeed), (1234, -0.1, 0.2));
    let MavMessage::LOCAL_POSITION_NED(l) = local else {
        panic!()
    };
    assert_eq!((l.x, l.y, l.z, l.vx, l.vz), (0.3, 0.0, -0.2, 0.5, 0.25));
    let MavMessage::GLOBAL_POSITION_INT(g) = global else {
        panic!()
    };
    assert_eq!(g.lon, 85_455_940);
    assert_eq!((g.alt, g.relative_alt, g.vx, g.vz), (488_200, 200, 50, 25));
    assert_eq!(g.lat - 473_977_420, 27, "0.3 m north is 2.7e-6 degrees");
    let MavMessage::SYS_STATUS(s) = snapshot.sys_status() else {
        panic!()
    };
    assert_eq!(s.errors_comm, 3);
    for id in POSITION_STREAMS.iter().chain(&STATUS_STREAMS) {
        assert_eq!(
            snapshot
                .message(*id)
                .map(|m| mavlink::Message::message_id(&m)),
            Some(*id)
        );
    }
}

#[test]
fn autopilot_version_is_a_px4_release_with_printable_custom_versions() {
    let MavMessage::AUTOPILOT_VERSION(v) = autopilot_version() else {
        panic!()
    };
    assert_eq!(v.flight_sw_version >> 8, (1 << 16) | (15 << 8));
    assert_eq!(v.flight_sw_version & 0xFF, 0xFF, "release");
    assert!(
        v.flight_sw_version >> 8 >= (1 << 16) | (4 << 8) | 1,
        "QGroundControl's minimum"
    );
    for bytes in [
        v.flight_custom_version,
        v.middleware_custom_version,
        v.os_custom_version,
    ] {
        assert!(
            bytes.iter().all(|b| b.is_ascii_graphic() || *b == b' '),
            "{bytes:?}"
        );
    }
    assert!(
        v.flight_custom_version
            .starts_with(env!("CARGO_PKG_VERSION").as_bytes())
    );
    assert_eq!(custom_version("0.1.0-very-long"), *b"0.1.0-ve");
    assert!(
        v.capabilities
            .contains(MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT)
    );
}
