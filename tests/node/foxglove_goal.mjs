// A Foxglove client of the live view, with the official protocol library
// (@foxglove/ws-protocol): as Foxglove's 3D panel publishes a clicked pose, it advertises
// /goal_pose (geometry_msgs/msg/PoseStamped, JSON) and publishes on it: a goal in a frame
// the stack does not know (refused), one of another type on a channel of its own (refused),
// then the goal X Y Z; it stays connected STAY_S seconds (the link alive) and prints one
// JSON line: the server's capabilities and encodings.
//
//     node foxglove_goal.mjs PORT X Y Z STAY_S

import wsProtocol from "@foxglove/ws-protocol";
import WebSocket from "ws";

const { FoxgloveClient } = wsProtocol;

const [port, x, y, z, stay] = process.argv.slice(2).map(Number);
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

// The client on its socket from the start (the server's first message comes at once),
// again until the live view is up.
async function connect() {
  for (let k = 0; k < 150; k++) {
    const ws = new WebSocket(`ws://127.0.0.1:${port}`, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
    const client = new FoxgloveClient({ ws });
    const info = await new Promise((resolve) => {
      client.on("serverInfo", resolve);
      client.on("error", () => resolve(null));
      client.on("close", () => resolve(null));
    });
    if (info) {
      return { client, info };
    }
    await sleep(100);
  }
  throw new Error(`no live view on port ${port}`);
}

const { client, info } = await connect();
const out = { capabilities: info.capabilities, encodings: info.supportedEncodings ?? [] };
const goal = client.advertise({
  topic: "/goal_pose",
  encoding: "json",
  schemaName: "geometry_msgs/msg/PoseStamped",
});
const other = client.advertise({ topic: "/goal_pose", encoding: "json", schemaName: "std_msgs/msg/String" });
await sleep(300);
const pose = (frame, px, py, pz) => ({
  header: { stamp: { sec: 0, nsec: 0 }, frame_id: frame },
  pose: { position: { x: px, y: py, z: pz }, orientation: { x: 0, y: 0, z: 0, w: 1 } },
});
const send = (ch, msg) => client.sendMessage(ch, new TextEncoder().encode(JSON.stringify(msg)));
send(goal, pose("odom", 0.5, 0, 1));
await sleep(300);
send(other, { data: "fly to the moon" });
await sleep(300);
send(goal, pose("map", x, y, z));
await sleep(stay * 1000);
client.close();
console.log(JSON.stringify(out));
