"""ROS parameters declared once: each is a ``Param`` (name, default, type, range, unit,
description, read-only or settable at run time), and everything else is derived from it:

* ``check(spec, value)``: why a value is refused (wrong type, NaN/inf, out of range, not
  one of the choices, wrong array length), or None. Used at start and on every set.
* ``descriptor(spec)``: the rcl_interfaces ParameterDescriptor (description with the
  unit, floating-point / integer range, read_only, the choices as constraints).
* ``declare(node, specs)``: declare them all on a node, check the start values (from
  ``--ros-args -p`` / ``--params-file``) and return name -> value; a refused value is a
  ValueError naming the parameter and the reason.
* ``refusal(specs, params)``: for an on-set-parameters callback: the reason the first
  refused value of a set is refused, or None (the callback only checks; apply the
  values in the post-set callback, once they are set).
* ``params_yaml(node, specs)``: the ``--params-file`` YAML of the defaults, nested by
  the dots of the names, each with its description, unit and range in a comment.

Units in the names: a parameter's ROS name is its ``name`` followed by the suffix of its
unit (``ros_name``; ``UNIT_SUFFIX``: ``command_timeout`` in s is ``command_timeout_s``,
``kp`` in rad/m is ``kp_rad_per_m``; a name that already ends with it keeps it:
``integration_rate_hz``), so that every parameters file a person writes carries the unit
in its keys. ``name`` is the key inside the Python core (controllers, runtimes), the ROS
name is what ROS, the parameter files, the command line and every error message show.
A unit missing from ``UNIT_SUFFIX`` is refused when the parameter is declared. The one
exception: arrays whose elements have different units (``unit`` lists them, comma
separated: the sliding-mode vectors) keep their name; the units are in the description.

Names with dots (``safe_commands.rudder``) are ROS's nested parameters: ``-p
safe_commands.rudder_rad:=0.1`` on the command line, ``safe_commands: {rudder_rad: 0.1}``
in a parameters file. No rclpy at import (``descriptor`` and ``declare`` import the message
types they need), so the specs can be used and tested without ROS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Mapping

TYPES = ('bool', 'int', 'float', 'str', 'float_array', 'str_array')
MAX_STRING = 4096
"""Longest string (and string array element) any parameter takes."""


UNIT_SUFFIX = {
    's': 's', 'Hz': 'hz', 'm': 'm', 'rad': 'rad', 'm/s': 'm_s', 'rad/s': 'rad_s',
    'm/s^2': 'm_s2', 'kg/m^3': 'kg_m3', 'Pa': 'pa', 'rpm': 'rpm',
    'rad/rad': 'rad_per_rad', 'rad/m': 'rad_per_m', 'm/rad': 'm_per_rad',
    'rad/(rad/s)': 'rad_per_rad_s', 'rad/(rad s)': 'rad_per_rad_per_s',
    'rad/(m s)': 'rad_per_m_per_s', '(rad/s)/(m/s)': 'rad_s_per_m_s',
    '(rad/s)/m': 'rad_s_per_m', 'rad s': 'rad_times_s',
}
"""Unit -> the suffix of a parameter name in it. ``a_b`` is a/b where b is a time (m_s,
rad_s, m_s2), ``_per_`` divides what stands before it (rad_per_m_per_s = rad/(m s)),
``_times_`` multiplies."""


def unit_suffix(unit: str) -> str:
    """The name suffix of ``unit`` ('' for a dimensionless value and for a list of
    element units); KeyError for a unit not in UNIT_SUFFIX."""
    if not unit or ',' in unit:
        return ''
    return UNIT_SUFFIX[unit]


@dataclass(frozen=True)
class Param:
    """One node parameter. ``minimum``/``maximum`` are inclusive (None: unbounded) and
    apply to each element of a float array; ``choices`` lists the allowed strings (of
    each element of a string array); ``max_length`` bounds a string (each element) to
    that many printable characters (otherwise MAX_STRING, any characters); ``length``
    the length of an array; ``read_only`` False makes it settable at run time. ``type``
    is inferred from the default when not given."""

    name: str
    default: object
    description: str
    unit: str = ''
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple = ()
    max_length: int | None = None
    length: int | None = None
    read_only: bool = True
    type: str = ''

    def __post_init__(self):
        kind = self.type or _infer(self.name, self.default)
        if kind not in TYPES:
            raise TypeError(f'parameter {self.name}: type must be one of {TYPES}, got {kind!r}')
        object.__setattr__(self, 'type', kind)
        if self.unit and ',' not in self.unit and self.unit not in UNIT_SUFFIX:
            raise ValueError(f'parameter {self.name}: unit {self.unit!r} has no name '
                             f'suffix (add it to UNIT_SUFFIX: {", ".join(UNIT_SUFFIX)})')
        if kind == 'float':
            object.__setattr__(self, 'default', float(self.default))
        elif kind == 'float_array':
            object.__setattr__(self, 'default', [float(v) for v in self.default])
        elif kind == 'str_array':
            object.__setattr__(self, 'default', [str(v) for v in self.default])
        object.__setattr__(self, 'choices', tuple(self.choices))
        reason = check(self, self.default)
        if reason is not None:
            raise ValueError(f'invalid default: {reason}')

    @property
    def ros_name(self) -> str:
        """The ROS name: ``name`` with its unit's suffix (see the module docstring)."""
        suffix = unit_suffix(self.unit)
        if not suffix or self.name.endswith('_' + suffix):
            return self.name
        return f'{self.name}_{suffix}'

    @property
    def range_text(self) -> str:
        """'[low, high]' (or '' when unbounded), as the YAML comments show it."""
        if self.minimum is None and self.maximum is None:
            return ''
        low = '-inf' if self.minimum is None else _number_text(self.minimum, self.type)
        high = 'inf' if self.maximum is None else _number_text(self.maximum, self.type)
        return f'[{low}, {high}]'


