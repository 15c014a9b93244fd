"""``--fast-path auto|off|require``: one decision per run of which parts run on plain tensors.

    routes = FastPath(cfg.fast_path).decide(collection=source, loss=loss_module, evaluation=evaluate)
    # {"collection": {"fast": True}, "loss": {"fast": False, "why": "ClipPPOLoss has no fast path ..."}, ...}

Three parts of a deep recipe can skip TorchRL's TensorDict bookkeeping: the collection (recipes/common/
collector_source.CollectorSource), the loss (modules/pg_losses.LeanClipPPOLoss, modules/dqn_loss.LeanDQNLoss) and
the evaluation (ReturnEvaluator). Each takes the same results either way (the equality tests run both). A
component offers a fast path by two methods:

    fast_path_why_not() -> str | None    None: it can run fast; else why not, in one sentence
    use_fast_path(on: bool)              the run's decision, made once, before the first batch

and it can run fast only through the tensor forms its networks declare (modules/tensor_form.py). A component
without these methods (a user's own, TorchRL's ClipPPOLoss) runs as it is and is reported as not fast.

    auto     each part runs fast where it can; a part that cannot prints why, once, at the start
    off      every part takes TorchRL's own path
    require  a part that cannot run fast stops the run at once (exit 2), naming the part and the component

config.json and summary.json record the decision under ``paths``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from envs.errors import ConfigError

MODES = ("auto", "off", "require")
PARTS = ("collection", "loss", "evaluation")


@dataclass
class FastPathOption:
    """The option of every deep recipe that has fast paths (the DQN family, the policy gradients, PPO, PPO + RND,
    distributed PPO)."""

    fast_path: Literal["auto", "off", "require"] = "auto"
    """auto: the collection, the loss and the evaluation each run on plain tensors where the run's components
    declare tensor forms (the same numbers, bit for bit), and a part that cannot says why at the start; off:
    TorchRL's own paths everywhere; require: stop at once (exit 2) if a part cannot run fast. config.json and
    summary.json record which path each part took ("paths")"""

    def check_fast_path(self) -> None:
        if self.fast_path not in MODES:
            raise ConfigError("fast_path", self.fast_path, "one of " + ", ".join(MODES))


def why_not(component) -> str | None:
    """Why ``component`` cannot run fast (None: it can)."""
    ask = getattr(component, "fast_path_why_not", None)
    if ask is None:
        return f"{type(component).__name__} has no fast path (it runs as it is)"
    return ask()


class FastPath:
    """The run's decision for each part, from ``mode`` (see the module docstring)."""

    def __init__(self, mode: str):
        if mode not in MODES:
            raise ConfigError("fast_path", mode, "one of " + ", ".join(MODES))
        self.mode = mode
        self.routes: dict[str, dict] = {}

    def decide(self, **parts) -> dict:
        """Decides each ``part=component`` (collection, loss, evaluation), tells the components and returns the
        routes {part: {"fast": bool, "why": sentence where not fast}}."""
        for part, component in parts.items():
            if part not in PARTS:
                raise ValueError(f"unknown part {part!r}; the parts are {PARTS}")
            reason = why_not(component)
            if self.mode == "off":
                reason = "--fast-path off"
            elif reason is not None and self.mode == "require":
                raise ConfigError("fast_path", "require", f"the {part} ({type(component).__name__}) cannot run fast: "
                                  f"{reason}. Use --fast-path auto to run it on TorchRL's path")
            if hasattr(component, "use_fast_path"):
                component.use_fast_path(reason is None)
            self.routes[part] = {"fast": True} if reason is None else {"fast": False, "why": reason}
        return self.routes

    def fallbacks(self) -> list[str]:
        """One line per part that does not run fast although fast was asked for (auto), for the start of a run."""
        if self.mode == "off":
            return []
        return [f"fast path: the {part} runs on TorchRL's path: {route['why']}"
                for part, route in self.routes.items() if not route["fast"]]
