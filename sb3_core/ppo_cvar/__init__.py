from sb3_core.ppo_cvar.ppo_cvar import PPOCVaR

__all__ = ["PPOCVaR"]
