#!/usr/bin/env python3
"""Reads a run's run.glb back with pygltflib (pip install pygltflib) and prints, as JSON, its
node names, the animation's channels (node, path, sample count) and whether its times rise.
Used by the CLI tests.

    python3 tools/readback/read_gltf.py runs/default/run.glb
"""

import json
import struct
import sys

import pygltflib


def main(path):
    g = pygltflib.GLTF2().load(path)
    blob = g.binary_blob()
    anim = g.animations[0]
    inp = g.accessors[anim.samplers[0].input]
    view = g.bufferViews[inp.bufferView]
    times = struct.unpack_from("<%df" % inp.count, blob, view.byteOffset or 0)
    channels = []
    for ch in anim.channels:
        out = g.accessors[anim.samplers[ch.sampler].output]
        channels.append([g.nodes[ch.target.node].name, ch.target.path, out.count])
    print(json.dumps({
        "nodes": [n.name for n in g.nodes],
        "meshes": len(g.meshes),
        "channels": channels,
        "samples": inp.count,
        "rising": all(b > a for a, b in zip(times, times[1:])),
        "last_time": times[-1] if times else None,
    }))


if __name__ == "__main__":
    main(sys.argv[1])
