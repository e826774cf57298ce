"""The analysis layer: what a robot design can reach and how dexterously.

Reachable workspace (:mod:`~rtrkit.analysis.workspace`), dexterity on the service ring and
ball (:mod:`~rtrkit.analysis.dexterity`), Dask sweeps (:mod:`~rtrkit.analysis.sweep`) and the
paper's Table II (:mod:`~rtrkit.analysis.reproduce`).

May import: :mod:`rtrkit.model` (and numpy, scipy; Dask lazily). Figures live in
:mod:`rtrkit.viz`.
"""
