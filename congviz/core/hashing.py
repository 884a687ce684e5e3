"""64-bit hashes of array rows: a cheap test that rows are distinct, and samples that follow the data
rather than its order in a file."""

from __future__ import annotations

import numpy as np

#: Odd multipliers of the first three columns (the golden-ratio and xxHash64 primes); column j ≥ 3
#: takes column j mod 3's plus 2·(j // 3), still odd.
_COLUMN_MULTIPLIERS = (0x9E3779B97F4A7C15, 0xC2B2AE3D27D4EB4F, 0x165667B19E3779F9)


def row_hashes(A: np.ndarray) -> np.ndarray:
    """``uint64`` hashes of the rows of ``A`` (``N×k``, 8-byte entries) from their bits: each column
    multiplied by its own odd constant and xored in, then splitmix64's finaliser (every input bit
    moves the low bits too). Equal rows hash alike; so distinct hashes prove rows distinct."""
    bits = np.ascontiguousarray(A).view(np.uint64).reshape(len(A), -1)
    h = np.zeros(len(A), dtype=np.uint64)
    with np.errstate(over="ignore"):  # wrapping multiplications: the hash's mixing
        for j in range(bits.shape[1]):
            h ^= bits[:, j] * np.uint64(_COLUMN_MULTIPLIERS[j % 3] + 2 * (j // 3))
        h ^= h >> np.uint64(29)
        h *= np.uint64(0xBF58476D1CE4E5B9)
        h ^= h >> np.uint64(32)
    return h
