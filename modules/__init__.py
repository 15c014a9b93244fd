"""Algorithms as small functions over tensors (tabular methods) and TensorDict modules."""
