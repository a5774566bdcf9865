"""PPO training of the three cases (stable-baselines3, the paper's Table 1), export to Drake."""
