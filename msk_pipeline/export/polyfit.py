"""Multivariate polynomials in the term order of OpenSim's ``MultivariatePolynomialFunction`` (pure).

For dimension 3 and order ``N`` the terms are ``x^i y^j z^k`` with
``i + j + k <= N``, ordered by ascending ``i``, then ``j``, then ``k``
(ascending powers starting from the last component, as OpenSim's property
documentation says): ``1, z, z^2, ..., y, yz, ..., x, ...``.  The test
``tests/test_osim_roundtrip.py`` checks the order against OpenSim's own
``getTermValues``.

:func:`fit_lengths` fits one polynomial per line to lengths *and* their
gradients (Hermite-style least squares), so that the moment arms of the
fitted function (its derivatives) follow the project's as closely as the
lengths do.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def exponents(dimension: int, order: int) -> np.ndarray:
    """Exponents (n_terms, dimension) of every term, in OpenSim's order.

    >>> exponents(3, 1).tolist()
    [[0, 0, 0], [0, 0, 1], [0, 1, 0], [1, 0, 0]]
    """
    out: list[tuple[int, ...]] = []

    def rec(prefix: tuple[int, ...], left: int):
        if len(prefix) == dimension:
            out.append(prefix)
            return
        for p in range(left + 1):
            rec(prefix + (p,), left - p)

    rec((), order)
    return np.array(out, dtype=int).reshape(-1, dimension)


def terms(x: np.ndarray, exps: np.ndarray) -> np.ndarray:
    """Term values (..., n_terms) at points ``x`` (..., dimension)."""
    x = np.asarray(x, dtype=float)
    return np.prod(x[..., None, :] ** exps, axis=-1)


def term_gradients(x: np.ndarray, exps: np.ndarray) -> np.ndarray:
    """Derivatives of the terms (..., dimension, n_terms) at ``x`` (..., dimension)."""
    x = np.asarray(x, dtype=float)
    d = exps.shape[1]
    out = np.empty(x.shape[:-1] + (d, exps.shape[0]))
    for k in range(d):
        e = exps.copy()
        coef = e[:, k].astype(float)
        e[:, k] = np.maximum(e[:, k] - 1, 0)
        out[..., k, :] = coef * np.prod(x[..., None, :] ** e, axis=-1)
    return out


@dataclass(frozen=True)
class PolynomialFit:
    """Coefficients (n_lines, n_terms) of one polynomial per line and its fit errors (m, m)."""

    order: int
    exponents: np.ndarray
    coefficients: np.ndarray
    rms_length_m: np.ndarray      # (n_lines,)
    max_length_m: np.ndarray      # (n_lines,)
    max_gradient_m: np.ndarray    # (n_lines,) max |dL/dq| error over samples and coordinates, m/rad

    def value(self, x: np.ndarray) -> np.ndarray:
        """Lengths (..., n_lines) at coordinates ``x`` (..., dimension)."""
        return terms(x, self.exponents) @ self.coefficients.T

    def gradient(self, x: np.ndarray) -> np.ndarray:
        """dL/dq (..., n_lines, dimension) at ``x``."""
        g = term_gradients(x, self.exponents)                  # (..., d, T)
        return np.einsum("...dt,nt->...nd", g, self.coefficients)


def fit_lengths(x: np.ndarray, lengths: np.ndarray, gradients: np.ndarray | None, order: int, *,
                gradient_weight: float = 1.0, main: int | None = None, off_order: int | None = None) -> PolynomialFit:
    """Least-squares polynomials of ``order`` through ``lengths`` (S, n) at ``x`` (S, d).

    ``gradients`` (S, n, d) are dL/dq at the samples (m/rad), fitted with ``gradient_weight``
    (1 rad counts as 1 m); pass None to fit the lengths only.  The columns are scaled to unit
    norm before the solve (conditioning), which does not change the least-squares solution.

    With ``main`` and ``off_order``, only the terms whose powers of the coordinates other than
    ``main`` sum to at most ``off_order`` are fitted (the others get coefficient 0): high powers
    of a coordinate sampled over a few degrees only would take huge coefficients that blow up
    between and beyond the samples.
    """
    x = np.asarray(x, dtype=float)
    L = np.asarray(lengths, dtype=float)
    exps = exponents(x.shape[1], order)
    keep = np.ones(len(exps), dtype=bool)
    if main is not None and off_order is not None:
        keep = np.delete(exps, main, axis=1).sum(axis=1) <= off_order
    A = terms(x, exps[keep])                                         # (S, T kept)
    rows, rhs = [A], [L]
    if gradients is not None:
        G = term_gradients(x, exps[keep])                            # (S, d, T kept)
        g = np.asarray(gradients, dtype=float)
        for k in range(x.shape[1]):
            rows.append(gradient_weight * G[:, k, :])
            rhs.append(gradient_weight * g[:, :, k])
    M = np.vstack(rows)
    b = np.vstack(rhs)
    scale = np.linalg.norm(M, axis=0)
    scale[scale == 0] = 1.0
    sol, *_ = np.linalg.lstsq(M / scale, b, rcond=None)
    coef = np.zeros((L.shape[1], len(exps)))
    coef[:, keep] = (sol / scale[:, None]).T                         # (n, T)
    fit_err = A @ coef[:, keep].T - L
    if gradients is not None:
        gerr = np.abs(np.einsum("sdt,nt->snd", G, coef[:, keep]) - gradients).max(axis=(0, 2))
    else:
        gerr = np.full(L.shape[1], np.nan)
    return PolynomialFit(order=order, exponents=exps, coefficients=coef,
                         rms_length_m=np.sqrt(np.mean(fit_err ** 2, axis=0)),
                         max_length_m=np.abs(fit_err).max(axis=0), max_gradient_m=gerr)
