"""Each law's 2-s default trial of every URDF in a folder, at the default substeps and at 4x,
as docs/arms.md's "Real arms tried" and BENCHMARKS.md's "Real arms" were made.

usage: python3 tools/real-arms/check.py HILBENCH FOLDER [FILE.urdf ...]

The folder of the tables: the serial arms of example-robot-data 6.0.0 (PyPI; not shipped
here), e.g. `pip download example-robot-data==6.0.0 --no-deps` and unzip its
`cmeel.prefix/share/example-robot-data/robots/*/{urdf,robots}/*.urdf` into FOLDER.
Prints one line per arm and law: the outcome, L2_T at the default substeps and at 40,
their relative difference, the most saturated joint's share of ticks, the `degraded` lines
and the summary's integration check; a refused trial prints hilbench's message. Then
`analyze`'s prediction against the measured outcome: the law's delay margin M in whole
extra ticks, and the trial at M extra ticks (predicted stable) and at M + 1 (predicted
unstable), each with its outcome and L2_T; `agree` when the zero-delay trial and the one
at M did not diverge where M >= 0 (and "margin unknown" otherwise); a trial diverged when it
did not complete or a joint saturated on more than 1 % of its ticks.
"""

import json
import os
import subprocess
import sys
import tempfile


def sim(hilbench, urdf, law, substeps=None, extra=()):
    args = [hilbench, "sim", "--arm", urdf, "--controller", law, "--duration", "2", "--json", *extra]
    if substeps:
        path = os.path.join(tempfile.mkdtemp(), "s.toml")
        with open(path, "w") as f:
            f.write(f'[arm]\nurdf = "{urdf}"\n[timing]\nsubsteps = {substeps}\n')
        args = [hilbench, "sim", "--scenario", path, "--controller", law, "--duration", "2", "--json", *extra]
    r = subprocess.run(args, capture_output=True, text=True, timeout=300)
    if not r.stdout.strip().startswith("{"):
        last = r.stderr.strip().splitlines()[-1] if r.stderr.strip() else ""
        return None, r.returncode, last
    return json.loads(r.stdout), r.returncode, ""


def main():
    hilbench, folder = sys.argv[1], sys.argv[2]
    names = sys.argv[3:] or sorted(f for f in os.listdir(folder) if f.endswith(".urdf"))
    for name in names:
        urdf = os.path.abspath(os.path.join(folder, name))
        for law in ["inverse-dynamics", "pd-compensation", "pd-plus"]:
            j, rc, err = sim(hilbench, urdf, law)
            if j is None:
                print(f"{name:32} {law:17} rc={rc} REFUSED {err}")
                continue
            ticks = max(j["samples_true"], 1)
            sat = max(j["saturated_ticks"]) / ticks
            j4, _, _ = sim(hilbench, urdf, law, substeps=40)
            l2 = j["l2_true_rad_s"]
            l24 = j4["l2_true_rad_s"] if j4 else float("nan")
            rel = abs(l24 - l2) / l2 if l2 else float("nan")
            print(f"{name:32} {law:17} rc={rc} {j['outcome'][:40]:40} L2={l2:.4g} L2@40={l24:.4g} "
                  f"rel={rel:.2%} satmax={sat:.1%} deg={len(j['degraded'])} {j.get('integration', '')}")
            print(f"{'':32} {law:17} {prediction(hilbench, urdf, law, j)}")


def diverged(j):
    """Not complete, or held bounded only by the torque limits: a joint saturated on more
    than 1 % of its ticks (an unstable loop at a delay past its margin often stays
    "complete" that way, with `degraded` lines and an L2 tens of times the zero-delay one)."""
    if j is None or j["outcome"] != "complete":
        return True
    return max(j["saturated_ticks"]) > 0.01 * max(j["samples_true"], 1)


def prediction(hilbench, urdf, law, at_zero):
    """analyze's delay margin for the law, and the trials at it and one tick past it."""
    r = subprocess.run([hilbench, "analyze", "--arm", urdf, "--controller", law, "--duration", "2", "--json"],
                       capture_output=True, text=True, timeout=300)
    try:
        a = json.loads(r.stdout)
    except json.JSONDecodeError:
        return f"analyze rc={r.returncode} {r.stderr.strip()[-120:]}"
    m = a["delay_margin_ticks"]
    if m is None:
        return f"margin unknown or unstable at zero delay; zero-delay trial {at_zero['outcome'][:30]}"
    cells, trials = [], []
    for k in (m, m + 1):
        j, _, err = sim(hilbench, urdf, law, extra=["--delay-ticks", str(k)])
        trials.append(j)
        shown = f"refused {err}" if j is None else f"{j['outcome'][:30]} L2={j['l2_true_rad_s']:.4g}"
        cells.append(f"+{k} ticks: {shown}")
    verdict = "agree" if not diverged(at_zero) and not diverged(trials[0]) else "DISAGREE"
    return f"margin {m} ticks; {'; '.join(cells)}; {verdict}"


if __name__ == "__main__":
    main()
