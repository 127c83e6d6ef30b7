"""Where a trial came from: trial → job → stages → checkpoints (sha256) → demo dataset hash → commit."""
