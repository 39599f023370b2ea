"""Issue 12: the numbers of the README's System B findings, each from two independent
computations. ``python benchmarks/system_b_findings.py`` (a few minutes; prints
Markdown tables; not part of run.py).

1. Modes and their damping: the undamped modes (``modes.modes``) and the damped
   eigenvalues (``modes.modal_damping``), and the ratio of the mesh frequency to each
   mode at the peak speeds.
2. The 7500-7800 rpm peak: single points from the static state, 400 settling and 256
   recorded cycles, 25 rpm apart: the dynamic factor, the share of the cycle with the
   teeth apart, the response type and rotation number from the Poincaré samples
   (``dytem_fast.response``) and, independently, the strongest lines of the DTE
   spectrum of a time history at 7650 and 7700 rpm that are not mesh harmonics
   (``spectra.spectrum`` over the 256 recorded cycles: resolution 1/256 order).
3. The 6300-6500 rpm subharmonic: the same runs' half-order DTE amplitude
   (``dte_order_0_5``, the kernel's DFT sums) and response type (Poincaré samples), and
   the ratio of half the mesh frequency to the 8409 rad/s mode.
"""

from __future__ import annotations

import math

import numpy as np

SETTLE, RECORD = 400, 256


def table(rows: list[dict]) -> str:
    cols = list(rows[0])
    out = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        out.append("| " + " | ".join(f"{v:.4g}" if isinstance(v, float) else str(v)
                                       for v in r.values()) + " |")
    return "\n".join(out)


def main() -> None:
    import dytem_fast as dy
    from dytem_fast import spectra
    from dytem_fast.modes import modal_damping, natural_frequencies
    from dytem_fast.presets import ozguven1991

    b = ozguven1991("B")
    w_und = natural_frequencies(b)[1:4]
    w_d, zeta = modal_damping(b)
    print("## Modes of System B (mean mesh stiffness)\n")
    print(table([{"undamped (rad/s)": float(u), "damped |lambda| (rad/s)": float(w),
                  "damping ratio (%)": 100 * float(z)} for u, w, z in zip(w_und, w_d, zeta)]))
    print("\nmesh frequency / mode: " + ", ".join(
        f"{rpm:g} rpm: {2 * math.pi * b.mesh_frequency(rpm) / w_und[1]:.4f} of {w_und[1]:.0f} rad/s"
        for rpm in (7650.0, 7700.0)) + "; half the mesh frequency at 6400 rpm: "
        f"{math.pi * b.mesh_frequency(6400.0) / w_und[0]:.4f} of {w_und[0]:.0f} rad/s\n")

    for title, rpm in (("The 7500-7800 rpm peak", np.arange(7500.0, 7801.0, 25.0)),
                       ("The 6300-6500 rpm subharmonic", np.arange(6300.0, 6501.0, 25.0))):
        df = dy.sweep(b, rpm, settle_cycles=SETTLE, record_cycles=RECORD, poincare=RECORD)
        print(f"## {title} (single points, {SETTLE} + {RECORD} cycles)\n")
        print(table([{"rpm": float(r.rpm), "df_pinion": float(r.df_pinion),
                      "separation_fraction": float(r.separation_fraction),
                      "dte_order_0_5 (um)": 1e6 * float(r.dte_order_0_5),
                      "dte_order_1 (um)": 1e6 * float(r.dte_order_1),
                      "response": str(r.response), "rotation number": float(r.response_frequency),
                      "settled": bool(r.settled)} for r in df.itertuples()]))
        top = df.loc[df["df_pinion"].idxmax()]
        print(f"\nlargest df_pinion: {top.df_pinion:.4g} at {top.rpm:g} rpm\n")

    print("## DTE spectrum of the time history (lines that are not mesh harmonics)\n")
    rows = []
    for rpm in (7650.0, 7700.0):
        r = dy.simulate(b, rpm, settle_cycles=SETTLE, record_cycles=RECORD)
        order, amp = spectra.spectrum(r.history["dte"].to_numpy(), r.settings.points_per_cycle, 3.0)
        harmonic = np.abs(order - np.round(order)) < 1e-9
        peak = np.r_[False, (amp[1:-1] >= amp[:-2]) & (amp[1:-1] >= amp[2:]), False] & ~harmonic
        idx = np.flatnonzero(peak)[np.argsort(amp[peak])[::-1][:4]]  # the 4 strongest peaks
        for i in sorted(idx, key=lambda i: order[i]):
            rows.append({"rpm": rpm, "order (of mesh)": float(order[i]), "amplitude (um)": 1e6 * float(amp[i])})
    print(table(rows))


if __name__ == "__main__":
    main()
