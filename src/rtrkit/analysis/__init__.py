"""The analysis layer: what a robot design can reach and how dexterously.

Reachable workspace (:mod:`~rtrkit.analysis.workspace`, on the occupied-cell sets of
:mod:`~rtrkit.analysis.cells`); dexterity (:mod:`~rtrkit.analysis.dexterity` gathers its
API): planar chains of divisions (:mod:`~rtrkit.analysis.divisions`), heading intervals on
the circle (:mod:`~rtrkit.analysis.heading_intervals`), the contour method
(:mod:`~rtrkit.analysis.heading_contour`), the service arc ``D_p``
(:mod:`~rtrkit.analysis.planar_dexterity`), ``D_p`` over division ratios
(:mod:`~rtrkit.analysis.dexterity_maps`) and the service ball ``D_s``
(:mod:`~rtrkit.analysis.service_ball`); Dask sweeps (:mod:`~rtrkit.analysis.sweep`) and the
paper's Table II (:mod:`~rtrkit.analysis.reproduce`).

May import: :mod:`rtrkit.model` (and numpy, scipy; Dask lazily). Figures live in
:mod:`rtrkit.viz`.
"""
