"""CLI subcommands.  Each module has ``register(subparsers, common)`` and ``run(args) -> int``."""
