"""The statics residual linearised at an equilibrium, with its active set held.

At a solved equilibrium (a :class:`~rtrkit.model.statics_result.StaticsResult`) the
problem is rebuilt with the tensions of force-controlled tendons and the lengths of
displacement-controlled ones as they were solved, and the active set frozen: joints that
ended on their stops stay there, slack tendons stay slack. What remains is the reduced
Newton system of :func:`rtrkit.model.statics_problem._reduced`, the KKT matrix

    [ A  B ]
    [ G  0 ]

with ``A = ∂r/∂θ`` over the free unknowns (p of them), ``B = ∂r/∂T`` over the taut
displacement-controlled tendons (c of them) and ``G = ∂g/∂θ`` their length constraints.
Both the tip compliance (:mod:`rtrkit.model.compliance`, right-hand side ``Jᵀ w``) and
the parameter sensitivity (:mod:`rtrkit.model.sensitivity`, right-hand side ``−∂r/∂p``)
solve against this one matrix; this module is the one place that builds it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rtrkit.model.errors import CommandError
from rtrkit.model.robot import TENDON_NAMES, Robot
from rtrkit.model.statics_problem import _build, _Problem, _reduced
from rtrkit.model.statics_result import StaticsResult

FloatArray = NDArray[np.float64]
__all__ = ["EquilibriumLinearisation", "linearise"]


@dataclass(frozen=True)
class EquilibriumLinearisation:
    """The reduced system at an equilibrium (see the module docstring).

    a: (p, p), b: (p, c), g: (c, p); free_vars: (p,) indices of the free unknowns into
    ``problem``'s variables (``problem.var_index`` maps joints to variables, −1 locked).
    """

    problem: _Problem
    a: FloatArray
    b: FloatArray
    g: FloatArray
    free_vars: NDArray[np.int64]

    @property
    def n_free(self) -> int:
        """p, the number of free unknowns (rows of ``a``)."""
        return int(self.a.shape[0])

    @property
    def n_constraints(self) -> int:
        """c, the number of taut displacement-controlled tendons (columns of ``b``)."""
        return int(self.b.shape[1])

    @property
    def kkt(self) -> FloatArray:
        """(p + c, p + c) ``[[A, B], [G, 0]]``."""
        p, c = self.n_free, self.n_constraints
        kkt = np.zeros((p + c, p + c))
        kkt[:p, :p] = self.a
        kkt[:p, p:] = self.b
        kkt[p:, :p] = self.g
        return kkt

    def solve(self, rhs: FloatArray, caller: str) -> FloatArray:
        """``kkt⁻¹ · rhs`` for rhs (p + c, k); raises :class:`CommandError` naming
        ``caller`` when the stiffness is singular (a buckling point)."""
        try:
            return np.asarray(np.linalg.solve(self.kkt, rhs), dtype=float)
        except np.linalg.LinAlgError:
            raise CommandError(
                f"{caller}: the stiffness is singular at this equilibrium (buckling point)"
            ) from None


def linearise(robot: Robot, result: StaticsResult) -> EquilibriumLinearisation:
    """Rebuild ``result``'s problem and reduce it at its angles, tensions and active set."""
    disp = {
        TENDON_NAMES.index(t): float(result.displacement_m[TENDON_NAMES.index(t)])
        for t in result.controlled
    }
    prob = _build(
        robot,
        result.locked,
        result.theta_lock_rad,
        tension_n=np.where([t in result.controlled for t in TENDON_NAMES], 0.0, result.tension_n),
        displacement_m=disp,
        motion_sign=result.motion_sign,
        mu=result.mu,
        tip_force_n=result.tip_force_n,
        force_frame=result.force_frame,
        gravity_m_s2=result.gravity_m_s2,
        link_mass_kg=result.link_mass_kg if result.link_mass_kg.size else 0.0,
        theta_init_rad=result.theta_rad,
        tol=result.tol,
        max_iter=100,
        payload=result.payload,
    )
    var_state = np.zeros(prob.nvar, dtype=np.int64)
    stop = set(result.at_stop)
    for j in range(robot.n_joints):
        if prob.var_index[j] >= 0 and (j + 1) in stop:
            var_state[prob.var_index[j]] = 1
    disp_state = prob.disp_state0.copy()
    for t in result.slack:
        disp_state[TENDON_NAMES.index(t)] = 2
    a, b, g, free_vars = _reduced(prob, result.theta_rad, result.tension_n, var_state, disp_state)
    return EquilibriumLinearisation(problem=prob, a=a, b=b, g=g, free_vars=free_vars)
