"""Golden vectors: committed files pass, and every kind of damage is caught and named."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from golden import commands
from golden.cases import load_cases
from golden.compare import EXACT, Tolerance, compare_array
from hil import protocol as p
from tests.command_line import tauhil

GOLDEN = commands.GOLDEN_DIR
SIZE_LIMIT_BYTES = 5 * 1024 * 1024


@pytest.fixture
def golden_copy(tmp_path: Path) -> Path:
    shutil.copy(GOLDEN / "cases.toml", tmp_path / "cases.toml")
    shutil.copytree(GOLDEN / "data", tmp_path / "data")
    return tmp_path


def check(root: Path, *names: str) -> tuple[int, str]:
    import io

    out = io.StringIO()
    status = commands.check(root / "cases.toml", root / "data", list(names) or None, out=out)
    return status, out.getvalue()


def flip_last_byte(path: Path) -> None:
    data = bytearray(path.read_bytes())
    data[-1] ^= 0x40
    path.write_bytes(bytes(data))


def test_committed_golden_files_pass():
    result = tauhil("golden", "check")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "all 22 cases passed against reference" in result.stdout


def test_changed_expected_byte_fails_naming_case_and_array(golden_copy):
    flip_last_byte(golden_copy / "data" / "lateral" / "theta.npy")
    result = tauhil("golden", "check", "--golden-dir", str(golden_copy))
    assert result.returncode == 1
    assert "FAIL lateral" in result.stdout
    assert "theta: 1 of 15 elements differ" in result.stdout
    assert "tauhil golden generate --case lateral --force" in result.stdout
    assert "1 of 22 cases failed" in result.stdout


def test_changed_input_frame_is_reported_by_file(golden_copy):
    flip_last_byte(golden_copy / "data" / "stride32" / "frames.npy")
    status, out = check(golden_copy, "stride32")
    assert status == 1
    assert "frames.npy differs from the one meta.json recorded" in out


def test_missing_and_corrupt_files_are_named(golden_copy):
    (golden_copy / "data" / "fps25" / "tau_s.npy").unlink()
    (golden_copy / "data" / "checker" / "cond.npy").write_bytes(b"not an npy file")
    status, out = check(golden_copy, "fps25", "checker")
    assert status == 1
    assert f"missing golden file {golden_copy / 'data' / 'fps25' / 'tau_s.npy'}" in out
    assert f"corrupt golden file {golden_copy / 'data' / 'checker' / 'cond.npy'}" in out


def test_unknown_format_version_fails(golden_copy):
    meta_path = golden_copy / "data" / "constant" / "meta.json"
    meta = json.loads(meta_path.read_text())
    meta["format_version"] = 99
    meta_path.write_text(json.dumps(meta))
    status, out = check(golden_copy, "constant")
    assert status == 1 and "unknown golden format_version 99" in out


def test_generate_refuses_to_overwrite_without_force(golden_copy):
    result = tauhil("golden", "generate", "--case", "thesis_default", "--golden-dir", str(golden_copy))
    assert result.returncode == 1
    assert "pass --force" in result.stdout
    frames_before = (golden_copy / "data" / "thesis_default" / "frames.npy").read_bytes()
    forced = tauhil("golden", "generate", "--case", "thesis_default", "--force", "--golden-dir", str(golden_copy))
    assert forced.returncode == 0, forced.stdout + forced.stderr
    assert "recomputed outputs" in forced.stdout
    assert (golden_copy / "data" / "thesis_default" / "frames.npy").read_bytes() == frames_before  # frozen
    assert check(golden_copy, "thesis_default")[0] == 0


def test_generate_renders_a_new_case(golden_copy):
    with (golden_copy / "cases.toml").open("a") as handle:
        handle.write('\n[[case]]\nname = "extra"\nseed = 99\npattern = "sine"\nn_frames = 3\n')
    status = commands.generate(golden_copy / "cases.toml", golden_copy / "data", ["extra"])
    assert status == 0
    frames = np.load(golden_copy / "data" / "extra" / "frames.npy", allow_pickle=False)
    assert frames.shape == (3, 160, 160) and frames.dtype == np.uint8
    meta = json.loads((golden_copy / "data" / "extra" / "meta.json").read_text())
    assert {"tauhil_version", "numpy_version", "git_commit", "date", "format_version"} <= set(meta)
    assert check(golden_copy, "extra")[0] == 0


def test_unknown_case_and_bad_device_are_one_line_errors():
    for args in (["golden", "check", "--case", "nope"], ["golden", "check", "--against", "gopher://x"]):
        result = tauhil(*args)
        assert result.returncode == 2
        assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr


def test_case_list_covers_what_devices_must_match():
    cases = {c.name: c for c in load_cases(GOLDEN / "cases.toml")}
    assert {1, 2, 4, 8, 16, 32} <= {c.stride for c in cases.values()}
    assert any(c.fps == 25 for c in cases.values())
    assert any(c.velocity_m_s[0] != 0 for c in cases.values())
    assert any(c.pattern == "checker" for c in cases.values())
    assert any(c.refine > 0 for c in cases.values())
    turning = [c for c in cases.values() if c.imu]
    assert {c.scheme for c in turning} == {"thesis", "centered"} and {c.refine > 0 for c in turning} == {True, False}
    assert all(c.tilt_deg > 0 and any(c.body_rate_rad_s) for c in turning)
    assert not np.load(GOLDEN / "data" / "constant" / "valid.npy").any()
    max_contrast = np.load(GOLDEN / "data" / "max_contrast" / "frames.npy")
    assert set(np.unique(max_contrast)) == {0, 255}
    exposed = [(c.exposure_s > 0, c.row_time_s > 0, c.refine > 0) for c in cases.values() if c.exposed]
    assert {(True, False, False), (False, True, False), (True, True, True)} <= set(exposed)


def test_the_refined_estimator_reads_the_hm01b0s_blurred_rolling_frames_within_a_millisecond():
    """Analytic truth against the reference's estimates on frames exposed for 4 ms and read
    row by row over 10 ms: the refinement passes reach the truth at the frames' stamps."""
    case = GOLDEN / "data" / "hm01b0_refine"
    tau, truth = np.load(case / "tau_s.npy"), np.load(case / "truth_tau_s.npy")
    assert np.max(np.abs(tau - truth)) <= 1e-3


