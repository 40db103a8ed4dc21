"""The ``cyltrack`` command: one module per group of subcommands, all on one typer app.

Exit codes (:data:`cyltrack.cli.app.EXIT_CODES`): 0 ok; 1 a run diverged (outputs are still
written); 2 bad input (nothing runs); 3 failed while running (one line says why); 130
interrupted (Ctrl-C).
"""

# importing a module registers its subcommands on the app
from cyltrack.cli import printing, reproduce, sweep  # noqa: F401
from cyltrack.cli.app import app

__all__ = ["app"]
