"""Which feet touch the ground, read from the plant's (sampled) contact results."""

from __future__ import annotations

import numpy as np

from ferl_drake.model import FOOT_BODIES


class FootContacts:
    """Per-foot contact flags and normal force sums from MultibodyPlant contact results
    (`feet`: body names; Ranger Max's two by default, ``flags`` and ``forces`` for those two).

    With the plant's sampled output ports (the default), the contact results are state of the
    last step, so reading them costs no extra contact solve.
    """

    def __init__(self, plant, feet=FOOT_BODIES):
        self.plant = plant
        self._feet = [int(plant.GetBodyByName(n).index()) for n in feet]
        self._world = int(plant.world_body().index())
        self._port = plant.get_contact_results_output_port()

    def feet_and_body(self, plant_context) -> tuple[tuple[bool, ...], bool]:
        """One pass over the contact pairs: a flag per foot (in the order given), and whether
        any body other than the feet touches the ground (the world) — a torso or shank
        dragging on it, which the feet's flags do not show."""
        results = self._port.Eval(plant_context)
        feet, world = self._feet, self._world
        out, body = [False] * len(feet), False
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            a, b = int(info.bodyA_index()), int(info.bodyB_index())
            for k, f in enumerate(feet):
                if a == f or b == f:
                    out[k] = True
            body = body or (a == world and b not in feet) or (b == world and a not in feet)
        return tuple(out), body

    def any_on_ground(self, plant_context) -> bool:
        """Does any of the bodies given touch the ground (the world) in the last step? A pair
        with another of the robot's bodies does not count."""
        results = self._port.Eval(plant_context)
        mine, world = self._feet, self._world
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            a, b = int(info.bodyA_index()), int(info.bodyB_index())
            if (a == world and b in mine) or (b == world and a in mine):
                return True
        return False

    def body_on_ground(self, plant_context) -> bool:
        """Does any body other than the feet touch the ground in the last step?"""
        return self.feet_and_body(plant_context)[1]

    def all_flags(self, plant_context) -> tuple[bool, ...]:
        """One flag per foot (any number of feet, in the order given)."""
        return self.feet_and_body(plant_context)[0]

    def forces(self, plant_context) -> np.ndarray:
        """[left, right] total contact force magnitudes on each foot (N)."""
        results = self._port.Eval(plant_context)
        out = np.zeros(2)
        left, right = self._feet
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            a, b = int(info.bodyA_index()), int(info.bodyB_index())
            f = info.contact_force()
            mag = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]) ** 0.5
            if a == left or b == left:
                out[0] += mag
            if a == right or b == right:
                out[1] += mag
        return out

    def flags(self, plant_context) -> tuple[bool, bool]:
        """(left, right): does any contact pair of the last step involve that foot?"""
        results = self._port.Eval(plant_context)
        left_foot, right_foot = self._feet
        left = right = False
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            a, b = int(info.bodyA_index()), int(info.bodyB_index())
            left = left or a == left_foot or b == left_foot
            right = right or a == right_foot or b == right_foot
            if left and right:
                break
        return left, right
