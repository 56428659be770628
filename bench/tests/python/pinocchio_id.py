"""Inverse dynamics (eqs. 13-14) for any URDF arm as an external hilbench controller,
written from docs/protocol.md, docs/timing.md and docs/arms.md with Pinocchio's RNEA, not
from the bench's Rust code:

    tau = M(q) [qd'' + Kv e + Ki z] + C(q, q') q' + g(q) + B q' = RNEA(q, q', qd'' + Kv e + Ki z) + B q'

- the arm: the scenario's `arm.urdf` (Pinocchio's model of it, gravity `arm.g_m_s2` along
  -z), its joints' damping B;
- qd'_i(t) = A_i sin(2 pi f_i t + phi_i), the scenario's `[motion]`;
- the velocity: the backward difference of the encoder angles; z by forward Euler;
- the gains: the scenario's, or the bench's rule for a URDF arm, Kv = 2 w, Ki = w^2 with
  w = 0.15 / h (docs/arms.md).
"""

import math
import os
import sys

import numpy as np
import pinocchio as pin

here = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(here, "..", "..", "..", "clients", "python"))
import hilbench_client as hc  # noqa: E402


def make_law(bench):
    arm = bench.scenario["arm"]
    model = pin.buildModelFromUrdf(arm["urdf"])
    model.gravity.linear = np.array([0.0, 0.0, -arm.get("g_m_s2", 9.81)])
    data = model.createData()
    n = bench.joints
    assert model.nv == n, f"the URDF has {model.nv} joints, the bench {n}"
    motion = bench.scenario["motion"]
    amp, freq, phase = motion["amplitude_rad_s"], motion["frequency_hz"], motion["phase_rad"]
    h = bench.tick_s
    w = 0.15 / h
    ctl = bench.scenario.get("controller", {})
    kv, ki = ctl.get("kv", [2.0 * w] * n), ctl.get("ki", [w * w] * n)
    damping = model.damping

    def desired(t):
        wt = [2.0 * math.pi * f for f in freq]
        qd = [amp[i] * math.sin(wt[i] * t + phase[i]) for i in range(n)]
        qdd = [amp[i] * wt[i] * math.cos(wt[i] * t + phase[i]) for i in range(n)]
        return qd, qdd

    def law(s, state):
        q = bench.position_rad(s)
        last = state.get("last")
        if last is None:
            dq = [0.0] * n
        else:
            span = h * float(s.tick - last[0])
            dq = [(q[i] - last[1][i]) / span for i in range(n)]
        z = state.get("z", [0.0] * n)
        if last is not None:
            z = [z[i] + last[2][i] * (h * float(s.tick - last[0])) for i in range(n)]
        qd, qdd = desired(bench.t_s(s.tick))
        e = [qd[i] - dq[i] for i in range(n)]
        a = np.array([qdd[i] + kv[i] * e[i] + ki[i] * z[i] for i in range(n)])
        tau = pin.rnea(model, data, np.array(q), np.array(dq), a)
        tau = tuple(float(tau[i] + damping[i] * dq[i]) for i in range(n))
        state["last"], state["z"] = (s.tick, q, e), z
        return hc.Answer(tau, tuple(dq), tuple(qd), tuple(e), tuple(z))

    return law


if __name__ == "__main__":
    bench = hc.Bench.from_env()
    stats = hc.serve(make_law(bench), bench)
    print(f"pinocchio_id.py: answered {stats['answered']} samples, {stats['stale']} stale, "
          f"{stats['rejected']} rejected", file=sys.stderr)
