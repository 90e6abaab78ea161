# Ablation: look-back window of the Beta-LSTM (0 = stateful, whole prefix).
#   teleintent sweep --config configs/sweeps/lookback.yaml --jobs 2
name: lookback
command: train
base: configs/models/beta_lstm.yaml
axes:
  - key: data.lookback
    values: [1, 3, 7, 15, 30, 0]
metrics: [val_correct_reach, val_correct_all]
