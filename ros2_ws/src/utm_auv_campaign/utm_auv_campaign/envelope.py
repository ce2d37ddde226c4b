"""Envelope figures of a campaign: every run's heading, depth and speed response (1 Hz,
thin grey), the 5-95 % and 25-75 % percentile bands over the runs at each second, and
the nominal run bold on top. matplotlib (Agg), PNG. Plain Python, no rclpy."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from utm_auv_campaign.campaign_run import RESPONSES

LABELS = {'heading_deg': 'heading (°, clockwise from north)', 'depth_m': 'depth (m, down)',
          'speed_m_s': 'surge speed (m/s)'}


def _matrix(rows: list, key: str) -> np.ndarray:
    """Runs x seconds, NaN-padded (a run that ended early or raised)."""
    series = [np.asarray(r[key] or [], float) for r in rows]
    n = max((len(s) for s in series), default=0)
    out = np.full((len(series), n), np.nan)
    for k, s in enumerate(series):
        out[k, :len(s)] = s
    return out


def envelope_figure(rows: list, nominal: dict | None, path: str | Path, title: str = '') -> Path:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(len(RESPONSES), 1, figsize=(9, 9), sharex=True)
    for ax, key in zip(axes, RESPONSES):
        m = _matrix(rows, key)
        t = np.arange(m.shape[1], dtype=float)
        for line in m[:200]:                # at most 200 thin lines: the bands say the rest
            ax.plot(t, line, color='0.6', lw=0.3, alpha=0.4)
        if m.shape[0]:
            with np.errstate(all='ignore'):
                p = np.nanpercentile(m, [5, 25, 50, 75, 95], axis=0)
            ax.fill_between(t, p[0], p[4], color='tab:blue', alpha=0.2, label='5–95 %')
            ax.fill_between(t, p[1], p[3], color='tab:blue', alpha=0.35, label='25–75 %')
            ax.plot(t, p[2], color='tab:blue', lw=1.0, label='median')
        if nominal is not None and nominal.get(key):
            ax.plot(np.arange(len(nominal[key])), nominal[key], color='k', lw=1.6,
                    label='nominal')
        ax.set_ylabel(LABELS[key])
    axes[1].invert_yaxis()
    axes[0].legend(loc='best', fontsize=8)
    axes[0].set_title(title or f'{len(rows)} runs')
    axes[-1].set_xlabel('mission time (s)')
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path
