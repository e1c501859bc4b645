"""Prints `{topic: length}` of `flightstack.read(RECORDING)` as JSON, with the truth's
first position, to check against `launcher inspect` and the Rust decoder.

Usage: python read_counts.py RECORDING
"""

import json
import sys

import flightstack


def main():
    data = flightstack.read(sys.argv[1])
    truth = data["plant/truth"]
    print(
        json.dumps(
            {
                "lengths": {t: len(a) for t, a in data.items()},
                "truth_seq": [int(s) for s in truth["header"]["seq"][:3]],
                "truth_pos_last": [float(x) for x in truth["pos_g_m"][-1]],
            }
        )
    )


if __name__ == "__main__":
    main()
