"""Write ``docs/cli.md``, the command reference, from the command line itself.

``python tools/cli_docs.py`` regenerates the page; ``python tools/cli_docs.py --check``
exits 1 (and says so) when the page on disk differs from what the CLI gives now;
``--out FILE`` writes elsewhere, ``-`` to standard output. tests/test_cli_docs.py runs the
same comparison, so a changed option, help text or panel fails the suite until the page is
regenerated.

The page is built by walking the Click command that Typer makes of ``drillscope.cli.app``
(``typer.main.get_command``), with nothing but Click's public attributes (names, defaults,
``required``, ``hidden``, ``help``, ``get_help_record``) and Typer's ``rich_help_panel``:

* every visible command, in the order ``drillscope --help`` lists them, grouped by the
  command's rich help panel when commands set one;
* the commands of a sub-group (a Typer app added with ``add_typer``) after the group;
* a hidden command named ``A-B`` where ``A`` is a command is the sub-command ``drillscope A B``
  (``drillscope.cli.main`` dispatches ``simulate sweep`` to ``simulate-sweep`` so);
  other hidden commands and hidden options (old spellings) are left out, as ``--help`` does;
* each command's whole help text, its usage line, then its arguments and options in one
  table per rich help panel: the panels in the order of their first parameter, options
  without a panel under "Options", arguments without one under "Arguments", as
  ``--help`` shows them.

Nothing depends on the terminal (no rich rendering, no width), so the page is the same on
every machine for the same code.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "cli.md"
PROG = "drillscope"

HEADER = """\
# Command reference

Generated from the command line by `python tools/cli_docs.py`: do not edit this page by
hand; change the help in `drillscope/cli/` and run the script again
(`tests/test_cli_docs.py` fails while the two differ). What the commands write, worked
examples and the environment variables are in [usage.md](usage.md).

Every command takes `--help`. Bad input ends in one sentence naming the file, the place and
the fix, with exit code 2; an internal error exits 1 (`DRILLSCOPE_DEBUG=1` shows the
traceback).
"""


def _unwrap(value: Any) -> Any:
    """Typer's ``DefaultPlaceholder`` (a setting left at its default) as its value."""
    return getattr(value, "value", value) if type(value).__name__ == "DefaultPlaceholder" else value


def _panel(obj: Any) -> str | None:
    panel = _unwrap(getattr(obj, "rich_help_panel", None))
    return str(panel) if panel else None


def _escape(text: str, in_table: bool = False) -> str:
    """Markdown text: backslash, ``<``, ``>`` and ``*`` escaped outside code spans (a help
    text's ``<log stem>`` would be read as an HTML tag), ``|`` everywhere in a table cell,
    lines joined."""
    parts = text.replace("\r", "").replace("\n", " ").split("`")
    for i in range(0, len(parts), 2):  # outside code spans
        parts[i] = re.sub(r"([\\<>*])", r"\\\1", parts[i])
    out = "`".join(parts) if len(parts) % 2 else "`".join(parts[:-1]) + "\\`" + parts[-1]  # an odd backtick
    return out.replace("|", "\\|") if in_table else out


def _paragraphs(text: str | None) -> list[str]:
    """A help text as Markdown paragraphs: Click's ``\\b`` paragraphs kept line by line, the
    others joined into one line each."""
    if not text:
        return []
    out = []
    for block in re.split(r"\n\s*\n", text.strip()):
        lines = [line.rstrip() for line in block.splitlines()]
        if lines and lines[0].strip() == "\b":
            out.append("```text\n" + "\n".join(lines[1:]) + "\n```")
        else:
            out.append(_escape(" ".join(line.strip() for line in lines)))
    return out


def _is_argument(param: Any) -> bool:
    return getattr(param, "param_type_name", "") == "argument"


def _argument_name(param: Any) -> str:
    name = param.metavar or (param.name or "").upper()
    if param.nargs == -1 and "..." not in name:
        name += "..."
    if not param.required and not name.startswith("["):
        name = f"[{name}]"
    return name


