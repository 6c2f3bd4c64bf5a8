"""Full-covariance Gaussians: evaluated in bulk, covariance floors, log-sum-exp and k-means initialisation."""
from __future__ import annotations

import numpy as np

from synthesis.models.hmmi.config import LOG_2PI


class GaussianBank:
    """Full-covariance Gaussians prepared for evaluating many frames at once.

    ``log N(x; mu, Sigma) = -1/2 (x^T P x - 2 mu^T P x + mu^T P mu + log|Sigma| + d log 2 pi)`` with
    ``P = Sigma^-1``: the quadratic term of all Gaussians is one matrix product of the frames' outer
    products (upper triangle, (frames, d(d+1)/2)) with the stacked precisions, which BLAS does far faster
    than one small product per Gaussian.

    Parameters
    ----------
    means : np.ndarray [shape=(G, d)]
    covars : np.ndarray [shape=(G, d, d)], symmetric positive definite
    """

    def __init__(self, means: np.ndarray, covars: np.ndarray):
        G, d = means.shape
        chol = np.linalg.cholesky(covars)  # Sigma = L L^T; fails loudly if not positive definite
        eye = np.broadcast_to(np.eye(d), covars.shape)
        prec = np.linalg.solve(np.swapaxes(chol, 1, 2), np.linalg.solve(chol, eye))  # (G, d, d)
        self.iu = np.triu_indices(d)
        scale = np.where(self.iu[0] == self.iu[1], 1.0, 2.0)  # off-diagonal terms appear twice
        self.quad = (prec[:, self.iu[0], self.iu[1]] * scale).T  # (d(d+1)/2, G)
        self.lin = np.einsum("gij,gj->ig", prec, means)  # (d, G): P mu
        log_det = 2 * np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(1)
        self.const = -0.5 * (np.einsum("gi,ig->g", means, self.lin) + log_det + d * LOG_2PI)  # (G,)

    def logpdf(self, x: np.ndarray, subset: np.ndarray | None = None) -> np.ndarray:
        """(frames, G) log-densities of frames ``x`` (frames, d), or (frames, len(subset)) of a subset."""
        quad, lin, const = self.quad, self.lin, self.const
        if subset is not None:
            quad, lin, const = quad[:, subset], lin[:, subset], const[subset]
        out = np.empty((len(x), quad.shape[1]))
        for s in range(0, len(x), 2048):  # bound the (chunk, d(d+1)/2) outer products
            xc = x[s: s + 2048]
            outer = xc[:, self.iu[0]] * xc[:, self.iu[1]]
            out[s: s + 2048] = -0.5 * (outer @ quad) + xc @ lin + const
        return out


def gaussian_logpdf(x: np.ndarray, means: np.ndarray, covars: np.ndarray) -> np.ndarray:
    """log N(x_t; mu_g, Sigma_g) for every frame and Gaussian.

    Parameters
    ----------
    x : np.ndarray [shape=(frames, d)]
    means : np.ndarray [shape=(G, d)]
    covars : np.ndarray [shape=(G, d, d)], symmetric positive definite

    Returns
    -------
    np.ndarray [shape=(frames, G)]
    """
    return GaussianBank(means, covars).logpdf(x)


def logsumexp(a: np.ndarray, axis: int) -> np.ndarray:
    m = np.max(a, axis=axis, keepdims=True)
    m = np.where(np.isfinite(m), m, 0.0)
    with np.errstate(divide="ignore"):
        return np.squeeze(m, axis) + np.log(np.sum(np.exp(a - m), axis=axis))


def floor_covariance(cov: np.ndarray, floor: float) -> np.ndarray:
    """Raise the eigenvalues of symmetric ``cov`` (..., d, d) to at least ``floor``."""
    w, q = np.linalg.eigh(0.5 * (cov + np.swapaxes(cov, -1, -2)))
    return (q * np.maximum(w, floor)[..., None, :]) @ np.swapaxes(q, -1, -2)


def kmeans(x: np.ndarray, k: int, rng, iterations: int = 10) -> np.ndarray:
    """Cluster labels (n,) of k-means on ``x`` (n, d), started from quantiles along the first principal
    axis so that no cluster starts empty."""
    if k == 1 or len(x) < 2 * k:
        return np.zeros(len(x), dtype=np.int64)
    xc = x - x.mean(0)
    axis = np.linalg.svd(xc[rng.choice(len(x), min(len(x), 2000), replace=False)], full_matrices=False)[2][0]
    order = np.argsort(xc @ axis)
    assign = np.empty(len(x), dtype=np.int64)
    assign[order] = np.arange(len(x)) * k // len(x)
    for _ in range(iterations):
        centres = np.stack([x[assign == j].mean(0) if np.any(assign == j) else x[rng.integers(len(x))]
                            for j in range(k)])
        new = np.argmin(((x[:, None] - centres[None]) ** 2).sum(-1), axis=1)
        if np.array_equal(new, assign):
            break
        assign = new
    if np.bincount(assign, minlength=k).min() < 2:  # degenerate: fall back to the quantile split
        assign[order] = np.arange(len(x)) * k // len(x)
    return assign
