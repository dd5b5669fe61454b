"""The obstacles of a scenario: ramps, boxes, bumps and rough ground, and their parsing.

Frames and units: world frame REP-103 (x forward, y left, z up), metres, radians. An
obstacle's ``side`` (``right``/``left``) centres it under that side's wheel track, y = -d/2 /
+d/2; the wheel separation d comes from the URDF, so the lateral position is resolved by
:meth:`Obstacle.lateral_position` when the plant builds the world. A ``heightfield`` is rough
ground (``terrain.py`` generates it; ``meshes.py`` builds the others' shapes).
"""

from dataclasses import dataclass

from duaxel_control.sim.scenario_fields import (check_keys, choice, dotted, number,
                                                ScenarioError, shown)


@dataclass(frozen=True)
class Obstacle:
    """Common part of the obstacles: lateral placement by explicit ``y`` or by wheel ``side``."""

    y: float | None = None
    side: str | None = None

    def lateral_position(self, wheel_separation):
        """Return the obstacle's y (m): the explicit ``y``, or -d/2 (right) / +d/2 (left).

        >>> Ramp(x=1.0, side='right').lateral_position(1.0)
        -0.5
        >>> Ramp(x=1.0, y=0.2).lateral_position(1.0)
        0.2
        """
        if self.y is not None:
            return self.y
        return -0.5 * wheel_separation if self.side == 'right' else 0.5 * wheel_separation


@dataclass(frozen=True)
class Ramp(Obstacle):
    """A trapezoidal ramp: up-slope, flat top, down-slope, all ``width`` wide.

    ``x`` is where the up-slope starts (m, along the ramp's own direction ``yaw``, rad, about the
    point (x, y)); lengths along that direction, ``height`` of the top above the ground.
    """

    x: float = 0.0
    up_length: float = 0.6
    top_length: float = 0.8
    down_length: float = 0.6
    height: float = 0.12
    width: float = 0.5
    yaw: float = 0.0

    @property
    def length(self):
        """Total length of the ramp along its direction (m)."""
        return self.up_length + self.top_length + self.down_length


@dataclass(frozen=True)
class Box(Obstacle):
    """A box standing on the ground, centred at (x, y), rotated by ``yaw`` about z."""

    x: float = 0.0
    length: float = 0.5
    width: float = 0.5
    height: float = 0.1
    yaw: float = 0.0


@dataclass(frozen=True)
class Bump(Obstacle):
    """A rounded bump: a circular segment (chord ``length``, rise ``height``) extruded ``width``.

    Centred at (x, y); its ridge runs across its direction ``yaw`` (rad), so at yaw 0 a rover
    driving along +x meets it head on.
    """

    x: float = 0.0
    length: float = 0.6
    width: float = 0.5
    height: float = 0.08
    yaw: float = 0.0


@dataclass(frozen=True)
class Heightfield:
    """Rough ground: a seeded Gaussian random field over a rectangle of the ground plane.

    Heights (m) about z = 0 with RMS ``rms_height`` and a Gaussian autocorrelation
    ``exp(-r^2 / correlation_length^2)`` (so ``correlation_length`` is the lag at which the
    correlation has fallen to 1/e), sampled every ``cell`` m over ``extent`` =
    ``(x_min, x_max, y_min, y_max)`` (m, world frame). Within ``blend`` (m, default the
    correlation length) of the extent's border the heights fade smoothly to 0, so the rough
    patch meets the flat ground without a step. ``seed`` makes it repeatable
    (``terrain.gaussian_heightfield``).
    """

    seed: int = 0
    rms_height: float = 0.03
    correlation_length: float = 0.8
    extent: tuple = (0.0, 10.0, -2.0, 2.0)
    cell: float = 0.1
    blend: float | None = None

    @property
    def blend_width(self):
        """The edge band (m) over which the heights fade to 0."""
        return self.correlation_length if self.blend is None else self.blend



