"""The catheter's physical properties (``config/physics.yaml``), validated; no rclpy.

Every value is checked at load, and a bad one raises ValueError naming its
field (``tendons.stiffness: ...``), which sim_node turns into exit code 2.
"""

import math
from dataclasses import dataclass
from pathlib import Path

from catheter_common.config_files import config_file
from catheter_navigation.vessel_map import load_yaml_file

PHYSICS_FILE = 'physics.yaml'


@dataclass(frozen=True)
class PhysicalProperties:
    outer_diameter: float          # m
    inner_diameter: float          # m
    tendon_channel_diameter: float  # m
    density: float                 # kg/m^3
    youngs_modulus: float          # Pa
    stiffness_reduction: tuple     # per segment, 0..1: share of EI the laser profile removes
    friction: float                # wall friction coefficient
    joint_damping_time: float      # s
    tendon_stiffness: float        # N/m, physical
    inextensible_stiffness: float  # N/m
    pretension: float              # N
    shaft_length: float            # m
    shaft_link_length: float       # m
    pinion_radius: float           # m
    torque_constant: float         # N m / A
    current_limit: float           # A: the servo's Current Limit, the most a rack can pull
    timestep: float                # s
    link_length: float             # m
    joint_armature: float          # kg m^2
    tendon_site_offset: float      # m
    wall_thickness: float          # m
    solref: tuple                  # (s, damping ratio)
    solimp: tuple                  # (dmin, dmax, width m)
    escape_depth: float            # m the catheter's surface may lie beyond a lumen wall
    max_tendon_speed: float        # m/s

    @property
    def radius(self):
        return self.outer_diameter / 2

    def bending_stiffness(self, segment, pitch_radius):
        """EI (N m^2) of a segment (0-based): the tube less its channels, less the laser profile."""
        return self.body_bending_stiffness(pitch_radius) * (1.0 - self.stiffness_reduction[segment])

    def body_bending_stiffness(self, pitch_radius):
        """EI (N m^2) of the unprofiled body (the passive shaft): the tube less its channels."""
        ro, ri, rc = self.outer_diameter / 2, self.inner_diameter / 2, self.tendon_channel_diameter / 2
        tube = math.pi / 4 * (ro ** 4 - ri ** 4)
        # eight channels at the pitch radius: about r^2 / 2 each on average over the angles
        channels = 8 * (math.pi / 4 * rc ** 4 + math.pi * rc ** 2 * pitch_radius ** 2 / 2)
        return self.youngs_modulus * (tube - channels)

    @property
    def max_tension(self):
        """N: the most a rack pulls its tendon, the servo at its current limit through the pinion."""
        return self.current_limit * self.torque_constant / self.pinion_radius

    @property
    def section_area(self):
        return math.pi / 4 * (self.outer_diameter ** 2 - self.inner_diameter ** 2)


# (section, key, attribute, lower bound exclusive, upper bound exclusive)
_FIELDS = [
    ('catheter', 'outer_diameter', 'outer_diameter', 0.0, 0.02),
    ('catheter', 'inner_diameter', 'inner_diameter', 0.0, 0.02),
    ('catheter', 'tendon_channel_diameter', 'tendon_channel_diameter', 0.0, 0.005),
    ('catheter', 'density', 'density', 0.0, 1e5),
    ('catheter', 'youngs_modulus', 'youngs_modulus', 0.0, 1e12),
    ('catheter', 'friction', 'friction', -1e-12, 5.0),
    ('catheter', 'joint_damping_time', 'joint_damping_time', 0.0, 1.0),
    ('tendons', 'stiffness', 'tendon_stiffness', 0.0, 1e9),
    ('tendons', 'inextensible_stiffness', 'inextensible_stiffness', 0.0, 1e9),
    ('tendons', 'pretension', 'pretension', -1e-12, 100.0),
    ('shaft', 'length', 'shaft_length', 0.0, 10.0),
    ('shaft', 'link_length', 'shaft_link_length', 0.0, 0.1),
    ('motor', 'pinion_radius', 'pinion_radius', 0.0, 1.0),
    ('motor', 'torque_constant', 'torque_constant', 0.0, 100.0),
    ('motor', 'current_limit', 'current_limit', 0.0, 10.0),
    ('simulation', 'timestep', 'timestep', 0.0, 0.01),
    ('simulation', 'link_length', 'link_length', 0.0, 0.1),
    ('simulation', 'joint_armature', 'joint_armature', -1e-12, 1.0),
    ('simulation', 'tendon_site_offset', 'tendon_site_offset', 0.0, 0.01),
    ('simulation', 'wall_thickness', 'wall_thickness', 0.0, 0.05),
    ('simulation', 'escape_depth', 'escape_depth', 0.0, 0.1),
    ('simulation', 'max_tendon_speed', 'max_tendon_speed', 0.0, 10.0),
]
_LISTS = [
    ('catheter', 'stiffness_reduction', 'stiffness_reduction', None, 0.0, 0.99),
    ('simulation', 'solref', 'solref', 2, 0.0, 100.0),
    ('simulation', 'solimp', 'solimp', 3, 0.0, 1.0),
]


def _number(value, field, low, high):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f'{field}: expected a finite number, got {value!r}')
    if not low < value < high:
        raise ValueError(f'{field}: {value} is outside ({low:g}, {high:g})')
    return float(value)


def properties_from_dict(data, n_segments):
    """Validated PhysicalProperties from the YAML's mapping; ValueError names the field."""
    if not isinstance(data, dict):
        raise ValueError(f'expected a mapping of sections, got {type(data).__name__}')
    sections = {section for section, *_ in _FIELDS + _LISTS}
    unknown = set(data) - sections
    if unknown:
        raise ValueError(f'unknown section(s) {sorted(unknown)}')
    known = {}
    for section, key, *_ in _FIELDS + _LISTS:
        known.setdefault(section, set()).add(key)
    values = {}
    for section in sections:
        entries = data.get(section)
        if not isinstance(entries, dict):
            raise ValueError(f'{section}: missing, or not a mapping')
        extra = set(entries) - known[section]
        if extra:
            raise ValueError(f'{section}: unknown key(s) {sorted(extra)}')
    for section, key, attribute, low, high in _FIELDS:
        field = f'{section}.{key}'
        if key not in data[section]:
            raise ValueError(f'{field}: missing')
        values[attribute] = _number(data[section][key], field, low, high)
    for section, key, attribute, count, low, high in _LISTS:
        field = f'{section}.{key}'
        entry = data[section].get(key)
        count = n_segments if count is None else count
        if not isinstance(entry, (list, tuple)) or len(entry) != count:
            raise ValueError(f'{field}: expected {count} numbers, got {entry!r}')
        values[attribute] = tuple(_number(x, f'{field}[{i}]', low, high if i or key != 'solref' else 1.0)
                                  for i, x in enumerate(entry))
    if values['inner_diameter'] >= values['outer_diameter']:
        raise ValueError('catheter.inner_diameter: must be smaller than catheter.outer_diameter')
    if values['solref'][0] < 2 * values['timestep']:
        raise ValueError(f"simulation.solref: a time constant of {values['solref'][0]} s is below two "
                         f"timesteps ({values['timestep']} s): MuJoCo would soften it")
    return PhysicalProperties(**values)


def physics_path(name_or_path=''):
    """The bundled physics.yaml, or a path."""
    return Path(name_or_path) if name_or_path else config_file('catheter_sim', PHYSICS_FILE)


def load_properties(n_segments, name_or_path=''):
    return load_yaml_file(physics_path(name_or_path), 'physics',
                          lambda data: properties_from_dict(data, n_segments))
