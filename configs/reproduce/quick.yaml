# The README's main job: every table and figure of the thesis, regenerated in
# about 5 minutes on a 2-core CPU.
#   teleintent reproduce --profile quick        (report: experiments/reproduce/quick/REPORT.md)
name: quick
description: >-
  Quick profile: the full default pick-and-place dataset (467 episodes), a
  240-episode grasp dataset and short trainings, so that every table and figure
  exists after about 5 minutes; the numbers are not the converged ones (see the
  paper profile).
out: experiments/reproduce/quick
threads: 2
jobs: 2
shortened:
  - "Grasp dataset: 30 scene settings (240 episodes, test 32, val 32) instead of 60 (480): the autoencoder is the costliest stage. With 12 scenes and 5 autoencoder epochs (this profile before 2026-12-24, 2.4 min in all) the shipped grasp network, trained over a camera pose per scene, fell below the ray baseline (49.6 against 53.8 %)."
  - "Beta-LSTM: at most 7 epochs (thesis: 279); blended MLP: at most 30 (thesis: 278). At 10 epochs both quick Beta-LSTMs (default operator and zoo) had their best validation loss at epoch 6."
  - "Autoencoder: 8 epochs (thesis: 165)."
  - "LSTM-MDN: at most 8 epochs (thesis: 45)."
  - "Table 4.1 sweep and the recipe ablation: 2 epochs per point."
  - "Operator transfer: no leave-one-style-out rows (the paper profile has all seven)."
  - "Operator zoo: 350 episodes per file instead of 1400 (the shipped models train on it)."
  - "Assistance in closed loop: 140 scenes (about 20 per style) instead of 700."
transfer_styles: []
stages:
  simulate_grasp:
    set: {sim.scenes: 30, sim.splits.test_scenes: 4, sim.splits.val_scenes: 4}
  train_beta_lstm:
    set: {train.epochs: 7}
  train_blended_mlp:
    set: {train.epochs: 30}
  train_autoencoder:
    set: {train.epochs: 8}
  train_lstm_mdn:
    set: {train.epochs: 8}
  sweep_feature_selection:
    set: {set.train.epochs: 2}
  simulate_zoo:
    set: {sim.episodes: 350}
  assist:
    set: {assist.episodes: 140}
