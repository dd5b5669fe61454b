"""The terrain model (duaxel_control.terrain_model) on a kinematic rover over known ground.

The rig (terrain_rig.py) puts the four contact points of the kinematic model on a height
function each control period, so the true slope under every wheel and the wheel speeds a
rigid rover needs are known without the model's formulas.
"""

import functools
import math

import numpy as np
import pytest

from duaxel_control import terrain_kernels, terrain_model, velocity_scaling
from duaxel_control.terrain_model import GroundEstimate, TerrainModel
from duaxel_control.velocity_scaling import VelocityScaler
from duaxel_control.kinematics import tilted_contact_heights, tilt_rows
from terrain_rig import drive, DUAXEL, ramp_profile

RAMP = ramp_profile(2.1, 0.6, 0.8, 0.6, 0.12)   # the paper's ramp: rises 0.12 m over 0.6 m
SLOPE = math.atan(0.12 / 0.6)


def run_model(ground, x_end, *, samples=None, **kwargs):
    """The model's estimate at every sample of a straight drive over ``ground``.

    ``samples``: the drive's samples when they are already at hand (see :func:`full_width`).
    """
    model = TerrainModel(DUAXEL, **kwargs)
    out = []
    for sample in samples if samples is not None else drive(ground, x_end):
        estimate = model.update((sample.x, 0.0, 0.0, sample.roll, sample.pitch), 0.0, 0.0,
                                sample.front_roll, sample.wheel_speeds, 0.02)
        out.append((sample, estimate))
    return model, out


@functools.cache
def _full_width_drive():
    return tuple(drive(lambda x, y: RAMP(x), 5.2))


def full_width(x_end):
    """The samples of the straight drive over the full-width ramp up to ``x_end`` (<= 5.2 m).

    Two tests drive it: it is driven once (``drive`` is deterministic, so a shorter drive is a
    prefix of the longer one).
    """
    return [sample for sample in _full_width_drive() if sample.x < x_end]


@pytest.mark.sim  # metres of simulated driving over the rig
def test_flat_ground_is_valid_after_start_up_and_scales_nothing():
    _, out = run_model(lambda x, y: 0.0, 3.0)
    starting = [e for s, e in out if s.x < DUAXEL.wheelbase - 0.02]
    driving = [e for s, e in out if s.x > DUAXEL.wheelbase + 0.02]
    assert starting and not any(e.valid for e in starting)
    assert all('start-up' in e.reason for e in starting[1:])
    assert driving and all(e.valid and e.reason == '' for e in driving)
    assert max(abs(s - 1.0) for e in driving for s in e.s_comp) < 1e-9
    assert max(abs(s) for e in driving for s in e.slopes) < 1e-9


def true_slopes(out, window=0.1):
    """Each wheel centre's true rise over its travel, fitted over the last ``window`` (sin).

    The least-squares line through the samples whose travel lies within ``window`` of the
    latest (more than 3 of them), from running sums: travel only grows along a drive, so each
    sample's window is a contiguous run of samples ending at it.
    """
    heights = np.array([s.centres[:, 2] for s, _ in out])
    travel = np.cumsum(np.array([s.travel for s, _ in out]), axis=0)
    slopes = np.zeros_like(heights)
    index = np.arange(len(out))
    for k in range(4):
        t, h = travel[:, k], heights[:, k]
        first = np.searchsorted(t, t - window, side='right')
        sums = [np.concatenate(([0.0], np.cumsum(v))) for v in (np.ones_like(t), t, h, t * t,
                                                                t * h)]
        n, st, sh, stt, sth = (c[index + 1] - c[first] for c in sums)
        fitted = n > 3
        slopes[fitted, k] = ((n * sth - st * sh)[fitted] / (n * stt - st * st)[fitted])
    return slopes


@pytest.mark.sim  # metres of simulated driving over the rig
def test_each_wheel_gets_its_own_track_slope_under_a_full_width_ramp():
    # The tracks give each wheel's level rise from the joints, the tilt and the ground the
    # other wheels touched: no odometry height, no ground assumption.
    _, out = run_model(None, 5.0, samples=full_width(5.0))
    truth = true_slopes(out)
    compared = 0
    for i, (sample, estimate) in enumerate(out):
        if estimate.valid:
            compared += 1
            assert np.allclose(estimate.slopes, truth[i], atol=2e-3), sample.x
    assert compared > 100
    flank = [i for i, (s, _) in enumerate(out) if 2.3 < s.centres[2, 0] < 2.6]
    assert flank and abs(truth[flank, 2].mean() - math.sin(SLOPE)) < 0.01


