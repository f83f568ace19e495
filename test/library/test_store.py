"""The library directory: written, read back equal, and refused when damaged (naming the entry)."""

import re

import numpy as np
import pytest

from spejbl_gait_planner.library.store import (IndexWriter, LibraryFileError, read_entries,
                                               read_index, write_manifest)

from library_helpers import synthetic_entries, synthetic_spec


@pytest.fixture()
def written(tmp_path):
    spec = synthetic_spec()
    entries = synthetic_entries(spec, infeasible=("gait_vx0.10_vy+0.00_wz-0.20",))
    write_manifest(tmp_path, spec)
    writer = IndexWriter(tmp_path, [])
    for entry in entries:
        writer.write(entry)
    writer.close()
    return tmp_path, spec, entries


def test_entries_read_back_equal_to_what_was_written(written):
    directory, spec, entries = written
    back = {entry.row["name"]: entry for entry in read_entries(directory, spec.fingerprint)}
    assert set(back) == {entry.row["name"] for entry in entries}
    for entry in entries:
        again = back[entry.row["name"]]
        assert again.row["status"] == entry.row["status"]
        for key in ("vx", "vy", "wz", "cost"):
            if entry.row[key] != "":
                assert float(again.row[key]) == entry.row[key]  # floats exactly (repr)
        for key, value in entry.arrays.items():
            np.testing.assert_array_equal(again.arrays[key], value)
    assert not back["gait_vx0.10_vy+0.00_wz-0.20"].arrays  # infeasible without a file


def test_a_corrupt_entry_file_is_refused_naming_the_entry(written):
    directory, spec, _ = written
    path = directory / "gaits" / "gait_vx0.20_vy+0.00_wz+0.20.npz"
    data = path.read_bytes()
    path.write_bytes(data[:len(data) // 2])
    with pytest.raises(LibraryFileError, match=r"'gait_vx0.20_vy\+0.00_wz\+0.20'.*corrupt"):
        read_entries(directory)


def test_a_missing_entry_file_is_refused_naming_the_entry(written):
    directory, _, _ = written
    (directory / "gaits" / "gait_vx0.30_vy+0.00_wz+0.00.npz").unlink()
    with pytest.raises(LibraryFileError, match=r"'gait_vx0.30_vy\+0.00_wz\+0.00'.*cannot be read"):
        read_entries(directory)


def test_a_truncated_index_is_refused_naming_the_entry_unless_resuming(written):
    directory, _, entries = written
    index = directory / "index.csv"
    text = index.read_text()
    last = entries[-1].row["name"]
    start = text.rstrip("\n").rfind("\n") + 1
    index.write_text(text[:start + len(f"transition,{last},0.3")])  # a killed run's half row
    with pytest.raises(LibraryFileError, match=re.escape(f"'{last}'") + ".*truncated"):
        read_entries(directory)
    assert len(read_index(directory, tolerate_truncation=True)) == len(entries) - 1


def test_another_library_is_refused_on_resume(written):
    directory, _, _ = written
    with pytest.raises(LibraryFileError, match="another library"):
        read_entries(directory, "0123456789abcdef")
