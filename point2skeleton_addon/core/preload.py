"""Load the engine and the model in a background thread, so that the first Skeletonize of a
session finds them ready.

The first click otherwise pays for importing scipy, trimesh, networkx and manifold3d (0.7 s
together on this project's machine), reading the model and the first forward pass; on the CPU
the network is the numpy one (``network.inference``), so torch (about 1.6 s more) is imported
only where its backend is asked for.
The Blender extension starts a ``Preload`` when it registers; a click checks its input first
(a bad selection is reported at once, not after torch), then waits for a preload still running
(``wait``) and calls the engine as usual. What the preload loaded is cached
(``inference.load_network`` loads a model file once per session), so the click reuses it; a step
that failed in the thread is done again by the click, which reports the error as it would have
without a preload (``error`` keeps the thread's exception).
"""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .network.inference import Network


class Preload:
    """One background load of the engine modules and the network of ``model_file`` (None: the
    bundled model). ``start`` returns at once. The thread is not a daemon, so the interpreter's
    exit waits for a load still running (a few seconds at most) before anything is torn down: a
    process that ended while torch ran in a daemon thread aborted (``std::terminate``, quitting
    2.2 s after registration, during the warm-up forward pass), and torch's ``atexit`` clean-up
    failed when it ran while torch was still being imported."""

    def __init__(self, model_file: str | Path | None = None):
        self.model_file = model_file
        self.error: BaseException | None = None
        self.network: Network | None = None  # the loaded network, which load_network returns from then on
        self.seconds: float | None = None  # wall time of the whole load, once it ended
        self._waited = threading.Event()  # a caller waits: skip the warm-up forward pass
        self._thread = threading.Thread(target=self._run, name="point2skeleton-preload", daemon=False)

    def start(self) -> Preload:
        self._thread.start()
        return self

    @property
    def running(self) -> bool:
        return self._thread.is_alive()

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the load has ended (or ``timeout`` seconds passed); True if it ended.
        The join releases the GIL, so the thread runs at full speed meanwhile; a load that has not
        yet run its warm-up forward pass skips it (the caller's own call warms up as well)."""
        self._waited.set()
        if self._thread.ident is not None:
            self._thread.join(timeout)
        return not self._thread.is_alive()

    def _run(self) -> None:
        start = time.perf_counter()
        try:
            import scipy.sparse  # the envelope's graph components
            import scipy.sparse.csgraph  # the power links' components and spanning tree (30 ms)
            import scipy.spatial  # noqa: F401  (the engine's KD-tree: core.neighbours imports it on first use)

            from . import (
                envelope,  # noqa: F401  (trimesh, which imports networkx and manifold3d)
                threads,
            )
            from .engine import skeletonize  # noqa: F401  (the surface, network and skeleton modules)
            from .network.inference import load_network  # torch only for its backend
            from .threads import blas_threads

            network = self.network = load_network(self.model_file)
            if not self._waited.is_set():  # a first call's one-time costs: the BLAS scan, torch's set-up
                with network.threads(threads.THREADS), blas_threads(threads.THREADS):
                    points = np.random.default_rng(0).uniform(-1, 1, (network.config.input_points, 3))
                    network.predict(points.astype(np.float32))
        except BaseException as e:  # reported by the click, which does the failed step again
            self.error = e
        finally:
            self.seconds = time.perf_counter() - start
