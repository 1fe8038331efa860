"""agents: Stable-Baselines3 agents trained on HRMAvoid-v0 and compared with the ELM expert."""