def _number_text(x, kind: str) -> str:
    """A bound as the comments show it: integers exact, floats to 6 digits (1e9, not
    1e+09)."""
    if kind == 'int':
        return str(int(x))
    text = f'{x:g}'
    mantissa, e, exponent = text.partition('e')
    return f'{mantissa}e{int(exponent)}' if e else text


def _infer(name: str, default) -> str:
    if isinstance(default, bool):
        return 'bool'
    if isinstance(default, int):
        return 'int'
    if isinstance(default, float):
        return 'float'
    if isinstance(default, str):
        return 'str'
    if isinstance(default, (list, tuple)) and default:
        if all(isinstance(v, str) for v in default):
            return 'str_array'
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in default):
            return 'float_array'
    raise TypeError(f'parameter {name}: cannot infer the type of {default!r}: give type=')


def _number(spec: Param, value, integer: bool) -> str | None:
    allowed = (int,) if integer else (int, float)
    if isinstance(value, bool) or not isinstance(value, allowed):
        return f'must be {"an integer" if integer else "a number"}, got {value!r}'
    if not math.isfinite(value):
        return f'must be finite, got {value!r}'
    low = -math.inf if spec.minimum is None else spec.minimum
    high = math.inf if spec.maximum is None else spec.maximum
    if not low <= value <= high:
        unit = f' {spec.unit}' if spec.unit else ''
        return f'= {value!r}{unit} is out of range {spec.range_text}{unit}'
    return None


def check(spec: Param, value) -> str | None:
    """The reason ``value`` is refused for ``spec``, or None. A bool is not a number, an
    int is accepted for a float, a float is not an int."""
    reason = _check(spec, value)
    if reason is None:
        return None
    return f'parameter {spec.ros_name} {reason}' if reason.startswith('=') else \
        f'parameter {spec.ros_name}: {reason}'


def _text(spec: Param, value) -> str | None:
    if not isinstance(value, str):
        return f'must be a string, got {value!r:.80}'
    if spec.max_length is not None:
        if len(value) > spec.max_length or not value.isprintable():
            return f'must be at most {spec.max_length} printable characters'
    elif len(value) > MAX_STRING:
        return f'must be at most {MAX_STRING} characters, got {len(value)}'
    if spec.choices and value not in spec.choices:
        return f'must be one of {", ".join(map(repr, spec.choices))}, got {value!r:.80}'
    return None


