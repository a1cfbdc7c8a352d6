#!/usr/bin/env python3
"""Record OpenSim 4.6's Schutte1993Muscle_Deprecated at random muscle states of the wrist model
(tests/data/opensim/collection/wrist.osim): for each state (activation, fibre length, the
default pose's muscle length; half of the states with the tendon taut, strain in [0, 0.05],
half with fibre lengths anywhere in [0.5, 1.7] L_opt) the tendon force and the fibre velocity OpenSim computes
(`computeActuation`: the fibre-length derivative). Each state is set on a fresh copy of the
initial state (reusing one State leaves OpenSim's fibre-velocity cache stale). Writes JSON that
tests/suite/schutte1993.rs compares sinew's family with.

    python3 tools/crosscheck/opensim_schutte.py [--out FILE] [--states N]
"""
import argparse
import json
import math
import os
import random

import opensim as osim

HERE = os.path.dirname(os.path.abspath(__file__))
MODEL = os.path.join(HERE, "..", "..", "tests", "data", "opensim", "collection", "wrist.osim")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(os.path.dirname(MODEL), "wrist_schutte_reference.json"))
    ap.add_argument("--states", type=int, default=8, help="random states per muscle")
    a = ap.parse_args()
    if a.states < 1:
        raise SystemExit(f"--states: must be at least 1, got {a.states}")
    osim.Logger.setLevelString("error")
    model = osim.Model(MODEL)
    s0 = model.initSystem()
    rng = random.Random(7)
    records = []
    muscles = model.getMuscles()
    for i in range(muscles.getSize()):
        mu = muscles.get(i)
        name = mu.getName()
        l_opt = mu.getOptimalFiberLength()
        l_slack = mu.getTendonSlackLength()
        height = l_opt * math.sin(mu.getPennationAngleAtOptimalFiberLength())
        length = mu.getLength(s0)
        for k in range(a.states):
            act = 0.02 + 0.96 * rng.random()
            along = length - l_slack * (1.0 + 0.05 * rng.random())
            if k % 2 == 0 and along > 0.0:
                fibre = math.hypot(along, height)
            else:
                fibre = l_opt * (0.5 + 1.2 * rng.random())
            s = osim.State(s0)
            model.setStateVariableValue(s, f"/forceset/{name}/activation", act)
            model.setStateVariableValue(s, f"/forceset/{name}/fiber_length", fibre)
            model.realizeAcceleration(s)
            records.append({
                "muscle": name,
                "activation": act,
                "fiber_length_m": fibre,
                "muscle_length_m": mu.getLength(s),
                "tendon_force_n": mu.getTendonForce(s),
                "fiber_velocity_m_s": mu.getFiberVelocity(s),
            })
    with open(a.out, "w") as fh:
        json.dump({"source": "OpenSim 4.6 Schutte1993Muscle_Deprecated on wrist.osim (tools/crosscheck/opensim_schutte.py)",
                   "records": records}, fh, indent=1)
        fh.write("\n")
    print(f"{a.out}: {len(records)} states of {muscles.getSize()} muscles")


if __name__ == "__main__":
    main()
