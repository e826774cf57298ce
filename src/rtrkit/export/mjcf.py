"""MJCF (MuJoCo) and URDF export of a robot, and a MuJoCo equilibrium for checks.

MJCF: one body per link, nested like the chain (docs/model.md#frames: body n's frame is
frame n, at ``(0, 0, d3)`` / ``(0, 0, L)`` in its parent); a hinge joint per free joint
with the free stiffness (``stiffness = k_free``, ``springref = 0``) and its limits;
sites at every tendon hole (base holes at z = 0 of the world, link holes at z = d1);
four spatial tendons ``t1..t4`` through those sites (their length is exactly the sum
of the per-joint hole-to-hole lengths, docs/model.md#tendon-lengths); one ``motor`` actuator per tendon with
gear 1 — a tendon motor's force acts along +length, so a tension T is ``ctrl = −T``.

A TDR with its own tendons per segment (``tendon_sets``; :class:`~rtrkit.model.routing.
Routing`, docs/coupling.md) exports one hinge per joint (its joints are independent, as
in :func:`~rtrkit.model.routed_statics.solve_routed`) and one spatial tendon per routed
tendon, named ``s2_t1`` for ``s2.t1``: through its own hole (x, y) on the base plane and
on links 1..e_m (e_m its termination link), in routing order, with a motor each. A
shared-angle TDR (segments without ``tendon_sets``) is refused: its joint coupling has
no exact MJCF form.

Locks: a rigidly locked joint is **removed** (its body is welded to its parent,
rotated by the lock angle). MuJoCo's joint equality constraints are soft (they
comply with solref/solimp) and at these small inertias a locked joint under tendon
load would creep; removing the joint is exact. A compliant lock (``k_lock``) stays a
hinge with ``stiffness = k_lock`` and ``springref`` = the lock angle. MuJoCo has no
tendon friction through sites: the export is frictionless (μ is ignored).

URDF: the same links and revolute joints (limits, ``dynamics damping``), locked rigid
joints as ``fixed`` with their lock rotation; tendons are omitted (URDF cannot say them).
"""

from __future__ import annotations

import math
from xml.sax.saxutils import quoteattr

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rtrkit.export._mjcf_text import (
    AXIS_VEC,
    _f,
    mjcf_name,
    routed_base_sites,
    routed_link_sites,
    tendon_path_sites,
)
from rtrkit.model.errors import CommandError
from rtrkit.model.loads import Payload
from rtrkit.model.robot import Robot
from rtrkit.model.routing import Routing


def _lock_args(
    robot: Robot, locked: ArrayLike | None, theta_lock_rad: ArrayLike | None
) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    n = robot.n_joints
    lk = np.zeros(n, dtype=bool) if locked is None else np.asarray(locked, dtype=bool)
    th = np.zeros(n) if theta_lock_rad is None else np.asarray(theta_lock_rad, dtype=float)
    if lk.shape != (n,) or th.shape != (n,):
        raise CommandError(f"locked / theta_lock_rad need shape ({n},) for {robot.name}")
    if robot.is_tdr and not robot.has_tendon_sets:
        raise CommandError(
            f"{robot.name} is a shared-angle TDR (segments without tendon_sets): export its "
            "RTR (robot.as_rtr()); joint coupling of segments has no exact MJCF form"
        )
    return lk, th


def _quat(axis: int, theta: float) -> str:
    c, s = math.cos(theta / 2), math.sin(theta / 2)
    return f"{_f(c)} {_f(s) if axis == 0 else '0'} {_f(s) if axis == 1 else '0'} 0"


