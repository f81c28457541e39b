#!/usr/bin/env python3
"""Reads a run's run.mcap back with the `mcap` Python reader (pip install mcap) and prints, as
JSON, each topic's schema name and message count, whether log times never go back within a
topic, and the scene's entity ids. Used by the CLI tests; handy to inspect a file.

    python3 tools/readback/read_mcap.py runs/default/run.mcap
"""

import json
import sys

from mcap.reader import make_reader


def main(path):
    topics = {}
    ordered = True
    last = {}
    entities = set()
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            t = topics.setdefault(channel.topic, {"schema": schema.name, "encoding": channel.message_encoding, "count": 0})
            t["count"] += 1
            if message.log_time < last.get(channel.topic, 0):
                ordered = False
            last[channel.topic] = message.log_time
            if channel.topic == "/skibot/scene":
                for e in json.loads(message.data)["entities"]:
                    entities.add(e["id"])
    print(json.dumps({"topics": topics, "ordered": ordered, "entities": sorted(entities)}))


if __name__ == "__main__":
    main(sys.argv[1])
