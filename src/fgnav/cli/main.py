# SPDX-License-Identifier: BSD-3-Clause
# Copyright the fgnav developers
"""Entry point ``fgnav``: the root group, logging set-up and the error-to-exit-code mapping.

Each command group lives in its own module and is registered in :data:`_COMMANDS`.
Heavy modules (gtsam, rosbags ...) are imported inside command bodies so ``--help`` is fast.
"""

from __future__ import annotations

import importlib
import logging
import re
import signal
import sys
import threading
from typing import Any

import click

from fgnav import __version__
from fgnav.errors import FgnavError

# (module, attribute) of every command or group attached to the root.
_COMMANDS: list[tuple[str, str]] = [
    ("fgnav.cli.demo", "demo"),
    ("fgnav.cli.simulate", "simulate"),
    ("fgnav.cli.solve", "solve"),
    ("fgnav.cli.stats", "stats"),
    ("fgnav.cli.report", "report"),
    ("fgnav.cli.batch", "batch"),
    ("fgnav.cli.rig", "rig"),
    ("fgnav.cli.importing", "inspect_cmd"),
    ("fgnav.cli.importing", "import_cmd"),
    ("fgnav.cli.calib", "calib"),
    ("fgnav.cli.export", "export_cmd"),
]


_VERBOSITY = re.compile(r"^(-q|--quiet|--verbose|-v+)$")


def hoist_verbosity(args: list[str]) -> list[str]:
    """Move ``-q``/``-v`` given after the subcommand to the front (before ``--``), so both places work."""
    end = args.index("--") if "--" in args else len(args)
    flags = [a for a in args[:end] if _VERBOSITY.match(a)]
    rest = [a for a in args[:end] if not _VERBOSITY.match(a)]
    return flags + rest + args[end:]


class FgnavGroup(click.Group):
    """A group that turns expected errors into one line on stderr and a non-zero exit code."""

    def parse_args(self, ctx: click.Context, args: list[str]) -> list[str]:
        """Parse the root's arguments, with -q/-v hoisted from after the subcommand."""
        if ctx.parent is None:
            args = hoist_verbosity(list(args))
        return super().parse_args(ctx, args)

    def invoke(self, ctx: click.Context) -> Any:
        """Run the command; map expected errors to one line and an exit code."""
        try:
            return super().invoke(ctx)
        except FgnavError as err:
            _fail(str(err), 2)
        except FileExistsError as err:
            _fail(f"{err.filename or err}: exists; pass --overwrite to replace it", 2)
        except (OSError, MemoryError) as err:
            _fail(
                f"{getattr(err, 'filename', '') or ''}{': ' if getattr(err, 'filename', None) else ''}"
                f"{err.strerror if isinstance(err, OSError) and err.strerror else err}",
                1,
            )
        except KeyboardInterrupt:
            _fail("interrupted", 130)


def _terminated(signum: int, frame: object) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


def _fail(msg: str, code: int) -> None:
    click.echo(f"fgnav: error: {msg}", err=True)
    sys.exit(code)


class RepeatedInfoFilter(logging.Filter):
    """Drop an INFO (or DEBUG) record whose logger and text were already shown; warnings always pass."""

    def __init__(self) -> None:
        super().__init__()
        self._seen: set[tuple[str, str]] = set()

    def filter(self, record: logging.LogRecord) -> bool:
        """Whether to show ``record``."""
        if record.levelno >= logging.WARNING:
            return True
        key = (record.name, record.getMessage())
        if key in self._seen:
            return False
        self._seen.add(key)
        return True


@click.group(cls=FgnavGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="fgnav")
@click.option("-v", "--verbose", count=True, help="More log output (-vv for debug).")
@click.option("-q", "--quiet", is_flag=True, help="Only warnings and errors.")
@click.pass_context
def cli(ctx: click.Context, verbose: int, quiet: bool) -> None:
    """fgnav: factor-graph post-processing of UAV flights (IMU, GNSS, laser, radar).

    -q/-v work before or after the command. On a terminal long steps show a progress bar;
    otherwise they log plain lines.
    """
    from fgnav import progress

    # SIGTERM (kill, a scheduler's timeout) unwinds like Ctrl-C, so no temporary output is left behind
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _terminated)
    level = logging.WARNING if quiet else (logging.DEBUG if verbose > 1 else logging.INFO)
    fmt = "%(levelname)s %(name)s: %(message)s"
    if not quiet and sys.stderr.isatty():
        backend = progress.RichBackend()
        handler = progress.log_handler()
        handler.setFormatter(logging.Formatter(fmt))
        logging.basicConfig(level=level, handlers=[handler], force=True)
        previous = progress.set_backend(backend)

        def _restore() -> None:
            backend.stop()
            progress.set_backend(previous)

        ctx.call_on_close(_restore)
    else:
        logging.basicConfig(level=level, format=fmt, stream=sys.stderr, force=True)
    if verbose < 2:
        # gtsam/matplotlib/dask chatter is not useful at INFO
        for name in ("matplotlib", "distributed", "asyncio", "tornado"):
            logging.getLogger(name).setLevel(logging.WARNING)
        # a solve re-runs its alignment for each noise-estimation solve, the passes and the checks:
        # the same INFO line eight times on the ArduCopter log. Each distinct one is shown once
        for h in logging.getLogger().handlers:
            h.addFilter(RepeatedInfoFilter())


for _mod, _attr in _COMMANDS:
    cli.add_command(getattr(importlib.import_module(_mod), _attr))


def main() -> None:
    """Console-script entry point."""
    cli()


if __name__ == "__main__":
    main()
