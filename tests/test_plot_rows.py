"""``bilateral simulate --plot`` keeps at most ``PLOT_ROWS`` evenly spaced rows (issue 15): memory
stays flat whatever the run's length; a short run's plot gets every row."""

from __future__ import annotations

import numpy as np
import pytest

from bilateral.cosim.results import Decimated

DT = np.dtype([("time", "f8"), ("a.y", "f8"), ("a.n", "i4")])


def rows(start: int, n: int) -> np.ndarray:
    r = np.zeros(n, DT)
    r["time"] = np.arange(start, start + n) * 0.5
    r["a.y"] = np.sin(np.arange(start, start + n))
    r["a.n"] = np.arange(start, start + n)
    return r


@pytest.mark.parametrize("chunks", [[7], [3, 4], [1000, 1, 999, 3], [4096] * 9 + [17]])
def test_decimated_keeps_every_kth_row_and_the_last(chunks):
    d = Decimated(max_rows=500)
    d.start(DT)
    n = 0
    for c in chunks:
        d.write(rows(n, c))
        n += c
    out = d.result()
    assert out.dtype == DT
    idx = out["a.n"]
    k = d.k
    assert len(out) <= 501 and idx[0] == 0 and idx[-1] == n - 1
    assert set(np.diff(idx[:-1])) <= {k} and (idx[:-1] % k == 0).all()
    if n <= 500:  # short runs: every row
        assert k == 1 and len(out) == n
    else:
        assert len(out) > 250  # at least half the budget used
    np.testing.assert_array_equal(out["a.y"], np.sin(idx))
