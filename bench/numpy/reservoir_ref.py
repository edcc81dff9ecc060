"""Straightforward numpy reference of purkinje's reservoir semantics (issue 3 benchmark baseline).

Same semantics as crates/reservoir (Simple ESN, thesis eq. 2.1), NOT the same random numbers:
    W_in ~ U(-0.5, 0.5) over [1; u],  W ~ U(-0.5, 0.5) rescaled by g / max|eig(W)|,
    x(t) = (1 - a) x(t-1) + a tanh(W_in [1; u(t)] + W x(t-1)),  x(-1) = 0, one random readout.

Measures (single thread: run with OPENBLAS_NUM_THREADS=1, as the Rust numbers are per core):
  - reBASICS candidate (N=100, 708 steps, pulse 5 for steps 0-25): build (draw + eigvals),
    run, accept rate (readout std over steps 108..707 >= 0.05);
  - ESN module (N=1000): build (draw + eigvals), run 608 steps (8 zero warm-up + 600 input).

Usage:  OPENBLAS_NUM_THREADS=1 python bench/numpy/reservoir_ref.py [candidates] [esn_modules]
Prints one JSON object.
"""

import json
import sys
import time

import numpy as np


def draw(rng, n, d, g):
    w_in = rng.random((n, 1 + d)) - 0.5
    w = rng.random((n, n)) - 0.5
    rho = np.max(np.abs(np.linalg.eigvals(w)))
    w *= g / rho
    readout = rng.integers(n)
    return w_in, w, readout


def run(w_in, w, readout, inputs, a):
    n = w.shape[0]
    x = np.zeros(n)
    out = np.empty(len(inputs))
    for t, u in enumerate(inputs):
        x = (1 - a) * x + a * np.tanh(w_in @ np.concatenate(([1.0], u)) + w @ x)
        out[t] = x[readout]
    return out


def rebasics(candidates, seed=0):
    rng = np.random.default_rng(seed)
    pulse = [np.array([5.0]) if t < 26 else np.array([0.0]) for t in range(708)]
    t_build = t_eig = t_run = 0.0
    accepted = 0
    c0 = time.thread_time()
    for _ in range(candidates):
        t0 = time.perf_counter()
        w_in = rng.random((100, 2)) - 0.5
        w = rng.random((100, 100)) - 0.5
        t1 = time.perf_counter()
        rho = np.max(np.abs(np.linalg.eigvals(w)))
        t2 = time.perf_counter()
        w *= 1.2 / rho
        readout = rng.integers(100)
        t3 = time.perf_counter()
        out = run(w_in, w, readout, pulse, 0.5)[108:]
        accepted += np.std(out) >= 0.05
        t4 = time.perf_counter()
        t_build += t3 - t0
        t_eig += t2 - t1
        t_run += t4 - t3
    cpu = time.thread_time() - c0
    return {
        "candidates": candidates,
        "total_cpu_ms_per_candidate": 1e3 * cpu / candidates,
        "accepted": int(accepted),
        "build_ms_per_candidate": 1e3 * t_build / candidates,
        "eig_ms_per_candidate": 1e3 * t_eig / candidates,
        "run_ms_per_candidate": 1e3 * t_run / candidates,
        "total_ms_per_candidate": 1e3 * (t_build + t_run) / candidates,
    }


def esn(modules, seed=1):
    rng = np.random.default_rng(seed)
    inputs = [np.zeros(2)] * 8 + [
        np.array([np.sin(t / 30.0), np.cos(t / 45.0)]) * 0.9 for t in range(600)
    ]
    t_build = t_run = c_build = c_run = 0.0
    for _ in range(modules):
        t0, c0 = time.perf_counter(), time.thread_time()
        w_in, w, readout = draw(rng, 1000, 2, 0.9)
        t1, c1 = time.perf_counter(), time.thread_time()
        run(w_in, w, readout, inputs, 0.5)
        t2, c2 = time.perf_counter(), time.thread_time()
        t_build += t1 - t0
        t_run += t2 - t1
        c_build += c1 - c0
        c_run += c2 - c1
    return {
        "modules": modules,
        "build_cpu_s_per_module": c_build / modules,
        "run_cpu_s_per_module": c_run / modules,
        "build_s_per_module": t_build / modules,
        "run_s_per_module": t_run / modules,
    }


if __name__ == "__main__":
    cands = int(sys.argv[1]) if len(sys.argv) > 1 else 300
    mods = int(sys.argv[2]) if len(sys.argv) > 2 else 3
    print(json.dumps({"numpy": np.__version__, "rebasics": rebasics(cands), "esn": esn(mods)}, indent=1))
