import os

import pytest

from modcal_pin.exceptions import ModcalError
from modcal_pin.files import refuse_overwriting_inputs, write_atomic


def test_atomic_write_replaces_and_keeps_ordinary_permissions(tmp_path):
    target = tmp_path / "out.txt"
    old = os.umask(0o022)
    try:
        write_atomic(target, "one")
        assert target.read_text() == "one" and (target.stat().st_mode & 0o777) == 0o644
        target.chmod(0o640)
        write_atomic(target, b"two")
        assert target.read_bytes() == b"two" and (target.stat().st_mode & 0o777) == 0o640
    finally:
        os.umask(old)
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"]  # no temporary left behind


def test_failures_leave_nothing_behind(tmp_path):
    with pytest.raises(ModcalError, match="does not exist"):
        write_atomic(tmp_path / "missing" / "out.txt", "x")
    with pytest.raises(TypeError):
        write_atomic(tmp_path / "out.txt", 42)
    assert list(tmp_path.iterdir()) == []


def test_unwritable_places_get_a_clear_error(tmp_path):
    with pytest.raises(ModcalError, match="it is a folder"):
        write_atomic(tmp_path, "x")
    if not os.path.isdir("/proc/self"):
        pytest.skip("needs Linux /proc, where nobody can create files")
    with pytest.raises(ModcalError, match="cannot write '/proc/modcal_out.txt'"):
        write_atomic("/proc/modcal_out.txt", "x")


def test_inputs_are_refused_as_outputs(tmp_path):
    source = tmp_path / "in.csv"
    source.write_text("x")
    with pytest.raises(ModcalError, match="also an input"):
        refuse_overwriting_inputs([tmp_path / "." / "in.csv"], [source])
    refuse_overwriting_inputs([tmp_path / "other.csv", None], [source, None])
