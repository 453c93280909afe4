"""The training progress bar: no ``Epoch 0/-2`` (training is one endless epoch, stopped on the
env-step budget; the bar's metrics show ``steps``, ``sps`` and ``train/SR``)."""

from __future__ import annotations

from typing import Any

from lightning.pytorch.callbacks import RichProgressBar


class GmnProgressBar(RichProgressBar):
    def _get_train_description(self, current_epoch: int) -> str:
        text = "Training"
        if len(self.validation_description) > len(text):
            text = f"{text:{len(self.validation_description)}}"  # equal widths: the bars do not flicker
        return text

    def get_metrics(self, trainer, pl_module) -> dict[str, Any]:
        items = super().get_metrics(trainer, pl_module)
        items.pop("v_num", None)  # the run folder's version number, not a metric
        return items
