"""Writes every version of the quadruped, models/quadruped_v<N>.sdf, from the numbers below
(docs/model.md#the-quadruped explains them).

A dog-size robot of 30 kg (between Unitree's Aliengo, 21 kg, and ANYmal C, 50 kg): a box
torso, four legs of three actuated joints (hip roll about x, hip pitch and knee about y), point
feet (a contact sphere on a foot body welded to the shank's end). The helpers (inertias,
contact properties, links) are the Ranger Max generator's. As there: a model edit is a new
version; tests/test_model.py checks the committed SDFs are what this script writes.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from models.generate_ranger_max import (  # noqa: E402
    box_inertia,
    inertial,
    link,
    material,
    rod_inertia,
    sphere_collision,
)
from models.generate_ranger_max import (
    joint as ranger_joint,
)

# --- dimensions (m), masses (kg) ---------------------------------------------------------------
TORSO = dict(mass=20.0, size=(0.60, 0.28, 0.14))
HIP_X, HIP_Y = 0.25, 0.13  # hip joints from the torso centre (fore +x, left +y)
HIP_LINK = dict(mass=0.8, radius=0.045)  # roll-to-pitch yoke with its motor
THIGH = dict(mass=1.2, length=0.25, radius=0.03, com=0.3)  # com: fraction of length from hip
SHANK = dict(mass=0.4, length=0.25, radius=0.018, com=0.4)
FOOT = dict(mass=0.1, radius=0.02)  # a point foot: one sphere
SOLE_STIFFNESS = 2.0e4  # N/m, the feet's (Ranger Max v2's soles')
POINT_STIFFNESS = 2.0e5  # N/m, knees and torso corners (touch only in a fall)
TORSO_SPHERE_R = 0.03
KNEE_SPHERE_R = 0.03
ROTOR_INERTIA = 0.005  # kg m², reflected inertia of each joint's gearbox
EFFORT, VELOCITY = 45.0, 20.0  # N m and rad/s per joint (Aliengo's 44 N m, 20 rad/s)
LIMITS = {"hip_roll": (-0.6, 0.6), "hip_pitch": (-2.0, 2.0), "knee": (0.2, 2.6)}
LEGS = {"lf": (HIP_X, HIP_Y), "rf": (HIP_X, -HIP_Y), "lh": (-HIP_X, HIP_Y),
        "rh": (-HIP_X, -HIP_Y)}  # the order of quadruped_gait: left/right fore, left/right hind


def joint(name, parent, child, axis, limits):
    return ranger_joint(name, parent, child, axis, limits, EFFORT, VELOCITY, ROTOR_INERTIA)


def torso():
    sx, sy, sz = TORSO["size"]
    corners = [sphere_collision(f"torso_corner_{i}", (x, y, z), TORSO_SPHERE_R)
               for i, (x, y, z) in enumerate((x, y, z) for x in (-sx / 2, sx / 2)
                                            for y in (-sy / 2, sy / 2)
                                            for z in (-sz / 2, sz / 2))]
    body = "\n".join([
        inertial(TORSO["mass"], box_inertia(TORSO["mass"], sx, sy, sz)),
        f"""      <visual name="torso_visual">
        <geometry><box><size>{sx:g} {sy:g} {sz:g}</size></box></geometry>
        {material("0.55 0.45 0.30 1")}
      </visual>""", *corners])
    return f"""    <link name="torso">
{body}
    </link>"""


def leg(name, x, y):
    tl, sl = THIGH["length"], SHANK["length"]
    color = "0.25 0.25 0.25 1" if name.endswith("f") else "0.45 0.45 0.45 1"
    return "\n".join([
        link(f"{name}_hip", ("torso", f"{x:g} {y:g} 0 0 0 0"),
             inertial(HIP_LINK["mass"], (1e-3, 1e-3, 1e-3)) + f"""
      <visual name="{name}_hip_visual">
        <geometry><sphere><radius>{HIP_LINK["radius"]:g}</radius></sphere></geometry>
        {material("0.2 0.2 0.2 1")}
      </visual>"""),
        link(f"{name}_thigh", (f"{name}_hip", "0 0 0 0 0 0"),
             inertial(THIGH["mass"], rod_inertia(THIGH["mass"], tl, THIGH["radius"]),
                      (0, 0, -THIGH["com"] * tl)) + f"""
      <visual name="{name}_thigh_visual">
        <pose>0 0 {-tl / 2:g} 0 0 0</pose>
        <geometry><capsule><radius>{THIGH["radius"]:g}</radius><length>{tl - 2 * THIGH["radius"]:g}</length></capsule></geometry>
        {material(color)}
      </visual>"""),
        link(f"{name}_shank", (f"{name}_thigh", f"0 0 {-tl:g} 0 0 0"),
             inertial(SHANK["mass"], rod_inertia(SHANK["mass"], sl, SHANK["radius"]),
                      (0, 0, -SHANK["com"] * sl)) + f"""
      <visual name="{name}_shank_visual">
        <pose>0 0 {-sl / 2:g} 0 0 0</pose>
        <geometry><capsule><radius>{SHANK["radius"]:g}</radius><length>{sl - 2 * SHANK["radius"]:g}</length></capsule></geometry>
        {material(color)}
      </visual>
""" + sphere_collision(f"{name}_knee_cap", (0.0, 0.0, 0.0), KNEE_SPHERE_R)),
        link(f"{name}_foot", (f"{name}_shank", f"0 0 {-sl:g} 0 0 0"),
             inertial(FOOT["mass"], (4e-6, 4e-6, 4e-6)) + f"""
      <visual name="{name}_foot_visual">
        <geometry><sphere><radius>{FOOT["radius"]:g}</radius></sphere></geometry>
        {material("0.1 0.1 0.1 1")}
      </visual>
""" + sphere_collision(f"{name}_sole", (0.0, 0.0, 0.0), FOOT["radius"], SOLE_STIFFNESS)),
        joint(f"{name}_hip_roll", "torso", f"{name}_hip", "1 0 0", LIMITS["hip_roll"]),
        joint(f"{name}_hip_pitch", f"{name}_hip", f"{name}_thigh", "0 -1 0", LIMITS["hip_pitch"]),
        joint(f"{name}_knee", f"{name}_thigh", f"{name}_shank", "0 1 0", LIMITS["knee"]),
        f"""    <joint name="{name}_ankle_weld" type="fixed">
      <parent>{name}_shank</parent>
      <child>{name}_foot</child>
    </joint>"""])


def sdf_text() -> str:
    legs = "\n".join(leg(n, x, y) for n, (x, y) in LEGS.items())
    return f"""<?xml version="1.0"?>
<!-- Generated by models/generate_quadruped.py: edit that script, not this file. -->
<sdf version="1.9" xmlns:drake="http://drake.mit.edu">
  <model name="quadruped">
{torso()}
{legs}
  </model>
</sdf>
"""


VERSIONS = {"quadruped_v1": {}}


if __name__ == "__main__":
    for version, kw in VERSIONS.items():
        out = Path(__file__).with_name(f"{version}.sdf")
        out.write_text(sdf_text(**kw))
        print(f"wrote {out}", file=sys.stderr)
