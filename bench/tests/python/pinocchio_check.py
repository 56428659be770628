"""Compares `hilbench dynamics` with Pinocchio on URDF arms at random states.

usage: pinocchio_check.py HILBENCH SEED N URDF...

For each URDF, N random states (q within the joint limits, a continuous joint's anywhere in [-pi, pi] (Pinocchio's (cos, sin)), q' in [-3, 3] rad/s, tau in
[-20, 20] N m): M(q) (crba), C(q, q') q' + g(q) (rnea with zero acceleration), g(q)
(computeGeneralizedGravity), C(q, q') (computeCoriolisMatrix, the Christoffel C) and
forward dynamics (aba) from Pinocchio's own URDF parser,
against the bench's (forward dynamics from `--tau`). Prints one JSON object: per file the
joints and the largest relative error of each quantity (norm of the difference over the
norm of Pinocchio's figure).
"""

import json
import subprocess
import sys

import numpy as np
import pinocchio as pin


def rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


def main():
    hilbench, seed, n = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    rng = np.random.default_rng(seed)
    report = {}
    for path in sys.argv[4:]:
        model = pin.buildModelFromUrdf(path)
        data = model.createData()
        worst = {"mass_matrix": 0.0, "bias": 0.0, "coriolis_matrix": 0.0, "gravity": 0.0, "forward_dynamics": 0.0}
        names = list(model.names)[1:]
        for _ in range(n):
            # one angle a joint (the bench's q); Pinocchio's configuration takes a continuous
            # joint's angle as (cos, sin)
            theta, q = [], []
            for j in model.joints[1:]:
                if j.nq == 2:
                    t = rng.uniform(-np.pi, np.pi)
                    q += [np.cos(t), np.sin(t)]
                else:
                    lo = max(model.lowerPositionLimit[j.idx_q], -np.pi)
                    hi = min(model.upperPositionLimit[j.idx_q], np.pi)
                    t = rng.uniform(lo, hi)
                    q.append(t)
                theta.append(t)
            q = np.array(q)
            dq = rng.uniform(-3.0, 3.0, model.nv)
            tau = rng.uniform(-20.0, 20.0, model.nv)
            out = subprocess.run(
                [hilbench, "dynamics", "--arm", path, "--json",
                 "--q", ",".join(repr(float(x)) for x in theta),
                 "--dq", ",".join(repr(float(x)) for x in dq),
                 "--tau", ",".join(repr(float(x)) for x in tau)],
                capture_output=True, text=True, check=True)
            ours = json.loads(out.stdout)
            assert ours["joints"] == names, (ours["joints"], names)
            m = pin.crba(model, data, q)
            m = np.triu(m) + np.triu(m, 1).T
            worst["mass_matrix"] = max(worst["mass_matrix"], rel(ours["mass_matrix"], m))
            worst["bias"] = max(worst["bias"], rel(ours["bias"], pin.rnea(model, data, q, dq, np.zeros(model.nv))))
            worst["coriolis_matrix"] = max(
                worst["coriolis_matrix"], rel(ours["coriolis_matrix"], pin.computeCoriolisMatrix(model, data, q, dq)))
            worst["gravity"] = max(worst["gravity"], rel(ours["gravity"], pin.computeGeneralizedGravity(model, data, q)))
            worst["forward_dynamics"] = max(
                worst["forward_dynamics"], rel(ours["forward_dynamics"], pin.aba(model, data, q, dq, tau)))
        report[path] = {"joints": names, "states": n, "worst_relative_error": worst}
    print(json.dumps(report))


if __name__ == "__main__":
    main()
