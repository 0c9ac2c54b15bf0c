"""The sweep machinery: a validated config run as batches on dask workers into a zarr store
(:mod:`hte_sweep.store`).

Internal: not part of the public API (see :mod:`hte_sweep`).

:mod:`.plan` cuts the grid into batches of equal work, :mod:`.worker` is
what runs on a worker, :mod:`.runner` submits the batches and writes each
to the store as it finishes, :mod:`.progress` reports, and
:mod:`.estimate` is what ``hte-sweep validate`` prints, :mod:`.python_api` is
``hte_sweep.run``.
"""
