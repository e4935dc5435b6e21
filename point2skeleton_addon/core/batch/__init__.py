"""Batches over data sets: resumable, sharded, on local processes or a Ray cluster.

``plan`` lists a folder's inputs, takes this shard's share and says which are done; ``run``
runs a per-file function over the rest (in this process, in worker processes or as Ray tasks),
writes every output atomically and keeps a manifest of one JSON record per input.
"""

from .jobs import Job, Plan, plan
from .manifest import Record
from .options import BatchOptions
from .runner import run, summary

__all__ = ["BatchOptions", "Job", "Plan", "Record", "plan", "run", "summary"]
