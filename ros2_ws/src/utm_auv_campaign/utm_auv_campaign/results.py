"""A campaign's output folder: what it was asked (``campaign.yaml`` and its fingerprint
in ``campaign.json``), the finished runs as Parquet part files written as runs finish
(``parts/part-<n>.parquet``, each written to a temporary name and renamed, so a killed
campaign leaves only whole parts), and when it ends ``runs.parquet`` (one row per run,
sorted by index, a run that finished twice kept once) and ``summary.md``.

Resume: the indices of every row already in the parts are done; a campaign started
again on the same folder flies only the others. A folder of another campaign (another
fingerprint) is refused. Plain Python (pyarrow), no rclpy.
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

from utm_auv_campaign.campaign_file import Campaign, campaign_yaml
from utm_auv_campaign.campaign_run import RESPONSES, schema


class OutputError(ValueError):
    """An output folder that belongs to another campaign."""


def arrow_schema(campaign: Campaign):
    import pyarrow as pa
    text = {'status', 'error', 'state', 'abort_reason'}
    ints = {'index', 'sensor_seed', 'rejected_inputs', 'safe_output_trips'}
    fields = []
    for name in schema(campaign):
        if name in RESPONSES:
            kind = pa.list_(pa.float64())
        elif name in text:
            kind = pa.string()
        elif name in ints:
            kind = pa.int64()
        else:
            d = campaign.distributions.get('parameters.' + name[2:]) if name.startswith('p.') \
                else None
            kind = pa.float64()
            if d is not None and d.kind in ('constant', 'choice') and not d.numeric:
                kind = pa.string() if all(isinstance(v, str) for v in d.values) else pa.bool_()
        fields.append(pa.field(name, kind))
    return pa.schema(fields)


class Output:
    def __init__(self, folder: str | Path, campaign: Campaign):
        self.folder = Path(folder)
        self.campaign = campaign
        self.parts = self.folder / 'parts'
        self.schema = arrow_schema(campaign)
        meta = self.folder / 'campaign.json'
        if meta.exists():
            known = json.loads(meta.read_text())
            if known.get('fingerprint') != campaign.fingerprint:
                raise OutputError(f'{self.folder} holds the output of another campaign '
                                  f'({known.get("name")!r}, fingerprint '
                                  f'{str(known.get("fingerprint"))[:12]}); use another folder')
        else:
            self.parts.mkdir(parents=True, exist_ok=True)
            (self.folder / 'campaign.yaml').write_text(campaign_yaml(campaign))
            meta.write_text(json.dumps({'name': campaign.name,
                                        'fingerprint': campaign.fingerprint,
                                        'runs': campaign.runs, 'seed': campaign.seed},
                                       indent=2) + '\n')
        self.parts.mkdir(parents=True, exist_ok=True)
        self._next = 1 + max((int(p.stem.split('-')[1]) for p in self.parts.glob('part-*.parquet')),
                             default=0)

    def done(self) -> set:
        """Indices of the runs already written."""
        import pyarrow.parquet as pq
        out = set()
        for p in sorted(self.parts.glob('part-*.parquet')):
            out.update(pq.read_table(p, columns=['index']).column('index').to_pylist())
        return out

    def write(self, rows: list) -> Path | None:
        """Write finished rows as one part file (atomically)."""
        import pyarrow as pa
        import pyarrow.parquet as pq
        if not rows:
            return None
        table = pa.Table.from_pylist([_clean(r) for r in rows], schema=self.schema)
        path = self.parts / f'part-{self._next:06d}.parquet'
        tmp = path.with_suffix('.tmp')
        pq.write_table(table, tmp)
        os.replace(tmp, path)
        self._next += 1
        return path

    def table(self):
        """Every run of the campaign written (index < runs), one row per index, sorted by
        index (pyarrow Table)."""
        import pyarrow as pa
        import pyarrow.parquet as pq
        parts = sorted(self.parts.glob('part-*.parquet'))
        if not parts:
            return self.schema.empty_table()
        table = pa.concat_tables([pq.read_table(p, schema=self.schema) for p in parts])
        index = table.column('index').to_numpy()
        _, first = np.unique(index, return_index=True)     # sorted by index, once each
        first = first[index[first] < self.campaign.runs]
        return table.take(pa.array(first, type=pa.int64()))

    def finish(self) -> Path:
        import pyarrow.parquet as pq
        path = self.folder / 'runs.parquet'
        tmp = path.with_suffix('.tmp')
        pq.write_table(self.table(), tmp)
        os.replace(tmp, path)
        return path


def _clean(row: dict) -> dict:
    out = {}
    for k, v in row.items():
        if isinstance(v, np.generic):
            v = v.item()
        out[k] = v
    return out


def read_runs(path: str | Path) -> list:
    """The rows of a runs.parquet (or an output folder) as dicts."""
    import pyarrow.parquet as pq
    path = Path(path)
    if path.is_dir():
        path = path / 'runs.parquet'
    return pq.read_table(path).to_pylist()


def none_to_nan(row: dict) -> dict:
    """Parquet's nulls back to NaN for the float columns (what ``fly`` returns)."""
    return {k: (math.nan if v is None else v) for k, v in row.items()}
