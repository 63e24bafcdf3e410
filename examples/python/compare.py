"""DIDO vs IEAR on the Double Bellows from Python: the table of `airloop compare` and its
pressure plot (tank and chambers, one panel per mechanism, like Fig. 2f/S5).

    pip install ./crates/py matplotlib
    python examples/python/compare.py [SYSTEM] [--out DIR]
"""

import argparse
import os

import airloop


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("system", nargs="?", default="double_bellows")
    ap.add_argument("--out", default=os.environ.get("AIRLOOP_EXAMPLE_OUT", "airloop-out"))
    args = ap.parse_args()

    system = airloop.load(args.system)
    comparison = system.compare(trace=True)  # every mechanism the layout supports, in parallel
    print(f"{system.name}: {system.description}")
    print(comparison)  # the CLI's table: f, p_tank, P, e and their change against DIDO

    import matplotlib

    matplotlib.use("Agg")  # files only: no display needed
    import matplotlib.pyplot as plt

    runs = list(comparison.runs.values())
    fig, axes = plt.subplots(len(runs), 1, figsize=(8, 2.6 * len(runs)), sharex=True, squeeze=False)
    for ax, run in zip(axes[:, 0], runs):
        tr = run.trace
        last = tr.t_s >= tr.t_s[-1] - 10.0  # the last 10 s, a few cycles
        for j, node in enumerate(tr.node_names):
            ax.plot(tr.t_s[last], tr.p_gauge_kpa[last, j], label=node, lw=1)
        ax.set_title(f"{run.mechanism.upper()}: f = {run.frequency_hz:.3f} Hz, e = {run.energy_mwh_per_cycle:.2f} mWh/cycle")
        ax.set_ylabel("pressure, gauge (kPa)")
        ax.legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("time (s)")
    fig.tight_layout()
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "pressures.png")
    fig.savefig(path, dpi=100)
    print(f"plot written to {path}")


if __name__ == "__main__":
    main()
