"""Learning: depth autoencoder, CFM velocity field, training, ODE inference, checkpoints.

Public API (see each module's docstring for the formulas and conventions):

* :class:`PairsDataset` (``from_npz`` / ``to_npz``; the ``.npz`` keys in :mod:`model.dataset`)
* :func:`train_autoencoder(images, config=None, progress=None, should_cancel=None)
  <model.train_ae.train_autoencoder>` → ``(ae_bytes, metrics)``
* :func:`train_cfm(pairs_dataset, ae_bytes, config=None, progress=None, should_cancel=None)
  <model.train_cfm.train_cfm>` → ``(cfm_bytes, metrics)``
* :class:`Predictor` (``from_bytes(ae_bytes, cfm_bytes)``, ``encode``, ``predict``,
  ``predict_batch``)
* :func:`evaluate_checkpoint` — offline metrics of saved checkpoints on a dataset
* errors: :class:`DatasetError`, :class:`DepthError`, :class:`CheckpointError`,
  :class:`TrainingDataError`, :class:`TrainingCancelled`
"""

from model import synthetic  # noqa: E402  (procedural data for tests and benchmarks)
from model.checkpoint import CheckpointError, read_header
from model.dataset import DatasetError, PairsDataset
from model.inference import Predictor
from model.offline import evaluate_checkpoint
from model.preprocess import DepthError, PreprocessConfig, preprocess_depth
from model.train_ae import AEConfig, load_autoencoder, train_autoencoder
from model.train_cfm import CFMConfig, load_cfm, train_cfm
from model.training import TrainingCancelled, TrainingDataError

__version__ = "0.1.0"

__all__ = [
    "AEConfig",
    "CFMConfig",
    "CheckpointError",
    "DatasetError",
    "DepthError",
    "PairsDataset",
    "Predictor",
    "PreprocessConfig",
    "TrainingCancelled",
    "TrainingDataError",
    "evaluate_checkpoint",
    "load_autoencoder",
    "load_cfm",
    "preprocess_depth",
    "read_header",
    "synthetic",
    "train_autoencoder",
    "train_cfm",
]
