"""The typer application and console every subcommand module registers on."""

from __future__ import annotations

import typer
from rich.console import Console

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="Trajectory-tracking control of a cylindrical (R-P-P) arm: the ASMC-NN "
                       "paper reproduced, corrected and audited. Exit codes: 0 ok, 1 a run "
                       "diverged (outputs are still written), 2 bad input.")
console = Console()


def _version(value: bool) -> None:
    if value:
        import cyltrack

        typer.echo(f"cyltrack {cyltrack.__version__}")
        raise typer.Exit()


@app.callback()
def _main(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                       help="print the version and exit")) -> None:
    """Trajectory-tracking control of a cylindrical (R-P-P) arm: the ASMC-NN paper reproduced,
    corrected and audited. Exit codes: 0 ok, 1 a run diverged (outputs are still written), 2
    bad input."""

#: the controllers reproduce, run and print compare by default
DEFAULT_CONTROLLERS = ("asmc-nn", "smc", "fsmc", "pid", "ctc", "stsmc")

#: every command's default output folder (a command's own files go in a subfolder of it)
OUT = "cyltrack-out"


def controllers_option(default: str) -> typer.models.OptionInfo:
    """The one spelling for choosing controllers, in every command: ``--controllers a,b``,
    repeatable (``--controllers a --controllers b``); ``--controller`` and ``-c`` are kept as
    aliases (``run`` and ``print`` spelled it so before). ``default`` completes the help."""
    return typer.Option("--controllers", "--controller", "-c",
                        help="controller names, comma-separated or with the option repeated "
                             f"(a built-in, a registered name or module:Class); default: "
                             f"{default}")


def controller_names(values: list[str] | None) -> list[str] | None:
    """The names :func:`controllers_option` collected, commas split; None when none given."""
    if not values:
        return None
    names = [s.strip() for v in values for s in v.split(",") if s.strip()]
    return names or None
