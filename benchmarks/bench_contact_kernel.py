"""Per-call timings of the elastic-foundation kernel (cosim.contact.kernel) through both of its
callers: the tibiofemoral contact on a 1 mm parametric insert (plain, with clusters, with the
solver's near set and Jacobian) and the patellofemoral contact of the default dome button on
the groove fitted to the generic model's held track (30 deg of knee flexion, 0.2 mm
interference), plus the kernel alone on the button.

    python benchmarks/bench_contact_kernel.py [--calls N]

Prints the best and the median of N calls (the median shows machine load) and the cost per
tested node; it is a script, not a timed test.
"""

import argparse
import time

import numpy as np

from cosim.contact import ContactSettings, evaluate_patellofemoral
from cosim.contact.evaluate import contact_state, near_nodes, node_clusters
from cosim.contact.kernel import ElasticLayer, layer_contact
from cosim.implant import DESIGNS, PatellarButton, build_implant, fit_trochlea
from cosim.implant.patella import held_track_centres


def timed(fn, calls: int) -> tuple[float, float]:
    """(best, median) wall time of ``calls`` calls [ms]."""
    fn()
    times = []
    for _ in range(calls):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times) * 1e3, float(np.median(times)) * 1e3


def patella_pose(button: PatellarButton, pole, ratio: float, flexion_rad: float) -> np.ndarray:
    """femur_M_patella on the held track at a knee flexion (patellar flexion = ratio x it)."""
    m = np.eye(4)
    c, s = np.cos(-ratio * flexion_rad), np.sin(-ratio * flexion_rad)
    m[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    m[:3, 3] = held_track_centres(button, pole, ratio, [flexion_rad])[0] - m[:3, :3] @ (
        button.sphere_centre_m)
    return m


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--calls", type=int, default=500)
    args = parser.parse_args()
    s = ContactSettings()
    implant = build_implant(DESIGNS["cr_conforming"], element_size=1e-3)
    q = np.array(implant.neutral_pose)
    q[4] -= 1e-4  # 0.1 mm into the insert
    clusters = node_clusters(implant.insert.node_positions)
    near = near_nodes(implant, q, 1.5e-3, clusters)
    button = PatellarButton()
    pole, ratio = np.array([0.04, 0.0, 0.0]), 0.7
    groove = fit_trochlea(button, pole, ratio, interference_m=2e-4)
    m = patella_pose(button, pole, ratio, np.radians(30.0))
    layer = ElasticLayer(button.node_positions, button.node_normals, button.node_areas,
                         button.thickness)
    cases = [
        ("tibiofemoral eval", lambda: contact_state(implant, q, s)),
        ("tibiofemoral eval, clusters", lambda: contact_state(implant, q, s, clusters=clusters)),
        ("tibiofemoral + Jacobian, near set",
         lambda: contact_state(implant, q, s, jacobian=True, nodes=near)),
        ("patellofemoral eval", lambda: evaluate_patellofemoral(button, groove, m, s)),
        ("kernel alone, button", lambda: layer_contact(groove, layer, s, m[:3, 3], w_M_l=m)),
    ]
    tf, _ = contact_state(implant, q, s)
    pf = evaluate_patellofemoral(button, groove, m, s)
    print(f"insert {implant.insert.n_nodes} nodes ({tf.n_candidates} candidates, {tf.n_active} "
          f"in contact, near set {len(near)}); button {button.n_nodes} nodes ({pf.n_active} in "
          f"contact, {pf.force_total_N:.0f} N); {args.calls} calls each")
    for name, fn in cases:
        best, median = timed(fn, args.calls)
        n = button.n_nodes if "button" in name or "patello" in name else implant.insert.n_nodes
        print(f"{name:<36} best {best:7.3f} ms  median {median:7.3f} ms  "
              f"({best / n * 1e6:6.1f} ns per node)")


if __name__ == "__main__":
    main()
