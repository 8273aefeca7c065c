"""``turtlescout arena generate|show``."""

from __future__ import annotations

from pathlib import Path

from turtlescout.commands.common import for_flag, non_negative_int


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
    show = arena_sub.add_parser("show", help="draw an arena to a PNG")
    show.add_argument("file", type=Path)
    show.add_argument("--out", type=Path, required=True, help="PNG to write")
    show.set_defaults(func=cmd_arena_show)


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

    save_arena_png(load_world(args.file), args.out)
    print(f"wrote {args.out}")
    return 0
