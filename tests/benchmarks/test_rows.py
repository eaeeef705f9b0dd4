"""benchmarks.rows.write_csv: the header, the folder, and nothing half-written."""

import csv

import pytest

from tentacle.benchmarks.rows import write_csv


def test_rows_are_written_under_the_given_or_the_first_rows_columns(tmp_path):
    rows = [{"a": 1, "b": 2.5}, {"a": 3, "b": "x"}]
    path = write_csv(tmp_path / "new" / "r.csv", rows)
    assert list(csv.DictReader(path.open())) == [{"a": "1", "b": "2.5"}, {"a": "3", "b": "x"}]
    path = write_csv(tmp_path / "r2.csv", rows, ["b", "a"])
    assert path.read_text().splitlines()[0] == "b,a"


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    path = write_csv(tmp_path / "r.csv", [{"a": 1}])
    with pytest.raises(ValueError):  # a row with a column the header does not have
        write_csv(path, [{"a": 1}, {"zz": 2}], ["a"])
    assert path.read_text().splitlines() == ["a", "1"]
    assert [p.name for p in tmp_path.iterdir()] == ["r.csv"]
