# Beta-GRU of the target-object task: the Beta-LSTM's data, loss and head
# (thesis Fig. 3.4) over a GRU cell instead of the LSTM (runs/model_kinds.h).
# teleintent train --config configs/models/beta_gru.yaml
# Blend over it: teleintent train --config configs/models/blended_mlp.yaml --set blend.lstm_run=latest:beta_gru
# It has no fused run-time path: predict and bench run it through libtorch.
name: beta_gru
seed: 1
compute_threads: {intra_op: 1}
data:
  file: data/pick_place_zoo.h5   # the operator zoo, as configs/models/beta_lstm.yaml
  features: [grab, hand_velocity, effector_line, effector_velocity_line, objects_line]
  axes: xyz
  lookback: 7
  phase: all
  blend_fraction: 0.3
model:
  kind: beta_gru
  hidden: 64               # a GRU of 64 units has ~0.6x the LSTM(100)'s recurrent weights
  dense1: 50
  dense2: 20
  dropout: 0.1
  loss: cell
train:
  epochs: 150
  batch_size: 512
  lr: 0.001
  schedule: plateau
  patience: 15