def paper_scales(out):
    """The paper's Alg. 2 on the same drive: heights above the two lowest contacts."""
    scaler = VelocityScaler(DUAXEL.wheel_radius)
    scales = []
    for sample, _ in out:
        tilt = tilt_rows(sample.roll, sample.pitch, math.cos, math.sin)
        scales.append(scaler.advance(tilted_contact_heights(DUAXEL, tilt, 0.0, 0.0,
                                                            sample.front_roll),
                                     sample.wheel_speeds, 0.02))
    return scales


#: Where the ramp's flanks are (m along x) and where its slope changes.
FLANKS = {'up': (2.1, 2.7), 'down': (3.5, 4.1)}
KINKS = (2.1, 2.7, 3.5, 4.1)


def axel_ratio(scales):
    """Front over rear mean wheel speed that ``scales`` command (equal feedforward)."""
    return (scales[2] + scales[3]) / (scales[0] + scales[1])


@pytest.mark.sim  # metres of simulated driving over the rig
def test_full_width_ramp_axel_speed_mismatch_is_below_unscaled_at_every_phase():
    # Both wheels of one Axel climb (or descend) while the other Axel is elsewhere on the
    # ramp or on flat ground. A rigid rover needs the Axels' wheel speeds in the ratio of
    # their wheel centres' true travel; the mismatch is the commanded ratio over that one, less 1.
    # Scaling off commands 1; the terrain model s_front / s_rear; the paper's Alg. 2 (heights
    # above the two lowest contacts) its own scales.
    _, out = run_model(None, 5.2, samples=full_width(5.2))
    paper = paper_scales(out)
    phases, settled = {}, []
    for i, (sample, estimate) in enumerate(out[1:], 1):
        need = (sample.travel[2] + sample.travel[3]) / (sample.travel[0] + sample.travel[1])
        mismatch = (abs(1.0 / need - 1.0), abs(axel_ratio(estimate.s_comp) / need - 1.0),
                    abs(axel_ratio(paper[i]) / need - 1.0))
        contacts = {'front': sample.centres[2, 0], 'rear': sample.centres[0, 0]}
        for axel, at in contacts.items():
            for flank, (start, end) in FLANKS.items():
                if start < at < end:
                    phases.setdefault((axel, flank), []).append(mismatch)
        # Away from each change of slope (the wheel rolls over it within r sin(slope / 2) of
        # it) and the slope window's lag after it, the scales are those a rigid rover needs.
        if all(not -0.05 <= at - kink < 0.1 + 0.05 for at in contacts.values()
               for kink in KINKS):
            settled.append(mismatch)
    assert set(phases) == {(a, f) for a in ('front', 'rear') for f in ('up', 'down')}
    for phase, rows in phases.items():
        off, on, reference = np.mean(np.array(rows), axis=0)
        assert on < off, (phase, on, off)
        assert on < reference, (phase, on, reference)
    settled = np.array(settled)
    assert settled[:, 1].max() < 5e-4 and settled[:, 0].max() > 0.01


@pytest.mark.sim  # metres of simulated driving over the rig
def test_one_sided_ramp_scales_the_climbing_wheel_by_its_level_slope():
    # Within an Axel the wheels' horizontal speeds along its heading must agree (else it
    # yaws): the climbing wheel's scale over its flat neighbour's is 1 / cos(slope).
    _, out = run_model(lambda x, y: RAMP(x) if y < 0.0 else 0.0, 3.0)
    ratios = [e.s_comp[3] / e.s_comp[2] for s, e in out if 2.3 < s.x + 0.6 < 2.6]
    assert ratios and max(abs(r - 1.0 / math.cos(SLOPE)) for r in ratios) < 2e-3


