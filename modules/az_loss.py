"""AlphaZero's loss (book 14.3) as a TorchRL LossModule: l = −πᵀ log p + (z − v)², weight decay in the optimiser.

    network = TensorDictModule(net, in_keys=["observation"], out_keys=["logits", "state_value"])
    loss = AlphaZeroLoss(network)
    out = loss(batch)                       # batch: observation, pi (visit distribution), z (game outcome)
    (out["loss_policy"] + out["loss_value"]).backward()
"""

from __future__ import annotations

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torchrl.objectives import LossModule


class AlphaZeroLoss(LossModule):
    def __init__(self, network: TensorDictModule):
        super().__init__()
        self.network = network

    def forward(self, batch: TensorDict) -> TensorDict:
        out = self.network(batch.select("observation").clone(False))
        log_p = torch.log_softmax(out["logits"], dim=-1)
        loss_policy = -(batch["pi"] * log_p).sum(-1).mean()  # cross-entropy to the search's π
        loss_value = (batch["z"] - out["state_value"]).pow(2).mean()  # the book: MSE to the outcome z
        with torch.no_grad():
            top1 = (out["logits"].argmax(-1) == batch["pi"].argmax(-1)).float().mean()
        return TensorDict({"loss_policy": loss_policy, "loss_value": loss_value, "policy_top1": top1}, batch_size=[])
