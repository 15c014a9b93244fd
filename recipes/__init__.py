"""One runnable recipe per algorithm of The Art of Reinforcement Learning: ``python -m recipes.<name>``."""
