"""MAVSDK (the `mavsdk` package, which bundles its own library) as a ground station: it
discovers the vehicle on UDP, reads what its autopilot and vehicle types are, and keeps
positions, attitudes, the landed and armed state, the flight mode and the home position as
its telemetry plugin reports them; JSON on stdout.

    python mavsdk_telemetry.py PORT
"""

import asyncio
import json
import sys

from mavsdk import ComponentType, Configuration
from mavsdk.asyncio import Mavsdk
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync


async def first(gen, timeout=10.0):
    return await asyncio.wait_for(anext(gen), timeout)


async def main(port):
    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(cfg) as m:
        await m.add_any_connection(f"udpin://127.0.0.1:{port}")
        print("listening", flush=True)
        s = await m.first_autopilot(timeout_s=60.0)
        if s is None:
            raise SystemExit("no autopilot")
        t = TelemetryAsync(s)
        out = {
            "system_id": await s.get_system_id(),
            "autopilot": int(await s.autopilot_type()),
            "vehicle": int(await s.vehicle_type()),
            "positions": [],
        }
        for _ in range(5):
            p = await first(t.subscribe_position())
            e = await first(t.subscribe_attitude_euler())
            out["positions"].append(
                {
                    "lat": p.latitude_deg,
                    "lon": p.longitude_deg,
                    "alt": p.absolute_altitude_m,
                    "roll": e.roll_deg,
                    "pitch": e.pitch_deg,
                    "yaw": e.yaw_deg,
                    "t_us": e.timestamp_us,
                }
            )
            await asyncio.sleep(0.3)
        out["landed"] = int(await first(t.subscribe_landed_state()))
        out["armed"] = bool(await first(t.subscribe_armed()))
        out["flight_mode"] = int(await first(t.subscribe_flight_mode()))
        h = await first(t.subscribe_home())
        out["home"] = [h.latitude_deg, h.longitude_deg, h.absolute_altitude_m]
        print(json.dumps(out), flush=True)


asyncio.run(main(int(sys.argv[1])))