def _check(spec: Param, value) -> str | None:
    kind = spec.type
    if kind == 'bool':
        return None if isinstance(value, bool) else f'must be true or false, got {value!r}'
    if kind in ('int', 'float'):
        return _number(spec, value, kind == 'int')
    if kind == 'str':
        return _text(spec, value)
    if not isinstance(value, (list, tuple)):
        return f'must be an array, got {value!r:.80}'
    if spec.length is not None and len(value) != spec.length:
        return f'must have {spec.length} elements, got {len(value)}'
    for i, v in enumerate(value):
        reason = _number(spec, v, False) if kind == 'float_array' else _text(spec, v)
        if reason is not None:
            return f'element {i} {reason}'
    return None


def descriptor(spec: Param):
    """The ROS ParameterDescriptor of ``spec``."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
    unit = f' [{spec.unit}]' if spec.unit else ''
    d = ParameterDescriptor(name=spec.ros_name, description=spec.description + unit,
                            read_only=spec.read_only)
    if spec.minimum is not None and spec.maximum is not None:
        if spec.type in ('float', 'float_array'):
            d.floating_point_range = [FloatingPointRange(from_value=float(spec.minimum),
                                                         to_value=float(spec.maximum))]
        elif spec.type == 'int':
            d.integer_range = [IntegerRange(from_value=int(spec.minimum),
                                            to_value=int(spec.maximum))]
    constraints = []
    if spec.choices:
        constraints.append(('each ' if spec.type == 'str_array' else '') + 'one of '
                           + ', '.join(spec.choices))
    if spec.length is not None:
        constraints.append(f'{spec.length} elements')
    if spec.type == 'float_array' and spec.range_text:
        constraints.append(f'each in {spec.range_text}')
    d.additional_constraints = '; '.join(constraints)
    return d


def by_ros_name(specs: Mapping[str, Param]) -> dict:
    """ROS name -> the core name (the key of ``specs``), for the parameters of ``specs``."""
    return {spec.ros_name: name for name, spec in specs.items()}


def core_values(specs: Mapping[str, Param], params: Iterable) -> dict:
    """The core name -> value of those rclpy Parameters (a set, by ROS name) that
    ``specs`` declares; arrays as lists."""
    names = by_ros_name(specs)
    out = {}
    for p in params:
        if p.name in names:
            value = p.value
            if isinstance(value, tuple) or type(value).__name__ == 'array':
                value = list(value)
            out[names[p.name]] = value
    return out


# rclpy's own parameters, which a start value may set on any node.
RCLPY_PARAMETERS = ('use_sim_time', 'start_type_description_service')


def _rclpy_own(name: str) -> bool:
    """``name`` is one of rclpy's own parameters (``use_sim_time``, ``qos_overrides.*``)."""
    return name in RCLPY_PARAMETERS or name.startswith('qos_overrides.')


