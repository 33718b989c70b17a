"""capbench agents: CLAC, SAC and MIRL as stable-baselines3 algorithms (built in the agents issue)."""
