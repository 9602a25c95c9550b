"""The tauhil command as a user runs it: help, bad input, and the accuracy table."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.command_line import assert_one_line_error, tauhil

ACCURACY_TIMEOUT_S = 600  # the accuracy table flies three approaches per estimator: minutes on a shared machine


@pytest.mark.parametrize("args", [[], ["accuracy"], ["fly"], ["emulate"], ["learn"], ["evaluate"], ["study"],
                                  ["results"], ["golden"], ["golden", "generate"], ["golden", "check"]])
def test_help_explains_each_command(args):
    result = tauhil(*args, "--help")
    assert result.returncode == 0
    assert "usage: tauhil" in result.stdout
    assert len(result.stdout.splitlines()) > 5


@pytest.mark.parametrize("args, phrase", [
    (["accuracy", "--fps", "0"], "positive integer"),
    (["accuracy", "--fps", "abc"], "positive integer"),
    (["accuracy", "--estimator", "magic"], "invalid choice"),
    (["fly-to-the-moon"], "invalid choice"),
    (["golden", "check", "--golden-dir", "/nonexistent"], "has no cases.toml"),
])
def test_bad_input_is_one_line_and_nonzero(args, phrase):
    assert_one_line_error(tauhil(*args), phrase)


def test_accuracy_prints_table_and_bars(tmp_path):
    result = tauhil("accuracy", "--fps", "100", "--estimator", "thesis", "refine3", "--quiet",
                    "--out", str(tmp_path), timeout=ACCURACY_TIMEOUT_S)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0].startswith("| FPS | estimator | max abs tau err [s]")
    rows = [line for line in lines if line.startswith("| 100 |")]
    assert [row.split("|")[2].strip() for row in rows] == ["thesis", "refine3"]
    assert "met    thesis at 100 FPS" in result.stdout
    for name in ("accuracy.csv", "accuracy.md", "accuracy.png"):
        assert (tmp_path / name).stat().st_size > 0


def test_reference_imports_its_public_names():
    code = "from reference import Camera, estimate, Ema, stride_cost; print(Camera().f_px)"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd="/")
    assert result.returncode == 0 and result.stdout.startswith("91.66")
