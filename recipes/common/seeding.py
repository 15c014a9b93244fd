"""Seeding: one seed fixes every random stream a recipe uses."""

import random

import numpy as np
import torch


def seed_everything(seed: int) -> torch.Generator:
    """Seeds Python, NumPy and torch, and applies the process settings results depend on (one thread, no
    distribution argument checks: recipes/common/config.apply_run_settings), as the CLI does; returns a
    torch.Generator that the recipe passes to all sampling."""
    from recipes.common.config import apply_run_settings

    apply_run_settings()
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)
    return torch.Generator().manual_seed(seed)
