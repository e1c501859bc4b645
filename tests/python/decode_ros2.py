"""Decodes a flightstack CDR recording with the stock `mcap` reader and `mcap-ros2-support`,
from the message definitions in the file alone, and prints each message of the topics named
on the command line as one JSON line: {"topic": ..., "message": {...}}.

Usage: python decode_ros2.py RECORDING TOPIC...
"""

import json
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def plain(v):
    """A decoded ROS 2 message as dicts, lists and numbers."""
    if hasattr(v, "__slots__"):
        return {k: plain(getattr(v, k)) for k in v.__slots__}
    if isinstance(v, (bytes, bytearray)):
        return list(v)
    if isinstance(v, (list, tuple)) or type(v).__name__ == "ndarray":
        return [plain(x) for x in v]
    return v


def main():
    path, topics = sys.argv[1], sys.argv[2:]
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, _, decoded in reader.iter_decoded_messages(topics=topics):
            assert schema.encoding == "ros2msg", schema.encoding
            print(json.dumps({"topic": channel.topic, "message": plain(decoded)}))


if __name__ == "__main__":
    main()
