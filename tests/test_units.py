"""FMU archives are extracted safely: nothing is written outside the temporary folder."""
import stat
import zipfile

import pytest

from orchestrator.errors import NetworkError
from orchestrator.units import FmuCache


def hostile(path, name, data=b"x", symlink=False):
    with zipfile.ZipFile(path, "w") as z:
        info = zipfile.ZipInfo(name)
        if symlink:
            info.external_attr = (stat.S_IFLNK | 0o777) << 16
        z.writestr(info, data)
    return path


@pytest.mark.parametrize("member,symlink,message", [
    ("../evil.txt", False, "outside the extraction folder"),
    ("resources/../../evil.txt", False, "outside the extraction folder"),
    ("/tmp/evil_abs.txt", False, "outside the extraction folder"),
    ("resources/link", True, "symbolic link"),
])
def test_hostile_member_is_refused_and_nothing_is_written(tmp_path, member, symlink, message):
    fmu = hostile(tmp_path / "bad.fmu", member, b"/etc/passwd" if symlink else b"x", symlink)
    cache = FmuCache()
    before = set(tmp_path.parent.rglob("evil*"))
    try:
        with pytest.raises(NetworkError, match=message):
            cache.unzip_dir(fmu)
        assert set(tmp_path.parent.rglob("evil*")) == before
        assert not list(cache.root.rglob("evil*"))
    finally:
        cache.close()
    assert not cache.root.exists()


def test_not_a_zip_is_refused(tmp_path):
    bad = tmp_path / "junk.fmu"
    bad.write_bytes(b"not a zip")
    cache = FmuCache()
    try:
        with pytest.raises(NetworkError, match="not a zip archive"):
            cache.unzip_dir(bad)
    finally:
        cache.close()
