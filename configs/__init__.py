"""The shipped training configs, one per case (ferl_drake.configs when installed)."""