def _value(param: Any, ctx: Any) -> tuple[str, bool]:
    """The placeholder of the value an option takes as ``--help`` shows it (``<path>``), and
    whether it may be given more than once."""
    if getattr(param, "is_flag", False) or getattr(param, "count", False):
        return "", False
    try:
        record = param.get_help_record(ctx)
    except Exception:  # noqa: BLE001 (a Click or Typer that renders differently: the metavar alone)
        record = None
    shown = record[0] if record else ""
    names = [*param.opts, *param.secondary_opts]
    end = max((shown.rfind(n) + len(n) for n in names if n in shown), default=0)
    rest = shown[end:].strip()
    if _is_argument(param):  # the record starts with the argument's name
        rest = shown.split(" ", 1)[1].strip() if " " in shown else ""
    repeat = bool(getattr(param, "multiple", False)) and not _is_argument(param)
    inner = re.fullmatch(r"<\s*(?:list|tuple|List|Tuple)\[\s*([^\]]+?)\s*\]\s*>", rest)
    if inner:  # Typer shows a repeatable option's type as <list[str]> (an argument's LOG... too)
        rest, repeat = f"<{inner.group(1).lower()}>", not _is_argument(param)
    elif re.fullmatch(r"<[^<>]+>", rest):
        rest = rest.lower()
    if param.metavar and not _is_argument(param):
        rest = param.metavar
    return rest, repeat


def _default(param: Any) -> str:
    if param.required:
        return "required"
    show = getattr(param, "show_default", True)
    if isinstance(show, str):  # Click's show_default="text"
        return _escape(show, in_table=True)
    default = _unwrap(param.default)
    if getattr(param, "is_flag", False):
        if param.secondary_opts:  # --report/--no-report: the one that is on
            return f"`{param.opts[0] if default else param.secondary_opts[0]}`"
        return "on" if default else ""
    if show is False or default is None or default == () or default == [] or callable(default):
        return ""
    if isinstance(default, (list, tuple)):
        return ", ".join(f"`{_plain(x)}`" for x in default)
    return f"`{_plain(default)}`"


