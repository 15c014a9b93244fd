"""What every recipe shares, once: config and CLI, run directory and logging, progress, seeding, checkpoints."""

import importlib.util
import sys

# tensordict 0.14's TensorDict.from_any, called for every tensor a TensorDictModule writes (each policy and value
# call, several per loss), ends in importlib.util.find_spec("pandas"): 78 µs a call here, a walk over sys.path
# every time when pandas is not installed. A None entry in sys.modules answers the same "not installed" at once.
if "pandas" not in sys.modules and importlib.util.find_spec("pandas") is None:
    sys.modules["pandas"] = None