def declare(node, specs: Mapping[str, Param]) -> dict:
    """Declare every parameter of ``specs`` on ``node`` under its ROS name and return
    core name -> value (arrays as lists). The start values go through ``check``; a
    refused one raises ValueError naming the parameter (rclpy's own refusals of a wrong
    type or range included). A start value under a parameter's name without its unit
    (``command_timeout`` for ``command_timeout_s``) is refused, naming the right one; so
    is one under a name the node does not have (a typo would otherwise be ignored)."""
    from rclpy.exceptions import ParameterException
    values = {}
    overrides = getattr(node, '_parameter_overrides', {}) or {}
    stale = {spec.name: spec.ros_name for spec in specs.values()
             if spec.ros_name != spec.name and spec.name in overrides}
    if stale:
        given, wanted = next(iter(stale.items()))
        raise ValueError(f'parameter {given}: needs its unit in the name: {wanted}'
                         + (f' (and {len(stale) - 1} more)' if len(stale) > 1 else ''))
    names = by_ros_name(specs)
    unknown = sorted(n for n in overrides if n not in names and not _rclpy_own(n))
    if unknown:
        import difflib
        close = difflib.get_close_matches(unknown[0], list(names), n=1, cutoff=0.6)
        raise ValueError(f'parameter {unknown[0]}: not a parameter of this node'
                         + (f' (did you mean {close[0]}?)' if close else '')
                         + (f' (and {len(unknown) - 1} more)' if len(unknown) > 1 else '')
                         + '; `ros2 param list` or its parameters file lists them')
    for key, spec in specs.items():
        name = spec.ros_name
        try:
            node.declare_parameter(name, spec.default, descriptor(spec))
        except ParameterException as exc:        # wrong type, out of the range
            given = overrides.get(name)
            reason = check(spec, given.value) if given is not None else None
            text = reason or f'parameter {name}: ' + ' '.join(str(exc).split())
            if "of type 'INTEGER', expecting type 'DOUBLE'" in text:
                text += ' (write it with a decimal point, e.g. 2.0)'
            raise ValueError(text) from exc
        value = node.get_parameter(name).value
        if isinstance(value, (list, tuple)) or type(value).__name__ == 'array':
            value = list(value)
        reason = check(spec, value)
        if reason is not None:
            raise ValueError(reason)
        values[key] = value
    return values


def refusal(specs: Mapping[str, Param], params: Iterable) -> str | None:
    """For an on-set-parameters callback: the reason the first value in ``params``
    (rclpy Parameters, by ROS name) that ``check`` refuses is refused, or None.
    Parameters not in ``specs`` (rclpy's own) are left to the caller."""
    names = by_ros_name(specs)
    for p in params:
        spec = specs.get(names.get(p.name, ''))
        if spec is None:
            continue
        value = p.value
        if isinstance(value, tuple) or type(value).__name__ == 'array':
            value = list(value)
        reason = check(spec, value)
        if reason is not None:
            return reason
    return None


def _yaml_value(value) -> str:
    import json
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        if not math.isfinite(value):
            return '.nan' if value != value else ('.inf' if value > 0 else '-.inf')
        text = repr(value)
        mantissa, e, exponent = text.partition('e')
        if e and '.' not in mantissa:       # YAML 1.1 reads 1e-06 as a string
            text = f'{mantissa}.0e{exponent if exponent[0] in "+-" else "+" + exponent}'
        return text
    if isinstance(value, list):
        return '[' + ', '.join(_yaml_value(v) for v in value) + ']'
    return json.dumps(value)


def params_yaml(node: str, specs: Mapping[str, Param], header: str = '',
                column: int = 48) -> str:
    """The ``--params-file`` YAML of the defaults of ``specs`` for ``/**/<node>``,
    under their ROS names (``Param.ros_name``), nested by the dots of the names in the
    order of ``specs``; each value with a comment: description, unit, range, and '(run
    time)' for a parameter that may change while the node runs."""
    lines = [f'# {line}' if line else '#' for line in header.splitlines()]
    lines += [f'/**/{node}:', '  ros__parameters:']
    open_path: list = []
    for spec in specs.values():
        *path, leaf = spec.ros_name.split('.')
        common = 0
        while common < min(len(path), len(open_path)) and path[common] == open_path[common]:
            common += 1
        for depth in range(common, len(path)):
            lines.append('    ' + '  ' * depth + f'{path[depth]}:')
        open_path = path
        text = '    ' + '  ' * len(path) + f'{leaf}: {_yaml_value(spec.default)}'
        notes = [spec.description]
        if spec.unit:
            notes.append(spec.unit)
        if spec.range_text:
            notes.append(spec.range_text)
        if not spec.read_only:
            notes.append('(run time)')
        text = text.ljust(column) + '  # ' + ' '.join(notes)
        lines.append(text)
    return '\n'.join(lines) + '\n'


def flatten(doc: Mapping, prefix: str = '') -> dict:
    """A nested parameters mapping ({'a': {'b': 1}}) as ROS names ({'a.b': 1})."""
    out = {}
    for key, value in doc.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            out.update(flatten(value, name + '.'))
        else:
            out[name] = value
    return out
