"""Development tools (training, evaluation, benchmarks, renders, the extension build and the batch),
kept out of the extension zip. Run them as modules from the repository root, e.g.
``.venv/bin/python -m tools.evaluate``; they import each other as ``tools.<name>`` and the shared
test shapes as ``tests.support.<name>``."""
