"""Benchmark of the static optimisation (msk_pipeline.core.optimisation).

Synthetic but realistic inputs: a 0-90 deg abduction in 91 frames, deltoid-like
straight lines from origins around the acromion to insertions on the lateral
humerus, capacities and PCSA of the thesis order of magnitude, the required
moment from the dynamics core; all three moment components enforced.
Prints ``BENCH <name>=<median seconds> s``.
"""

from __future__ import annotations

import sys
from functools import partial
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import backends, bench, cpu_time, median_time

from msk_pipeline.core.dynamics import required_moment
from msk_pipeline.core.kinematics import axis_angle_matrix
from msk_pipeline.core.model import A_REST, Segment
from msk_pipeline.core.optimisation import static_optimisation

GH_H = np.array([0.0, 0.0, -0.13551])
SEGMENT = Segment(mass=3.05, inertia_cog=np.diag([0.0253, 0.0277, 0.0053]))


def movement(frames=91, duration_s=2.0):
    t = np.linspace(0.0, duration_s, frames)
    ang = 0.25 * np.pi * (1 - np.cos(np.pi * t / duration_s))
    w = 0.25 * np.pi * np.pi / duration_s * np.sin(np.pi * t / duration_s)
    a = 0.25 * np.pi * (np.pi / duration_s) ** 2 * np.cos(np.pi * t / duration_s)
    omega = np.zeros((frames, 3))
    alpha = np.zeros((frames, 3))
    omega[:, 2], alpha[:, 2] = w, a
    return axis_angle_matrix(np.array([0.0, 0.0, 1.0]), ang) @ A_REST, omega, alpha


def problem(n_lines, frames=91, seed=0):
    rng = np.random.default_rng(seed)
    rot, omega, alpha = movement(frames)
    phi = rng.uniform(-1.2, 1.2, n_lines)                     # around the acromion, front to back
    origin_g = np.stack([0.02 + 0.02 * np.cos(phi), 0.035 + 0.01 * rng.random(n_lines),
                         0.04 * np.sin(phi)], axis=1)
    insertion_h = np.stack([0.012 + 0.004 * rng.random(n_lines), 0.004 * rng.normal(size=n_lines),
                            -0.02 + 0.01 * rng.random(n_lines)], axis=1)
    ins_g = np.einsum("fij,nj->fni", rot, insertion_h - GH_H)
    u = origin_g[None] - ins_g
    u /= np.linalg.norm(u, axis=2, keepdims=True)
    arms = np.cross(ins_g, u)
    pcsa = np.full(n_lines, 11.35e-4 / n_lines)
    cap = np.full((frames, n_lines), 2545.1 / n_lines) * (0.8 + 0.2 * rng.random((frames, n_lines)))
    m_req = required_moment(rot, omega, alpha, SEGMENT, GH_H, 9.81)
    return arms, m_req, cap, pcsa


def main():
    for backend in backends():
        for n_lines, repeat in ((12, 31), (1000, 5)):
            arms, m_req, cap, pcsa = problem(n_lines)
            solve = partial(static_optimisation, arms, m_req, cap, pcsa)
            res = solve()
            name = f"optimisation_91x{n_lines}"
            bench(f"{name}_s", median_time(solve, repeat=repeat), "s", backend)
            bench(f"{name}_cpu_s", cpu_time(solve, repeat=repeat), "s", backend)
            bench(f"{name}_frames_needing_reserve", int(res.needs_reserve.sum()), "frames", backend)
            bench(f"{name}_max_iterations", int(res.iterations.max()), "iterations", backend)
            bench(f"{name}_movement_axis_s",
                  median_time(partial(solve, enforce="movement_axis", axis=[0.0, 0.0, 1.0]), repeat=repeat), "s",
                  backend)


if __name__ == "__main__":
    main()
