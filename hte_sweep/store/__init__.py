"""The zarr (format 3) store of a sweep: the stage between the results and the sweep that fills it.

Internal: not part of the public API (see :mod:`hte_sweep`).

The layout is written once, from the full grid, before any case runs: the
dataset of :func:`hte_sweep.results.dataset.template` (every case "not computed")
with chunks aligned to the batches, and a group ``sweep`` holding
``batch_done``, one int8 flag per batch in a chunk of its own. A finished
batch is written to its region, then its flag is set; a batch counts as done
only by its flag, never by which chunks exist.

A run killed at any moment leaves a store that the next run resumes: the
layout appears at its path complete or not at all, zarr's ``LocalStore``
writes every file (a shard too) to a temporary and renames it into place,
the metadata is written (and consolidated) once, by the layout, and a batch
whose flag is not set is simply computed and written again.

One module per concern:

- :mod:`.layout`: the store's places and groups, shard sizing, laying out the
  store (and replacing one), consolidating its metadata;
- :mod:`.batches`: the state of a store (its attributes and completion flags),
  batch writes, flags reset, failed cases;
- :mod:`.integrity`: checksums and damaged chunks, chunks lost from the store,
  the metadata files checked and rebuilt;
- :mod:`.lock`: the writer's lock, one run at a time;
- :mod:`.faults`: a test hook that kills a run at a named stage (the store's
  stages and the runner's), here because the store is the earliest stage that has one.

``xr.open_zarr(path)`` gives the dataset of the schema; the ``sweep`` group
is not part of it.
"""
