"""Thread counts during a call: torch's and numpy's BLAS, set alike.

Their threads spin while they wait, so two threads beside a busy process oversubscribe the cores
and make every call several times slower; a call runs on ``THREADS`` of each.
"""

from __future__ import annotations

import os
from contextlib import AbstractContextManager
from functools import cache

THREADS = int(os.environ.get("POINT2SKELETON_THREADS", "1"))  # torch and BLAS threads during a call


@cache
def _blas():
    """threadpoolctl's view of the BLAS libraries loaded (numpy's, scipy's), found once."""
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def blas_threads(n: int) -> AbstractContextManager:
    """numpy's BLAS limited to ``n`` threads inside the ``with`` block, as torch is (``THREADS``)."""
    return _blas().limit(limits=n, user_api="blas")
