"""Part I: dynamic programming, Monte Carlo and temporal-difference methods over finite MDPs.

Sampling methods run B independent copies ("runs") at once: value tables are [B, S] or [B, S, A].
"""
