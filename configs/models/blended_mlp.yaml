# Blended model (thesis §3.2.4, Fig. 3.5): LSTM output + goal posterior (+ scene for combine residual, mlp) -> object.
# teleintent train --config configs/models/blended_mlp.yaml
name: blended_mlp
seed: 1
blend:
  lstm_run: latest         # newest experiments/runs/beta_lstm-*; or a run folder
  phase: reach
  max_obstacles: 2
model:
  kind: blended_mlp
  dense1: 50
  dense2: 20
  dropout: 0.1
  combine: pool            # w_lstm log p_lstm + w_base log p_base, weights from the two predictions' confidence (docs/models.md); residual, mlp (the thesis's)
train:
  epochs: 150
  batch_size: 512          # thesis
  lr: 0.001
  patience: 15
