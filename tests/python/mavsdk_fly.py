"""MAVSDK (the `mavsdk` package) flies the vehicle as a user's script would: its param
plugin lists the parameters and sets the link-lost action, its action plugin sets the
take-off altitude to 1.2 m (a parameter), arms the vehicle and takes it off, its offboard
plugin flies a square of 1 m sides at 1 m by NED positions, the action plugin lands it, and
the telemetry plugin watches it disarm on the ground. JSON on stdout: each step's outcome,
the parameters read, how long each step took.

With `--mission` its mission plugin flies a mission instead: three items about home (1 m
north at 1 m and 1 m/s, 1 m north-east at 0.5 m/s, a landing 1 m east) uploaded,
downloaded again, armed, started, and the mission's progress watched until it is finished
and the vehicle disarmed on the ground.

    python mavsdk_fly.py PORT [--mission]
"""

import asyncio
import json
import math
import sys
import time

from mavsdk import ComponentType, Configuration
from mavsdk.asyncio import Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.mission import MissionAsync
from mavsdk.plugins.mission.mission import MissionItem, MissionPlan
from mavsdk.asyncio.plugins.offboard import OffboardAsync, PositionNedYaw
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync


async def first(gen, timeout=10.0):
    return await asyncio.wait_for(anext(gen), timeout)


async def until(what, cond, timeout):
    t0 = time.time()
    while time.time() - t0 < timeout:
        if await cond():
            return round(time.time() - t0, 3)
        await asyncio.sleep(0.05)
    raise SystemExit(f"timed out: {what}")


async def main(port):
    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(cfg) as m:
        await m.add_any_connection(f"udpin://127.0.0.1:{port}")
        print("listening", file=sys.stderr, flush=True)
        s = await m.first_autopilot(timeout_s=60.0)
        if s is None:
            raise SystemExit("no autopilot")
        t, a, o = TelemetryAsync(s), ActionAsync(s), OffboardAsync(s)
        out = {"steps": {}}

        async def ned():
            return (await first(t.subscribe_position_velocity_ned())).position

        async def near(n, e, d, tol=0.1):
            p = await ned()
            return math.dist((p.north_m, p.east_m, p.down_m), (n, e, d)) < tol

        async def step(name, coro):
            try:
                await coro
                out["steps"][name] = "ok"
            except Exception as e:  # the plugin's error, named in the JSON
                out["steps"][name] = type(e).__name__ + ": " + str(e)

        await until("armable", lambda: first_health(t), 30)
        if "--mission" in sys.argv:
            await fly_mission(s, t, a, step, out)
            print(json.dumps(out), flush=True)
            return
        p = ParamAsync(s)
        every = await p.get_all_params()
        out["params"] = {x.name: x.value for x in every.float_params + every.int_params}
        await step("set_link_lost", p.set_param_int("NAV_DLL_ACT", 1))
        out["link_lost"] = await p.get_param_int("NAV_DLL_ACT")
        try:
            await p.set_param_float("MPC_LAND_SPEED", -1.0)
            out["steps"]["bad_param"] = "ok"
        except Exception as e:
            out["steps"]["bad_param"] = type(e).__name__
        await step("set_takeoff_altitude", a.set_takeoff_altitude(1.2))
        out["takeoff_altitude"] = await a.get_takeoff_altitude()
        await step("arm", a.arm())
        out["armed_s"] = await until("armed", lambda: first(t.subscribe_armed()), 5)
        await step("takeoff", a.takeoff())
        out["takeoff_s"] = await until("at 1.2 m", lambda: near(0, 0, -1.2), 15)
        await o.set_position_ned(PositionNedYaw(0.0, 0.0, -1.0, 0.0))
        await step("offboard", o.start())
        out["corners_s"] = []
        for n, e in [(1.0, 0.0), (1.0, 1.0), (0.0, 1.0), (0.0, 0.0)]:
            await o.set_position_ned(PositionNedYaw(n, e, -1.0, 0.0))
            out["corners_s"].append(await until(f"corner {n, e}", lambda: near(n, e, -1.0), 15))
        await step("land", a.land())

        async def disarmed():
            return not await first(t.subscribe_armed())

        out["landed_s"] = await until("disarmed", disarmed, 30)
        print(json.dumps(out), flush=True)


async def fly_mission(s, t, a, step, out):
    home = await first(t.subscribe_home())
    # 1 m north and east as degrees (a sphere of 6371 km).
    north = math.degrees(1.0 / 6371000.0)
    east = north / math.cos(math.radians(home.latitude_deg))
    A = MissionItem.VehicleAction

    def item(dn, de, speed, action):
        return MissionItem(
            latitude_deg=home.latitude_deg + dn * north,
            longitude_deg=home.longitude_deg + de * east,
            relative_altitude_m=1.0,
            speed_m_s=speed,
            is_fly_through=True,
            camera_action=MissionItem.CameraAction.NONE,
            vehicle_action=action,
        )

    plan = [item(1, 0, 1.0, A.NONE), item(1, 1, 0.5, A.NONE), item(0, 1, 0.5, A.LAND)]
    m = MissionAsync(s)
    await step("upload", m.upload_mission(MissionPlan(plan)))
    got = (await m.download_mission()).mission_items
    out["downloaded"] = [
        [round((x.latitude_deg - home.latitude_deg) / north, 3), round((x.longitude_deg - home.longitude_deg) / east, 3), round(x.relative_altitude_m, 3), round(x.speed_m_s, 3)]
        for x in got
    ]
    out["progress"] = []

    async def watch():
        async for p in m.subscribe_mission_progress():
            if not out["progress"] or out["progress"][-1] != [p.current, p.total]:
                out["progress"].append([p.current, p.total])

    watcher = asyncio.ensure_future(watch())
    await step("arm", a.arm())
    await until("armed", lambda: first(t.subscribe_armed()), 5)
    await step("start", m.start_mission())
    out["mission_s"] = await until("the mission finished", m.is_mission_finished, 40)

    async def disarmed():
        return not await first(t.subscribe_armed())

    out["landed_s"] = await until("disarmed", disarmed, 30)
    await asyncio.sleep(1.5)
    watcher.cancel()


async def first_health(t):
    return (await first(t.subscribe_health())).is_armable


asyncio.run(main(int(sys.argv[1])))
