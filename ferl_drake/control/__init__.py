"""Drake LeafSystems of the FERL controller: feedforward state machine, observation, neural policy."""
