"""One row of a run's record: the plant's ground truth and the controller's step, per period.

Both loops sample a row (:func:`sample_row`) after each control period; :data:`COLUMNS` are
the record's per-step columns, the experiment's CSV.
"""

import math

import numpy as np

from duaxel_control.geometry import wrap_angle
from duaxel_control.interface import NS_PER_S, WHEELS
from duaxel_control.sim.metrics import path_errors
from duaxel_control.steer_compensation import axel_headings

#: Per-step columns of a run's record (SI units: m, rad, rad/s, s).
COLUMNS = (
    't', 'distance', 'x', 'y', 'z', 'yaw', 'heading_error', 'lateral_offset', 'front_roll',
    'steer_rear', 'steer_front', 'rear_axel_heading_error', 'front_axel_heading_error',
    'steer_target_rear', 'steer_target_front', 'heading_offset', 'newton_iterations',
    's_comp_rear_left', 's_comp_rear_right', 's_comp_front_left', 's_comp_front_right',
    'cmd_rear_left', 'cmd_rear_right', 'cmd_front_left', 'cmd_front_right', 'all_on_ground')


def sample_row(stamp, plant, scenario, result, command):
    """One record row (``COLUMNS``) at ``stamp`` (ns): ground truth and the controller's step.

    ``result`` is the controller's ``StepResult`` (None after a stop), ``command`` the wheel
    command it published, rad/s.
    """
    pose = plant.base_pose()
    _, _, yaw = plant.roll_pitch_yaw()
    joints = plant.joint_positions()
    (desired,), (offset,) = path_errors(scenario.path, scenario.start, [pose.position[0]],
                                        [pose.position[1]])
    wheels = [plant.link_position(f'{wheel}_wheel') for wheel in WHEELS]
    # Eq. 10 on the true wheel centres, against the path's tangent at each Axel's middle: on
    # an arc each Axel points along its own tangent, which is what the nominal steer asks.
    ground_headings = axel_headings(np.array(wheels))
    heading = {}
    for axel, (left, right), ground in zip(('rear', 'front'), (wheels[0:2], wheels[2:4]),
                                           ground_headings):
        middle = (left + right) / 2
        (tangent,), _ = path_errors(scenario.path, scenario.start, [middle[0]], [middle[1]])
        heading[axel] = float(wrap_angle(float(ground) - tangent))
    contacts = plant.wheel_contacts()
    row = {
        't': stamp / NS_PER_S, 'x': float(pose.position[0]), 'y': float(pose.position[1]),
        'z': float(pose.position[2]),
        'yaw': float(yaw), 'heading_error': float(wrap_angle(float(yaw) - desired)),
        'lateral_offset': float(offset), 'front_roll': joints['front_roll_joint'],
        'steer_rear': joints['rear_steer_joint'], 'steer_front': joints['front_steer_joint'],
        'rear_axel_heading_error': heading['rear'],
        'front_axel_heading_error': heading['front'],
        'all_on_ground': float(all(c.in_contact and not c.on_obstacle for c in contacts)),
    }
    nan = math.nan
    row.update({
        'steer_target_rear': result.steer_target[0] if result else nan,
        'steer_target_front': result.steer_target[1] if result else nan,
        'heading_offset': result.heading_offset if result else nan,
        'newton_iterations': float(result.newton_iterations) if result else nan,
    })
    for i, wheel in enumerate(WHEELS):
        row[f's_comp_{wheel}'] = result.s_comp[i] if result else nan
        row[f'cmd_{wheel}'] = float(command[i])
    return row
