# Topic spec for grasp recordings (scenario B: depth camera + hand), read by
# `teleintent import rosbag` and by teleintent_ros with an lstm_mdn run
# (docs/import.md#rosbag, docs/ros.md). One bag = one episode.
#   teleintent import rosbag --spec configs/import/rosbag_grasp.yaml grasp_*.bag --out data/my_grasp.h5
#   teleintent_ros --run experiments/runs/lstm_mdn-... --spec configs/import/rosbag_grasp.yaml
# Labels are derived: contact = the first tracked sample with grab >= contact.grab_threshold;
# the palm ray (hand position along the palm normal, world frame) gives the
# contact point, segment (object top/side) and grasp type; the target is the
# object hit; the mask marks stored pixels whose camera ray hits an object.
scenario: grasp
rate_hz: 60
generator: my stack via teleintent import rosbag
stamp: header
max_age: 0.1
length: m
hand_frame:              # the Leap's pose: p_sensor = R p_world + t (used for the labels and markers)
  frame: sensor
  rpy_deg: [-90, 0, 0]   # the simulator's Leap: world = origin + (x, -z, y)_sensor
  translation: [0, -0.05, 0.15]
hand:
  position: {topic: /leap_motion/hand, field: "hands[0].palm_position"}
  velocity: {topic: /leap_motion/hand, field: "hands[0].palm_velocity"}
  palm_normal: {topic: /leap_motion/hand, field: "hands[0].palm_normal"}
  grab: {topic: /leap_motion/hand, field: "hands[0].grab_strength"}
effector:
  position: {topic: /gripper/pose, field: pose.position}
  yaw: {topic: /gripper/pose, field: pose.orientation}
depth:
  image: /camera/depth/image_raw          # sensor_msgs/Image 16UC1 (mm) or 32FC1 (m)
  camera_info: /camera/depth/camera_info  # or camera.K below
  crop: 360                               # centred square crop (native px)
  image_size: 100                         # valid-minimum downsampling to 100 x 100
contact:
  grab_threshold: 0.9
camera:
  T_world_cam:           # camera -> world, row-major 4x4 (the simulator's default camera)
    - [1.0, 0.0, 0.0, 0.0]
    - [0.0, -0.86587, 0.50028, 0.05]
    - [0.0, -0.50028, -0.86587, 0.95]
    - [0.0, 0.0, 0.0, 1.0]
frame_id: world
scene:
  objects:               # x, y, z_base, radius, height
    - [-0.12, 0.55, 0.0, 0.035, 0.14]
    - [0.0, 0.62, 0.0, 0.03, 0.10]
    - [0.12, 0.55, 0.0, 0.04, 0.12]
    - [0.0, 0.48, 0.0, 0.03, 0.16]
  obstacles: []
  start: [0.0, 0.25, 0.25]
  goal: [0.0, 0.25, 0.25]   # unused in this scenario (the schema stores it)
