"""The MJCF scene of the robot cell, built from the Peg and Tube dimensions (SI inside).

* The tube: a ring of ``segments`` convex wedge prisms with inner faces tangent to R1 and
  outer faces tangent to R2 (a plate: the same ring out to :func:`plate_radius_mm`, wider than
  any start; measured: no slower), on a mocap body (static for the physics, movable for the "tube
  moved" fault). A hollow tube is not convex. A ring of convex pieces was the most
  accurate model measured (shared/notes/mujoco-contact.md); SDFs were ~100x worse. A chamfered
  inner edge cuts each piece's inner top edge by a plane (a pentagonal prism, still convex): the
  chamfer's cone as 128 flat facets.
* The table: a plane at z = -H.
* The robot: a flange on stiff position servos. Slides x, y, z in the world, then hinges for
  azimuth (about z), tilt (about the turned y) and spin (about the peg axis). All pivot at the peg's
  bottom-cap centre, so the joint values *are* the tool pose. Armature stands in for the reflected
  mass of an industrial arm.
* A force/torque sensor on a site between the flange and the gripper body.
* The gripper: optional lateral compliance (two spring slides) between the flange and the peg.
* The peg: a cylinder primitive hanging below the gripper, its bottom cap at the pivot. A chamfer
  on its bottom edge is a convex mesh (256 facets, vertices on the true circles) below a
  cylinder that starts where the chamfer ends.

Solver settings follow the measured notes: 1 ms steps, implicitfast, elliptic cones, Newton with
tight tolerance, tight CCD, zero margin, stiff solref/solimp, exact diagonal (diagexact).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pegtube.geometry import Peg, Tube
from pegtube.units import m_from_mm

#: where a dry run's (and a served controller's) simulated peg starts: offset from the tube axis
#: [mm] (the paper's Fig. 5 case) and height above the tube top [mm]
DRY_RUN_OFFSET_MM = (-7.53, -7.2)
DRY_RUN_START_Z_MM = 3.0


@dataclass(frozen=True)
class SceneConfig:
    """Scene parameters. Lengths in [mm], angles in [deg], masses in [kg], like the public API.

    Attributes:
        segments: convex pieces in the tube ring (128: ~0.5 um max profile error, from the notes).
        peg_length_mm: peg length (only the bottom matters).
        friction: sliding friction coefficient between peg and tube (0 = frictionless).
        tube_tilt_deg: tilt of the tube's top face (the paper: "never perfectly flat").
        tube_tilt_azimuth_deg: direction in which the tube top face descends.
        flatness_mm: 1-sigma height scatter of the ring pieces (surface waviness).
        flatness_seed: seed of that scatter.
        compliance_n_per_mm: lateral gripper stiffness; None = rigid gripper.
        reflected_mass_kg: armature on the slides (reflected arm mass).
        servo_kp_n_per_mm: position servo stiffness of the slides.
        tube_present: False leaves the tube out (a fault case: nothing to find).
        grasp_tilt_deg, grasp_tilt_azimuth_deg: the held peg's axis tilted from the tool axis by
            this much, toward this azimuth of the tool frame (a crooked grasp; the pivot is the
            peg's bottom-cap centre).
        grasp_offset_mm: the peg's bottom-cap centre this far from the nominal tool point, (x, y)
            in the tool frame.
    """

    segments: int = 128
    peg_length_mm: float = 60.0
    friction: float = 0.3
    tube_tilt_deg: float = 0.0
    tube_tilt_azimuth_deg: float = 0.0
    flatness_mm: float = 0.0
    flatness_seed: int = 0
    compliance_n_per_mm: float | None = None
    reflected_mass_kg: float = 1.0
    servo_kp_n_per_mm: float = 200.0
    tube_present: bool = True
    grasp_tilt_deg: float = 0.0
    grasp_tilt_azimuth_deg: float = 0.0
    grasp_offset_mm: tuple[float, float] = (0.0, 0.0)


def _peg_placement(c: SceneConfig, along_m: float) -> tuple[str, str]:
    """The ``pos`` and ``axisangle`` attributes, in the gripper frame, of a peg geom whose centre is
    ``along_m`` up the peg's axis from its cap, and the site of its true bottom-cap centre: a
    crooked grasp moves and turns the peg about its cap."""
    ox, oy = (m_from_mm(v) for v in c.grasp_offset_mm)
    t, a = math.radians(c.grasp_tilt_deg), math.radians(c.grasp_tilt_azimuth_deg)
    # the axis leans toward the azimuth: a turn by t about the horizontal axis Rz(a) e_y
    centre = (ox + math.sin(t) * math.cos(a) * along_m, oy + math.sin(t) * math.sin(a) * along_m,
              math.cos(t) * along_m)
    turn = f' axisangle="{-math.sin(a):.12f} {math.cos(a):.12f} 0 {t:.12f}"' if t else ""
    pos = " ".join(f"{v:.12g}" if (ox, oy, t) != (0, 0, 0) else f"{v:g}" for v in centre)
    cap = f'<site name="cap" pos="{ox:.12g} {oy:.12g} 0"/>'
    return f'pos="{pos}"{turn}', cap


#: flat facets of a chamfered peg's cone (vertices on the true circles: the peg stays within r)
PEG_CHAMFER_FACETS = 256


def _frustum_vertices(r_cap: float, r_top: float, height: float, n: int = PEG_CHAMFER_FACETS) -> str:
    """Vertices of a peg's chamfer: n points on the cap's rim and n on the top circle, ``height``
    above it, in the peg's frame (its convex hull is what MuJoCo collides)."""
    pts = []
    for rad, z in ((r_cap, 0.0), (r_top, height)):
        for k in range(n):
            a = 2.0 * math.pi * (k + 0.5) / n
            pts.append(f"{rad * math.cos(a):.9f} {rad * math.sin(a):.9f} {z:.9f}")
    return " ".join(pts)


def _peg_geoms(peg: Peg, c: SceneConfig, friction: float) -> tuple[str, str, str]:
    """The peg's geoms (a cylinder; above a chamfer's mesh if it has one), the mesh asset, and
    the cap site."""
    r, length = m_from_mm(peg.radius_mm), m_from_mm(c.peg_length_mm)
    look = f'friction="{friction} 0 0" rgba="0.85 0.55 0.2 1"'
    if peg.chamfer_mm == 0:
        placement, cap = _peg_placement(c, length / 2)
        return (f'<geom name="peg" type="cylinder" size="{r} {length / 2}" {placement} {look} mass="0.13"/>',
                "", cap)
    up = m_from_mm(peg.chamfer_height_mm)
    body, cap = _peg_placement(c, up + (length - up) / 2)
    at_cap, _ = _peg_placement(c, 0.0)
    mesh = (f'<mesh name="peg_chamfer" vertex="{_frustum_vertices(m_from_mm(peg.cap_radius_mm), r, up)}" '
            'inertia="convex"/>')
    geoms = (f'<geom name="peg" type="cylinder" size="{r} {(length - up) / 2}" {body} {look} mass="0.13"/>'
             f'<geom name="peg_chamfer" type="mesh" mesh="peg_chamfer" {at_cap} {look} mass="0.002"/>')
    return geoms, mesh, cap


_OPTION = """
  <option timestep="0.001" integrator="implicitfast" cone="elliptic" solver="Newton"
          tolerance="1e-10" ccd_tolerance="1e-9" ccd_iterations="100" iterations="100"
          ls_iterations="50">
    <flag multiccd="enable" diagexact="enable"/>
  </option>
  <default>
    <geom solref="0.002 1" solimp="0.99 0.99 0.001 0.5 2" margin="0"/>
  </default>
"""


def _wedge_vertices(r1: float, r2: float, a0: float, a1: float, z0: float, z1: float,
                    chamfer: float = 0.0, chamfer_depth: float = 0.0) -> str:
    """Vertices of a prism whose inner/outer faces are tangent to r1/r2 on the sector [a0, a1].

    With a chamfer (radial width and depth), the inner top edge is cut by a plane from r1 at
    ``z1 - chamfer_depth`` to r1 + ``chamfer`` at ``z1``: a pentagonal prism, still convex.
    """
    half = 0.5 * (a1 - a0)
    ri, ro = r1 / math.cos(half), r2 / math.cos(half)
    section = [(ri, z0), (ro, z0), (ro, z1)]
    if chamfer > 0:
        section += [((r1 + chamfer) / math.cos(half), z1), (ri, z1 - chamfer_depth)]
    else:
        section.append((ri, z1))
    pts = [f"{rad * math.cos(a):.9f} {rad * math.sin(a):.9f} {z:.9f}" for rad, z in section for a in (a0, a1)]
    return " ".join(pts)


#: the simulated robot's reach around the tube axis: the cell refuses starts further out
MAX_START_MM = 200.0


def plate_radius_mm(peg: Peg) -> float:
    """The simulated plate's outer radius: wider than any start the cell accepts, plus the peg."""
    return MAX_START_MM + peg.radius_mm + 10.0


def build_mjcf(peg: Peg, tube: Tube, cfg: SceneConfig | None = None) -> str:
    """The MJCF XML of the cell: tube frame = world frame (axis z, top face z = 0)."""
    c = cfg or SceneConfig()
    r1, h = m_from_mm(tube.inner_radius_mm), m_from_mm(tube.height_mm)
    chamfer, chamfer_depth = m_from_mm(tube.chamfer_mm), m_from_mm(tube.chamfer_depth_mm)
    r2 = m_from_mm(plate_radius_mm(peg) if tube.outer_radius_mm is None else tube.outer_radius_mm)
    length = m_from_mm(c.peg_length_mm)
    n = c.segments
    rng = np.random.default_rng(c.flatness_seed)
    bumps = rng.normal(0.0, m_from_mm(c.flatness_mm), n) if c.flatness_mm > 0 else np.zeros(n)
    meshes, geoms = [], []
    for k in range(n if c.tube_present else 0):
        a0, a1 = 2 * math.pi * k / n, 2 * math.pi * (k + 1) / n
        verts = _wedge_vertices(r1, r2, a0, a1, -h, bumps[k], chamfer, chamfer_depth)
        meshes.append(f'<mesh name="seg{k}" vertex="{verts}"/>')
        geoms.append(f'<geom name="tube{k}" type="mesh" mesh="seg{k}" class="tube"/>')
    tilt = math.radians(c.tube_tilt_deg)
    az = math.radians(c.tube_tilt_azimuth_deg)
    # the tube top descends toward the azimuth: rotate about the horizontal axis perpendicular to it
    axis = f"{-math.sin(az):.9f} {math.cos(az):.9f} 0"
    kp = c.servo_kp_n_per_mm * 1e3  # N/m
    m = c.reflected_mass_kg
    kv = 2.0 * math.sqrt(kp * m)  # critically damped slides
    rot_inertia = 0.02  # kg m^2 reflected on the wrist hinges
    kp_rot = 2000.0
    kv_rot = 2.0 * math.sqrt(kp_rot * rot_inertia)
    compliance = ""
    if c.compliance_n_per_mm is not None:
        k_lat = c.compliance_n_per_mm * 1e3
        compliance = (
            f'<joint name="comp_x" type="slide" axis="1 0 0" stiffness="{k_lat}" damping="{0.2 * math.sqrt(k_lat * 0.2):.4f}"/>'
            f'<joint name="comp_y" type="slide" axis="0 1 0" stiffness="{k_lat}" damping="{0.2 * math.sqrt(k_lat * 0.2):.4f}"/>'
        )
    friction = max(c.friction, 0.0)
    peg_geoms, peg_mesh, cap_site = _peg_geoms(peg, c, friction)
    return f"""<mujoco model="pegtube_cell">
  <compiler angle="radian" autolimits="true"/>
  {_OPTION}
  <default>
    <default class="tube"><geom friction="{friction} 0.0 0.0" rgba="0.72 0.74 0.78 1"/></default>
  </default>
  <asset>
    {''.join(meshes)}{peg_mesh}
    <texture name="grid" type="2d" builtin="checker" rgb1="0.22 0.24 0.27" rgb2="0.3 0.32 0.35" width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="8 8"/>
  </asset>
  <visual><global offwidth="960" offheight="720"/><quality shadowsize="2048"/></visual>
  <worldbody>
    <light pos="0.05 -0.08 0.25" dir="-0.2 0.3 -1" diffuse="0.9 0.9 0.9"/>
    <geom name="table" type="plane" pos="0 0 {-h}" size="0.3 0.3 0.01" material="grid" friction="{friction} 0 0"/>
    <body name="tube" mocap="true" pos="0 0 0" axisangle="{axis} {tilt:.12f}">
      {''.join(geoms)}
    </body>
    <camera name="side" pos="0.162 0.059 0.140" xyaxes="-0.355 0.935 0.000 -0.526 -0.199 0.827" fovy="35"/>
    <body name="carriage_x" pos="0 0 0">
      <joint name="x" type="slide" axis="1 0 0" armature="{m}" damping="0"/>
      <inertial pos="0 0 0" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>
      <body name="carriage_y">
        <joint name="y" type="slide" axis="0 1 0" armature="{m}"/>
        <inertial pos="0 0 0" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>
        <body name="carriage_z">
          <joint name="z" type="slide" axis="0 0 1" armature="{m}"/>
          <inertial pos="0 0 0" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>
          <body name="wrist_azimuth">
            <joint name="azimuth" type="hinge" axis="0 0 1" armature="{rot_inertia}"/>
            <inertial pos="0 0 0" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>
            <body name="wrist_tilt">
              <joint name="tilt" type="hinge" axis="0 1 0" armature="{rot_inertia}"/>
              <inertial pos="0 0 0" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>
              <body name="flange">
                <joint name="spin" type="hinge" axis="0 0 1" armature="{rot_inertia}"/>
                <inertial pos="0 0 0" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>
                <body name="gripper">
                  <site name="ft" pos="0 0 {length}"/>
                  {compliance}
                  <inertial pos="0 0 {length / 2}" mass="0.2" diaginertia="1e-4 1e-4 1e-5"/>
                  {cap_site}
                  {peg_geoms}
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="ax" joint="x" kp="{kp}" kv="{kv}"/>
    <position name="ay" joint="y" kp="{kp}" kv="{kv}"/>
    <position name="az" joint="z" kp="{kp}" kv="{kv}"/>
    <position name="aazimuth" joint="azimuth" kp="{kp_rot}" kv="{kv_rot}"/>
    <position name="atilt" joint="tilt" kp="{kp_rot}" kv="{kv_rot}"/>
    <position name="aspin" joint="spin" kp="{kp_rot}" kv="{kv_rot}"/>
  </actuator>
  <sensor>
    <force name="ft_force" site="ft"/>
    <torque name="ft_torque" site="ft"/>
  </sensor>
</mujoco>
"""
