"""Draw docs/families.png (one arena of every family, seed 3000, to one scale) and
docs/families/<family>.png.

    python3 docs/draw_families.py

Low walls are drawn for the TurtleBot 2's scan plane, the robot the families were
designed for (the TurtleBot 4's lidar, 0.193 m up, sees the 0.2 m ones).
"""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure

from turtlescout.descriptions import TURTLEBOT2
from turtlescout.outputs.figures import draw_arena, save_arena_png
from turtlescout.world.families import FAMILIES
from turtlescout.world.generator import generate_arena

SEED = 3000
COLUMNS = 4
DOCS = Path(__file__).parent


def main() -> None:
    """Draw and save the pictures."""
    names = list(FAMILIES)
    rows = -(-len(names) // COLUMNS)
    fig = Figure(figsize=(3.3 * COLUMNS, 3.4 * rows + 0.4), layout="constrained")
    axes = fig.subplots(rows, COLUMNS, sharex=True, sharey=True).ravel()
    worlds = {name: generate_arena(SEED, name) for name in names}
    handles: dict[str, object] = {}
    for ax, name in zip(axes, names, strict=False):
        for h in draw_arena(ax, worlds[name], TURTLEBOT2):
            handles.setdefault(h.get_label(), h)
        ax.set_title(name)
        ax.grid(True, color="#dddddd", linewidth=0.5)
        ax.set_axisbelow(True)
    half = max(max(abs(v) for v in w.bounds(margin=0.1)) for w in worlds.values())
    axes[0].set_xlim(-half, half)
    axes[0].set_ylim(-half, half)
    for ax in axes[len(names):]:
        ax.axis("off")
    fig.legend(handles=list(handles.values()), loc="outside lower center", ncols=3,
               frameon=False)
    fig.suptitle(f"arena families, seed {SEED} (metres, all to one scale)")
    fig.savefig(DOCS / "families.png", dpi=100)
    (DOCS / "families").mkdir(exist_ok=True)
    for name, world in worlds.items():
        save_arena_png(world, DOCS / "families" / f"{name}.png", TURTLEBOT2, dpi=80,
                       title=f"{name}, seed {SEED}")
    print(f"wrote {DOCS / 'families.png'} and {len(names)} pictures in {DOCS / 'families'}")


if __name__ == "__main__":
    main()
