"""A Foxglove WebSocket client written to the published protocol (foxglove/ws-protocol, v1),
used by the live-view tests and to measure the live view's latency.

  python foxglove_client.py URL --subscribe /plant/truth,/tf --out received.json
      [--recording RUN.mcap] [--latency]
  python foxglove_client.py URL --stall

The first form subscribes to the topics, decodes every message from the schema the server
advertised (CDR with the ROS 2 definition, or JSON), and reads until the server closes. With
--recording it then reads that MCAP file (complete once the live view closes: the recorder
finishes the file first) and compares every message received with the recording's message of
the same topic and log time: the same bytes, and the same decoded values. With --latency it
also reports, per topic, the wall time from a message's publication (its header's
`wall_publish_ns`, CLOCK_MONOTONIC) to its arrival here, p50 / p99 / p99.9 / max in
microseconds. The report is one JSON object, in --out.

The second form subscribes to every channel and never reads: a stalled client.
"""

import argparse
import json
import struct
import sys
import time

from mcap.reader import make_reader
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory
from websockets.sync.client import connect

from decode_ros2 import plain

SUBPROTOCOL = "foxglove.websocket.v1"
OP_MESSAGE_DATA = 0x01
OP_TIME = 0x02


def decoder(channel):
    """A function from a message's bytes to its plain value, for an advertised channel."""
    if channel["encoding"] == "json":
        return lambda data: json.loads(data)
    if channel["encoding"] == "cdr" and channel["schemaEncoding"] == "ros2msg":
        schema = Schema(
            id=1,
            name=channel["schemaName"],
            encoding="ros2msg",
            data=channel["schema"].encode(),
        )
        decode = DecoderFactory().decoder_for("cdr", schema)
        return lambda data: plain(decode(data))
    raise SystemExit(f"channel {channel['topic']}: no decoder for {channel['encoding']}")


def handshake(ws):
    """serverInfo, then the channels advertised (by topic)."""
    info = json.loads(ws.recv())
    assert info["op"] == "serverInfo", info
    channels = {}
    while True:
        m = json.loads(ws.recv())
        if m["op"] == "advertise":
            for c in m["channels"]:
                channels[c["topic"]] = c
            return info, channels


def percentiles(xs):
    xs = sorted(xs)
    if not xs:
        return None
    at = lambda q: xs[min(len(xs) - 1, int(q * len(xs)))]
    return {"n": len(xs), "p50": at(0.5), "p99": at(0.99), "p999": at(0.999), "max": xs[-1]}


def open_ws(url, timeout_s):
    """Connects, retrying until the server listens (it comes up with the run)."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            return connect(url, subprotocols=[SUBPROTOCOL], max_size=None)
        except OSError as e:
            if time.monotonic() > deadline:
                raise SystemExit(f"cannot connect to {url}: {e}")
            time.sleep(0.05)


def stall(args):
    with open_ws(args.url, args.connect_timeout) as ws:
        _, channels = handshake(ws)
        subs = [{"id": i, "channelId": c["id"]} for i, c in enumerate(channels.values())]
        ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        print(f"stalled client: subscribed to {len(subs)} channels", file=sys.stderr, flush=True)
        # Never reads: the server's queue for this client fills and drops.
        while True:
            time.sleep(3600)


def watch(args):
    topics = args.subscribe.split(",")
    with open_ws(args.url, args.connect_timeout) as ws:
        info, channels = handshake(ws)
        missing = [t for t in topics if t not in channels]
        if missing:
            raise SystemExit(f"not advertised: {missing} (advertised: {sorted(channels)})")
        by_sub = {}
        subs = []
        for i, t in enumerate(topics):
            by_sub[i] = (t, decoder(channels[t]))
            subs.append({"id": i, "channelId": channels[t]["id"]})
        ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        print("subscribed", file=sys.stderr, flush=True)
        received = {t: {} for t in topics}
        latency = {t: [] for t in topics}
        times = 0
        for frame in ws:
            now = time.monotonic_ns()
            if isinstance(frame, str):
                continue
            op = frame[0]
            if op == OP_TIME:
                times += 1
                continue
            if op != OP_MESSAGE_DATA:
                continue
            sub, log_time = struct.unpack_from("<IQ", frame, 1)
            data = bytes(frame[13:])
            topic, decode = by_sub[sub]
            value = decode(data)
            received[topic][log_time] = (data, value)
            if args.latency and isinstance(value, dict) and "header" in value:
                wall = value["header"].get("wall_publish_ns", 0)
                if wall:
                    latency[topic].append((now - wall) / 1000.0)
    report = {
        "server": info["name"],
        "session": info.get("sessionId"),
        "time_messages": times,
        "topics": {t: {"received": len(received[t])} for t in topics},
    }
    if args.latency:
        for t in topics:
            report["topics"][t]["latency_us"] = percentiles(latency[t])
    if args.recording:
        compare(args.recording, received, report)
    with open(args.out, "w") as f:
        json.dump(report, f)


def compare(path, received, report):
    """Each message received against the recording's of the same topic and log time."""
    recorded = {t: {} for t in received}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message in reader.iter_messages(topics=list(received)):
            recorded[channel.topic][message.log_time] = (schema, message.data)
    factory = DecoderFactory()
    for t, msgs in received.items():
        r = report["topics"][t]
        r["recorded"] = len(recorded[t])
        same_bytes = same_values = 0
        first_difference = None
        for log_time, (data, value) in sorted(msgs.items()):
            rec = recorded[t].get(log_time)
            if rec is None:
                first_difference = first_difference or f"{log_time}: not in the recording"
                continue
            schema, rec_data = rec
            if rec_data == data:
                same_bytes += 1
            if schema.encoding == "ros2msg":
                rec_value = plain(factory.decoder_for("cdr", schema)(rec_data))
            else:
                rec_value = json.loads(rec_data)
            if rec_value == value:
                same_values += 1
            elif first_difference is None:
                first_difference = f"{log_time}: live {value} recorded {rec_value}"
        r["same_bytes"] = same_bytes
        r["same_values"] = same_values
        r["first_difference"] = first_difference


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("url")
    p.add_argument("--subscribe", default="/plant/truth,/tf")
    p.add_argument("--out")
    p.add_argument("--recording")
    p.add_argument("--latency", action="store_true")
    p.add_argument("--stall", action="store_true")
    p.add_argument("--connect-timeout", type=float, default=30.0)
    args = p.parse_args()
    if args.stall:
        stall(args)
    else:
        watch(args)


if __name__ == "__main__":
    main()
