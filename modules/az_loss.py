"""AlphaZero's loss (book 14.3) as a TorchRL LossModule: l = −πᵀ log p + (z − v)², weight decay in the optimiser.
With playout caps (a policy_weight per position, 0 for a fast search's move) the policy term averages over the
positions of weight 1 only; the value term over all.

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
        cross_entropy = -(batch["pi"] * log_p).sum(-1)  # to the search's π
        if "policy_weight" in batch.keys():  # playout caps: only full-search positions are policy targets
            w = batch["policy_weight"]
            loss_policy = (w * cross_entropy).sum() / w.sum().clamp_min(1.0)
        else:
            loss_policy = cross_entropy.mean()
        loss_value = (batch["z"] - out["state_value"]).pow(2).mean()  # the book: MSE to the outcome z
        with torch.no_grad():
            top1 = (out["logits"].argmax(-1) == batch["pi"].argmax(-1)).float().mean()
        return TensorDict({"loss_policy": loss_policy, "loss_value": loss_value, "policy_top1": top1}, batch_size=[])
