"""`magbots scenes`: the shipped scenes, what each is, and its effects."""

from __future__ import annotations

import argparse

from magbots.commands._common import emit
from magbots.scene import load_scene, scene_names

NAME = "scenes"
HELP = "list the scenes: name, what it is, its effects"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print JSON")


def run(args: argparse.Namespace) -> int:
    rows = []
    for name in scene_names():
        s = load_scene(name)
        rows.append(
            {
                "name": name,
                "description": s.description,
                "effects": sorted(s.effects),
                "cells": s.structure.n_cells,
                "preset": s.preset,
            }
        )
    width = max(len(r["name"]) for r in rows)
    human = "\n".join(
        f"{r['name']:<{width}}  {r['description']}\n{'':<{width}}  effects: {', '.join(r['effects'])}"
        for r in rows
    )
    emit({"scenes": rows}, args.json, human)
    return 0
