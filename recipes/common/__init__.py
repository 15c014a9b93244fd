"""What every recipe shares, once: config and CLI, run directory and logging, progress, seeding, checkpoints."""