def test_golden_set_fits_the_size_budget():
    total = sum(p.stat().st_size for p in (GOLDEN / "data").rglob("*") if p.is_file())
    assert total <= SIZE_LIMIT_BYTES


def test_comparison_reports_counts_and_errors():
    expected = np.array([1.0, 2.0, np.inf, np.nan])
    assert compare_array("x", expected.copy(), expected, Tolerance(1e-9, 0.0, "")) is None
    mismatch = compare_array("x", np.array([1.0, 2.5, np.inf, 0.0]), expected, Tolerance(1e-9, 0.0, ""))
    assert (mismatch.n_bad, mismatch.n_total, mismatch.max_abs_err, mismatch.first_index) == (2, 4, 0.5, (1,))
    ints = compare_array("n", np.array([3, 4]), np.array([3, 5]), EXACT)
    assert ints.n_bad == 1 and ints.max_abs_err == 1.0


def test_a_changed_imu_input_is_caught(golden_copy):
    normal = golden_copy / "data" / "tilted_rotating" / "normal.npy"
    flip_last_byte(normal)
    status, out = check(golden_copy, "tilted_rotating")
    assert status == 1 and "normal.npy differs from the one meta.json recorded" in out


def test_a_device_without_the_imu_skips_the_turning_cases():
    from golden.device_backend import DeviceBackend

    cases = {c.name: c for c in load_cases(GOLDEN / "cases.toml")}
    backend = DeviceBackend("emulator://")
    try:
        backend.capabilities &= ~p.Capability.IMU
        assert "capability bits 7, 8" in backend.cannot_run(cases["tilted_rotating"])
        assert backend.cannot_run(cases["lateral"]) is None
        backend.capabilities |= p.Capability.IMU
        assert backend.cannot_run(cases["tilted_rotating"]) is None
    finally:
        backend.close()
