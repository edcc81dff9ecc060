#!/usr/bin/env bash
# Shows that the current tree writes the same files as an earlier revision: builds both
# (the revision in a temporary worktree, cached under target/same-output/), runs `run` on a
# small config that touches every learner, path, schedule, lead and reservoir kind, `babble`
# and `reservoir inspect`, and compares the results byte for byte.
#
#   scripts/same-output.sh REV            e.g. scripts/same-output.sh HEAD~3
#   BASE_BIN=path/to/purkinje scripts/same-output.sh   (skip building a revision)
#
# Every file must match byte for byte, but for three things, listed rather than hidden: the
# resolved config.toml (a config's spelling may change between versions; it must still parse
# to the same experiment), summary.json's wall-clock seconds, and the wording of report.md /
# report.html, whose differing lines are printed for a reader to judge (every number in them
# comes from the files that must match).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

if [[ -z "${BASE_BIN:-}" ]]; then
  rev=${1:?usage: scripts/same-output.sh REV (or BASE_BIN=... scripts/same-output.sh)}
  # the revision's sources in their own folder: $work/base holds its results
  git worktree add --detach "$work/src" "$rev" >/dev/null
  trap 'git -C "$root" worktree remove --force "$work/src"; rm -rf "$work"' EXIT
  CARGO_TARGET_DIR="$root/target/same-output" cargo build --release --locked -q -p purkinje \
    --manifest-path "$work/src/Cargo.toml"
  BASE_BIN="$root/target/same-output/release/purkinje"
fi
cargo build --release --locked -q -p purkinje
NEW_BIN="$root/target/release/purkinje"

cat >"$work/main.toml" <<'TOML'
name = "same-output-main"
noise_floor_repeats = 1
mlp_only_repeats = 1
runs = 2
[babble]
points = 120
[reservoirs.rebasics]
modules = 12
neurons = 30
[[conditions]]
name = "thesis"
reservoir = "rebasics"
[conditions.loop]
units = "raw"
init = "glorot_uniform"
bias = true
adam = { learning_rate = 1e-3, epsilon = 1e-7, epsilon_hat = true }
max_steps = 3
timing = { settle_ticks = 30, rest_ticks = 30 }
[[conditions]]
name = "recommended"
reservoir = "rebasics"
[conditions.loop]
paths = "input"
auto_lead = true
kappa = 0.5
max_steps = 3
timing = { settle_ticks = 30, rest_ticks = 30 }
TOML

# every learner, path, schedule and reservoir kind: the main job's two conditions and six more
sed 's/^name = "same-output-main"/name = "same-output"/' "$work/main.toml" >"$work/small.toml"
cat >>"$work/small.toml" <<'TOML'
[[conditions]]
name = "sequential-esn"
reservoir = "esn"
[conditions.loop]
schedule = "sequential"
switch_patience = 1
lead_ticks = 3
bound_input_correction = true
max_steps = 4
timing = { settle_ticks = 30, rest_ticks = 30 }
[[conditions]]
name = "theta-ridge"
reservoir = "esn_theta"
[conditions.loop]
learner = "ridge"
schedule = "alternating"
bound_angle_correction = true
angle_reference = "clamped"
max_steps = 3
timing = { settle_ticks = 30, rest_ticks = 30 }
[[conditions]]
name = "lms"
reservoir = "rebasics"
[conditions.loop]
paths = "input"
learner = "lms"
lms_rate = 0.05
max_steps = 2
timing = { settle_ticks = 30, rest_ticks = 30 }
[[conditions]]
name = "rls"
reservoir = "esn"
[conditions.loop]
paths = "angle"
learner = "rls"
max_steps = 2
timing = { settle_ticks = 30, rest_ticks = 30 }
[[conditions]]
name = "hebbian"
reservoir = "rebasics"
[conditions.loop]
learner = "hebbian"
target_mode = "error"
max_steps = 2
timing = { settle_ticks = 30, rest_ticks = 30 }
[[conditions]]
name = "ilc"
reservoir = "none"
[conditions.loop]
learner = "ilc"
auto_lead = true
ilc_sigma_ticks = 1.5
max_steps = 3
timing = { settle_ticks = 30, rest_ticks = 30 }
[reservoirs.esn]
modules = 4
neurons = 40
TOML

for side in base new; do
  bin=$BASE_BIN
  [[ $side == new ]] && bin=$NEW_BIN
  out="$work/$side"
  mkdir -p "$out"
  "$bin" --quiet run --config "$work/main.toml" --out "$out/run" --no-cache --threads 2 >/dev/null
  "$bin" --quiet run --config "$work/small.toml" --out "$out/all-learners" --no-cache --threads 2 >/dev/null
  "$bin" --quiet babble --points 60 --seed 3 --out "$out/babble" >/dev/null
  "$bin" --quiet reservoir inspect --kind rebasics --modules 6 --neurons 30 --out "$out/rebasics" >/dev/null
  "$bin" --quiet reservoir inspect --kind esn --modules 3 --neurons 50 --out "$out/esn" >/dev/null
done

python3 - "$work/base" "$work/new" <<'PY'
import json, pathlib, sys
base, new = map(pathlib.Path, sys.argv[1:])
def files(d):
    return {p.relative_to(d).as_posix(): p for p in d.rglob("*") if p.is_file()}
a, b = files(base), files(new)
bad = 0
for rel in sorted(set(a) | set(b)):
    if rel not in a or rel not in b:
        print(f"only in {'base' if rel in a else 'new'}: {rel}"); bad += 1; continue
    x, y = a[rel].read_bytes(), b[rel].read_bytes()
    if rel.endswith("summary.json"):
        strip = lambda t: {k: v for k, v in json.loads(t).items() if "seconds" not in k}
        x, y = json.dumps(strip(x)), json.dumps(strip(y))
    if x != y:
        if rel.endswith("config.toml"):
            print(f"expected (config spelling): {rel}")
        elif rel.split("/")[-1] in ("report.md", "report.html"):
            print(f"report wording: {rel}")
            if rel.endswith(".md"):
                import difflib
                for line in difflib.unified_diff(x.decode().splitlines(), y.decode().splitlines(), "base", "new", n=0, lineterm=""):
                    print("   ", line)
        else:
            print(f"DIFFERS: {rel}")
            bad += 1
print(f"{len(a)} files compared, {bad} differ")
sys.exit(1 if bad else 0)
PY
