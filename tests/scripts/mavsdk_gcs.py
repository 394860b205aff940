#!/usr/bin/env python3
"""What a MAVSDK app sees of the autopilot: health, parameters, modes. Used by the end-to-end
tests with the pinned mavsdk package (its bundled library).

    python3 mavsdk_gcs.py udpin://127.0.0.1:PORT

Prints one `key value` line per check (health_all_ok, armable, global_position_ok,
home_position_ok, params N, NAV_ACC_RAD, MIS_TAKEOFF_ALT, takeoff, rtl, hold, pause) and exits 0; 3 when no autopilot
is found or a value never arrives.
"""

import sys
import time
from pathlib import Path

from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.action import Action
from mavsdk.plugins.mission import Mission
from mavsdk.plugins.param import Param
from mavsdk.plugins.telemetry import Telemetry

# The scripts' shared module, beside them in gcs-scripts/.
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "gcs-scripts"))
from sitl_link import poll_until  # noqa: E402


def main() -> int:
    if len(sys.argv) != 2:
        print("usage: mavsdk_gcs.py URL", file=sys.stderr)
        return 2
    mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    mavsdk.add_any_connection(sys.argv[1])
    system = mavsdk.first_autopilot(timeout_s=30.0)
    if system is None:
        print("timed out: no autopilot", flush=True)
        return 3
    telemetry, param, action, mission = Telemetry(system), Param(system), Action(system), Mission(system)
    deadline = time.monotonic() + 30.0

    def until(read, valid, what):
        return poll_until(read, valid, what, deadline)

    try:
        health = until(telemetry.health, lambda h: h.is_global_position_ok and h.is_home_position_ok, "health")
        print(f"health_all_ok {telemetry.health_all_ok()}", flush=True)
        print(f"armable {health.is_armable}", flush=True)
        print(f"global_position_ok {health.is_global_position_ok}", flush=True)
        print(f"home_position_ok {health.is_home_position_ok}", flush=True)
        print(f"calibrated {health.is_gyrometer_calibration_ok and health.is_accelerometer_calibration_ok}",
              flush=True)
        all_params = param.get_all_params()
        print(f"params {len(all_params.int_params) + len(all_params.float_params)}", flush=True)
        param.set_param_float("NAV_ACC_RAD", 0.2)
        print(f"NAV_ACC_RAD {param.get_param_float('NAV_ACC_RAD'):.3f}", flush=True)
        # MAVSDK's takeoff reads MIS_TAKEOFF_ALT; in the air it means: climb there and hold.
        action.set_takeoff_altitude(0.3)
        print(f"MIS_TAKEOFF_ALT {param.get_param_float('MIS_TAKEOFF_ALT'):.3f}", flush=True)
        action.takeoff()
        print("takeoff accepted", flush=True)
        action.return_to_launch()
        mode = until(telemetry.flight_mode, lambda m: m.name == "RETURN_TO_LAUNCH", "RTL mode")
        print(f"rtl {mode.name}", flush=True)
        action.hold()
        mode = until(telemetry.flight_mode, lambda m: m.name == "HOLD", "hold mode")
        print(f"hold {mode.name}", flush=True)
        mission.pause_mission()
        print(f"pause {until(telemetry.flight_mode, lambda m: m.name == 'HOLD', 'paused').name}", flush=True)
        return 0
    except TimeoutError as e:
        print(f"timed out: {e}", flush=True)
        return 3
    except Exception as e:  # MAVSDK raises its own errors with the result in them
        print(f"error: {e}", flush=True)
        return 2
    finally:
        mavsdk.destroy()


if __name__ == "__main__":
    sys.exit(main())
