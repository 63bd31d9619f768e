"""The broken-file corpus check shared by the field-format readers' tests (WITSML, LAS,
DLIS): one sentence naming the file under strict, the CLI's one-line error, and under
lenient either the repaired log or the same refusal."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import assert_cli_error, assert_one_sentence

from drillscope.cli import main
from drillscope.errors import FormatError
from drillscope.io.formats import reader_for


def check_broken(path: Path, fragment: str, capsys: pytest.CaptureFixture[str],
                 lenient: tuple[int, str] | None = None) -> None:
    """``path`` fails with a message holding ``fragment``; under policy lenient it reads
    into ``lenient[0]`` rows with a warning holding ``lenient[1]``, or (``None``) fails too."""
    with pytest.raises(FormatError) as info:
        reader_for(path).read(path)
    assert fragment in str(info.value)
    assert_one_sentence(str(info.value), path)
    assert main(["inspect", str(path)]) == 2
    assert_cli_error(capsys.readouterr().err, path)
    if lenient is None:
        with pytest.raises(FormatError):
            reader_for(path).read(path, policy="lenient")
        return
    log = reader_for(path).read(path, policy="lenient")
    rows, warning = lenient
    assert len(log) == rows and any(warning in w for w in log.warnings), log.warnings
