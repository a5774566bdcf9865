"""Writes every version of the Ranger Max model, models/ranger_max_v<N>.sdf, from the numbers
below (docs/model.md explains them).

A model edit is a new version: add it to VERSIONS with what changed (never change an existing
version's numbers: the policies trained on it run on it), run
`python models/generate_ranger_max.py`, and point resources.CURRENT_MODEL at it. Tests check
the committed SDFs are what this script writes and hold each version's hash.
"""

from __future__ import annotations

import sys
from pathlib import Path

# --- dimensions (m), masses (kg); see docs/model.md for the reasoning -------------------------
TORSO = dict(mass=30.0, size=(0.25, 0.36, 0.60), com_z=0.25)  # box centre above the hip axis
HEAD_RADIUS, HEAD_Z = 0.10, 0.66  # visual only, its mass is part of the torso
HIP_Y = 0.10  # lateral offset of each hip joint from the pelvis centre
HIP_LINK = dict(mass=0.5, radius=0.05)  # roll-to-pitch yoke
THIGH = dict(mass=5.0, length=0.45, radius=0.055, com=0.40)  # com: fraction of length from hip
SHANK = dict(mass=3.0, length=0.45, radius=0.045, com=0.40)
FOOT = dict(mass=1.0, size=(0.24, 0.10, 0.05), heel=0.07, ankle_height=0.06)
SOLE_SPHERE_R = 0.01  # four per foot, at the sole corners
KNEE_SPHERE_R = 0.05  # knee-cap contact, only touches when falling
TORSO_SPHERE_R = 0.03  # eight torso corners, only touch when fallen
ROTOR_INERTIA = 0.02  # reflected inertia of each chain drive (kg m^2)
EFFORT, VELOCITY = 200.0, 10.0  # paper: ~200 Nm and ~10 rad/s peak per joint
LIMITS = {  # rad; flexion / dorsiflexion / abduction positive
    "hip_roll": (-0.5, 0.5),
    "hip_pitch": (-1.0, 2.0),
    "knee": (0.0, 2.5),
    "ankle": (-1.0, 0.8),
}
FRICTION = 1.0
POINT_STIFFNESS = 2.0e5  # N/m per contact point of the knees and torso
# N/m per sole sphere: 8e4 a flat foot, of the order of a human heel pad and shoe in series.
# The v1 model's 2e5 let a landing foot sink ~v·dt at the 0.01 s step and be thrown out again
# (a stance-foot bounce the policies exploited; docs/stance_bounce.md).
SOLE_STIFFNESS = 2.0e4
SOLE_STIFFNESS_V1 = 2.0e5
RELAXATION_TIME = 0.05  # s, dissipation for discrete_contact_approximation "sap"
HUNT_CROSSLEY = 20.0  # s/m, dissipation for "lagged" / "similar" (restitution ~0)


def box_inertia(m, x, y, z):
    return (m / 12 * (y * y + z * z), m / 12 * (x * x + z * z), m / 12 * (x * x + y * y))


def rod_inertia(m, length, r):
    transverse = m * (3 * r * r + length * length) / 12
    return (transverse, transverse, m * r * r / 2)


def inertial(m, ixyz, pose=(0, 0, 0)):
    ixx, iyy, izz = ixyz
    px, py, pz = pose
    return f"""      <inertial>
        <pose>{px:g} {py:g} {pz:g} 0 0 0</pose>
        <mass>{m:g}</mass>
        <inertia><ixx>{ixx:.6g}</ixx><iyy>{iyy:.6g}</iyy><izz>{izz:.6g}</izz>
          <ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia>
      </inertial>"""


def material(rgba):
    return f"<material><diffuse>{rgba}</diffuse></material>"


def contact_props(stiffness=POINT_STIFFNESS, dissipation=HUNT_CROSSLEY):
    return f"""<drake:proximity_properties>
            <drake:mu_dynamic>{FRICTION}</drake:mu_dynamic>
            <drake:mu_static>{FRICTION}</drake:mu_static>
            <drake:point_contact_stiffness>{stiffness:g}</drake:point_contact_stiffness>
            <drake:relaxation_time>{RELAXATION_TIME:g}</drake:relaxation_time>
            <drake:hunt_crossley_dissipation>{dissipation:g}</drake:hunt_crossley_dissipation>
          </drake:proximity_properties>"""


