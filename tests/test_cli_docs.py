"""docs/cli.md is the command line's own help (tools/cli_docs.py), and README.md stays one page:
at most 100 lines and 1,000 words, the two Quick start commands as they are, one table row per
command."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Optional

import typer
from conftest import load_tool

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
#: The README's Quick start, exactly: .ci/run runs these two on a fresh machine.
QUICK_START = [
    "python3 -m pip install . && drillscope analyze sample_logs/stick_slip.mcap --force",
    'python3 -m pip install ".[test]" && python3 -m pytest',
]


cli_docs = load_tool("cli_docs")


def _section(text: str, heading: str) -> str:
    """The text under ``heading`` (a level-2 heading) up to the next one."""
    start = text.index(f"\n## {heading}\n")
    end = text.find("\n## ", start + 1)
    return text[start:] if end < 0 else text[start:end]


def test_docs_cli_md_is_what_the_cli_says():
    page = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")
    assert page == cli_docs.render(), "docs/cli.md is out of date with the CLI: run python tools/cli_docs.py"


def test_every_command_and_visible_option_is_documented_in_its_own_section():
    page = cli_docs.render()
    listed = cli_docs.commands(cli_docs._group())
    names = [full for full, _, _ in listed]
    assert "drillscope analyze" in names and "drillscope simulate sweep" in names  # a sub-command dispatched by main
    assert "drillscope simulate-sweep" not in names  # the hidden spelling
    for full, command, _ in listed:
        section = _section(page, full)
        for param in command.params:
            if param.param_type_name != "option":
                continue
            for opt in [*param.opts, *param.secondary_opts]:
                assert (f"`{opt}`" in section) != param.hidden, (full, opt)
    assert "`--format`" not in _section(page, "drillscope analyze")  # the hidden old spelling of --table-format


def test_the_generator_groups_options_by_rich_help_panel_and_is_independent_of_the_terminal(monkeypatch):
    """What the lead developer's panels will look like: options under their panel, in the order
    of their first option, those without one under Options first; a hidden option left out."""
    app = typer.Typer(name="drillscope", add_completion=False, rich_markup_mode=None)

    @app.command()
    def run(
        log: Path = typer.Argument(..., metavar="LOG", help="A log."),
        out: Optional[Path] = typer.Option(None, "--out", "-o", help="Output folder <stem>."),
        policy: str = typer.Option("strict", "--policy", rich_help_panel="Input", help="strict | lenient."),
        window: float = typer.Option(30.0, "--window", rich_help_panel="Detection", help="Window [s]."),
        mapping: Optional[list[str]] = typer.Option(None, "--map", rich_help_panel="Input", help="ROLE=COLUMN."),
        report: bool = typer.Option(True, "--report/--no-report", rich_help_panel="Outputs", help="Report."),
        old: Optional[str] = typer.Option(None, "--old", hidden=True),
    ) -> None:
        """Run it.

        Second paragraph."""

    @app.command("run-more", hidden=True)
    def run_more(spec: Path = typer.Argument(..., metavar="SPEC.toml")) -> None:
        """More of it."""

    @app.command(rich_help_panel="Model")
    def design() -> None:
        """Design it."""

    fleet = typer.Typer(help="Many logs.")

    @fleet.command("run")
    def fleet_run(jobs: int = typer.Option(2, "--jobs", help="Workers.")) -> None:
        """Run many."""

    app.add_typer(fleet, name="fleet")

    page = cli_docs.render(app)
    monkeypatch.setenv("COLUMNS", "40")
    assert cli_docs.render(app) == page
    section = _section(page, "drillscope run")
    panels = re.findall(r"^\*\*(.+)\*\*$", section, flags=re.M)
    assert panels == ["Arguments", "Options", "Input", "Detection", "Outputs"]
    inputs = section.split("**Input**")[1].split("**Detection**")[0]
    assert "`--policy` `<str>` | `strict` | strict \\| lenient." in inputs and "`--map` `<str>`" in inputs
    assert "`--window` `<float>` | `30` |" in section.split("**Detection**")[1]
    assert "`--report` / `--no-report` | `--report` |" in section.split("**Outputs**")[1]
    assert "`-o`, `--out` `<path>` |  | Output folder \\<stem\\>." in section
    assert "--old" not in page
    assert "drillscope run [OPTIONS] LOG" in section and "Second paragraph." in section
    assert "## drillscope run more\n" in page and "drillscope run more SPEC.toml" in page
    assert "**Model**" in page.split("## drillscope run\n")[0]  # the command panels in the index
    assert "## drillscope fleet\n" in page and "drillscope fleet COMMAND [ARGS]..." in page  # a sub-app
    assert "`--jobs` `<int>` | `2` | Workers." in _section(page, "drillscope fleet run")


def test_the_readme_fits_on_a_page():
    text = README.read_text(encoding="utf-8")
    lines, words = len(text.splitlines()), len(text.split())
    assert lines <= 100, f"README.md has {lines} lines; at most 100 (the rest belongs in docs/)"
    assert words <= 1000, f"README.md has {words} words; at most 1000 (the rest belongs in docs/)"


def test_the_readme_quick_start_has_exactly_the_two_commands():
    quick = _section(README.read_text(encoding="utf-8"), "Quick start")
    blocks = re.findall(r"```[a-z]*\n(.*?)```", quick, flags=re.S)
    assert len(blocks) == 1, "the Quick start has one code block"
    commands = [line.strip() for line in blocks[0].splitlines() if line.strip()]
    assert commands == QUICK_START


def test_the_readme_command_table_has_one_row_per_command():
    table = _section(README.read_text(encoding="utf-8"), "Commands")
    rows = [line for line in table.splitlines() if line.startswith("| `drillscope ")]
    named = []
    for row in rows:
        words = row.split("`")[1].split()[1:]
        named.append(" ".join(w for w in words[: next((i for i, w in enumerate(words)
                                                        if not re.fullmatch(r"[a-z][a-z-]*", w)), len(words))]))
    cli = [full.split(" ", 1)[1] for full, _, _ in cli_docs.commands(cli_docs._group())]
    assert sorted(named) == sorted(cli), "README.md's command table and the CLI's commands differ"
