"""Radial-basis-function network of Wu et al. 2017, Equations 2-3.

``y(x) = sum_i w_i phi_i(x) + b`` with Gaussian kernels ``phi_i(x) = exp(-||x - c_i||^2 / (2 delta^2))``.
Centres come from K-means on the training inputs; the output weights (and bias) are trained by
gradient descent on the mean squared error (back-propagation through the linear output layer),
counted in epochs. Inputs and outputs are normalised to [0, 1] by the caller; errors are mean
absolute errors on that scale (the paper's "< 0.1 is a success" scale).

Beyond the paper (all off by default, so the paper profile is plain gradient descent):
``optimizer="cg"`` (conjugate-gradient back-propagation: the same gradient, a full-batch step along
a Polak-Ribiere direction with an exact line search; it sees the thin, ill-conditioned directions
of a near-body pool that plain descent takes thousands of epochs to learn), ``optimizer="adam"``,
``lr_scale="lipschitz"`` (step divided by the largest eigenvalue of the
kernel Gram matrix, which makes one learning rate work for any width/centre count),
``train_centres=True`` (also back-propagate into centres and width), and
``init(X, Y, warm_start=True)`` (closed-form least-squares output weights).
"""

from __future__ import annotations

import json
import os
from typing import Literal

import numpy as np

from devlearn.runs.checkpoint import save_npz_atomic

Optimizer = Literal["gd", "adam", "cg"]
LrScale = Literal["none", "lipschitz"]


