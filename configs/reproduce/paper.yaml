# The thesis's dataset sizes and architectures, with training lengths a 2-core
# CPU finishes in about half an hour. Its report is committed under
# experiments/reproduce/paper/.
#   teleintent reproduce --profile paper
name: paper
description: >-
  Paper profile: the thesis-sized pick-and-place dataset (467 episodes), the
  shipped grasp dataset (960 episodes of 100x100 depth frames, twice the
  thesis's 480) and the thesis's architectures
  (Beta-LSTM 100-50-20, blended MLP, CNN-BiLSTM autoencoder at the lean widths
  of docs/models.md, LSTM-MDN with 5 components), every training shortened to
  what this 2-core CPU finishes in about half an hour.
out: experiments/reproduce/paper
# the plain PyTorch Beta-LSTM of issue 15 on this profile's data, written by
#   /usr/bin/python3 scripts/reference_beta_lstm.py --train experiments/reproduce/paper/data/pick_place.h5 \
#     --score experiments/reproduce/paper/data/pick_place_zoo.h5 --out experiments/reference/beta_lstm_paper.json
reference_lstm: experiments/reference/beta_lstm_paper.json
threads: 2
jobs: 2
shortened:
  - "Beta-LSTM and blended MLP: early stopping on the validation loss (patience 15, at most 150 epochs) instead of the thesis's fixed 279 / 278 epochs; the blended MLP is trained on the 30 % of training episodes held out from the LSTM (hold-out blending), not out-of-fold."
  - "Autoencoder: at most 12 epochs (early stopping, patience 5) instead of 165, over non-overlapping 7-frame windows (stride 7: every frame once per epoch instead of in 7 window positions), at half the lean net's widths with skip connections into the decoder (docs/grasp.md), about 55 s per epoch on 2 threads."
  - "LSTM-MDN: trained on the frozen encoder's features computed once and cached, at most 13 epochs (thesis 45; the shipped config stops early with patience 10, at most 60); the stages' logs say at which epoch each network reached its best validation loss."
  - "Table 4.1 sweep and the recipe ablation: the Beta-LSTM defaults per point but early stopping after 8 epochs without improvement instead of 15 (the recipe sweep in 209 s instead of 431 s; its slowest-converging point, the thesis's param loss, 74.3 % instead of 77.0 % validation reach correct rate), 2 workers with one thread each."
  - "Operator transfer (beyond the thesis): the seven leave-one-style-out Beta-LSTMs stop early after 8 epochs without improvement instead of 15."
stages:
  # both sweeps (sweep_recipe mirrors these settings): the target stages within issue 15's 15 minutes
  sweep_feature_selection:
    set: {set.train.patience: 8}
  transfer_train_beta_lstm:
    set: {train.patience: 8}
  train_autoencoder:
    set: {train.epochs: 12}
  # the hand-only ablation stage inherits it
  train_lstm_mdn:
    set: {train.epochs: 13}
