"""Holds the feedback action of each control step for the feedforward's period input."""

from __future__ import annotations

from pydrake.systems.framework import LeafSystem


class ActionLatch(LeafSystem):
    """Samples its input at each control tick in an *unrestricted* update.

    Why: with sampled output ports the plant steps in an unrestricted update, which Drake's
    simulator applies before discrete updates. A feedforward tick reading the policy directly
    would then see the action of the *next* state. Sampling in an unrestricted update, beside
    the plant, hands the feedforward the action a_k = π(x_k) the plant stepped with, exactly
    as the Gymnasium env does. Only the closed-loop varied case needs it.
    """

    def __init__(self, size: int, period: float):
        super().__init__()
        self._in = self.DeclareVectorInputPort("u", size)
        self._held = self.DeclareDiscreteState(size)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._sample)
        self.DeclareStateOutputPort("y", self._held)

    def _sample(self, context, state):
        state.get_mutable_discrete_state(self._held).SetFromVector(self._in.Eval(context))
