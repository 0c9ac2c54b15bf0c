"""What to compute: the YAML config, the models and their data, the grid of cases, the validated study.

Internal: not part of the public API (see :mod:`hte_sweep`).

The first stage of the pipeline (config -> study -> cases -> kernels -> results
-> store -> analysis -> outputs): :mod:`~hte_sweep.study.config` reads a YAML
config, :mod:`~hte_sweep.study.build` checks every input and plans the steps
of every case, :mod:`~hte_sweep.study.cases` expands the grid into cases and
:mod:`~hte_sweep.study.models` assembles each case's matrices.
"""