def _heightfield(data, where):
    check_keys(data, where, OBSTACLE_KEYS['heightfield'],
               required=('seed', 'rms_height', 'correlation_length', 'extent', 'cell'))
    seed = data['seed']
    if not (isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0):
        raise ScenarioError(f'{dotted(where, "seed")}: must be an integer >= 0, got {shown(seed)}')
    extent = data['extent']
    name = dotted(where, 'extent')
    if not isinstance(extent, (list, tuple)) or len(extent) != 4:
        raise ScenarioError(f'{name}: must be [x_min, x_max, y_min, y_max] (m), '
                            f'got {shown(extent)}')
    values = tuple(number({k: v}, k, name) for k, v in
                   zip(('x_min', 'x_max', 'y_min', 'y_max'), extent))
    x_min, x_max, y_min, y_max = values
    if not (x_max > x_min and y_max > y_min):
        raise ScenarioError(f'{name}: needs x_min < x_max and y_min < y_max, got {list(values)}')
    field_ = Heightfield(
        seed=seed, extent=values,
        rms_height=number(data, 'rms_height', where, positive=True),
        correlation_length=number(data, 'correlation_length', where, positive=True),
        cell=number(data, 'cell', where, positive=True),
        blend=number(data, 'blend', where, default=None, non_negative=True))
    short = min(x_max - x_min, y_max - y_min)
    if field_.cell > short / 4:
        raise ScenarioError(f'{dotted(where, "cell")}: must be at most a quarter of the '
                            f"extent's shorter side ({short / 4:g} m), got {field_.cell:g}")
    if field_.cell > field_.correlation_length / 2:
        raise ScenarioError(f'{dotted(where, "cell")}: must be at most half the '
                            f'correlation_length ({field_.correlation_length / 2:g} m) to '
                            f'resolve the roughness, got {field_.cell:g}')
    if 2 * field_.blend_width >= short:
        raise ScenarioError(f'{dotted(where, "blend")}: the edge band on both sides '
                            f'({2 * field_.blend_width:g} m) must be narrower than the '
                            f"extent's shorter side ({short:g} m)")
    if (x_max - x_min) * (y_max - y_min) / field_.cell ** 2 > 4e6:
        raise ScenarioError(f'{dotted(where, "cell")}: {field_.cell:g} m gives more than 4e6 '
                            'height samples over this extent; use a coarser cell')
    return field_


def _lateral(data, where):
    if 'y' in data and 'side' in data:
        raise ScenarioError(f'{where}: give either y or side, not both')
    if 'side' in data:
        return {'side': choice(data, 'side', where, ('right', 'left'))}
    if 'y' in data:
        return {'y': number(data, 'y', where)}
    raise ScenarioError(f'{where}: required: y or side (right|left)')


#: The keys each obstacle ``type`` takes.
OBSTACLE_KEYS = {
    'ramp': {'type', 'x', 'y', 'side', 'up_length', 'top_length', 'down_length', 'height',
             'width', 'yaw'},
    'box': {'type', 'x', 'y', 'side', 'length', 'width', 'height', 'yaw'},
    'bump': {'type', 'x', 'y', 'side', 'length', 'width', 'height', 'yaw'},
    'heightfield': {'type', 'seed', 'rms_height', 'correlation_length', 'extent', 'cell',
                    'blend'},
}


def parse_obstacle(data, where):
    """One entry of ``obstacles:`` (``where`` its dotted name, ``obstacles[0]``)."""
    if not isinstance(data, dict):
        raise ScenarioError(f'{where}: must be a mapping, got {shown(data)}')
    kind = choice(data, 'type', where, tuple(OBSTACLE_KEYS))
    if kind == 'heightfield':
        return _heightfield(data, where)
    check_keys(data, where, OBSTACLE_KEYS[kind], required=('x',))
    common = dict(x=number(data, 'x', where), yaw=number(data, 'yaw', where, default=0.0),
                  **_lateral(data, where))
    if kind == 'ramp':
        ramp = Ramp(up_length=number(data, 'up_length', where, positive=True),
                    top_length=number(data, 'top_length', where, default=0.0, non_negative=True),
                    down_length=number(data, 'down_length', where, positive=True),
                    height=number(data, 'height', where, positive=True),
                    width=number(data, 'width', where, default=0.5, positive=True), **common)
        return ramp
    cls = Box if kind == 'box' else Bump
    obstacle = cls(length=number(data, 'length', where, positive=True),
                   width=number(data, 'width', where, positive=True),
                   height=number(data, 'height', where, positive=True), **common)
    if kind == 'bump' and obstacle.height > obstacle.length / 2:
        raise ScenarioError(f'{dotted(where, "height")}: a bump is at most a half-cylinder, '
                            f'height <= length / 2, got {obstacle.height} > {obstacle.length / 2}')
    return obstacle

