"""ESN module speed from Python: purkinje's binding against ReservoirPy, side by side, and the
binding's overhead against the Rust run (the CLI's `reservoir inspect` run time).

    python python/bench/esn_vs_reservoirpy.py [--cli target/release/purkinje] [--steps 6000]

Both run one dense leaky ESN module (leak 0.5, spectral radius 0.9, 2 inputs, float64) over
the same input; the times exclude building the weights. Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

import purkinje


def timed(f, repeats: int, clock=time.perf_counter) -> float:
    times = []
    for _ in range(repeats):
        t0 = clock()
        f()
        times.append(clock() - t0)
    return statistics.median(times)


def cpu(f, repeats: int) -> float:
    """Median process CPU time (every thread; not inflated by waiting for a core)."""
    return timed(f, repeats, time.process_time)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cli", help="a release `purkinje` binary for the Rust run time")
    ap.add_argument("--steps", type=int, default=6000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    t = np.arange(args.steps)
    raw = np.c_[np.cos(2 * np.pi * t / 120), np.sin(2 * np.pi * t / 120)]
    u = purkinje.scale_inputs(raw)
    rows = []

    # 1. a 100-neuron module: purkinje vs ReservoirPy
    esn = purkinje.ESNEnsemble(modules=1, neurons=100, warmup_steps=0, seed=1)
    ours = timed(lambda: esn.run(u), args.repeats)
    ours_cpu = cpu(lambda: esn.run(u), args.repeats)
    try:
        import reservoirpy
        from reservoirpy.nodes import Reservoir

        res = Reservoir(100, lr=0.5, sr=0.9, input_connectivity=1.0, rc_connectivity=1.0,
                        input_dim=2, seed=1)
        res.run(u[:10])  # initialise (draw the weights) outside the timing
        theirs = timed(lambda: (res.reset(), res.run(u)), args.repeats)
        theirs_cpu = cpu(lambda: (res.reset(), res.run(u)), args.repeats)
        rows.append(("100 neurons, wall", f"purkinje {ours * 1e3:.2f} ms",
                     f"ReservoirPy {reservoirpy.__version__} {theirs * 1e3:.1f} ms",
                     f"{theirs / ours:.1f}x faster"))
        rows.append(("100 neurons, CPU", f"purkinje {ours_cpu * 1e3:.2f} ms",
                     f"ReservoirPy {reservoirpy.__version__} {theirs_cpu * 1e3:.1f} ms",
                     f"{theirs_cpu / ours_cpu:.1f}x faster"))
    except ImportError:
        rows.append(("100 neurons", f"purkinje {ours * 1e3:.2f} ms", "ReservoirPy missing", ""))

    # 2. a 1000-neuron module: the binding against the Rust run
    big = purkinje.ESNEnsemble(modules=1, neurons=1000, seed=1)
    py_s = timed(lambda: big.run(u), args.repeats)
    if args.cli:
        with tempfile.TemporaryDirectory() as d:
            csv = Path(d) / "u.csv"
            np.savetxt(csv, raw, delimiter=",", header="x,y", comments="")
            rust = []
            for _ in range(args.repeats):
                out = subprocess.run(
                    [args.cli, "reservoir", "inspect", "--kind", "esn", "--modules", "1",
                     "--neurons", "1000", "--seed", "1", "--input", str(csv), "--json",
                     "--quiet"], check=True, capture_output=True, text=True)
                rust.append(json.loads(out.stdout)["run_seconds"])
            rust_s = statistics.median(rust)
        rows.append(("1000 neurons", f"Python call {py_s * 1e3:.1f} ms",
                     f"Rust run {rust_s * 1e3:.1f} ms",
                     f"overhead {100 * (py_s - rust_s) / rust_s:+.1f} %"))
    else:
        rows.append(("1000 neurons", f"Python call {py_s * 1e3:.1f} ms", "(no --cli)", ""))

    # 3. the binding's fixed cost per call (conversions, GIL release, dispatch): a one-neuron
    #    module over one step, no warm-up: next to nothing to compute
    tiny = purkinje.ESNEnsemble(modules=1, neurons=1, warmup_steps=0, seed=1)
    one = u[:1]
    call = timed(lambda: tiny.run(one), 2000)
    rows.append(("call overhead (1 neuron, 1 step)", f"{call * 1e6:.1f} µs per call",
                 f"= {100 * call / py_s:.4f} % of the 1000-neuron run", ""))

    print(f"| module ({args.steps} steps, 2 inputs) | purkinje | other | ratio |")
    print("|---|---|---|---|")
    for r in rows:
        print("| " + " | ".join(r) + " |")


if __name__ == "__main__":
    main()
