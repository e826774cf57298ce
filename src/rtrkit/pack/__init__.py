"""The pack layer: the six-motor actuation pack and the programs it runs.

Motion-time laws, pulley layout, exact rail ordering and the compilation of plan steps into
motor programs (:mod:`~rtrkit.pack.program`); driving a pack (docs/protocol.md): the frame
codec (:mod:`~rtrkit.pack.protocol`), the pyserial driver (:mod:`~rtrkit.pack.driver`),
the job's operations (:mod:`~rtrkit.pack.operations`), plan execution with safe stop and
resume (:mod:`~rtrkit.pack.execute`), the SQLite run
journal (:mod:`~rtrkit.pack.journal`), and the simulated pack (:mod:`~rtrkit.pack.sim`) with
its statics world (:mod:`~rtrkit.pack.world`) and fault injection (:mod:`~rtrkit.pack.faults`).

May import: :mod:`rtrkit.model`. The planner (:mod:`rtrkit.planning`) builds on this layer,
because its cost is the pack's execution time; the pack reads plans as files and never
imports the planner (see docs/model.md#layers).
"""
