"""Golden SPP/DGPS of static_pair, first 30 epochs, as JSON on stdout (see tests/nav/gnss/test_batch.py).

Runs against the scalar solvers of commit 644858c (module paths of that tree).
"""

import itertools
import json
import sys
from pathlib import Path

import numpy as np
from insgps_ros.io.gnss_config import load_gnss_settings

from insgps_ros.io.rinex import read_nav_file, read_obs
from insgps_ros.nav.gnss.ephemeris import EphemerisStore
from insgps_ros.nav.gnss.pipeline import dgps_solutions, spp_solutions
from insgps_ros.nav.gnss.propagation import KlobucharCoefficients

EPOCHS = 30
data = Path(sys.argv[1])
settings = load_gnss_settings()
nav = read_nav_file(data / "base.nav")
iono = KlobucharCoefficients(nav.klobuchar_alpha, nav.klobuchar_beta)
store = EphemerisStore(settings.ephemeris, nav.ephemerides)
base = np.array([-3817681.1213, 3562839.4311, 3650159.1593])


def epochs(name: str):  # type: ignore[no-untyped-def]
    return itertools.islice(read_obs(data / name), EPOCHS)


runs = {"dgps": dgps_solutions(epochs("rover.obs"), epochs("base.obs"), base, store, settings.solver,
                               settings.dd, iono),
        "spp": spp_solutions(epochs("rover.obs"), store, settings.solver, iono)}
rows = {name: [{"gps_ns": x.gps_ns, "pos_e": x.pos_e.tolist(), "pos_cov_e": x.pos_cov_e.tolist(),
                "vel_e": x.vel_e.tolist(), "vel_cov_e": x.vel_cov_e.tolist(), "n_satellites": x.n_satellites}
               for x in sols] for name, sols in runs.items()}
json.dump(rows, sys.stdout, indent=1)
