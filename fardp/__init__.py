"""fardp: FA-RDP, a frequency-adaptive reactive visual-force diffusion policy, and its lab tooling."""
__version__ = "0.1.0"