@pytest.mark.sim  # metres of simulated driving over the rig
def test_the_body_height_comes_from_the_tracks_when_three_wheels_are_raised():
    # The right track's ramp starts 0.4 m after the left one's: for a while the front Axel and
    # the rear left wheel are up and only the rear right wheel is on the flat. The paper's
    # reference (the two lowest contacts) then takes the climbing rear left wheel for ground;
    # the tracks place the body where it is, and each wheel's slope is its own.
    def ground(x, y):
        return RAMP(x if y > 0.0 else x - 0.4)
    _, out = run_model(ground, 5.0)
    paper = paper_scales(out)
    truth = true_slopes(out)
    checked = 0
    for i, (sample, estimate) in enumerate(out):
        # To the tracks' sampling: straight between samples 1 cm apart, which cuts each of
        # the ramps' kinks by up to 0.1 mm, once per Axel.
        assert estimate.body_height == pytest.approx(sample.height - DUAXEL.contact_drop,
                                                     abs=5e-4)
        rear_left, rear_right = sample.centres[0, 0], sample.centres[1, 0]
        if 2.25 < rear_left < 2.6 and rear_right < 2.4:     # RL climbing, RR on the flat
            checked += 1
            assert estimate.slopes[0] == pytest.approx(truth[i, 0], abs=2e-3)
            assert abs(estimate.slopes[1]) < 2e-3
            # Within the rear Axel: the climbing wheel over the flat one, 1 / cos(slope).
            assert estimate.s_comp[0] / estimate.s_comp[1] == pytest.approx(
                1.0 / math.cos(SLOPE), abs=1e-3)
            assert paper[i][1] > 1.0 + 1e-3        # the paper's speeds up the flat wheel
    assert checked > 10


