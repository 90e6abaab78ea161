# Scores the Beta-LSTM, the goal-posterior baseline and the blended model on
# the test split (thesis Tables 4.2, 4.3; Figs. 3.3, 4.1, 4.2).
# teleintent eval --config configs/eval/pick_place.yaml
name: eval_pick_place
seed: 1
eval:
  task: target
  lstm_run: latest
  blended_run: latest
  file: ""                 # empty: the LSTM run's data file
  split: test
  bins: 20
  bootstrap: 2000
