# Beta-LSTM of the target-object task (thesis §3.2.2, Fig. 3.4, Table 4.2).
# teleintent train --config configs/models/beta_lstm.yaml
# The thesis's recipe: --set data.file=data/pick_place.h5 --set model.loss=param
#   --set 'data.features=[grab, hand_velocity, hand_position_rel]'
name: beta_lstm
seed: 1
# The fused LSTM's small matrix products gain nothing from a second torch
# thread (12 quick-profile epochs: 28.9 s on 1 thread, 30.9 s on 2), so this
# model keeps one even under --threads 2 (docs/configuration.md).
compute_threads: {intra_op: 1}
data:
  # the operator zoo (configs/sim/pick_place_zoo.yaml: seven operator styles
  # mixed), so that no one operator's habits are learned as the task; on the
  # default dataset's test split it scores as well as training on that dataset
  # (docs/models.md). The thesis's single operator: data/pick_place.h5
  file: data/pick_place_zoo.h5
  # scene-aware features in the object line's frame (docs/models.md); the
  # thesis's 7: [grab, hand_velocity, hand_position_rel]
  features: [grab, hand_velocity, effector_line, effector_velocity_line, objects_line]
  axes: xyz
  lookback: 7              # thesis look-back; 0 = whole prefix (stateful)
  phase: all
  blend_fraction: 0.3      # train-split episodes held out for the blended model
  # the LSTM also trains on each training episode's left-right mirror image
  # (data/mirror.h): on eight files of the independent simulator +0.4 to +0.7
  # points over the recipe without it at each of three seeds, ahead in 22 of
  # 24 cells (docs/transfer.md, "Augmenting the target LSTM"); the LSTM then
  # trains about twice as long per epoch
  mirror: true
model:
  kind: beta_lstm
  hidden: 100
  dense1: 50
  dense2: 20
  dropout: 0.1
  loss: cell               # cell (-log P(target's cell)) | nll (Beta NLL at the target's u) | param (thesis)
                           # cell: +5.5 points reach correct rate over nll on the default test split (docs/models.md)
train:
  epochs: 150
  batch_size: 512          # thesis
  lr: 0.001
  schedule: plateau
  patience: 15
