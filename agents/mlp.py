"""A small multi-layer perceptron in numpy: one logistic hidden layer, a linear output.

Seed 000's estimator: "one hidden layer with 12 nodes ... logistic
sigmoidal activation ... one linear output node", trained by
backpropagation "for 500 epochs with a learning rate of 0.05 and momentum
0.2". Here in mini-batches (``batch`` samples per update, mean gradient of
the squared error), on inputs and targets standardised by the training
set's mean and deviation (as Weka's MultilayerPerceptron normalises). numpy
only, so it trains and runs on a robot's own computer.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class MLP:
    w1: np.ndarray
    b1: np.ndarray
    w2: np.ndarray
    b2: float
    x_mean: np.ndarray
    x_std: np.ndarray
    y_mean: float
    y_std: float

    def predict(self, x: np.ndarray) -> np.ndarray:
        z = (np.atleast_2d(x) - self.x_mean) / self.x_std
        hidden = 1.0 / (1.0 + np.exp(-(z @ self.w1 + self.b1)))
        return (hidden @ self.w2 + self.b2) * self.y_std + self.y_mean

    def to_dict(self) -> dict:
        return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in self.__dict__.items()}

    @classmethod
    def from_dict(cls, d: dict) -> MLP:
        return cls(**{k: (np.asarray(v, float) if isinstance(v, list) else v) for k, v in d.items()})


def train(x: np.ndarray, y: np.ndarray, rng: np.random.Generator, hidden: int = 12, epochs: int = 500,
          learning_rate: float = 0.05, momentum: float = 0.2, batch: int = 64) -> MLP:
    x, y = np.asarray(x, float), np.asarray(y, float).reshape(-1)
    x_mean, x_std = x.mean(axis=0), x.std(axis=0) + 1e-12
    y_mean, y_std = float(y.mean()), float(y.std() + 1e-12)
    z, t = (x - x_mean) / x_std, (y - y_mean) / y_std
    n, m = z.shape
    w1 = rng.uniform(-0.5, 0.5, (m, hidden))
    b1 = rng.uniform(-0.5, 0.5, hidden)
    w2 = rng.uniform(-0.5, 0.5, hidden)
    b2 = 0.0
    velocity = [np.zeros_like(w1), np.zeros_like(b1), np.zeros_like(w2), 0.0]
    for _ in range(epochs):
        order = rng.permutation(n)
        for start in range(0, n, batch):
            idx = order[start:start + batch]
            zb, tb = z[idx], t[idx]
            h = 1.0 / (1.0 + np.exp(-(zb @ w1 + b1)))
            err = (h @ w2 + b2) - tb  # d(loss)/d(output), loss = err^2 / 2
            grad_w2 = h.T @ err / len(idx)
            grad_b2 = float(err.mean())
            back = np.outer(err, w2) * h * (1 - h)
            grad_w1 = zb.T @ back / len(idx)
            grad_b1 = back.mean(axis=0)
            grads = (grad_w1, grad_b1, grad_w2, grad_b2)
            velocity = [momentum * v - learning_rate * g for v, g in zip(velocity, grads, strict=True)]
            w1, b1, w2 = w1 + velocity[0], b1 + velocity[1], w2 + velocity[2]
            b2 = b2 + velocity[3]
    return MLP(w1, b1, w2, b2, x_mean, x_std, y_mean, y_std)
