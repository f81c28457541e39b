#!/usr/bin/env python3
"""Reads a run's run.mcap back with the `mcap` Python reader (pip install mcap) and prints, as
JSON, each topic's schema name and message count, whether log times never go back within a
topic, the scene's entity ids, and for the cameras' `foxglove.CompressedImage` topics the
images' format and size (the PNG decoded from its base64 data); and every message checked
against its schema record (`jsonschema`, pip install jsonschema): how many were validated,
and the first error per topic. Used by the CLI tests; handy to inspect a file.

    python3 tools/readback/read_mcap.py runs/default/run.mcap
"""

import base64
import json
import struct
import sys

import jsonschema
from mcap.reader import make_reader


def main(path):
    topics = {}
    ordered = True
    last = {}
    entities = set()
    validators = {}
    validated = 0
    invalid = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            t = topics.setdefault(channel.topic, {"schema": schema.name, "encoding": channel.message_encoding, "count": 0})
            t["count"] += 1
            if message.log_time < last.get(channel.topic, 0):
                ordered = False
            last[channel.topic] = message.log_time
            if schema.encoding == "jsonschema":
                if schema.id not in validators:
                    spec = json.loads(schema.data)
                    validators[schema.id] = jsonschema.Draft202012Validator(spec)
                err = next(validators[schema.id].iter_errors(json.loads(message.data)), None)
                validated += 1
                if err is not None:
                    invalid.setdefault(channel.topic, f"{list(err.absolute_path)}: {err.message}"[:300])
            if schema.name == "foxglove.CompressedImage":
                m = json.loads(message.data)
                png = base64.b64decode(m["data"])
                ok = png[:8] == b"\x89PNG\r\n\x1a\n" and m["format"] == "png"
                w, h = struct.unpack(">II", png[16:24]) if ok else (0, 0)
                t.setdefault("images", set()).add(f"{m['format']} {w}x{h}" if ok else "not a PNG")
            if channel.topic == "/skibot/scene":
                for e in json.loads(message.data)["entities"]:
                    entities.add(e["id"])
    for t in topics.values():
        if "images" in t:
            t["images"] = sorted(t["images"])
    print(json.dumps({"topics": topics, "ordered": ordered, "entities": sorted(entities),
                      "validated": validated, "invalid": invalid}))


if __name__ == "__main__":
    main(sys.argv[1])
