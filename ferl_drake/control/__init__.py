"""Drake systems of the FERL controller: feedforward, observation, neural policy, latch."""
