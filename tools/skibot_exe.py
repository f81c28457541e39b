"""Where the tools find the `skibot` binary: this checkout's release build, else PATH."""

import os
import shutil
import sys


def skibot():
    here = os.path.dirname(os.path.abspath(__file__))
    built = os.path.join(here, "..", "target", "release", "skibot")
    if os.path.exists(built):
        return built
    found = shutil.which("skibot")
    if found:
        return found
    sys.exit("skibot not found: build it with `cargo build --release -p skibot`")
