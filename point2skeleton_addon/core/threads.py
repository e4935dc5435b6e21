"""Thread counts during a call: torch's and numpy's BLAS, set alike.

Their threads spin while they wait, so two threads beside a busy process oversubscribe the cores
and make every call several times slower; a call runs on ``THREADS`` of each.
"""

from __future__ import annotations

import os
from contextlib import AbstractContextManager
from functools import cache

THREADS = int(os.environ.get("POINT2SKELETON_THREADS", "1"))  # torch and BLAS threads during a call
THREAD_VARIABLES = ("POINT2SKELETON_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def set_threads(n: int) -> None:
    """Run every later call on ``n`` torch and BLAS threads, in this process and in the processes it
    starts (through ``THREAD_VARIABLES``, which they read when they load torch and numpy)."""
    global THREADS
    THREADS = n
    os.environ.update(dict.fromkeys(THREAD_VARIABLES, str(n)))


@cache
def _blas():
    """threadpoolctl's view of the BLAS libraries loaded (numpy's, scipy's), found once."""
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def blas_threads(n: int) -> AbstractContextManager:
    """numpy's BLAS limited to ``n`` threads inside the ``with`` block, as torch is (``THREADS``)."""
    return _blas().limit(limits=n, user_api="blas")
