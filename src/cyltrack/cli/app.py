"""The typer application and console every subcommand module registers on, the exit codes,
and the one place where a command's errors become one line and an exit code."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

import typer
import typer.core
from rich.console import Console
from rich.markup import escape
from typer.core import TyperGroup

#: every exit code of every command (README "Commands" lists the same)
EXIT_CODES = {
    0: "ok",
    1: "a run diverged (outputs are still written)",
    2: "bad input (nothing runs)",
    3: "failed while running: an I/O error or a fault in cyltrack, said in one line "
       "(outputs already written stay; CYLTRACK_DEBUG=1 shows the traceback)",
    75: "the Dask cluster was lost mid-run (sysexits.h EX_TEMPFAIL: try again later); "
        "finished chunks, trials and evaluations are kept: run the same command again to "
        "resume",
    130: "interrupted (Ctrl-C): finished work is kept; run the same command again to resume "
         "where the command resumes",
}
BAD_INPUT, FAILED, CLUSTER_LOST, INTERRUPTED = 2, 3, 75, 130
EXIT_HELP = "Exit codes: " + ", ".join(f"{k} {v.split(' (')[0].split(':')[0]}"
                                       for k, v in EXIT_CODES.items()) + "."

console = Console()


def error(msg: str, code: int = BAD_INPUT, label: str = "error") -> typer.Exit:
    """Print ``label: msg`` (``msg`` escaped: a file name or value is never read as markup) on
    one logical line and return the ``typer.Exit`` to raise."""
    colour = "yellow" if code == INTERRUPTED else "red"
    console.print(f"[{colour}]{label}:[/{colour}] {escape(' '.join(str(msg).split()))}",
                  highlight=False, soft_wrap=True)
    return typer.Exit(code)


def writable(name: str, path: Path) -> Path:
    """Check, before any work, that directory ``path`` can be written, or created where it is
    missing: its nearest existing ancestor must be a directory that takes a file (tried with a
    temporary file, which is removed; nothing else is created). Else bad input naming the
    option."""
    try:
        base = path.absolute()
        while not base.exists() and base != base.parent:
            base = base.parent
        if not base.is_dir():
            raise NotADirectoryError(f"{base} is not a directory")
        with tempfile.NamedTemporaryFile(dir=base, prefix=".cyltrack-write-check-"):
            pass
    except OSError as exc:
        raise error(f"{name}: cannot write to {str(path)!r}: "
                    f"{exc.strerror or exc}") from None
    return path


# typer >= 0.23 carries its own copy of click; earlier versions use click itself
_click: Any = getattr(typer.core, "_click", None)
if _click is None:  # pragma: no cover - typer < 0.23
    import click as _click
#: what click itself turns into an exit code and a message (usage errors: exit 2)
_CLICK = (typer.Exit, typer.Abort, _click.ClickException)


class Group(TyperGroup):
    """The command group: whatever a command raises ends in one line and a documented exit
    code (:data:`EXIT_CODES`), never a traceback (unless ``CYLTRACK_DEBUG`` is set)."""

    def invoke(self, ctx: Any) -> Any:
        try:
            return super().invoke(ctx)
        except _CLICK:
            raise
        except KeyboardInterrupt:
            raise error("stopped by Ctrl-C; what was finished is kept", INTERRUPTED,
                        "interrupted") from None
        except Exception as exc:
            if os.environ.get("CYLTRACK_DEBUG"):
                raise
            if isinstance(exc, ValueError):  # cyltrack's bad-input errors name the argument
                raise error(str(exc)) from None
            what = "cannot write or read" if isinstance(exc, OSError) else "internal error"
            raise error(f"{what}: {type(exc).__name__}: {exc}", FAILED) from None


app = typer.Typer(cls=Group, add_completion=False, no_args_is_help=True,
                  help="Trajectory-tracking control of a cylindrical (R-P-P) arm: the ASMC-NN "
                       "paper reproduced, corrected and audited. " + EXIT_HELP)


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
    bad input, 3 failed while running, 130 interrupted."""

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
