from sb3_core.trpo_u.trpo_u import TRPOU

__all__ = ["TRPOU"]
