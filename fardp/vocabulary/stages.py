"""The pipeline's stages, in order, and the training stages among them (what each trains depends on the method:
its registry entry lists the modules)."""
from __future__ import annotations

DEMOS, STAGE1, STAGE2, STAGE3, EVAL = "demos", "stage1", "stage2", "stage3", "eval"
STAGE_ORDER = (DEMOS, STAGE1, STAGE2, STAGE3, EVAL)
TRAINING_STAGES = (STAGE1, STAGE2, STAGE3)
