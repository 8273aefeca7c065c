"""Many contests in parallel: ``turtlescout bench``.

* :mod:`~turtlescout.bench.jobs`: the job description, the sweep's cross product, job keys.
* :mod:`~turtlescout.bench.local`: local worker processes with a per-job timeout.
* :mod:`~turtlescout.bench.dask_backend`: the same on a Dask ``distributed`` cluster.
* :mod:`~turtlescout.bench.results`: the append-only ``results.jsonl``.
* :mod:`~turtlescout.bench.summary`: the summary table, CSV, Markdown and coverage plot.
"""