def to_mjcf(
    robot: Robot,
    *,
    locked: ArrayLike | None = None,
    theta_lock_rad: ArrayLike | None = None,
    link_mass_kg: float | None = None,
    gravity_m_s2: ArrayLike = (0.0, 0.0, 0.0),
    damping_nms_per_rad: float = 2e-4,
    armature_kgm2: float = 1e-7,
    timestep_s: float = 5e-4,
) -> str:
    """The MJCF text of ``robot`` with the given lock state (default: all free).

    ``link_mass_kg`` sits at z = L/2 of each link frame (as the statics' gravity does),
    with a slender link's inertia; None: the robot file's ``dynamics`` masses and inertias.
    ``gravity_m_s2`` defaults to zero (the statics default). Damping and armature only
    shape the dynamics on the way to rest.
    """
    lk, th = _lock_args(robot, locked, theta_lock_rad)
    routing = Routing.from_robot(robot)
    n = robot.n_joints
    d1, d3, r, pitch = robot.d1, robot.d3, robot.r, robot.pitch_m
    k_lock = robot.k_lock_per_joint
    g = np.asarray(gravity_m_s2, dtype=float)
    if link_mass_kg is None:
        masses = np.asarray(robot.link_mass_kg, dtype=float)
        inertias = np.asarray(robot.link_inertia_kgm2, dtype=float)
    else:
        m = float(link_mass_kg)
        if not m > 0:
            raise CommandError(f"link_mass_kg: {m}; MuJoCo needs a positive link mass")
        t = m * pitch * pitch / 12.0
        masses = np.full(n, m)
        inertias = np.tile([t, t, t / 10.0], (n, 1))
    lines = [
        f"<mujoco model={quoteattr(robot.name)}>",
        "  <!-- written by rtrkit.export.to_mjcf; frames, holes and tendons as docs/model.md -->",
        '  <compiler angle="radian" autolimits="true"/>',
        f'  <option timestep="{_f(timestep_s)}" gravity="{_f(g[0])} {_f(g[1])} {_f(g[2])}" integrator="implicitfast"/>',
        "  <default>",
        f'    <joint type="hinge" damping="{_f(damping_nms_per_rad)}" armature="{_f(armature_kgm2)}"/>',
        '    <geom contype="0" conaffinity="0" rgba="0.6 0.6 0.65 1"/>',
        f'    <site size="{_f(r / 8)}" rgba="0.9 0.3 0.2 1"/>',
        "  </default>",
        "  <worldbody>",
        f'    <geom name="base" type="cylinder" size="{_f(1.5 * r)} {_f(r / 4)}" pos="0 0 {_f(-r / 4)}"/>',
    ]
    lines += routed_base_sites(routing)
    indent = "    "
    for j in range(n):
        step = d3 if j == 0 else pitch
        ax = int(robot.axis_index[j])
        rigid = bool(lk[j]) and k_lock is None
        quat = f' quat="{_quat(ax, float(th[j]))}"' if rigid else ""
        lines.append(f'{indent}<body name="link{j + 1}" pos="0 0 {_f(step)}"{quat}>')
        inner = indent + "  "
        if rigid:
            lines.append(
                f"{inner}<!-- joint {j + 1} rigidly locked at {math.degrees(th[j]):.6g} deg: joint removed -->"
            )
        else:
            lim = float(robot.limit_rad[j])
            if lk[j]:
                assert k_lock is not None
                stiff, ref = float(k_lock[j]), float(th[j])
            else:
                stiff, ref = float(robot.k_free_per_joint[j]), 0.0
            lines.append(
                f'{inner}<joint name="joint{j + 1}" axis="{AXIS_VEC[ax]}" stiffness="{_f(stiff)}" '
                f'springref="{_f(ref)}" range="{_f(-lim)} {_f(lim)}"/>'
            )
        ixx, iyy, izz = (float(v) for v in inertias[j])
        lines.append(
            f'{inner}<inertial pos="0 0 {_f(pitch / 2)}" mass="{_f(float(masses[j]))}" '
            f'diaginertia="{_f(ixx)} {_f(iyy)} {_f(izz)}"/>'
        )
        lines.append(
            f'{inner}<geom type="capsule" fromto="0 0 0 0 0 {_f(pitch if j < n - 1 else robot.tip_offset_m)}" size="{_f(r / 4)}" mass="0"/>'
        )
        lines.append(
            f'{inner}<geom type="box" size="{_f(1.2 * r)} {_f(1.2 * r)} {_f(r / 10)}" pos="0 0 {_f(d1)}" mass="0"/>'
        )
        lines += routed_link_sites(j + 1, routing, d1, inner)
        if j == n - 1:
            lines.append(f'{inner}<site name="tip" pos="0 0 {_f(robot.tip_offset_m)}"/>')
        indent = inner
    for j in range(n - 1, -1, -1):
        indent = "    " + "  " * j
        lines.append(f"{indent}</body>")
    lines += ["  </worldbody>", "  <tendon>"]
    names = [mjcf_name(t) for t in routing.names]
    for name, end in zip(names, routing.end_link, strict=True):
        lines.append(f'    <spatial name="{name}" width="{_f(r / 10)}">')
        lines += tendon_path_sites(name, int(end))
        lines.append("    </spatial>")
    lines += ["  </tendon>", "  <actuator>"]
    for name in names:
        lines.append(
            f'    <motor name="{name}" tendon="{name}" gear="1"/>  <!-- ctrl = -tension (N) -->'
        )
    lines += ["  </actuator>", "</mujoco>", ""]
    return "\n".join(lines)


