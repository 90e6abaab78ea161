# Topic spec of `teleintent import rosbag` and of the teleintent_ros node
# (docs/import.md, docs/ros.md): which topic and message field carries each
# schema-v1 field, the units and frame, and the scene. One bag = one episode,
# named after the file.
#   teleintent import rosbag --spec configs/import/rosbag_pick_place.yaml trial_*.bag --out data/mine.h5
# A field is {topic, field}: `field` is a path into the messages, e.g.
# pose.position (geometry_msgs/PoseStamped), data (std_msgs/Float32),
# hands[0].palm_position (a Leap-style driver message). Its leaf must be a
# number, a numeric array or a message of numbers (Point, Vector3, Quaternion).
rate_hz: 60
generator: my stack via teleintent import rosbag
stamp: header           # header.stamp (messages without a header: their record/arrival time) | receipt
max_age: 0.1            # s: samples whose latest message on some field is older are dropped
length: m               # unit of positions and velocities (m | cm | mm)
hand_frame:
  frame: sensor         # the Leap Motion's frame, stored as is (world: p_sensor = R p_world + t)
  translation: [0, 0, 0]
  rpy_deg: [0, 0, 0]
hand:
  position: {topic: /leap_motion/hand, field: "hands[0].palm_position"}   # the samples
  velocity: {topic: /leap_motion/hand, field: "hands[0].palm_velocity"}   # topic "" = central differences
  palm_normal: {topic: /leap_motion/hand, field: "hands[0].palm_normal"}  # or a quaternion rotating palm_axis
  palm_axis: [0, -1, 0]
  yaw: {topic: "", field: ""}                                             # "" = 0; a quaternion gives its yaw about z
  grab: {topic: /leap_motion/hand, field: "hands[0].grab_strength"}       # [0, 1]; grabbed when >= 0.5
  tracked: {topic: "", field: ""}                                         # "" = always tracked
effector:
  position: {topic: /gripper/pose, field: pose.position}                  # world frame
  yaw: {topic: /gripper/pose, field: pose.orientation}
frame_id: world         # teleintent_ros: frame of the RViz markers
scene:                  # world frame, metres; or scene_file: scenes.yaml
  objects:              # x, y, z_base, radius, height
    - [0.45, -0.20, 0.0, 0.03, 0.12]
    - [0.45, 0.00, 0.0, 0.03, 0.12]
    - [0.45, 0.20, 0.0, 0.03, 0.12]
  obstacles: []
  start: [0.10, 0.0, 0.20]
  goal: [0.20, 0.35, 0.05]
  target: 0
  group: recorded
# episodes:             # per-bag overrides (by file stem): target, group, or a whole scene
#   trial_03: {target: 2}
# splits: {train: [trial_01, trial_02], val: [], test: [trial_03]}
