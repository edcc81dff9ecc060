"""Side-by-side timing of purkinje's reservoirs against the numpy reference (issue 12).

Alternates ROUNDS times: the numpy reference (one BLAS thread), then purkinje's
`bench_report` example (one rayon thread), so both see the same machine load; prints each
round's per-candidate / per-module times and the median over rounds of each round's
ratio numpy / purkinje.

Usage (from the repository root, after `cargo build --release -p purkinje-reservoir --examples`):
    /tmp/npvenv/bin/python bench/numpy/side_by_side.py [ROUNDS] [CANDIDATES]
    BENCH_REPORT=path/to/bench_report /tmp/npvenv/bin/python bench/numpy/side_by_side.py ...
"""

import json
import os
import statistics
import subprocess
import sys

rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 3
cands = int(sys.argv[2]) if len(sys.argv) > 2 else 300
env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1",
           RAYON_NUM_THREADS="1")
here = os.path.dirname(os.path.abspath(__file__))
ref = os.path.join(here, "reservoir_ref.py")
# BENCH_REPORT: another build's bench_report (e.g. an earlier revision's, for a baseline)
rust = os.environ.get("BENCH_REPORT") or os.path.join(here, "..", "..", "target", "release",
                                                      "examples", "bench_report")
rows = []
for r in range(rounds):
    np_out = json.loads(subprocess.run([sys.executable, ref, str(cands), "2"], env=env,
                                       check=True, capture_output=True, text=True).stdout)
    rs_out = json.loads(subprocess.run([rust, str(cands)], env=env, check=True,
                                       capture_output=True, text=True).stdout)
    row = {
        "round": r,
        "numpy_candidate_ms": np_out["rebasics"]["total_ms_per_candidate"],
        "purkinje_candidate_ms": rs_out["rebasics_candidate_ms"],
        "numpy_candidate_cpu_ms": np_out["rebasics"]["total_cpu_ms_per_candidate"],
        "purkinje_candidate_cpu_ms": rs_out["rebasics_candidate_cpu_ms"],
        "numpy_esn_build_cpu_s": np_out["esn"]["build_cpu_s_per_module"],
        "purkinje_esn_build_cpu_s": rs_out["esn1000_build_cpu_s"],
        "purkinje_esn_run_f64_cpu_s": rs_out["esn1000_run608_f64_cpu_s"],
        "purkinje_esn_run_f32_cpu_s": rs_out["esn1000_run608_f32_cpu_s"],
        "numpy_eig100_ms": np_out["rebasics"]["eig_ms_per_candidate"],
        "purkinje_eig100_ms": rs_out["eig100_hqr_ms"],
        "numpy_esn_build_s": np_out["esn"]["build_s_per_module"],
        "purkinje_esn_build_s": rs_out["esn1000_build_s"],
        "numpy_esn_run_s": np_out["esn"]["run_s_per_module"],
        "purkinje_esn_run_f64_s": rs_out["esn1000_run608_f64_s"],
        "purkinje_esn_run_f32_s": rs_out["esn1000_run608_f32_s"],
        "purkinje_candidate_no_early_reject_ms": rs_out["rebasics_candidate_no_early_reject_ms"],
        "purkinje_dense_eig1000_s": rs_out["esn1000_dense_eig_s"],
    }
    rows.append(row)
    print(json.dumps(row), flush=True)


def ratio(num, den):
    """Median over rounds of each round's ratio: numpy and purkinje ran back to back in a
    round, so a machine whose speed drifts between rounds (a shared host) cancels out."""
    return statistics.median(r[num] / r[den] for r in rows)


print(json.dumps({
    "numpy": np_out["numpy"],
    "rounds": rounds,
    "median_ratio_candidate": ratio("numpy_candidate_ms", "purkinje_candidate_ms"),
    "median_ratio_candidate_cpu": ratio("numpy_candidate_cpu_ms", "purkinje_candidate_cpu_ms"),
    "median_ratio_esn_build_cpu": ratio("numpy_esn_build_cpu_s", "purkinje_esn_build_cpu_s"),
    "median_f32_speedup_esn_run_cpu": ratio("purkinje_esn_run_f64_cpu_s",
                                            "purkinje_esn_run_f32_cpu_s"),
    "median_ratio_eig100": ratio("numpy_eig100_ms", "purkinje_eig100_ms"),
    "median_ratio_esn_build": ratio("numpy_esn_build_s", "purkinje_esn_build_s"),
    "median_ratio_esn_run_f64": ratio("numpy_esn_run_s", "purkinje_esn_run_f64_s"),
    "median_f32_speedup_esn_run": ratio("purkinje_esn_run_f64_s", "purkinje_esn_run_f32_s"),
}, indent=1))
