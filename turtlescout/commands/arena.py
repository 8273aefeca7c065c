"""``turtlescout arena generate|show|import``."""

from __future__ import annotations

import math
from pathlib import Path

from turtlescout.commands.common import add_gazebo_arguments, for_flag, non_negative_int
from turtlescout.errors import InputError


def register(sub) -> None:
    """Add ``arena generate`` and ``arena show`` to the subcommand parsers ``sub``."""
    from turtlescout.world.families import DEFAULT_FAMILY, FAMILIES

    arena = sub.add_parser("arena", help="generate or draw arenas")
    arena_sub = arena.add_subparsers(dest="arena_command", required=True)
    gen = arena_sub.add_parser("generate", help="write a random contest arena")
    gen.add_argument("--family", default=DEFAULT_FAMILY, metavar="NAME",
                     help=f"arena family: {', '.join(FAMILIES)} (default {DEFAULT_FAMILY})")
    gen.add_argument("--seed", type=non_negative_int, required=True)
    gen.add_argument("--out", type=Path, required=True, help="world file to write (.yaml)")
    gen.set_defaults(func=cmd_arena_generate)
    show = arena_sub.add_parser("show", help="draw an arena (YAML or Gazebo .world) to a PNG")
    show.add_argument("file", type=Path)
    show.add_argument("--out", type=Path, required=True, help="PNG to write")
    add_gazebo_arguments(show)
    show.set_defaults(func=cmd_arena_show)
    imp = arena_sub.add_parser("import", help="convert a Gazebo .world file to a world file")
    imp.add_argument("file", type=Path, help="the Gazebo world (.world or .sdf)")
    imp.add_argument("--out", type=Path, required=True, help="world file to write (.yaml)")
    add_gazebo_arguments(imp)
    imp.set_defaults(func=cmd_arena_import)


def cmd_arena_generate(args) -> int:
    """Write the arena of ``--seed`` and ``--family`` to ``--out``, print a summary; exit 0."""
    from turtlescout.world.files import save_world
    from turtlescout.world.generator import generate_arena

    with for_flag("--family"):
        world = generate_arena(args.seed, args.family)
    save_world(world, args.out)
    n_low = sum(not ob.visible for ob in world.obstacles)
    print(f"wrote {args.out}: {world.name}, {len(world.obstacles)} obstacles ({n_low} low), "
          f"start ({world.start.x:.2f}, {world.start.y:.2f})")
    return 0


def cmd_arena_show(args) -> int:
    """Draw the world file ``args.file`` to the PNG ``--out``; exit code 0."""
    from turtlescout.outputs.figures import save_arena_png
    from turtlescout.world.files import load_world

    save_arena_png(load_world(args.file, args.model_path, args.start), args.out)
    print(f"wrote {args.out}")
    return 0


def cmd_arena_import(args) -> int:
    """Write the ``turtlescout-world/1`` equivalent of a Gazebo world; exit code 0."""
    from turtlescout.world.files import GAZEBO_SUFFIXES, save_world
    from turtlescout.world.gazebo import load_gazebo_world

    if args.file.suffix.lower() not in GAZEBO_SUFFIXES:
        raise InputError(f"{args.file}: expected a Gazebo world (.world or .sdf)")
    world = load_gazebo_world(args.file, args.model_path, args.start)
    save_world(world, args.out)
    n_low = sum(not ob.visible for ob in world.obstacles)
    s = world.start
    print(f"wrote {args.out}: {world.name or args.file.stem}, {len(world.obstacles)} obstacles "
          f"({n_low} low), start ({s.x:.2f}, {s.y:.2f}, {math.degrees(s.yaw):.0f}°) from "
          f"{_START_FROM[world.meta['start_from']]}")
    return 0


_START_FROM = {"robot": "the saved robot", "given": "--start", "default": "the default"}
