"""The 10-s 7-joint trial against the paper's 2-joint one, alternated, for BENCHMARKS.md's
issue-33 ratio (criterion times the paper's trial first and the Panda's seconds later; on a
shared VM the machine's speed moves by more than a fifth in between).

usage: python3 tools/real-arms/trial_ratio.py ROUNDS HILBENCH [HILBENCH ...]

Each round runs, for each binary in turn, `hilbench sim --json` of the paper's default
trial (10 s at 400 Hz, 10 substeps) and of the Panda's example (examples/arms/panda.toml)
at 1 kHz and 1 substep for 10 s, each less the same command at 0.01 s (the start-up: the
scenario's resolution, the URDF). Prints per binary the minimum and the median of each
and the ratios of the minimums and of the medians (Panda / paper). Give two binaries to
compare builds in one run.
"""

import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

REPO = pathlib.Path(__file__).resolve().parents[2]


def elapsed(binary, args):
    start = time.perf_counter()
    subprocess.run([binary, "sim", *args, "--json"], capture_output=True, check=True)
    return time.perf_counter() - start


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    rounds, binaries = int(sys.argv[1]), sys.argv[2:]
    with tempfile.TemporaryDirectory() as tmp:
        scenario = pathlib.Path(tmp) / "panda-1khz-1substep.toml"
        text = (REPO / "examples/arms/panda.toml").read_text()
        text = text.replace('urdf = "panda.urdf"', f'urdf = "{REPO / "examples/arms/panda.urdf"}"')
        scenario.write_text(text.replace("substeps = 4", "substeps = 1").replace("duration_s = 2.0", "duration_s = 10.0"))
        panda = ["--scenario", str(scenario)]
        times = {b: {"paper": [], "panda": []} for b in binaries}
        for r in range(rounds):
            for b in binaries:
                times[b]["paper"].append(elapsed(b, ["--duration", "10"]) - elapsed(b, ["--duration", "0.01"]))
                times[b]["panda"].append(elapsed(b, panda) - elapsed(b, [*panda, "--duration", "0.01"]))
            print(f"round {r + 1} of {rounds}", file=sys.stderr)
    for b in binaries:
        pa, pb = times[b]["paper"], times[b]["panda"]
        print(
            f"{b}: paper min {min(pa) * 1e3:.1f} ms median {statistics.median(pa) * 1e3:.1f} ms; "
            f"panda min {min(pb) * 1e3:.1f} ms median {statistics.median(pb) * 1e3:.1f} ms; "
            f"ratio of minimums {min(pb) / min(pa):.2f}, of medians {statistics.median(pb) / statistics.median(pa):.2f}"
        )


if __name__ == "__main__":
    main()
