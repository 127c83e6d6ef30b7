from fardp.diffusion.schedule import NoiseSchedule, squaredcos_cap_v2_betas

__all__ = ["NoiseSchedule", "squaredcos_cap_v2_betas"]