def test_standing_still_and_reversing_fall_back_with_a_reason():
    model = TerrainModel(DUAXEL)
    for sample in drive(lambda x, y: 0.0, 2.0):
        model.update((sample.x, 0.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, sample.wheel_speeds, 0.02)
    assert model.estimate.valid
    still = model.update((2.0, 0.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, (0.0,) * 4, 0.02)
    assert not still.valid and 'still' in still.reason
    back = model.update((2.0, 0.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, (-0.4,) * 4, 0.02)
    assert not back.valid and 'reversing' in back.reason
    assert model.update((2.0, 0.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, (0.4,) * 4, 0.0) is \
        model.estimate


def test_rear_wheels_away_from_the_tracks_fall_back():
    model = TerrainModel(DUAXEL)
    for sample in drive(lambda x, y: 0.0, 2.0):
        model.update((sample.x, 0.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, sample.wheel_speeds, 0.02)
    jumped = model.update((2.0, 0.3, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, (0.4,) * 4, 0.02)
    assert not jumped.valid and 'off the mapped tracks' in jumped.reason


def test_a_step_the_tracks_cannot_explain_falls_back():
    model = TerrainModel(DUAXEL)
    for sample in drive(lambda x, y: 0.0, 2.0):
        model.update((sample.x, 0.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, sample.wheel_speeds, 0.02)
    # The body rolls 5 deg while both rear wheels stay on the mapped flat tracks: the two
    # rear contacts now disagree with the map by d sin(5 deg) = 8.7 cm.
    rolled = model.update((2.002, 0.0, 0.0, math.radians(5.0), 0.0), 0.0, 0.0, 0.0,
                          (0.4,) * 4, 0.02)
    assert not rolled.valid and 'cannot explain' in rolled.reason


@pytest.mark.sim  # metres of simulated driving over the rig
def test_memory_stays_bounded_over_a_long_drive():
    model = TerrainModel(DUAXEL, track_length=2.0)
    for sample in drive(lambda x, y: 0.02 * np.sin(x), 12.0, speed=0.5):
        model.update((sample.x, 0.0, 0.0, sample.roll, sample.pitch), 0.0, 0.0,
                     sample.front_roll, sample.wheel_speeds, 0.02)
    samples = [p for track in model.track_points() for p in track]
    # Each track keeps track_length of travel, and drops its oldest samples 32 at a time.
    assert len(samples) <= 2 * (2.0 / model.spacing + 2 + 32)
    assert min(x for x, _, _ in samples) > 12.0 - 2.0 - 0.1


def test_settings_are_checked():
    with pytest.raises(ValueError, match='track_length'):
        TerrainModel(DUAXEL, track_length=1.0)
    with pytest.raises(ValueError, match='spacing'):
        TerrainModel(DUAXEL, spacing=0.5)
    assert GroundEstimate(False, 'x').s_comp == (1.0, 1.0, 1.0, 1.0)


def random_drive(rng, steps):
    """A drive of ``steps`` periods with every kind of step, ``(reset first, arguments)``.

    On, fast, stopped, creeping, reversing, turning, over a rolling ground (the tilt a smooth
    function of x with sensor noise on it), with resets, pauses, repeated stamps, jumps
    sideways off the tracks and roll steps the tracks cannot explain here and there.
    """
    x = y = yaw = 0.0
    for k in range(steps):
        if k % 250 == 0:
            speed = rng.choice([0.4, 0.4, 0.4, 2.0, 0.0, -0.4, 5e-4])
            turn = rng.choice([0.0, 0.0, 0.02, -0.05, 0.4])
        event = rng.choice(['reset', 'pause', 'repeat', 'side', 'roll']) if \
            rng.random() < 0.005 else ''
        dt = {'pause': 0.7, 'repeat': 0.0}.get(event, 0.02)
        speeds = tuple((speed + 0.002 * rng.standard_normal(4) * (speed != 0.0)).tolist())
        travel = sum(speeds) / 4 * DUAXEL.wheel_radius * dt
        yaw += turn * travel
        x += travel * math.cos(yaw) + 2e-5 * rng.standard_normal()
        y += travel * math.sin(yaw) + 2e-5 * rng.standard_normal() + (0.2 if event == 'side'
                                                                       else 0.0)
        roll = 0.01 * math.sin(0.3 * x) + 1e-3 * rng.standard_normal() + (0.05 if event == 'roll'
                                                                           else 0.0)
        pitch = 0.05 * math.sin(0.7 * x) + 1e-3 * rng.standard_normal()
        steer_rear, steer_front = (turn * np.array([-0.6, 0.6]) +
                                   0.003 * rng.standard_normal(2)).tolist()
        front_roll = 0.02 * math.sin(0.5 * x) + 1e-3 * rng.standard_normal()
        yield event == 'reset', ((x, y, yaw, roll, pitch), steer_rear, steer_front, front_roll,
                                 speeds, dt)


def interpreted_kernels(patch):
    """The terrain model's kernels and the windows' as the Python functions they compile."""
    for name in ('wheel_centres', 'append_sample', 'seed_track', 'track_height', 'anchor',
                 'rigid_axel_scales', 'terrain_step'):
        patch.setattr(terrain_kernels, name, getattr(terrain_kernels, name).py_func)
    patch.setattr(terrain_model, 'advance_windows', velocity_scaling.advance_windows.py_func)
    patch.setattr(velocity_scaling, '_start_window', velocity_scaling._start_window.py_func)


def model_bits(model):
    """Every float of a model's state, as bytes (-0.0 is not 0.0 here, NaN is NaN)."""
    estimate = model.estimate
    floats = np.array([*estimate.slopes, *estimate.s_comp, estimate.body_height])
    return (estimate.valid, estimate.reason, floats.tobytes(), model._state.tobytes(),
            model._tracks.tobytes(), *(array.tobytes() for array in model._windows))


@pytest.mark.parametrize('seed', range(3))
def test_the_compiled_step_gives_the_floats_of_its_python_source(seed, monkeypatch):
    # The model's step runs as machine code (duaxel_control.terrain_kernels): the same
    # kernels run by the interpreter must give the same estimate, tracks and windows to the
    # bit, through start-up, stops, reversals, resets, tracks dropping their oldest samples
    # and every reason the ground is uncertain.
    rng = np.random.default_rng(seed)
    settings = dict(track_length=1.5, spacing=0.005) if seed == 1 else {}
    compiled, interpreted = TerrainModel(DUAXEL, **settings), TerrainModel(DUAXEL, **settings)
    reasons, drops, lengths = set(), 0, (0, 0)
    for reset, args in random_drive(rng, 4000):
        if reset:
            compiled.reset()
            interpreted.reset()
            lengths = (0, 0)
        compiled.update(*args)
        with monkeypatch.context() as patch:
            interpreted_kernels(patch)
            interpreted.update(*args)
        assert model_bits(compiled) == model_bits(interpreted)
        reasons.add(compiled.estimate.reason.split(' by ')[0])
        counts = compiled._state[terrain_kernels.COUNT:terrain_kernels.COUNT + 2]
        before, lengths = lengths, counts.tolist()
        drops += sum(now < then for now, then in zip(lengths, before))
    assert compiled.contacts == interpreted.contacts
    assert compiled.track_points() == interpreted.track_points()
    assert {'', 'standing still', 'the rear wheels disagree with the tracks'} <= reasons
    assert drops > 0
