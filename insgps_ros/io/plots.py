"""PNG figures of ``insgps report`` (matplotlib: the optional ``plots`` extra, Agg backend, no display).

- :func:`errors_figure`: errors of three components against time with the +-1 sigma envelope from the
  ``sd_`` columns, one panel each: the layout of the thesis's figs. 6.7-6.9 (velocity, position,
  attitude errors of van test #1). Without a reference, :func:`sigma_figure` draws the sigmas alone.
- :func:`trajectory_figure`: east/north metres from the first point on a grid (equal axes), coloured
  by ``solution`` mode, the reference in grey beneath, the origin's latitude/longitude in the title.
- :func:`satellites_figure`: satellites used (and PDOP when the file has it) against time.
- :func:`innovations_figure`: normalized innovations per measurement type against time, with +-3
  (the gate of eq. 5.20).
- :func:`nees_figure`: NEES per epoch against time with the chi-square 95 % band.

:func:`available` says whether matplotlib can be imported (the report writes its tables and KML
either way, and says when the plots were skipped).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from insgps_ros.io.atomic import atomic_binary_output

FloatArray = npt.NDArray[np.float64]
MODE_COLOURS = {"ins-dgps": "tab:green", "dgps": "tab:green", "ins-spp": "tab:orange", "spp": "tab:orange",
                "ins-gnss": "tab:blue", "ins-free": "tab:red", "ins-align": "tab:purple"}


def available() -> str | None:
    """None when plots can be drawn, else why not."""
    try:
        import matplotlib

        matplotlib.use("Agg")
    except ImportError as err:
        return (f"matplotlib is not installed ({err}); install the plots extra: "
                "pip install 'insgps_ros[plots]'")
    return None


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> None:
    plt = _pyplot()
    with atomic_binary_output(path) as fh:
        fig.savefig(fh, format="png", dpi=110)
    plt.close(fig)


def errors_figure(path: Path, title: str, t_s: FloatArray, err: FloatArray, sd: FloatArray,
                  names: Sequence[str], unit: str) -> None:
    """Three panels: error (line) and +-sigma (grey band) against time."""
    plt = _pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for i, ax in enumerate(axes):
        s = sd[:, i]
        if np.any(np.isfinite(s)):
            ax.fill_between(t_s, -s, s, color="0.85", label="±1σ (sd_ columns)", linewidth=0)
        ax.plot(t_s, err[:, i], color="tab:blue", linewidth=0.8, label="error")
        ax.axhline(0.0, color="0.4", linewidth=0.5)
        ax.set_ylabel(f"{names[i]} ({unit})")
        ax.grid(True, linewidth=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time since start (s)")
    fig.suptitle(title)
    fig.tight_layout()
    _save(fig, path)


def sigma_figure(path: Path, title: str, t_s: FloatArray, sd: FloatArray, names: Sequence[str],
                 unit: str) -> None:
    plt = _pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(t_s, sd[:, i], color="tab:blue", linewidth=0.8)
        ax.set_ylabel(f"σ {names[i]} ({unit})")
        ax.set_ylim(bottom=0.0)
        ax.grid(True, linewidth=0.3)
    axes[-1].set_xlabel("time since start (s)")
    fig.suptitle(title)
    fig.tight_layout()
    _save(fig, path)


def trajectory_figure(path: Path, title: str, east_m: FloatArray, north_m: FloatArray, modes: Sequence[str],
                      ref_east_m: FloatArray | None = None, ref_north_m: FloatArray | None = None) -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 8))
    if ref_east_m is not None and ref_north_m is not None:
        ax.plot(ref_east_m, ref_north_m, color="0.7", linewidth=3, label="reference", zorder=1)
    arr = np.asarray(modes)
    for mode in sorted(set(modes)):
        sel = arr == mode
        ax.scatter(east_m[sel], north_m[sel], s=4, color=MODE_COLOURS.get(mode, "0.3"),
                   label=mode or "(no mode)", zorder=2)
    ax.plot(east_m[:1], north_m[:1], "k^", markersize=8, label="start", zorder=3)
    ax.plot(east_m[-1:], north_m[-1:], "ks", markersize=8, label="end", zorder=3)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.grid(True, linewidth=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    _save(fig, path)


def satellites_figure(path: Path, title: str, t_s: FloatArray, num_sats: FloatArray,
                      pdop: FloatArray | None) -> None:
    plt = _pyplot()
    panels = 2 if pdop is not None else 1
    fig, axes = plt.subplots(panels, 1, figsize=(9, 3 + 2.5 * panels), sharex=True, squeeze=False)
    ax = axes[0, 0]
    ax.step(t_s, num_sats, where="post", color="tab:blue", linewidth=0.8)
    ax.set_ylabel("satellites used")
    ax.set_ylim(bottom=0)
    ax.grid(True, linewidth=0.3)
    if pdop is not None:
        ax2 = axes[1, 0]
        ax2.plot(t_s, pdop, color="tab:orange", linewidth=0.8)
        ax2.axhline(3.0, color="0.5", linewidth=0.5, linestyle="--")
        ax2.set_ylabel("PDOP")
        ax2.grid(True, linewidth=0.3)
    axes[-1, 0].set_xlabel("time since start (s)")
    fig.suptitle(title)
    fig.tight_layout()
    _save(fig, path)


def innovations_figure(path: Path, title: str, t_s: FloatArray, normalized: FloatArray,
                       kinds: Sequence[str]) -> None:
    plt = _pyplot()
    names = sorted(set(kinds))
    fig, axes = plt.subplots(len(names), 1, figsize=(9, 2.2 + 2.2 * len(names)), sharex=True, squeeze=False)
    arr = np.asarray(kinds)
    for ax, name in zip(axes[:, 0], names, strict=True):
        sel = arr == name
        ax.scatter(t_s[sel], normalized[sel], s=2, color="tab:blue")
        for g in (-3.0, 3.0):
            ax.axhline(g, color="tab:red", linewidth=0.6, linestyle="--")
        inside = float(np.mean(np.abs(normalized[sel]) <= 2.0)) * 100 if np.any(sel) else 0.0
        ax.set_ylabel(f"{name}\nz/σ")
        ax.set_title(f"{name}: {int(np.count_nonzero(sel))} rows, {inside:.1f} % within ±2σ "
                     "(95.4 % expected)", fontsize=9)
        ax.grid(True, linewidth=0.3)
    axes[-1, 0].set_xlabel("time since start (s)")
    fig.suptitle(title)
    fig.tight_layout()
    _save(fig, path)


def nees_figure(path: Path, title: str, t_s: FloatArray, nees: FloatArray, band: tuple[float, float],
                dof: int) -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9, 4))
    ax.semilogy(t_s, np.maximum(nees, 1e-3), color="tab:blue", linewidth=0.8, label="NEES")
    ax.axhspan(band[0], band[1], color="tab:green", alpha=0.15, label=f"χ²({dof}) 95 % band")
    ax.axhline(dof, color="tab:green", linewidth=0.6)
    ax.set_xlabel("time since start (s)")
    ax.set_ylabel("NEES")
    ax.grid(True, linewidth=0.3, which="both")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    _save(fig, path)
