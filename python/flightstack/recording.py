"""Recordings as numpy arrays: `read` loads an MCAP file of the stack, CDR or JSON."""

from . import wire

__all__ = ["read"]


def _dtype(payload):
    """The numpy structured dtype of a wire type (its memory layout)."""
    import numpy as np

    return np.dtype(payload)


def read(path, topics=None):
    """A recording's topics as numpy arrays: `{topic: array}` with one element per message,
    in log-time order. The stack's own CDR channels become structured arrays of their wire
    type (`data["plant/truth"]["pos_g_m"]` is an (n, 3) array); JSON channels (a JSON
    recording, the derived `/tf` and `/rotors`) become arrays of decoded objects. Topics are
    named without their leading slash; `topics` limits what is read."""
    import json

    import numpy as np
    from mcap.reader import make_reader

    chunks = {}
    kinds = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        wanted = None if topics is None else ["/" + t.lstrip("/") for t in topics]
        # Every channel, those without a message too.
        summary = reader.get_summary()
        for channel in summary.channels.values() if summary else []:
            if wanted is None or channel.topic in wanted:
                topic = channel.topic.lstrip("/")
                chunks.setdefault(topic, [])
                type_name = channel.metadata.get("iceoryx2.type_name")
                cdr = channel.message_encoding == "cdr" and type_name in wire.TYPES
                kinds[topic] = wire.TYPES[type_name][0] if cdr else None
        for schema, channel, message in reader.iter_messages(topics=wanted, log_time_order=True):
            topic = channel.topic.lstrip("/")
            type_name = channel.metadata.get("iceoryx2.type_name")
            if channel.message_encoding == "cdr" and type_name in wire.TYPES:
                payload, size = wire.TYPES[type_name]
                if len(message.data) != 4 + size:
                    raise ValueError(
                        f"{channel.topic}: a message of {len(message.data)} bytes, "
                        f"not the 4 + {size} of {type_name}"
                    )
                kinds[topic] = payload
                chunks.setdefault(topic, []).append(message.data[4:])
            elif channel.message_encoding == "json":
                kinds[topic] = None
                chunks.setdefault(topic, []).append(json.loads(message.data))
            else:
                raise ValueError(
                    f"{channel.topic}: encoding {channel.message_encoding} of "
                    f"{type_name or schema.name if schema else '?'} is not one this "
                    "flightstack package knows (a newer recording?)"
                )
    out = {}
    for topic, parts in chunks.items():
        payload = kinds[topic]
        if payload is None:
            arr = np.empty(len(parts), dtype=object)
            arr[:] = parts
            out[topic] = arr
        else:
            out[topic] = np.frombuffer(b"".join(parts), dtype=_dtype(payload))
    return out
