"""The summary of a campaign's rows: per numeric metric its 5th, 50th and 95th
percentile over the runs that have it (numpy's linear interpolation), how many runs
lack it (NaN: a leg not reached, a response not settled), and the failure rate: a run
fails when it raised (status 'error') or its mission did not complete (state other
than 'completed', with the aborts metrics kept), with the reasons counted. Markdown.
Plain Python, no rclpy."""
from __future__ import annotations

import math
from collections import Counter

import numpy as np

from utm_auv_campaign.campaign_run import BOOKKEEPING, RESPONSES

TEXT = ('state', 'abort_reason')


def failed(row: dict) -> str | None:
    """Why a run failed, or None."""
    if row.get('status') == 'error':
        return 'error: ' + str(row.get('error', ''))[:80]
    state = row.get('state')
    if isinstance(state, str) and state and state != 'completed':
        reason = row.get('abort_reason') or ''
        return f'{state}: {reason}' if reason else state
    return None


def metric_names(rows: list) -> list:
    if not rows:
        return []
    return [k for k in rows[0] if k not in BOOKKEEPING and k not in RESPONSES
            and k not in TEXT and not k.startswith('p.')]


def summary(rows: list) -> dict:
    """{'runs', 'failures', 'failure_rate', 'reasons': {reason: n},
    'metrics': {name: {'p5', 'p50', 'p95', 'missing'}}}."""
    reasons = Counter(r for r in map(failed, rows) if r is not None)
    metrics = {}
    for name in metric_names(rows):
        values = np.array([math.nan if r[name] is None else float(r[name]) for r in rows])
        have = values[np.isfinite(values)]
        p5, p50, p95 = (np.percentile(have, [5, 50, 95]).tolist() if have.size
                        else (math.nan,) * 3)
        metrics[name] = {'p5': p5, 'p50': p50, 'p95': p95,
                         'missing': int(values.size - have.size)}
    n = sum(reasons.values())
    return {'runs': len(rows), 'failures': n,
            'failure_rate': n / len(rows) if rows else math.nan,
            'reasons': dict(reasons.most_common()), 'metrics': metrics}


def _g(x: float) -> str:
    return '–' if not math.isfinite(x) else f'{x:.3g}'


def markdown(s: dict, title: str = '') -> str:
    head = f'{s["runs"]} runs, {s["failures"]} failed ({100.0 * s["failure_rate"]:.1f} %)'
    if s['reasons']:
        head += ': ' + '; '.join(f'{n}× {r}' for r, n in s['reasons'].items())
    lines = [f'**{title}**: {head}' if title else head, '',
             '| metric | p5 | p50 | p95 | runs without it |', '|---|---|---|---|---|']
    for name, m in s['metrics'].items():
        lines.append(f'| {name} | {_g(m["p5"])} | {_g(m["p50"])} | {_g(m["p95"])} | '
                     f'{m["missing"]} |')
    return '\n'.join(lines) + '\n'
