"""congviz.core.hashing: row hashes follow the rows' bits, not their places."""

import numpy as np

from congviz.core.hashing import row_hashes


def test_equal_rows_hash_alike_and_distinct_rows_apart():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(20000, 3))
    h = row_hashes(A)
    assert h.dtype == np.uint64 and np.unique(h).size == len(A)
    perm = rng.permutation(len(A))
    assert np.array_equal(row_hashes(A[perm]), h[perm])
    B = np.r_[A[:5], A[:5]]
    assert np.array_equal(row_hashes(B)[:5], row_hashes(B)[5:])
    # the columns are told apart (a swap changes the hash), integers and wider rows too
    assert not np.array_equal(row_hashes(A[:, ::-1]), h)
    F = rng.integers(0, 1000, size=(5000, 5))
    assert np.unique(row_hashes(F)).size == np.unique(F, axis=0).shape[0]
