"""The command line, ``python -m stabcheck``: one module per subcommand, :func:`main` the entry point."""

from stabcheck.cli.main import main

__all__ = ["main"]
