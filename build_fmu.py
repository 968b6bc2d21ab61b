#!/usr/bin/env python3
"""Build SmartBeam.fmu and AvcController.fmu (same as ``smartbeam build``).

    python build_fmu.py [--out build/fmus] [--config my_beam.toml] [--container] [--standalone]
"""
import sys

from smartbeam.cli import main

if __name__ == "__main__":
    sys.exit(main(["build", *sys.argv[1:]]))
