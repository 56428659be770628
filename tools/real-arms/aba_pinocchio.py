"""Pinocchio's forward dynamics (ABA) of a URDF arm, per call, for BENCHMARKS.md's comparison
with the bench's own forward dynamics (`cargo bench -p hil-common --bench dynamics`).

usage: python3 tools/real-arms/aba_pinocchio.py FILE.urdf [ROUNDS]

Needs Pinocchio (`pip install pin`; 4.1 here). Times `pinocchio.aba(model, data, q, v, tau)` at
one random state (joints off a 7-joint chain, e.g. the Panda's fingers, locked as the bench
locks them: the model is reduced to its first revolute joints up to the bench's count, given
by HILBENCH_JOINTS, default all), ROUNDS rounds (default 7) of 20 000 calls each, and the same
call on a one-joint arm: Python's cost of a call and of passing three vectors. Prints the
median per call of each, and their difference, the ABA's own time.
"""

import os
import statistics
import sys
import time

import numpy as np
import pinocchio as pin

ONE_JOINT = """<robot name="one"><link name="base"/><link name="l1"><inertial><origin xyz="0 0 0.1"/>
<mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 1 0"/>
<limit lower="-3" upper="3" effort="10" velocity="2"/></joint></robot>"""

CALLS = 20_000


def per_call_ns(model, rounds):
    data = model.createData()
    rng = np.random.default_rng(1)
    q = pin.randomConfiguration(model)
    v = rng.uniform(-1, 1, model.nv)
    tau = rng.uniform(-5, 5, model.nv)
    times = []
    for _ in range(rounds):
        t0 = time.perf_counter_ns()
        for _ in range(CALLS):
            pin.aba(model, data, q, v, tau)
        times.append((time.perf_counter_ns() - t0) / CALLS)
    return statistics.median(times)


def main():
    path = sys.argv[1]
    rounds = int(sys.argv[2]) if len(sys.argv) > 2 else 7
    model = pin.buildModelFromUrdf(path)
    keep = int(os.environ.get("HILBENCH_JOINTS", model.njoints - 1))
    locked = list(range(keep + 1, model.njoints))
    if locked:
        model = pin.buildReducedModel(model, locked, pin.neutral(model))
    one = pin.buildModelFromXML(ONE_JOINT)
    arm_ns = per_call_ns(model, rounds)
    one_ns = per_call_ns(one, rounds)
    print(f"pinocchio {pin.__version__} aba, {os.path.basename(path)} ({model.nv} joints): {arm_ns:.0f} ns a call; "
          f"a one-joint arm (the call's own cost): {one_ns:.0f} ns; the ABA itself: {arm_ns - one_ns:.0f} ns")


if __name__ == "__main__":
    main()