def _rpy(axis: int, theta: float) -> str:
    return f"{_f(theta)} 0 0" if axis == 0 else f"0 {_f(theta)} 0"


def to_urdf(
    robot: Robot,
    *,
    locked: ArrayLike | None = None,
    theta_lock_rad: ArrayLike | None = None,
    link_mass_kg: float = 1e-3,
) -> str:
    """URDF text: links ``base``, ``link1..N``, ``tip``; revolute joints (rigid locks fixed)."""
    lk, th = _lock_args(robot, locked, theta_lock_rad)
    n = robot.n_joints
    pitch = robot.pitch_m
    m = float(link_mass_kg)
    inertia = m * pitch * pitch / 12.0
    out = [
        '<?xml version="1.0"?>',
        f"<robot name={quoteattr(robot.name)}>",
        "  <!-- written by rtrkit.export.to_urdf; tendons omitted (URDF cannot describe them) -->",
        '  <link name="base"/>',
    ]
    for j in range(n):
        length = pitch if j < n - 1 else robot.tip_offset_m
        out += [
            f'  <link name="link{j + 1}">',
            f'    <inertial><origin xyz="0 0 {_f(pitch / 2)}"/><mass value="{_f(m)}"/>'
            f'<inertia ixx="{_f(inertia)}" iyy="{_f(inertia)}" izz="{_f(inertia / 10)}" ixy="0" ixz="0" iyz="0"/></inertial>',
            f'    <visual><origin xyz="0 0 {_f(length / 2)}"/><geometry><cylinder radius="{_f(robot.r / 4)}" length="{_f(length)}"/></geometry></visual>',
            "  </link>",
        ]
    for j in range(n):
        step = robot.d3 if j == 0 else pitch
        ax = int(robot.axis_index[j])
        parent = "base" if j == 0 else f"link{j}"
        rigid = bool(lk[j]) and robot.k_lock_per_joint is None
        if rigid:
            out += [
                f'  <joint name="joint{j + 1}" type="fixed">  <!-- locked at {math.degrees(th[j]):.6g} deg -->',
                f'    <parent link="{parent}"/><child link="link{j + 1}"/>',
                f'    <origin xyz="0 0 {_f(step)}" rpy="{_rpy(ax, float(th[j]))}"/>',
                "  </joint>",
            ]
        else:
            lim = float(robot.limit_rad[j])
            out += [
                f'  <joint name="joint{j + 1}" type="revolute">',
                f'    <parent link="{parent}"/><child link="link{j + 1}"/>',
                f'    <origin xyz="0 0 {_f(step)}" rpy="0 0 0"/><axis xyz="{AXIS_VEC[ax]}"/>',
                f'    <limit lower="{_f(-lim)}" upper="{_f(lim)}" effort="1" velocity="10"/>',
                '    <dynamics damping="0.0002"/>',
                "  </joint>",
            ]
    out += [
        '  <link name="tip"/>',
        '  <joint name="tip" type="fixed">',
        f'    <parent link="link{n}"/><child link="tip"/><origin xyz="0 0 {_f(robot.tip_offset_m)}"/>',
        "  </joint>",
        "</robot>",
        "",
    ]
    return "\n".join(out)


