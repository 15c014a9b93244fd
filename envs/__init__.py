"""Environments: finite MDPs (book toy MDPs, gymnasium toy-text) and factories."""
