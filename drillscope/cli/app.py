"""The command-line application and what its commands share: the one-sentence error line and
exit codes, progress bars, serving a recording."""

from __future__ import annotations

import os
from functools import wraps
from pathlib import Path
from typing import Any, Callable, Optional

import typer
import typer.core

from .. import __version__
from ..errors import DrillscopeError

app = typer.Typer(
    name="drillscope",
    help="What the bit was doing, from surface drilling data.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # help text is plain: "[rad/s]", "drillscope[dask]" shown as written
)


class PanelledCommand(typer.core.TyperCommand):
    """A command whose plain help (rich markup is off, module ``app``) groups its options
    under their ``rich_help_panel`` headings, in the order they first appear; options
    without one stay under "Options"."""

    def format_options(self, ctx: Any, formatter: Any) -> None:
        args: list[tuple[str, str]] = []
        panels: dict[str, list[tuple[str, str]]] = {}
        for param in self.get_params(ctx):
            record = param.get_help_record(ctx)
            if record is None:
                continue
            if param.param_type_name == "argument":
                args.append(record)
            else:
                panels.setdefault(getattr(param, "rich_help_panel", None) or "Options", []).append(record)
        if args:
            with formatter.section("Arguments"):
                formatter.write_dl(args)
        for name, rows in panels.items():
            with formatter.section(name):
                formatter.write_dl(rows)


def _fail(message: str, code: int) -> None:
    typer.echo(f"drillscope: error: {_shown(message)}", err=True)
    raise typer.Exit(code)


def _shown(text: object) -> str:
    """Text from a file, or a file name, for the console: unprintable characters (an escape
    sequence or a newline in a name) written as Python escapes, everything else as is."""
    s = str(text)
    return s if s.isprintable() else "".join(
        c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in s)


def _console(stderr: bool = False):  # type: ignore[no-untyped-def]
    """The rich console for tables: no markup (a file named "[/bold]x.csv" prints as it is
    named), and no wrapping at 80 columns when the output is not a terminal."""
    from rich.console import Console

    plain = {"stderr": stderr, "markup": False, "highlight": False, "emoji": False}
    console = Console(**plain)
    return console if console.is_terminal else Console(**plain, width=1 << 16, soft_wrap=True)


def _guarded(func: Callable[..., Any]) -> Callable[..., Any]:
    @wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except DrillscopeError as exc:
            _fail(str(exc), 2)
        except typer.Exit:
            raise
        except Exception as exc:  # internal error: exit 1, traceback on request
            if os.environ.get("DRILLSCOPE_DEBUG"):
                raise
            _fail(f"internal error: {type(exc).__name__}: {exc} (set DRILLSCOPE_DEBUG=1 for the traceback)", 1)

    return wrapper


def _version(value: bool) -> None:
    if value:
        typer.echo(f"drillscope {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Optional[bool] = typer.Option(None, "--version", callback=_version, is_eager=True,
                                           help="Print the version."),
) -> None:
    """What the bit was doing, from surface drilling data."""


def _channel_spec(mapping: Optional[list[str]], channel_map: Optional[Path]) -> dict[str, Any] | None:
    from ..io.mnemonics import load_channel_map, parse_map_option

    spec = load_channel_map(channel_map) if channel_map else {}
    spec.update(parse_map_option(mapping or []))
    return spec or None


def _serve(send: Callable[[Any], None], name: str, url: Optional[str], bind: Optional[str]) -> None:
    """Serve a recording over gRPC on ``bind`` (default loopback) until interrupted (Ctrl-C)."""
    from ..viewer import close_stream, keep_serving, open_stream

    rec, sentence = open_stream("serve", application_id="drillscope", recording_name=name, save_path=None, url=url,
                                bind=bind)
    try:
        send(rec)
        typer.echo(f"{sentence} (Ctrl-C stops serving)")
        keep_serving(rec)
    except KeyboardInterrupt:
        pass
    finally:
        close_stream(rec, "serve")


def _progress(hidden: bool, count: int):  # type: ignore[no-untyped-def]
    """A rich progress bar on standard error (hidden for --quiet, --json and non-terminals)."""
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    console = Console(stderr=True)
    return Progress(TextColumn("{task.description}"), BarColumn(), TimeElapsedColumn(), console=console,
                    disable=hidden or not console.is_terminal, transient=True)
