"""Side-by-side timing of purkinje's reservoirs against the numpy reference (issue 12).

Alternates ROUNDS times: the numpy reference (one BLAS thread), then purkinje's
`bench_report` example (one rayon thread), so both see the same machine load; prints each
round's per-candidate / per-module times and the median ratio numpy / purkinje.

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


def med(key):
    return statistics.median(r[key] for r in rows)


print(json.dumps({
    "numpy": np_out["numpy"],
    "median_ratio_candidate": med("numpy_candidate_ms") / med("purkinje_candidate_ms"),
    "median_ratio_candidate_cpu": med("numpy_candidate_cpu_ms") / med("purkinje_candidate_cpu_ms"),
    "median_ratio_esn_build_cpu": med("numpy_esn_build_cpu_s") / med("purkinje_esn_build_cpu_s"),
    "median_f32_speedup_esn_run_cpu": med("purkinje_esn_run_f64_cpu_s") / med("purkinje_esn_run_f32_cpu_s"),
    "median_ratio_eig100": med("numpy_eig100_ms") / med("purkinje_eig100_ms"),
    "median_ratio_esn_build": med("numpy_esn_build_s") / med("purkinje_esn_build_s"),
    "median_ratio_esn_run_f64": med("numpy_esn_run_s") / med("purkinje_esn_run_f64_s"),
    "median_f32_speedup_esn_run": med("purkinje_esn_run_f64_s") / med("purkinje_esn_run_f32_s"),
}, indent=1))
