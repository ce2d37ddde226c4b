"""Which publishers a node takes a topic from, and how fast: the policy, without rclpy.

A node lists, per topic, the nodes it trusts (fully qualified names, e.g.
``/auv/heading_controller`` for ``cmd/rudder``); a message from any other publisher is
not used, and the first one from each such publisher is reported (an ERROR on
/diagnostics naming it). A message whose publisher the ROS graph cannot name yet is not
used either (the node looks it up again; discovery names a new publisher within
moments). Every trusted publisher is also held to a rate: at most ``max_rate_hz`` on
average with a burst of ``burst`` messages (a token bucket on the node's clock); what is
above it is dropped and reported once per flood (a flood ends after 1 s without a
drop). An empty trust list takes every
publisher (a bench set-up without the plant, say): then only the rate limit applies.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Verdict:
    accepted: bool
    report: str = ''       # non-empty: tell the operator this, once (a new condition)


@dataclass
class _Bucket:
    tokens: float
    last_s: float
    dropping: bool = False
    dropped: int = 0
    last_drop_s: float = 0.0


@dataclass
class SourcePolicy:
    trusted: dict                      # topic -> tuple of node names ('' tuple: any)
    max_rate_hz: float = 50.0
    burst: float = 20.0
    rejected: dict = field(default_factory=dict)      # (topic, publisher) -> count
    dropped: dict = field(default_factory=dict)       # (topic, publisher) -> count
    _buckets: dict = field(default_factory=dict)

    def admit(self, topic: str, publisher: str | None, gid_text: str, now_s: float) -> Verdict:
        """Use this message? ``publisher`` is the sending node's name (None: unknown yet),
        ``now_s`` the clock the rate is counted in, s."""
        allowed = trusted_for(self.trusted, topic)
        who = publisher or f'an unnamed publisher (gid {gid_text})'
        if allowed and publisher not in allowed:
            key = (topic, who)
            first = key not in self.rejected
            self.rejected[key] = self.rejected.get(key, 0) + 1
            return Verdict(False, (f'{topic}: messages from {who} ignored: not a trusted '
                                   f'source (trusted: {", ".join(allowed)})') if first else '')
        key = (topic, publisher or gid_text)
        b = self._buckets.get(key)
        if b is None:
            b = self._buckets[key] = _Bucket(self.burst, now_s)
        b.tokens = min(self.burst, b.tokens + (now_s - b.last_s) * self.max_rate_hz)
        b.last_s = now_s
        if b.tokens >= 1.0:
            b.tokens -= 1.0
            report = ''
            if b.dropping and now_s - b.last_drop_s >= 1.0:
                report = (f'{topic}: flood from {who} over: {b.dropped} messages dropped '
                          f'above {self.max_rate_hz:g} Hz')
                b.dropping, b.dropped = False, 0
            return Verdict(True, report)
        self.dropped[key] = self.dropped.get(key, 0) + 1
        b.dropped += 1
        b.last_drop_s = now_s
        if not b.dropping:
            b.dropping = True
            return Verdict(False, f'{topic}: {who} sends faster than {self.max_rate_hz:g} Hz: '
                                  'messages above that rate are dropped')
        return Verdict(False)

    @property
    def untrusted_publishers(self) -> list:
        """'topic: publisher' for every untrusted publisher seen so far."""
        return sorted(f'{t}: {p}' for t, p in self.rejected)


def trusted_map(entries, namespace: str) -> dict:
    """['cmd/rudder=heading_controller', 'sensors/*=plant'] -> {'cmd/rudder':
    ('/auv/heading_controller',)}; names without a leading '/' are in ``namespace``;
    several names separated by '|'. A topic pattern ending in '*' stands for every topic
    with that prefix (resolved by :func:`trusted_for`)."""
    ns = namespace.rstrip('/')
    out: dict[str, tuple] = {}
    for entry in entries:
        topic, sep, names = (part.strip() for part in str(entry).partition('='))
        if not sep or not topic:
            raise ValueError(f"trusted source entry {entry!r} must be 'topic=node[|node...]'")
        out[topic] = tuple(n if n.startswith('/') else f'{ns}/{n}'
                           for n in (x.strip() for x in names.split('|')) if n)
    return out


def trusted_for(trusted: dict, topic: str) -> tuple:
    """The trust list that applies to ``topic``: its own entry, else the longest
    'prefix*' entry that matches, else () (any publisher)."""
    if topic in trusted:
        return trusted[topic]
    best = None
    for pattern in trusted:
        if pattern.endswith('*') and topic.startswith(pattern[:-1]):
            if best is None or len(pattern) > len(best):
                best = pattern
    return trusted[best] if best is not None else ()
