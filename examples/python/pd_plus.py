"""The paper's PD+ velocity controller (eqs. 18-19) as an external hilbench controller,
written from the paper "Velocity control of robot manipulators: analysis and
experiments" and the bench's timing semantics (docs/timing.md), not from its Rust code:

    tau = M(q) qd'' + C(q, q') qd' + g(q) + B qd' + Kv e + Ki z,   e = qd' - q',  z' = e

- the velocity q' is the backward difference of the encoder angles over the last
  sample used (the paper's experiments, section 4.5);
- z integrates by forward Euler: the torque at tick k uses the errors up to tick k-1;
- M, C, g of section 4 with Table 1's parameters; viscous friction B added to C
  (section 2's footnote); gains Kv = diag(63.25, 15), Ki = diag(1000, 1000) (eqs. 25-26)
  unless the scenario gives others.

Run it in the loop:  hilbench run --controller-cmd "python3 examples/python/pd_plus.py"
"""

import math
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "clients", "python"))
import hilbench_client as hc  # noqa: E402

# eq. (21): qd'_i(t) = a t^2 E + b t^2 E sin(w t) + c (1 - E) cos(w t), E = exp(-alpha t^3)
EQ21 = [(4.71, 1.05, 2.62, 15.0, 2.0), (5.65, 11.78, 7.64, 3.5, 1.8)]


def desired(t):
    """qd'(t) and qd''(t) of eq. (21)."""
    v, acc = [], []
    for a, b, c, w, al in EQ21:
        t2 = t * t
        e = math.exp(-al * t2 * t)
        de = -3.0 * al * t2 * e
        s, co = math.sin(w * t), math.cos(w * t)
        v.append(a * t2 * e + b * t2 * e * s + c * (1.0 - e) * co)
        acc.append(a * (2.0 * t * e + t2 * de) + b * (2.0 * t * e * s + t2 * de * s + t2 * e * w * co)
                   + c * (-de * co - (1.0 - e) * w * s))
    return v, acc


def arm_model(scenario):
    """Table 1 folded into the five base parameters, and B (scaled by any model error)."""
    arm = {"l1_m": 0.45, "l2_m": 0.45, "lc1_m": 0.091, "lc2_m": 0.048, "m1_kg": 23.90, "m2_kg": 3.88,
           "i1_kgm2": 1.27, "i2_kgm2": 0.09, "g_m_s2": 9.8, "b1_nms": 2.288, "b2_nms": 0.175}
    arm.update(scenario.get("arm", {}))
    err = scenario.get("controller", {}).get("model_error", {})
    p = {k: v * (1.0 + err.get(k, 0.0)) for k, v in arm.items()}
    l1, lc1, lc2, m1, m2 = p["l1_m"], p["lc1_m"], p["lc2_m"], p["m1_kg"], p["m2_kg"]
    th1 = m1 * (lc1 * lc1) + m2 * (l1 * l1 + lc2 * lc2) + p["i1_kgm2"] + p["i2_kgm2"]
    th2 = m2 * l1 * lc2
    th3 = m2 * (lc2 * lc2) + p["i2_kgm2"]
    th4 = (m1 * lc1 + m2 * l1) * p["g_m_s2"]
    th5 = m2 * lc2 * p["g_m_s2"]
    return th1, th2, th3, th4, th5, (p["b1_nms"], p["b2_nms"])


def make_law(bench):
    th1, th2, th3, th4, th5, b = arm_model(bench.scenario)
    ctl = bench.scenario.get("controller", {})
    kv, ki = ctl.get("kv", [63.25, 15.0]), ctl.get("ki", [1000.0, 1000.0])
    h = bench.tick_s

    def law(s, state):
        q = bench.position_rad(s)
        last = state.get("last")  # (tick, q, e) of the previous sample used
        if last is None:
            dq = [0.0, 0.0]  # before the first difference the arm is at rest
        else:
            span = h * float(s.tick - last[0])
            dq = [(q[i] - last[1][i]) / span for i in range(2)]
        z = state.get("z", [0.0, 0.0])
        if last is not None:
            z = [z[i] + last[2][i] * (h * float(s.tick - last[0])) for i in range(2)]
        qd, qdd = desired(bench.t_s(s.tick))
        e = [qd[i] - dq[i] for i in range(2)]
        c2, hs = math.cos(q[1]), th2 * math.sin(q[1])
        m11, m12, m22 = th1 + 2.0 * th2 * c2, th3 + th2 * c2, th3
        # C(q, q') + B
        c11, c12, c21, c22 = -hs * dq[1] + b[0], -hs * (dq[0] + dq[1]), hs * dq[0], 0.0 + b[1]
        s12 = math.sin(q[0] + q[1])
        g = [th4 * math.sin(q[0]) + th5 * s12, th5 * s12]
        mq = [m11 * qdd[0] + m12 * qdd[1], m12 * qdd[0] + m22 * qdd[1]]
        cq = [c11 * qd[0] + c12 * qd[1], c21 * qd[0] + c22 * qd[1]]
        tau = tuple(mq[i] + cq[i] + g[i] + kv[i] * e[i] + ki[i] * z[i] for i in range(2))
        state["last"], state["z"] = (s.tick, q, e), z
        return hc.Answer(tau, tuple(dq), tuple(qd), tuple(e), tuple(z))

    return law


if __name__ == "__main__":
    bench = hc.Bench.from_env()
    stats = hc.serve(make_law(bench), bench)
    print(f"pd_plus.py: answered {stats['answered']} samples, {stats['stale']} stale, {stats['rejected']} rejected",
          file=sys.stderr)
