"""The seed's autoencoder: 512-d ResNet18 features -> 128-d code (section III.D).

Encoder fully connected 512 -> 256 -> 256 -> 448 -> 128, decoder 128 -> 448 -> 256 -> 256 -> 512,
ReLU between layers (the code and the reconstruction are linear), RMSprop, mean squared
reconstruction error. Inputs are standardized with training statistics first (ResNet features have
very different scales per channel). :func:`tune_autoencoder` is the seed's Optuna tuning: TPE over
learning rate, batch size and weight decay, minimising reconstruction loss on a validation part
made of whole training demonstrations (never test data).
"""
from __future__ import annotations

import logging
from typing import Optional, Sequence

import numpy as np
import torch
from sklearn.base import BaseEstimator, TransformerMixin
from torch import nn

from segmenter._torch_utils import batch_orders, seeded_torch
from segmenter.errors import DataError, NotFittedError
from segmenter.progress import AUTOENCODER_EPOCHS, AUTOENCODER_TRIALS, ProgressCallback, report


def _mlp(sizes: Sequence[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
        layers.append(nn.Linear(a, b))
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class AENet(nn.Module):
    """``encoder`` and ``decoder`` as plain MLPs."""

    def __init__(self, input_dim: int, hidden: Sequence[int], code_dim: int) -> None:
        super().__init__()
        hidden = [int(h) for h in hidden]
        self.encoder = _mlp([input_dim, *hidden, code_dim])
        self.decoder = _mlp([code_dim, *reversed(hidden), input_dim])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.decoder(self.encoder(x))


class Autoencoder(TransformerMixin, BaseEstimator):
    """sklearn-style autoencoder: ``fit(X)``, ``transform(X) -> codes``, ``score(X) -> -MSE``.

    Fitted attributes: ``net_`` (AENet, eval mode), ``mean_``/``scale_`` (input standardization),
    ``loss_curve_`` (training MSE per epoch), ``n_features_in_``.
    """

    def __init__(self, code_dim: int = 128, hidden: Sequence[int] = (256, 256, 448),
                 lr: float = 1e-3, epochs: int = 60, batch_size: int = 64,
                 weight_decay: float = 0.0, random_state: int = 0) -> None:
        self.code_dim = code_dim
        self.hidden = hidden
        self.lr = lr
        self.epochs = epochs
        self.batch_size = batch_size
        self.weight_decay = weight_decay
        self.random_state = random_state

    def fit(self, X: np.ndarray, y=None, progress: Optional[ProgressCallback] = None
            ) -> "Autoencoder":
        """Train on the (N, D) features ``X``.

        Parameters
        ----------
        X : (N, D) array
            Training features, N >= 2.
        y : ignored
        progress : callable, optional
            ``progress("autoencoder epoch", k, epochs)`` after each epoch
            (:mod:`segmenter.progress`).

        Returns
        -------
        Autoencoder
            ``self``, fitted.
        """
        X = np.asarray(X, dtype=np.float32)
        if X.ndim != 2 or len(X) < 2:
            raise DataError(f"autoencoder needs a (N >= 2, D) feature array; got {X.shape}")
        self.n_features_in_ = X.shape[1]
        self.mean_ = X.mean(axis=0)
        self.scale_ = X.std(axis=0) + 1e-6
        Z = torch.from_numpy((X - self.mean_) / self.scale_)
        with seeded_torch(self.random_state):
            net = AENet(X.shape[1], self.hidden, self.code_dim)
        opt = torch.optim.RMSprop(net.parameters(), lr=self.lr, weight_decay=self.weight_decay)
        rng = np.random.default_rng(self.random_state)
        self.loss_curve_ = []
        net.train()
        report(progress, AUTOENCODER_EPOCHS, 0, int(self.epochs))
        for epoch in range(int(self.epochs)):
            total = 0.0
            for idx in batch_orders(len(Z), int(self.batch_size), rng):
                xb = Z[torch.from_numpy(idx)]
                loss = nn.functional.mse_loss(net(xb), xb)
                opt.zero_grad()
                loss.backward()
                opt.step()
                total += loss.item() * len(idx)
            self.loss_curve_.append(total / len(Z))
            report(progress, AUTOENCODER_EPOCHS, epoch + 1, int(self.epochs))
        net.eval()
        self.net_ = net
        return self

    def _check(self) -> None:
        if not hasattr(self, "net_"):
            raise NotFittedError("Autoencoder is not fitted; call fit first")

    def _standardize(self, X: np.ndarray) -> torch.Tensor:
        X = np.asarray(X, dtype=np.float32)
        return torch.from_numpy((X - self.mean_) / self.scale_)

    def transform(self, X: np.ndarray) -> np.ndarray:
        self._check()
        with torch.inference_mode():
            return self.net_.encoder(self._standardize(X)).numpy().astype(np.float64)

    def encode_tensor(self, x: torch.Tensor) -> torch.Tensor:
        """Online path: (N, 512) float tensor -> (N, code) tensor, no numpy round trip."""
        z = (x - torch.from_numpy(self.mean_)) / torch.from_numpy(self.scale_)
        return self.net_.encoder(z)

    def reconstruction_error(self, X: np.ndarray) -> float:
        """Mean squared reconstruction error in standardized units."""
        self._check()
        Z = self._standardize(X)
        with torch.inference_mode():
            return float(nn.functional.mse_loss(self.net_(Z), Z))

    def score(self, X: np.ndarray, y=None) -> float:
        return -self.reconstruction_error(X)


def split_groups(groups: np.ndarray, val_fraction: float,
                 rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Boolean (train, val) masks holding out whole groups (demonstrations); with a single group,
    the last ``val_fraction`` of its frames."""
    groups = np.asarray(groups)
    uniq = np.unique(groups)
    if len(uniq) >= 2:
        n_val = min(len(uniq) - 1, max(1, int(round(val_fraction * len(uniq)))))
        val_groups = rng.choice(uniq, size=n_val, replace=False)
        val = np.isin(groups, val_groups)
    else:
        val = np.zeros(len(groups), bool)
        val[int(len(groups) * (1 - val_fraction)):] = True
    return ~val, val


def tune_autoencoder(X: np.ndarray, groups: np.ndarray, *, n_trials: int, epochs: int,
                     val_fraction: float = 0.2, base: Optional[dict] = None,
                     random_state: int = 0, progress: Optional[ProgressCallback] = None
                     ) -> tuple[dict, list[dict]]:
    """Optuna TPE search of ``lr``, ``batch_size``, ``weight_decay`` on a validation split by
    demonstration of the TRAINING features ``X`` (``groups``: demonstration index per row).

    Returns (best params to pass to :class:`Autoencoder`, one dict per trial with its
    validation MSE). ``progress("autoencoder tuning trial", k, n_trials)`` after each trial.
    """
    import optuna

    logging.getLogger("optuna").setLevel(logging.WARNING)
    base = dict(base or {})
    rng = np.random.default_rng(random_state)
    tr, va = split_groups(groups, val_fraction, rng)
    X = np.asarray(X, dtype=np.float32)

    def objective(trial: "optuna.Trial") -> float:
        params = dict(base)
        params.update(
            lr=trial.suggest_float("lr", 1e-4, 1e-2, log=True),
            batch_size=trial.suggest_categorical("batch_size", [32, 64, 128]),
            weight_decay=trial.suggest_float("weight_decay", 1e-8, 1e-3, log=True),
            epochs=epochs, random_state=random_state,
        )
        ae = Autoencoder(**params).fit(X[tr])
        return ae.reconstruction_error(X[va])

    sampler = optuna.samplers.TPESampler(seed=random_state)
    study = optuna.create_study(direction="minimize", sampler=sampler)
    report(progress, AUTOENCODER_TRIALS, 0, int(n_trials))
    callbacks = None if progress is None else [
        lambda st, t: report(progress, AUTOENCODER_TRIALS, t.number + 1, int(n_trials))]
    study.optimize(objective, n_trials=int(n_trials), callbacks=callbacks)
    trials = [dict(number=t.number, val_mse=t.value, **t.params) for t in study.trials]
    best = dict(base)
    best.update(study.best_params)
    return best, trials
