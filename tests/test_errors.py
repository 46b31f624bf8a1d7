"""`DataError` keeps its message across processes (pickling, DataLoader workers)."""

from __future__ import annotations

import pickle
from pathlib import Path

from vo.errors import DataError


def test_pickle_round_trip_keeps_file_line_and_message() -> None:
    err = pickle.loads(pickle.dumps(DataError(Path("/d/poses/00.txt"), "expected 12 numbers", 3)))
    assert (err.path, err.line, err.message) == (Path("/d/poses/00.txt"), 3, "expected 12 numbers")
    assert str(err) == "/d/poses/00.txt:3: expected 12 numbers"


def test_rebuilt_from_its_text_alone() -> None:
    # As torch's DataLoader re-raises a worker's exception: type(formatted text).
    err = DataError("Caught DataError in DataLoader worker process 0.\n... /d/x.png: bad")
    assert err.path is None and err.line is None
    assert str(err).endswith("/d/x.png: bad")
    again = pickle.loads(pickle.dumps(err))
    assert str(again) == str(err) and again.path is None
