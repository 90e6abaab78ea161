# Thesis Table 4.1: 7 vs 13 features x absolute vs relative hand position (Beta-LSTM).
# The thesis's "validation result" is undefined; each point reports the per-step
# correct rate on the validation split over all steps (reach and carry) and over
# the reach only (BRIEF §5).
#   teleintent sweep --config configs/sweeps/feature_selection.yaml --jobs 2
name: feature_selection
command: train
base: configs/models/beta_lstm.yaml
points:
  - label: "13 absolute known"
    set: {data.features: [grab, hand_velocity, hand_position_abs, object_positions]}
  - label: "7 absolute unknown"
    set: {data.features: [grab, hand_velocity, hand_position_abs]}
  - label: "13 relative known"
    set: {data.features: [grab, hand_velocity, hand_position_rel, object_positions]}
  - label: "7 relative unknown"
    set: {data.features: [grab, hand_velocity, hand_position_rel]}
  # beyond the thesis: the effector and the objects in the object line's frame
  - label: "line frame (scene-aware)"
    set: {data.features: [grab, hand_velocity, effector_line, effector_velocity_line, objects_line]}
metrics: [val_correct_all, val_correct_reach]
reference_title: "Thesis Table 4.1 (%)"
reference:
  "13 absolute known": 83.38
  "7 absolute unknown": 84.08
  "13 relative known": 98.29
  "7 relative unknown": 98.59
