"""Fisher vectors (Perronnin et al., ECCV 2010, 'improved' FV) over PCA-reduced descriptors.

One codebook per descriptor kind: PCA to half the dimension (decorrelates, so a diagonal
GMM fits), then a K-component diagonal GMM. A video's vector holds the gradients of the mean
log-likelihood w.r.t. the GMM means and variances, then power (signed square root) and L2
normalisation, as Wang & Schmid use for iDT. Fitting uses scikit-learn; encoding is NumPy
only, so a saved model classifies without scikit-learn or pickles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from miburi.errors import MiburiError


@dataclass
class Codebook:
    mean: np.ndarray  # (D,) PCA centre
    components: np.ndarray  # (d, D) PCA rows
    weights: np.ndarray  # (K,)
    means: np.ndarray  # (K, d)
    variances: np.ndarray  # (K, d) diagonal covariances

    @property
    def size(self) -> int:
        """Length of this codebook's Fisher vector: 2 K d."""
        return 2 * self.means.size

    def project(self, x: np.ndarray) -> np.ndarray:
        return (np.asarray(x, np.float64) - self.mean) @ self.components.T

    def encode(self, x: np.ndarray) -> np.ndarray:
        """Normalised Fisher vector (2Kd,) of a video's raw descriptors (T, D)."""
        return normalise(fisher_vector(self.project(x), self.weights, self.means, self.variances))

    def arrays(self, prefix: str) -> dict[str, np.ndarray]:
        return {f"{prefix}.{k}": getattr(self, k).astype(np.float32) for k in _FIELDS}

    @classmethod
    def from_arrays(cls, arrays, prefix: str) -> "Codebook":
        return cls(**{k: np.asarray(arrays[f"{prefix}.{k}"], np.float64) for k in _FIELDS})


_FIELDS = ("mean", "components", "weights", "means", "variances")


def posteriors(x: np.ndarray, weights: np.ndarray, means: np.ndarray, variances: np.ndarray) -> np.ndarray:
    """(T, K) responsibilities of the diagonal GMM for each row of x, via log-sum-exp."""
    inv = 1.0 / variances
    log_det = np.log(variances).sum(axis=1)
    d2 = (x * x) @ inv.T - 2.0 * x @ (means * inv).T + (means * means * inv).sum(axis=1)
    log_p = np.log(weights) - 0.5 * (x.shape[1] * np.log(2 * np.pi) + log_det + d2)
    log_p -= log_p.max(axis=1, keepdims=True)
    p = np.exp(log_p)
    return p / p.sum(axis=1, keepdims=True)


def fisher_vector(x: np.ndarray, weights: np.ndarray, means: np.ndarray, variances: np.ndarray) -> np.ndarray:
    """Unnormalised FV [G_mu (K*d) | G_sigma (K*d)] of descriptors x (T, d):
    G_mu_k = 1/(T sqrt(w_k)) sum_t g_tk (x_t - mu_k) / sigma_k,
    G_sigma_k = 1/(T sqrt(2 w_k)) sum_t g_tk ((x_t - mu_k)^2 / sigma_k^2 - 1).
    Zeros for a video without descriptors (it carries no evidence)."""
    k, d = means.shape
    if len(x) == 0:
        return np.zeros(2 * k * d)
    x = np.asarray(x, np.float64)
    g = posteriors(x, weights, means, variances)
    s0 = g.sum(axis=0)[:, None]  # (K, 1)
    s1 = g.T @ x  # (K, d)
    s2 = g.T @ (x * x)
    sigma = np.sqrt(variances)
    n = float(len(x))
    g_mu = (s1 - s0 * means) / sigma / (n * np.sqrt(weights)[:, None])
    g_sig = ((s2 - 2 * means * s1 + s0 * means ** 2) / variances - s0) / (n * np.sqrt(2 * weights)[:, None])
    return np.concatenate([g_mu.ravel(), g_sig.ravel()])


def normalise(fv: np.ndarray) -> np.ndarray:
    """Power normalisation sign(x)|x|^0.5, then L2 (a zero vector stays zero)."""
    v = np.sign(fv) * np.sqrt(np.abs(fv))
    n = np.linalg.norm(v)
    return (v / n if n > 0 else v).astype(np.float32)


def pca(x: np.ndarray, dim: int) -> tuple[np.ndarray, np.ndarray]:
    """(mean, top-`dim` principal axes as rows) from the covariance's eigenvectors: exact and
    instant for descriptors of at most 108 dimensions, however many rows."""
    mean = x.mean(axis=0)
    xc = x - mean
    vals, vecs = np.linalg.eigh(xc.T @ xc / max(1, len(x) - 1))
    return mean, vecs[:, np.argsort(vals)[::-1][:dim]].T.copy()


def fit_codebook(x: np.ndarray, *, k: int, seed: int = 0, max_iter: int = 100, name: str = "descriptor") -> Codebook:
    """PCA to half of x's dimension, then a diagonal GMM with k components, on sample rows x."""
    try:
        from sklearn.mixture import GaussianMixture
    except ImportError:
        raise MiburiError("fitting iDT codebooks needs scikit-learn (pip install 'miburi[train]')") from None
    x = np.asarray(x, np.float64)
    dim = max(1, x.shape[1] // 2)
    if len(x) < max(k, dim):
        raise MiburiError(f"only {len(x)} training {name} descriptors for a {k}-component GMM over {dim} "
                          "PCA dimensions; use a smaller --gmm-k or more training videos")
    mean, components = pca(x, dim)
    z = (x - mean) @ components.T
    gmm = GaussianMixture(n_components=k, covariance_type="diag", max_iter=max_iter, random_state=seed,
                          reg_covar=1e-6).fit(z)
    return Codebook(mean, components, gmm.weights_, gmm.means_, gmm.covariances_)
