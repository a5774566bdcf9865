"""The one stepping function every consumer shares: Drake's Simulator plus a unit quaternion.

Drake's discrete MultibodyPlant integrates the floating base's quaternion without projecting it
back onto the unit sphere (drake issue 14800). Its own kinematics normalize before use, so the
motion is right, but the state's norm grows (1.09 after 10 s of running here) and everything
that reads the state raw — the policy's observation, the reward's angles, a return map's
section state — sees a drifting value. ``FerlSimulator`` steps the diagram one plant step at a
time and renormalizes the quaternion after each, so env, ``record``, return maps and a user's
own loop all step the same mended system. ``PlantOptions(unit_quaternion=False)`` keeps the
old, drifting physics (how policies shipped before the mend were trained).
"""

from __future__ import annotations

import math

from pydrake.systems.analysis import Simulator


class FerlSimulator:
    """A Drake ``Simulator`` whose plant state keeps a unit base quaternion.

    The methods used by this package (``Initialize``, ``AdvanceTo``, ``AdvancePendingEvents``,
    ``get_context``, ``get_mutable_context``) have Drake's names and meaning; anything else is
    forwarded to the wrapped Simulator (``.simulator``).

    :param system: the diagram to step
    :param context: its root context (None: a default one)
    :param plant: the MultibodyPlant inside ``system`` whose floating base is renormalized;
        None (or a plant without a quaternion floating base) steps exactly as Drake does
    :param renormalize: False: step exactly as Drake does (the drifting quaternion)
    """

    def __init__(self, system, context=None, *, plant=None, renormalize: bool = True):
        self.simulator = Simulator(system, context) if context is not None else \
            Simulator(system)
        self._plant = None
        self._start = 0
        if plant is not None and renormalize:
            bodies = [plant.get_body(i) for i in plant.GetFloatingBaseBodies()]
            quat = [b for b in bodies if b.has_quaternion_dofs()]
            if len(quat) > 1:
                raise ValueError("FerlSimulator renormalizes one floating base; the plant "
                                 f"has {len(quat)}")
            if quat:
                self._plant, self._start = plant, quat[0].floating_positions_start()
                self._dt = plant.time_step()
                if not self._dt > 0:
                    raise ValueError("FerlSimulator steps a discrete plant (time_step > 0)")
        context = self.simulator.get_mutable_context()
        self._plant_context = self._plant.GetMyMutableContextFromRoot(context) \
            if self._plant is not None else None

    def __getattr__(self, name):
        return getattr(self.simulator, name)

    @property
    def renormalizes(self) -> bool:
        """Whether this simulator keeps the quaternion a unit one."""
        return self._plant is not None

    def get_context(self):
        return self.simulator.get_context()

    def get_mutable_context(self):
        return self.simulator.get_mutable_context()

    def Initialize(self):
        self._normalize()
        return self.simulator.Initialize()

    def AdvancePendingEvents(self):
        return self.simulator.AdvancePendingEvents()

    def AdvanceTo(self, t: float):
        """Advances to time ``t``, one plant step at a time, renormalizing after each."""
        if self._plant is None:
            return self.simulator.AdvanceTo(t)
        dt = self._dt
        now = self.simulator.get_context().get_time()
        # The plant updates at multiples of dt; stop at each boundary in (now, t].
        k = math.floor(now / dt + 1e-9) + 1
        status = None
        while k * dt <= t + 1e-12 * max(1.0, abs(t)):
            target = min(k * dt, t)
            status = self.simulator.AdvanceTo(target)
            self._normalize()
            k += 1
        if self.simulator.get_context().get_time() < t:
            status = self.simulator.AdvanceTo(t)
        return status

    def _normalize(self) -> None:
        if self._plant is None:
            return
        pc, s = self._plant_context, self._start
        q = self._plant.GetPositions(pc)
        n = math.sqrt(q[s] ** 2 + q[s + 1] ** 2 + q[s + 2] ** 2 + q[s + 3] ** 2)
        if n != 1.0 and n > 0.0:
            q[s:s + 4] /= n
            self._plant.SetPositions(pc, q)