def sphere_collision(name, pos, r, stiffness=POINT_STIFFNESS, dissipation=HUNT_CROSSLEY):
    return f"""      <collision name="{name}">
        <pose>{pos[0]:g} {pos[1]:g} {pos[2]:g} 0 0 0</pose>
        <geometry><sphere><radius>{r:g}</radius></sphere></geometry>
          {contact_props(stiffness, dissipation)}
      </collision>"""


def link(name, pose, body):
    return f"""    <link name="{name}">
      <pose relative_to="{pose[0]}">{pose[1]}</pose>
{body}
    </link>"""


def joint(name, parent, child, axis, limits, effort=EFFORT, velocity=VELOCITY,
          rotor_inertia=ROTOR_INERTIA):
    lo, hi = limits
    return f"""    <joint name="{name}" type="revolute">
      <parent>{parent}</parent>
      <child>{child}</child>
      <axis>
        <xyz expressed_in="__model__">{axis}</xyz>
        <limit><lower>{lo}</lower><upper>{hi}</upper><effort>{effort:g}</effort><velocity>{velocity:g}</velocity></limit>
        <dynamics><damping>0</damping></dynamics>
      </axis>
      <drake:rotor_inertia>{rotor_inertia:g}</drake:rotor_inertia>
      <drake:gear_ratio>1</drake:gear_ratio>
    </joint>"""


def torso():
    sx, sy, sz = TORSO["size"]
    cz = TORSO["com_z"]
    corners = [
        sphere_collision(f"torso_corner_{i}", (x, y, z), TORSO_SPHERE_R)
        for i, (x, y, z) in enumerate(
            (x, y, z)
            for x in (-sx / 2, sx / 2)
            for y in (-sy / 2, sy / 2)
            for z in (cz - sz / 2, cz + sz / 2)
        )
    ]
    body = "\n".join(
        [
            inertial(TORSO["mass"], box_inertia(TORSO["mass"], sx, sy, sz), (0, 0, cz)),
            f"""      <visual name="torso_visual">
        <pose>0 0 {cz:g} 0 0 0</pose>
        <geometry><box><size>{sx:g} {sy:g} {sz:g}</size></box></geometry>
        {material("0.20 0.35 0.65 1")}
      </visual>
      <visual name="head_visual">
        <pose>0 0 {HEAD_Z:g} 0 0 0</pose>
        <geometry><sphere><radius>{HEAD_RADIUS:g}</radius></sphere></geometry>
        {material("0.85 0.85 0.85 1")}
      </visual>""",
            *corners,
        ]
    )
    return f"""    <link name="torso">
{body}
    </link>"""


