"""Write OpenSim 4.6's lengths and moment arms of arm26's muscles wherever a wrap object is
active (BIClong over the BIClonghh ellipsoid; BRA, TRIlat, TRImed over the TRI cylinder;
TRIlong over TRIlonghh with the TRIlongglen and TRI cylinders) at random states within the
coordinate ranges, for tests/suite/osim_import.rs:

    python3 tools/crosscheck/opensim_wrap_reference.py tests/data/opensim/arm26.osim \
        tests/data/opensim/arm26_wrap_reference.json

Each record: the state `q` (rad, in the model's coordinate order), the muscle, OpenSim's
`getLength` (m), `computeMomentArm` per coordinate (m) and the wrap objects active.
"""
import json
import sys

import numpy as np

from opensim_model import OsimModel

STATES = 80
SEED = 7


def main():
    osim_path, out = sys.argv[1], sys.argv[2]
    osm = OsimModel(osim_path)
    names = osm.names
    rng = np.random.default_rng(SEED)
    ranges = [(osm.coords.get(n).getRangeMin(), osm.coords.get(n).getRangeMax()) for n in names]
    records = []
    for _ in range(STATES):
        q = np.array([lo + (hi - lo) * rng.uniform() for lo, hi in ranges])
        for m in osm.muscles_at(names, q):
            if m["wrapped"]:
                records.append({"q": list(map(float, q)), "muscle": m["name"], "length": float(m["length"]),
                                "arms": list(map(float, m["arms"])), "wraps": m["wraps"]})
    doc = {"source": "OpenSim 4.6 (pip opensim), tools/crosscheck/opensim_wrap_reference.py",
           "coordinates": names, "records": records}
    with open(out, "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")
    print(f"{out}: {len(records)} records")


if __name__ == "__main__":
    main()