def _plain(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    return str(getattr(value, "value", value))  # an Enum's value


def _row(param: Any, ctx: Any) -> str:
    value, repeat = _value(param, ctx)
    if _is_argument(param):
        names = f"`{_argument_name(param)}`"
    else:
        names = ", ".join(f"`{n}`" for n in sorted(param.opts, key=lambda n: (n.startswith("--"), n)))
        if param.secondary_opts:
            names += " / " + ", ".join(f"`{n}`" for n in param.secondary_opts)
        if value:
            names += f" `{value}`"
    notes = []
    if repeat and "repeatable" not in (param.help or "").lower():
        notes.append("repeatable")
    envvar = getattr(param, "envvar", None)
    if envvar:
        notes.append("environment: " + ", ".join(f"`{e}`" for e in ([envvar] if isinstance(envvar, str) else envvar)))
    if getattr(param, "deprecated", False):
        notes.append("deprecated")
    text = _escape((param.help or "").strip(), in_table=True)
    if notes:
        text = f"{text} ({'; '.join(notes)})" if text else "; ".join(notes)
    return f"| {names.replace('|', chr(92) + '|')} | {_default(param)} | {text} |"


def _tables(command: Any, ctx: Any) -> list[str]:
    """The command's parameters, one table per help panel, as ``--help`` groups them."""
    panels: dict[str, list[Any]] = {}
    for param in command.params:
        if getattr(param, "hidden", False):
            continue
        default = "Arguments" if _is_argument(param) else "Options"
        panels.setdefault(_panel(param) or default, []).append(param)
    order = [p for p in ("Arguments", "Options") if p in panels] + [p for p in panels if p not in ("Arguments",
                                                                                                   "Options")]
    out = []
    for name in order:
        head = "argument" if all(_is_argument(p) for p in panels[name]) else "option"
        out += [f"**{_escape(name)}**", "", f"| {head} | default | description |", "|---|---|---|"]
        out += [_row(param, ctx) for param in panels[name]]
        out.append("")
    return out


def _usage(command: Any, path: str) -> str:
    pieces = [path]
    if any(not _is_argument(p) and not getattr(p, "hidden", False) for p in command.params):
        pieces.append(getattr(command, "options_metavar", None) or "[OPTIONS]")
    if hasattr(command, "list_commands"):
        pieces.append("COMMAND [ARGS]...")
    pieces += [_argument_name(p) for p in command.params if _is_argument(p) and not getattr(p, "hidden", False)]
    return " ".join(pieces)


def _anchor(title: str) -> str:
    """GitHub's anchor of a heading."""
    return re.sub(r"[^\w\- ]", "", title.lower()).replace(" ", "-")


def _group(app: Any = None) -> Any:
    """The Click group of a Typer app (default ``drillscope.cli.app``)."""
    import typer

    if app is None:
        from drillscope.cli import app
    return typer.main.get_command(app)


def commands(group: Any, prefix: str = PROG) -> list[tuple[str, Any, str | None]]:
    """The documented commands of ``group``: (full name, Click command, command panel), in
    the order ``--help`` lists them, each sub-command right after its parent (the commands of
    a sub-group, a Typer app added with ``add_typer``, likewise)."""
    ctx = group.context_class(group, info_name=prefix.rsplit(" ", 1)[-1])
    names = list(group.list_commands(ctx))
    found = {name: group.get_command(ctx, name) for name in names}
    visible = [n for n in names if not found[n].hidden]
    sub: dict[str, list[str]] = {}  # hidden "A-B" -> parent "A"
    for name in names:
        if found[name].hidden:
            parent = next((v for v in sorted(visible, key=len, reverse=True) if name.startswith(v + "-")), None)
            if parent:
                sub.setdefault(parent, []).append(name)
    out = []
    for name in visible:
        full = f"{prefix} {name}"
        out.append((full, found[name], _panel(found[name])))
        if hasattr(found[name], "list_commands"):  # a sub-group
            out += [(f, c, _panel(found[name])) for f, c, _ in commands(found[name], full)]
        for child in sub.get(name, []):
            out.append((f"{full} {child[len(name) + 1:]}", found[child], _panel(found[name])))
    return out


def render(app: Any = None) -> str:
    """The whole page, from the CLI as it is now (``app``: another Typer app, for tests)."""
    group = _group(app)
    ctx = group.context_class(group, info_name=PROG)
    listed = commands(group)
    lines = [HEADER, f"## {PROG}", "", "```text", _usage(group, PROG), "```", ""]
    lines += [p + "\n" for p in _paragraphs(group.help)]
    lines += _tables(group, ctx)
    panels: dict[str, list[tuple[str, Any]]] = {}
    for full, command, panel in listed:
        panels.setdefault(panel or "Commands", []).append((full, command))
    for panel, members in panels.items():
        lines += [f"**{_escape(panel)}**", "", "| command | what it does |", "|---|---|"]
        for full, command in members:
            summary = command.get_short_help_str(limit=10_000) if hasattr(command, "get_short_help_str") else ""
            lines.append(f"| [`{full}`](#{_anchor(full)}) | {_escape(summary, in_table=True)} |")
        lines.append("")
    for full, command, _ in listed:
        sub = command.context_class(command, info_name=full.rsplit(" ", 1)[1], parent=ctx)
        lines += [f"## {full}", "", "```text", _usage(command, full), "```", ""]
        if getattr(command, "deprecated", False):
            lines += ["Deprecated.", ""]
        lines += [p + "\n" for p in _paragraphs(command.help)]
        lines += [p + "\n" for p in _paragraphs(getattr(command, "epilog", None))]
        lines += _tables(command, sub)
    return "\n".join(lines).rstrip("\n") + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(PAGE), help="file to write (default docs/cli.md; - for standard output)")
    parser.add_argument("--check", action="store_true", help="write nothing; exit 1 when the page is out of date")
    args = parser.parse_args(argv)
    text = render()
    if args.check:
        target = Path(args.out)
        current = target.read_text(encoding="utf-8") if target.exists() else ""
        if current != text:
            print(f"{target}: out of date with the CLI; run python tools/cli_docs.py", file=sys.stderr)
            return 1
        print(f"{target}: up to date")
        return 0
    if args.out == "-":
        sys.stdout.write(text)
    else:
        Path(args.out).write_text(text, encoding="utf-8")
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
