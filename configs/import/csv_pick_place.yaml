# Column-mapping spec of `teleintent import csv` (docs/import.md): which CSV
# column holds each schema-v1 field, the units and frame, and the scene.
#   teleintent import csv --spec configs/import/csv_pick_place.yaml trial_*.csv --out data/mine.h5
rate_hz: 60
generator: my recorder via teleintent import csv
delimiter: ","
columns:
  time: t                          # shifted so that each episode starts at 0
  hand_position: [hand_x, hand_y, hand_z]
  hand_velocity: []                # [] = central differences of the position
  hand_palm_normal: [normal_x, normal_y, normal_z]
  hand_yaw: yaw
  hand_grab: grab                  # [0, 1]; grabbed when >= 0.5
  hand_tracked: tracked            # 0 rows may leave hand fields empty: they repeat the last row
  effector_position: [gripper_x, gripper_y, gripper_z]
  effector_yaw: gripper_yaw
  episode: ""                      # "" = one episode per file, named after the file
  target: target                   # object index, constant per episode
  group: ""                        # "" = scene.group
  split: ""                        # train/val/test per episode; "" = no stored splits: inspect and eval (eval.split: all) read the file, train refuses it
units:
  time: ms
  length: mm
  angle: deg
hand:
  frame: sensor                    # the Leap Motion's frame, stored as is
  translation: [0, 0, 0]           # used with frame: world (p_sensor = R p_world + t)
  rpy_deg: [0, 0, 0]
scene:                             # world frame, metres; or scene_file: scenes.yaml
  objects:                         # x, y, z_base, radius, height
    - [0.45, -0.20, 0.0, 0.03, 0.12]
    - [0.45, 0.00, 0.0, 0.03, 0.12]
    - [0.45, 0.20, 0.0, 0.03, 0.12]
  obstacles: []
  start: [0.10, 0.0, 0.20]
  goal: [0.20, 0.35, 0.05]
  target: 0                        # when there is no target column
  group: recorded
# episodes:                        # per-episode overrides: target, group, or a whole scene
#   trial_03: {target: 2}
