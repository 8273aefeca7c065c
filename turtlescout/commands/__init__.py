"""The ``turtlescout`` subcommands, one module each.

Each module has ``register(subparsers)``, which adds its parser and sets
``func(args) -> exit code`` as the parser's default.
"""

# Subcommand modules, in the order ``turtlescout --help`` lists them.
COMMANDS = (
    "turtlescout.commands.run",
    "turtlescout.commands.arena",
    "turtlescout.commands.replay",
    "turtlescout.commands.bench",
    "turtlescout.commands.grade",
    "turtlescout.commands.ros",
)
