# Scores the LSTM-MDN (mixture mean and top component) and the ray baseline
# on the grasp test split (thesis Tables 4.4, 4.5, 4.6; Figs. 4.3 - 4.7).
# teleintent eval --config configs/eval/grasp.yaml
name: eval_grasp
seed: 1
eval:
  task: grasp
  mdn_run: latest          # newest experiments/runs/lstm_mdn-*; its autoencoder run comes with it
  file: ""                 # empty: the autoencoder run's data file
  split: test
  bins: 20
  bootstrap: 2000
