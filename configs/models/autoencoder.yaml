# CNN-BiLSTM autoencoder of the point-of-grasp task (thesis §3.3.1, Fig. 3.6):
# 7 depth frames (100x100) -> 7 object masks. Layer sizes: docs/grasp.md.
# teleintent train --config configs/models/autoencoder.yaml
name: autoencoder
seed: 1
data:
  file: data/grasp.h5
  window: 7
  stride: 7          # non-overlapping windows: ~12 min per epoch on 2 threads (docs/performance.md)
model:
  kind: conv_bilstm_ae
  loss: mse          # thesis; or bce
train:
  epochs: 20
  batch_size: 64     # thesis Table 4.4
  lr: 0.001
  patience: 5
