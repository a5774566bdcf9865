"""The hidden-layer activations a policy may name, without torch (the config checks names here)."""

# Name in configs and policy files → the torch.nn class that control/actor.py builds.
TORCH_CLASSES = {"silu": "SiLU", "tanh": "Tanh", "relu": "ReLU"}