def mujoco_equilibrium(
    robot: Robot,
    *,
    locked: ArrayLike | None = None,
    theta_lock_rad: ArrayLike | None = None,
    tension_n: ArrayLike | None = None,
    tip_force_n: ArrayLike = (0.0, 0.0, 0.0),
    force_frame: str = "world",
    gravity_m_s2: ArrayLike = (0.0, 0.0, 0.0),
    link_mass_kg: float = 1e-3,
    settle_tol_rad: float = 1e-10,
    max_time_s: float = 20.0,
    payload: Payload | None = None,
) -> tuple[NDArray[np.float64], float]:
    """Step the exported MJCF to rest under constant tendon tensions (M,) N (the robot's
    :class:`~rtrkit.model.routing.Routing` order: t1..t4, or s1.t1 … for ``tendon_sets``;
    default all 0) and a tip force
    (world- or tip-fixed, applied at the tip site); ``payload``: a mass over a fixed
    pulley, its cable force recomputed from the tip site at every step. Returns the joint angles (n,) —
    rigidly locked joints at their lock angles — and the simulated time to rest.

    Needs the ``sim`` extra (mujoco)."""
    try:
        import mujoco
    except ImportError:  # pragma: no cover - depends on the environment
        raise CommandError("mujoco is not installed (pip install rtrkit[sim])") from None
    lk, th = _lock_args(robot, locked, theta_lock_rad)
    xml = to_mjcf(
        robot, locked=lk, theta_lock_rad=th, link_mass_kg=link_mass_kg, gravity_m_s2=gravity_m_s2
    )
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    names = Routing.from_robot(robot).names
    tension = np.zeros(len(names)) if tension_n is None else np.asarray(tension_n, dtype=float)
    if tension.shape != (len(names),) or not np.all(np.isfinite(tension)):
        raise CommandError(
            f"tension_n: {np.asarray(tension_n).tolist()}; {robot.name} needs ({len(names)},) "
            f"finite tensions in N for {', '.join(names)}"
        )
    data.ctrl[:] = -tension
    force = np.asarray(tip_force_n, dtype=float)
    tip = model.site("tip").id
    last = model.body(f"link{robot.n_joints}").id
    joint_qpos = {}
    for j in range(robot.n_joints):
        try:
            jid = model.joint(f"joint{j + 1}").id
        except KeyError:
            continue
        joint_qpos[j] = int(model.jnt_qposadr[jid])
        data.qpos[joint_qpos[j]] = th[j] if lk[j] else 0.0
    mujoco.mj_forward(model, data)
    steps = int(max_time_s / model.opt.timestep)
    window = 200
    prev = data.qpos.copy()
    for i in range(steps):
        if np.any(force != 0) or payload is not None:
            f_world = force if force_frame == "world" else data.site_xmat[tip].reshape(3, 3) @ force
            if payload is not None:
                f_world = f_world + payload.force_n(data.site_xpos[tip])
            data.qfrc_applied[:] = 0.0
            mujoco.mj_applyFT(
                model,
                data,
                f_world,
                np.zeros(3),
                data.site_xpos[tip].copy(),
                last,
                data.qfrc_applied,
            )
        mujoco.mj_step(model, data)
        if (i + 1) % window == 0:
            if (
                np.max(np.abs(data.qpos - prev)) < settle_tol_rad
                and np.max(np.abs(data.qvel)) < settle_tol_rad
            ):
                break
            prev = data.qpos.copy()
    theta = th.copy()
    for j, adr in joint_qpos.items():
        theta[j] = data.qpos[adr]
    return theta, float(data.time)