def leg(side, sole_stiffness, sole_dissipation=HUNT_CROSSLEY, sole_radius=SOLE_SPHERE_R):
    s = 1.0 if side == "left" else -1.0
    tl, sl = THIGH["length"], SHANK["length"]
    fx, fy, fz = FOOT["size"]
    ah = FOOT["ankle_height"]
    foot_cx = fx / 2 - FOOT["heel"]
    sole_z = -ah + sole_radius  # the spheres' lowest points on the sole plane
    soles = [
        sphere_collision(f"{side}_sole_{i}", (x, y, sole_z), sole_radius, sole_stiffness,
                         sole_dissipation)
        for i, (x, y) in enumerate(
            (x, y) for x in (-FOOT["heel"], fx - FOOT["heel"]) for y in (-0.04, 0.04)
        )
    ]
    color = "0.75 0.30 0.20 1" if side == "left" else "0.30 0.60 0.30 1"
    parts = [
        link(
            f"{side}_hip",
            ("torso", f"0 {s * HIP_Y:g} 0 0 0 0"),
            inertial(HIP_LINK["mass"], (1e-3, 1e-3, 1e-3))
            + f"""
      <visual name="{side}_hip_visual">
        <geometry><sphere><radius>{HIP_LINK["radius"]:g}</radius></sphere></geometry>
        {material("0.3 0.3 0.3 1")}
      </visual>""",
        ),
        link(
            f"{side}_thigh",
            (f"{side}_hip", "0 0 0 0 0 0"),
            inertial(
                THIGH["mass"],
                rod_inertia(THIGH["mass"], tl, THIGH["radius"]),
                (0, 0, -THIGH["com"] * tl),
            )
            + f"""
      <visual name="{side}_thigh_visual">
        <pose>0 0 {-tl / 2:g} 0 0 0</pose>
        <geometry><capsule><radius>{THIGH["radius"]:g}</radius><length>{tl - 2 * THIGH["radius"]:g}</length></capsule></geometry>
        {material(color)}
      </visual>""",
        ),
        link(
            f"{side}_shank",
            (f"{side}_thigh", f"0 0 {-tl:g} 0 0 0"),
            inertial(
                SHANK["mass"],
                rod_inertia(SHANK["mass"], sl, SHANK["radius"]),
                (0, 0, -SHANK["com"] * sl),
            )
            + f"""
      <visual name="{side}_shank_visual">
        <pose>0 0 {-sl / 2:g} 0 0 0</pose>
        <geometry><capsule><radius>{SHANK["radius"]:g}</radius><length>{sl - 2 * SHANK["radius"]:g}</length></capsule></geometry>
        {material(color)}
      </visual>
"""
            + sphere_collision(f"{side}_knee_cap", (0.0, 0.0, 0.0), KNEE_SPHERE_R),
        ),
        link(
            f"{side}_foot",
            (f"{side}_shank", f"0 0 {-sl:g} 0 0 0"),
            inertial(FOOT["mass"], box_inertia(FOOT["mass"], fx, fy, fz), (foot_cx, 0, -ah + fz / 2))
            + f"""
      <visual name="{side}_foot_visual">
        <pose>{foot_cx:g} 0 {-ah + fz / 2:g} 0 0 0</pose>
        <geometry><box><size>{fx:g} {fy:g} {fz:g}</size></box></geometry>
        {material("0.15 0.15 0.15 1")}
      </visual>
"""
            + "\n".join(soles),
        ),
        joint(f"{side}_hip_roll", "torso", f"{side}_hip", f"{s:g} 0 0", LIMITS["hip_roll"]),
        joint(f"{side}_hip_pitch", f"{side}_hip", f"{side}_thigh", "0 -1 0", LIMITS["hip_pitch"]),
        joint(f"{side}_knee", f"{side}_thigh", f"{side}_shank", "0 1 0", LIMITS["knee"]),
        joint(f"{side}_ankle", f"{side}_shank", f"{side}_foot", "0 -1 0", LIMITS["ankle"]),
    ]
    return "\n".join(parts)


def sdf_text(sole_stiffness: float = SOLE_STIFFNESS, sole_dissipation: float = HUNT_CROSSLEY,
             sole_radius: float = SOLE_SPHERE_R) -> str:
    """The model's SDF; the sole arguments make the contact variants of studies
    (analysis/stance_bounce.py: ``variant``)."""
    return f"""<?xml version="1.0"?>
<!-- Generated by models/generate_ranger_max.py: edit that script, not this file. -->
<sdf version="1.9" xmlns:drake="http://drake.mit.edu">
  <model name="ranger_max">
{torso()}
{leg("left", sole_stiffness, sole_dissipation, sole_radius)}
{leg("right", sole_stiffness, sole_dissipation, sole_radius)}
  </model>
</sdf>
"""


# version -> sdf_text's arguments: v1 the first model (stiff soles), v2 the soles softened
# (docs/stance_bounce.md).
VERSIONS = {"ranger_max_v1": {"sole_stiffness": SOLE_STIFFNESS_V1},
            "ranger_max_v2": {"sole_stiffness": SOLE_STIFFNESS}}


def variant(version: str, stiffness: float = 1.0, dissipation: float = 1.0,
            sole_radius: float | None = None) -> str:
    """A version's SDF with its soles' contact stiffness and dissipation scaled, or their
    spheres' radius set (m; the lowest point stays on the sole plane): for studies, never
    shipped."""
    kw = dict(VERSIONS[version])
    kw["sole_stiffness"] = kw.get("sole_stiffness", SOLE_STIFFNESS) * stiffness
    kw["sole_dissipation"] = HUNT_CROSSLEY * dissipation
    if sole_radius is not None:
        kw["sole_radius"] = sole_radius
    return sdf_text(**kw)


if __name__ == "__main__":
    for version, kw in VERSIONS.items():
        out = Path(__file__).with_name(f"{version}.sdf")
        out.write_text(sdf_text(**kw))
        print(f"wrote {out}", file=sys.stderr)
