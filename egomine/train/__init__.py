"""Reference GAT trainer: model, losses, data, training, checkpoints and evaluation."""

from egomine.train.data import AED_CLASSES, GatEvalSplit
from egomine.train.gat import GAT, GATConfig, dice_loss, focal_loss
from egomine.train.trainer import TrainResult, evaluate_gat, load_gat, save_gat, train_gat

__all__ = [
    "AED_CLASSES",
    "GAT",
    "GATConfig",
    "GatEvalSplit",
    "TrainResult",
    "dice_loss",
    "evaluate_gat",
    "focal_loss",
    "load_gat",
    "save_gat",
    "train_gat",
]
