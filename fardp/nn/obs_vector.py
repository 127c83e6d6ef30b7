"""The slow observation as one global condition vector (for the conv-UNet baselines): per observation
step, proprioception plus either object poses or pooled camera features, concatenated over steps."""
from __future__ import annotations

import torch
import torch.nn as nn

from fardp.interfaces import IMAGES, LOWDIM, PROPRIO
from fardp.nn.encoders import ImageEncoder, MLPToken


class ObsVectorEncoder(nn.Module):
    def __init__(self, obs: str, d_model: int, obs_steps: int, lowdim_dim: int = 0, n_cameras: int = 2,
                 cnn_widths: tuple[int, ...] = (16, 32, 64), token_grid: int = 3):
        super().__init__()
        self.obs = obs
        self.proprio = MLPToken(9, d_model)
        if obs == "images":
            self.images = ImageEncoder(cnn_widths, d_model, token_grid)
            n_feat = 1 + n_cameras
        else:
            if lowdim_dim <= 0:
                raise ValueError("the low-dim observation option needs lowdim_dim > 0")
            self.lowdim = MLPToken(lowdim_dim, d_model)
            n_feat = 2
        self.out_dim = d_model * n_feat * obs_steps

    def forward(self, batch: dict) -> torch.Tensor:
        """-> (B, out_dim); the wrench is not an input."""
        proprio = batch[PROPRIO]  # (B, h_o, 9)
        B, ho, _ = proprio.shape
        feats = [self.proprio(proprio)[:, :, None]]  # (B, h_o, 1, d)
        if self.obs == "images":
            imgs = batch[IMAGES]  # (B, h_o, C, 3, H, W)
            t = self.images(imgs.flatten(0, 2)).mean(1)  # (B*h_o*C, d): spatial tokens pooled
            feats.append(t.view(B, ho, imgs.shape[2], -1))  # (B, h_o, C, d)
        else:
            feats.append(self.lowdim(batch[LOWDIM])[:, :, None])  # (B, h_o, 1, d)
        return torch.cat(feats, dim=2).flatten(1)
