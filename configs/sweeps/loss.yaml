# Ablation: training loss of the Beta-LSTM (thesis parameter regression vs
# NLL of the target coordinate vs the target cell's probability) x dropout.
#   teleintent sweep --config configs/sweeps/loss.yaml --jobs 2
name: loss
command: train
base: configs/models/beta_lstm.yaml
axes:
  - key: model.loss
    values: [param, nll, cell]
  - key: model.dropout
    values: [0.0, 0.1]
metrics: [val_correct_reach, val_correct_all]
