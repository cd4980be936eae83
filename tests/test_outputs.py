"""Output paths checked before a command works: a folder that is a file, a file that is a folder,
or either under a file, is one line naming the flag and the path; what can be made passes."""

import pytest

from miburi.errors import MiburiError
from miburi.utils.outputs import check_out_dir, check_out_file


def test_what_can_be_written_passes(tmp_path):
    assert check_out_dir(tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    assert check_out_dir(tmp_path) == tmp_path
    assert check_out_file(tmp_path / "new" / "r.json", "--json") == tmp_path / "new" / "r.json"
    assert check_out_file("/dev/null", "--json") is not None  # a device is written in place (utils.atomic)
    assert check_out_dir(None) is None and check_out_file(None) is None


def test_what_cannot_be_is_refused_naming_flag_and_path(tmp_path):
    (tmp_path / "afile").write_text("x")
    for call, path, said in [(check_out_dir, tmp_path / "afile", "is a file, not a folder"),
                             (check_out_dir, tmp_path / "afile" / "d", f"{tmp_path / 'afile'} is a file, not a folder"),
                             (check_out_file, tmp_path, "is a directory, not a file to write"),
                             (check_out_file, tmp_path / "afile" / "a" / "r.json", f"{tmp_path / 'afile'} is a file")]:
        with pytest.raises(MiburiError) as exc:
            call(path, "--out")
        assert str(exc.value).startswith(f"--out {path}: ") and said in str(exc.value)