class RBFNetwork:
    """Gaussian RBF network with K-means centres and gradient-trained output weights.

    ``momentum`` is classical (heavy-ball) momentum for ``optimizer="gd"``. ``batch_size=None`` in
    :meth:`train_epoch` means one full-batch step per epoch; otherwise the shuffled samples are
    visited in mini-batches (several steps per epoch). ``optimizer="cg"`` is full-batch only and
    its line search sets the step (``learning_rate``, ``momentum`` and ``lr_scale`` do not apply).
    Deterministic for a given ``seed``.
    """

    def __init__(
        self,
        n_centres: int,
        width: float,
        learning_rate: float,
        seed: int,
        momentum: float = 0.0,
        *,
        optimizer: Optimizer = "gd",
        lr_scale: LrScale = "none",
        train_centres: bool = False,
        init_scale: float = 0.01,
        kmeans_n_init: int = 3,
    ) -> None:
        if n_centres < 1:
            raise ValueError(f"RBF n_centres must be >= 1, got {n_centres}")
        if not width > 0:
            raise ValueError(f"RBF width must be positive, got {width}")
        if not learning_rate > 0:
            raise ValueError(f"RBF learning_rate must be positive, got {learning_rate}")
        if not 0 <= momentum < 1:
            raise ValueError(f"RBF momentum must be in [0, 1), got {momentum}")
        if optimizer not in ("gd", "adam", "cg"):
            raise ValueError(f"RBF optimizer must be 'gd', 'adam' or 'cg', got {optimizer!r}")
        if optimizer == "cg" and train_centres:
            raise ValueError("RBF optimizer 'cg' trains the output layer only (train_centres=False)")
        if lr_scale not in ("none", "lipschitz"):
            raise ValueError(f"RBF lr_scale must be 'none' or 'lipschitz', got {lr_scale!r}")
        self.n_centres = int(n_centres)
        self.width = float(width)
        self.learning_rate = float(learning_rate)
        self.seed = int(seed)
        self.momentum = float(momentum)
        self.optimizer = optimizer
        self.lr_scale = lr_scale
        self.train_centres = bool(train_centres)
        self.init_scale = float(init_scale)
        self.kmeans_n_init = int(kmeans_n_init)
        self.rng = np.random.default_rng(seed)
        self.centres: np.ndarray | None = None
        self.weights: np.ndarray | None = None  # (n_centres, n_out)
        self.bias: np.ndarray | None = None  # (n_out,)
        self.step_scale = 1.0  # learning-rate divisor fixed at init (lr_scale="lipschitz")
        self.epochs_trained = 0
        self._opt: dict[str, np.ndarray] = {}
        self._adam_t = 0

    # ----- set-up -------------------------------------------------------------------------------
    @property
    def initialised(self) -> bool:
        return self.centres is not None

    def init(self, X: np.ndarray, Y: np.ndarray | None = None, n_out: int | None = None,
             warm_start: bool = False) -> RBFNetwork:
        """Centres by K-means on ``X``; output weights small random (size from ``Y`` or ``n_out``).

        With neither ``Y`` nor ``n_out`` the output layer is drawn at the first :meth:`train_epoch`,
        sized from its targets (the same draw, since the generator is not used in between).

        ``warm_start=True`` solves the output layer by least squares instead (not the paper's method).
        """
        from sklearn.cluster import KMeans  # heavy import, only needed here

        X = _as_2d(X, "X")
        if Y is not None:
            Y = _as_2d(Y, "Y")
            n_out = Y.shape[1]
        if len(X) < self.n_centres:
            raise ValueError(f"RBF init: {len(X)} samples cannot place {self.n_centres} K-means centres")
        km = KMeans(n_clusters=self.n_centres, n_init=self.kmeans_n_init, random_state=self.seed)
        self.centres = km.fit(X).cluster_centers_.astype(float)
        self.weights = self.bias = None
        if n_out is not None:
            self._draw_output_layer(n_out)
        phi = self.features(X)
        self.update_step_scale(X)
        if warm_start:
            if Y is None:
                raise ValueError("RBF warm start needs Y")
            a = np.hstack([phi, np.ones((len(X), 1))])
            sol, *_ = np.linalg.lstsq(a, Y, rcond=None)
            self.weights, self.bias = sol[:-1], sol[-1]
        self._opt = {}
        self._adam_t = 0
        self.epochs_trained = 0
        return self

    def refit_centres(self, X: np.ndarray) -> RBFNetwork:
        """Move the centres to new inputs by K-means started from the present centres, keeping the
        output weights: what the network learned carries over to a re-collected sample pool."""
        from sklearn.cluster import KMeans

        self._require_init()
        X = _as_2d(X, "X")
        km = KMeans(n_clusters=self.n_centres, init=self.centres, n_init=1, random_state=self.seed)
        self.centres = km.fit(X).cluster_centers_.astype(float)
        self.update_step_scale(X)
        self._opt = {}
        self._adam_t = 0
        return self

    def update_step_scale(self, X: np.ndarray) -> float:
        """Recompute the ``lr_scale="lipschitz"`` divisor for the inputs ``X`` (call it when training
        continues on a re-collected sample pool, e.g. R1 after the wrist and gripper are freed)."""
        if self.lr_scale == "lipschitz":
            # Largest eigenvalue of the MSE Hessian [phi 1]^T [phi 1] / N: lr=1 is then the classic 1/L step.
            X = _as_2d(X, "X")
            a = np.hstack([self.features(X), np.ones((len(X), 1))])
            self.step_scale = float(np.linalg.eigvalsh(a.T @ a / len(X))[-1])
        return self.step_scale

    def _draw_output_layer(self, n_out: int) -> None:
        self.weights = self.rng.normal(0.0, self.init_scale, (self.n_centres, n_out))
        self.bias = self.rng.normal(0.0, self.init_scale, n_out)

    # ----- forward ------------------------------------------------------------------------------
    def _sq_dist(self, X: np.ndarray) -> np.ndarray:
        # ||x||^2 - 2 x.c + ||c||^2, clipped at 0 against round-off.
        d2 = (X * X).sum(1)[:, None] - 2.0 * X @ self.centres.T + (self.centres**2).sum(1)[None, :]
        return np.maximum(d2, 0.0)

    def features(self, X: np.ndarray) -> np.ndarray:
        """Kernel activations, shape (N, n_centres)."""
        self._require_init()
        X = _as_2d(X, "X")
        return np.exp(-self._sq_dist(X) / (2.0 * self.width**2))

    def predict(self, X: np.ndarray) -> np.ndarray:
        """Outputs for samples ``X`` (N, d); a single sample of shape (d,) gives shape (n_out,)."""
        self._require_init(output=True)
        x = np.asarray(X, dtype=float)
        if x.ndim == 1 and x.shape[0] == self.centres.shape[1]:
            return (self.features(x[None, :]) @ self.weights + self.bias)[0]
        return self.features(x) @ self.weights + self.bias

    def mae(self, X: np.ndarray, Y: np.ndarray) -> float:
        """Mean absolute error over samples and outputs."""
        return float(np.mean(np.abs(self.predict(X) - _as_2d(Y, "Y"))))

    # ----- training -----------------------------------------------------------------------------
    def _step(self, X: np.ndarray, Y: np.ndarray, phi: np.ndarray | None = None) -> None:
        """One descent step on the samples ``X``; ``phi`` is their kernel activations when the
        centres are fixed (the epoch computes them once), else they are computed here."""
        if phi is None:
            d2 = self._sq_dist(X)
            phi = np.exp(-d2 / (2.0 * self.width**2))
        err = phi @ self.weights + self.bias - Y  # (B, m)
        n = len(X)
        # Gradient of 0.5 * mean over samples of ||err||^2 (summed over outputs).
        grad_w, grad_b = phi.T @ err / n, err.sum(0) / n
        lr = self.learning_rate / self.step_scale
        if self.optimizer == "gd" and not self.train_centres:
            # The paper's case, tens of thousands of small steps a stage: the loop below's
            # bookkeeping would cost more than the arithmetic.
            opt, mom = self._opt, self.momentum
            vel_w = opt["vel_weights"] = mom * opt.get("vel_weights", 0.0) + grad_w
            vel_b = opt["vel_bias"] = mom * opt.get("vel_bias", 0.0) + grad_b
            self.weights, self.bias = self.weights - lr * vel_w, self.bias - lr * vel_b
            return
        grads = {"weights": grad_w, "bias": grad_b}
        if self.train_centres:
            back = (err @ self.weights.T) * phi  # (B, K): dL/dphi * phi
            w2 = self.width**2
            diff = X[:, None, :] - self.centres[None, :, :]  # (B, K, d)
            grads["centres"] = (back[:, :, None] * diff).sum(0) / (n * w2)
            grads["width"] = np.array((back * d2).sum() / (n * w2 * self.width))
        if self.optimizer == "adam":
            self._adam_t += 1
            b1, b2 = 0.9, 0.999
            for k, g in grads.items():
                m = self._opt[f"m_{k}"] = b1 * self._opt.get(f"m_{k}", 0.0) + (1 - b1) * g
                v = self._opt[f"v_{k}"] = b2 * self._opt.get(f"v_{k}", 0.0) + (1 - b2) * g * g
                mhat, vhat = m / (1 - b1**self._adam_t), v / (1 - b2**self._adam_t)
                self._apply(k, lr * mhat / (np.sqrt(vhat) + 1e-8))
        else:
            for k, g in grads.items():
                vel = self._opt[f"vel_{k}"] = self.momentum * self._opt.get(f"vel_{k}", 0.0) + g
                self._apply(k, lr * vel)

    def _cg_step(self, phi: np.ndarray, Y: np.ndarray) -> None:
        """One conjugate-gradient step on the output layer, from the kernel activations ``phi`` of
        all samples. The loss is quadratic in ``[w; b]``, so the line search along the direction is
        exact; the direction restarts as steepest descent whenever Polak-Ribiere's beta turns
        negative (and after :meth:`init` / :meth:`refit_centres`)."""
        a = np.hstack([phi, np.ones((len(phi), 1))])
        theta = np.vstack([self.weights, self.bias[None, :]])
        n = len(phi)
        grad = a.T @ (a @ theta - Y) / n
        previous = self._opt.get("cg_grad")
        direction = -grad
        if previous is not None:
            beta = max(0.0, float(np.sum(grad * (grad - previous)) / max(np.sum(previous * previous), 1e-300)))
            direction = direction + beta * self._opt["cg_dir"]
        ad = a @ direction
        curvature = float(np.sum(ad * ad)) / n
        if curvature > 0:  # zero only at an exact minimum, where there is nothing left to do
            theta = theta - (float(np.sum(grad * direction)) / curvature) * direction
        self.weights, self.bias = theta[:-1], theta[-1]
        self._opt["cg_grad"], self._opt["cg_dir"] = grad, direction

    def _apply(self, name: str, delta: np.ndarray) -> None:
        if name == "width":
            self.width = max(float(self.width - delta), 1e-3)  # a width cannot cross zero
        else:
            setattr(self, name, getattr(self, name) - delta)

    def train_epoch(self, X: np.ndarray, Y: np.ndarray, batch_size: int | None = None) -> float:
        """One epoch of gradient descent; returns the training MAE after the epoch."""
        self._require_init()
        X, Y = _as_2d(X, "X"), _as_2d(Y, "Y")
        if len(X) != len(Y):
            raise ValueError(f"RBF train: {len(X)} inputs but {len(Y)} targets")
        if self.weights is None:
            self._draw_output_layer(Y.shape[1])
        if Y.shape[1] != self.weights.shape[1]:
            raise ValueError(f"RBF train: targets have {Y.shape[1]} columns, "
                             f"network has {self.weights.shape[1]}")
        if batch_size is not None and batch_size < 1:
            raise ValueError(f"RBF train: batch_size must be >= 1, got {batch_size}")
        if self.optimizer == "cg" and batch_size is not None and batch_size < len(X):
            raise ValueError(f"RBF train: optimizer 'cg' takes full batches, got batch_size={batch_size}")
        with np.errstate(over="ignore", invalid="ignore"):
            # With the centres fixed, the activations of all samples are computed once per epoch,
            # for every step and the error after it.
            phi = None if self.train_centres else self.features(X)
            if self.optimizer == "cg":
                self._cg_step(phi, Y)
            elif batch_size is None or batch_size >= len(X):
                self._step(X, Y, phi)
            else:
                order = self.rng.permutation(len(X))
                for s in range(0, len(X), batch_size):
                    idx = order[s:s + batch_size]
                    # A one-row product takes another BLAS routine with other last bits (_step's
                    # own activations are what a batch of one always learned from).
                    self._step(X[idx], Y[idx], None if phi is None or len(idx) == 1 else phi[idx])
            self.epochs_trained += 1
            if phi is None:
                phi = self.features(X)
            err = float(np.mean(np.abs(phi @ self.weights + self.bias - Y)))
        # Targets live in [0, 1], so an error this large can only mean the steps blew up.
        if not err < 1e6 or not np.all(np.isfinite(self.weights)):
            raise FloatingPointError(
                f"RBF training diverged at epoch {self.epochs_trained} (learning_rate="
                f"{self.learning_rate:g}, optimizer={self.optimizer}, lr_scale={self.lr_scale}): "
                "lower the rate or use lr_scale='lipschitz'"
            )
        return err

    def fit(self, X: np.ndarray, Y: np.ndarray, epochs: int, batch_size: int | None = None) -> list[float]:
        """Initialise if needed, then train ``epochs`` epochs; returns the per-epoch training MAE."""
        if not self.initialised:
            self.init(X, Y)
        return [self.train_epoch(X, Y, batch_size) for _ in range(epochs)]

    # ----- persistence --------------------------------------------------------------------------
    def state_dict(self) -> dict[str, np.ndarray]:
        """Everything needed to continue exactly where training stopped (parameters, optimiser, RNG)."""
        self._require_init(output=True)
        config = {"n_centres": self.n_centres, "width": self.width, "learning_rate": self.learning_rate,
                  "seed": self.seed, "momentum": self.momentum, "optimizer": self.optimizer,
                  "lr_scale": self.lr_scale, "train_centres": self.train_centres,
                  "init_scale": self.init_scale, "kmeans_n_init": self.kmeans_n_init,
                  "step_scale": self.step_scale, "epochs_trained": self.epochs_trained,
                  "adam_t": self._adam_t, "rng": self.rng.bit_generator.state}
        state = {"config": np.array(json.dumps(config)), "centres": self.centres,
                 "weights": self.weights, "bias": self.bias}
        state.update({f"opt_{k}": np.asarray(v) for k, v in self._opt.items()})
        return state

    @classmethod
    def from_state_dict(cls, state: dict[str, np.ndarray]) -> RBFNetwork:
        cfg = json.loads(str(state["config"]))
        net = cls(cfg["n_centres"], cfg["width"], cfg["learning_rate"], cfg["seed"], cfg["momentum"],
                  optimizer=cfg["optimizer"], lr_scale=cfg["lr_scale"], train_centres=cfg["train_centres"],
                  init_scale=cfg["init_scale"], kmeans_n_init=cfg["kmeans_n_init"])
        net.centres = np.array(state["centres"], dtype=float)
        net.weights = np.array(state["weights"], dtype=float)
        net.bias = np.array(state["bias"], dtype=float)
        net.step_scale = cfg["step_scale"]
        net.epochs_trained = cfg["epochs_trained"]
        net._adam_t = cfg["adam_t"]
        net.rng.bit_generator.state = cfg["rng"]
        net._opt = {k[4:]: np.array(v) for k, v in state.items() if k.startswith("opt_")}
        return net

    def save(self, path: str | os.PathLike) -> None:
        """Atomic npz write of :meth:`state_dict`."""
        save_npz_atomic(path, **self.state_dict())

    @classmethod
    def load(cls, path: str | os.PathLike) -> RBFNetwork:
        try:
            with np.load(path, allow_pickle=False) as z:
                state = {k: z[k] for k in z.files}
        except (OSError, ValueError) as exc:
            raise ValueError(f"RBF network file {path}: unreadable ({exc})") from exc
        missing = {"config", "centres", "weights", "bias"} - set(state)
        if missing:
            raise ValueError(f"RBF network file {path}: missing {sorted(missing)}")
        return cls.from_state_dict(state)

    def _require_init(self, output: bool = False) -> None:
        if self.centres is None:
            raise RuntimeError("RBF network used before init(X) placed its centres")
        if output and self.weights is None:
            raise RuntimeError("RBF network has no output layer yet (init without Y/n_out and not trained)")

    def __repr__(self) -> str:
        return (f"RBFNetwork(n_centres={self.n_centres}, width={self.width:.4g}, lr={self.learning_rate:g}, "
                f"optimizer={self.optimizer}, epochs_trained={self.epochs_trained})")


def _as_2d(a: np.ndarray, name: str) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2:
        raise ValueError(f"RBF {name} must be 2-D (samples x dims), got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"RBF {name} contains non-finite values")
    return a
