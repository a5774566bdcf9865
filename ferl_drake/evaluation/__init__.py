"""Evaluation: the episode loop every study shares, the 50-episode protocol, the paper's claims."""
